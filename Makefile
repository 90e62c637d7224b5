# The two commands a new user needs: `make demo` and `make test`.
# Each sets up the environment first (deploy/bootstrap.sh is idempotent).
VENV ?= .venv
PY := $(VENV)/bin/python
# Ray binds loopback only; W&B never tries to reach a server unless asked.
export RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER := 0
export WANDB_MODE ?= offline
export WANDB_SILENT := true

.PHONY: setup demo test test-slow test-rllib smoke bench tables gpu-bundle gpu-check clean

setup:
	@COLMAR_VENV=$(VENV) bash deploy/bootstrap.sh

demo: setup
	$(PY) -m colmar demo $(ARGS)

# The suite on TEST_PROCESSES pytest processes (pytest-xdist; 0 runs it in this one process). Much of its
# time is waiting (Ray and subprocess start-up, timeouts, polling), so two processes on two cores finish well
# before one (docs/results.md). Not more by default: each process holds torch, Open3D and Ray (~1.5 GiB).
# `make test-slow` stays in one process: its `ray stop --force` would end the Rays of tests beside it.
TEST_PROCESSES ?= 2
test: setup
	$(PY) -m pytest -n $(TEST_PROCESSES) --dist worksteal $(ARGS)

test-slow: setup
	$(PY) -m pytest -m "slow" $(ARGS)

# The RLlib adapter's tests (colmar.integrations.rllib), in a venv of its own with the rllib extra.
RLLIB_VENV ?= .venv-rllib
test-rllib:
	@COLMAR_VENV=$(RLLIB_VENV) COLMAR_EXTRAS=dev,rllib bash deploy/bootstrap.sh
	$(RLLIB_VENV)/bin/python -m pytest -m rllib $(ARGS)

smoke: setup
	$(PY) -m pytest -m smoke $(ARGS)

bench: setup
	$(PY) -m colmar bench sensing

# The paper's tables (configs/tables.yaml) from the checkpoints kept in the repository: no training, no GPU.
# Into docs/tables/, which is committed with every table's episodes: a later run, on any machine, runs only
# the episodes a changed table lacks.
tables: setup
	$(PY) -m colmar tables --out docs/tables --workers 2 $(ARGS)

# The CUDA paths (gsplat, the GPU learner) on a machine with an NVIDIA GPU; gpu-bundle packs what
# a bare GPU machine with torch needs to run deploy/gpu_check.sh (see its header).
gpu-bundle: setup
	bash deploy/gpu_bundle.sh

gpu-check: setup
	bash deploy/gpu_check.sh $(ARGS)

clean:
	rm -rf runs demo-output .pytest_cache
