# COLMAR on AWS: `ray up deploy/aws.yaml`, then submit training as a Ray job (README).
# The head runs the trainer and the learner (a GPU instance: the learner uses CUDA);
# CPU workers host the rollout-worker actors.
cluster_name: colmar
max_workers: 8
upscaling_speed: 1.0
idle_timeout_minutes: 10

provider:
  type: aws
  region: us-west-2
  cache_stopped_nodes: true

auth:
  ssh_user: ubuntu

available_node_types:
  head.gpu:
    node_config:
      InstanceType: g5.2xlarge  # 1 A10G GPU, 8 vCPUs
      ImageId: ami-0a2363a9cff180a64  # Ubuntu 22.04 LTS (us-west-2); replace for other regions
      BlockDeviceMappings:
        - DeviceName: /dev/sda1
          Ebs: {VolumeSize: 120, VolumeType: gp3}
    resources: {}
    min_workers: 0
    max_workers: 0
  worker.cpu:
    node_config:
      InstanceType: c6i.4xlarge  # 16 vCPUs: 16 rollout workers at train.worker_cpus=1
      ImageId: ami-0a2363a9cff180a64
      BlockDeviceMappings:
        - DeviceName: /dev/sda1
          Ebs: {VolumeSize: 80, VolumeType: gp3}
    resources: {}
    min_workers: 1
    max_workers: 8

head_node_type: head.gpu

# The project is copied to every node and installed there by its own setup script.
file_mounts:
  "~/colmar": "."
file_mounts_sync_continuously: false
rsync_exclude: [".venv", "runs", "wandb", ".git", "**/__pycache__"]

setup_commands:
  - cd ~/colmar && bash deploy/bootstrap.sh

head_start_ray_commands:
  - ~/colmar/.venv/bin/ray stop
  - export PATH=$HOME/colmar/.venv/bin:$PATH && ulimit -n 65536 && ray start --head --port=6379
    --dashboard-host=127.0.0.1 --object-manager-port=8076 --autoscaling-config=~/ray_bootstrap_config.yaml
    --disable-usage-stats

worker_start_ray_commands:
  - ~/colmar/.venv/bin/ray stop
  - export PATH=$HOME/colmar/.venv/bin:$PATH && ulimit -n 65536 && ray start --address=$RAY_HEAD_IP:6379
    --object-manager-port=8076 --disable-usage-stats
