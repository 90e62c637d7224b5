# COLMAR on your own machines (Ray's `local` provider): list the head and worker
# addresses, then `ray up deploy/onprem.yaml` from a checkout of this repository.
cluster_name: colmar-onprem

provider:
  type: local
  head_ip: 10.0.0.10  # replace with your head node
  worker_ips: [10.0.0.11, 10.0.0.12]  # replace with your worker nodes

auth:
  ssh_user: colmar
  ssh_private_key: ~/.ssh/id_ed25519

max_workers: 2
upscaling_speed: 1.0
idle_timeout_minutes: 5

file_mounts:
  "~/colmar": "."
rsync_exclude: [".venv", "runs", "wandb", ".git", "**/__pycache__"]

setup_commands:
  - cd ~/colmar && bash deploy/bootstrap.sh

head_start_ray_commands:
  - ~/colmar/.venv/bin/ray stop
  - export PATH=$HOME/colmar/.venv/bin:$PATH && ulimit -n 65536 && ray start --head --port=6379
    --dashboard-host=127.0.0.1 --autoscaling-config=~/ray_bootstrap_config.yaml --disable-usage-stats

worker_start_ray_commands:
  - ~/colmar/.venv/bin/ray stop
  - export PATH=$HOME/colmar/.venv/bin:$PATH && ulimit -n 65536 && ray start --address=$RAY_HEAD_IP:6379
    --disable-usage-stats
