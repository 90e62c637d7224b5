"""deploy/: every `ray up` YAML passes Ray's own cluster-config validation; gpu_check.sh's toolkit check."""

import copy
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import torch
import yaml
from ray.autoscaler._private.util import prepare_config, validate_config

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"
CLUSTER_YAMLS = sorted(DEPLOY.glob("*.yaml"))


def test_there_is_a_cloud_and_an_on_prem_cluster():
    providers = {yaml.safe_load(path.read_text())["provider"]["type"] for path in CLUSTER_YAMLS}
    assert "local" in providers and providers - {"local"}


@pytest.mark.parametrize("path", CLUSTER_YAMLS, ids=lambda p: p.name)
def test_cluster_yaml_passes_ray_validation(path):
    config = yaml.safe_load(path.read_text())
    validate_config(prepare_config(copy.deepcopy(config)))  # what `ray up` runs before it touches a machine
    commands = " ".join(config["setup_commands"])
    assert "deploy/bootstrap.sh" in commands  # nodes install the project with its own setup script


def test_validation_is_strict_enough_to_catch_a_typo():
    config = yaml.safe_load((DEPLOY / "onprem.yaml").read_text())
    config["setup_comands"] = config.pop("setup_commands")
    with pytest.raises(jsonschema.ValidationError):
        validate_config(prepare_config(config))



def _gpu_check_with_nvcc(tmp_path: Path, release: str) -> subprocess.CompletedProcess:
    """deploy/gpu_check.sh with no stage, a stand-in nvcc of CUDA `release` first on PATH and no bundle."""
    bin_dir = tmp_path / f"cuda-{release}"
    bin_dir.mkdir()
    (bin_dir / "nvcc").write_text(f"#!/bin/sh\necho 'Cuda compilation tools, release {release}, V{release}.1'\n")
    (bin_dir / "nvcc").chmod(0o755)
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "PY": sys.executable, "STAGES": "",
           "BUNDLE": str(tmp_path / "no-bundle"), "RESULTS": str(tmp_path / "results")}
    return subprocess.run(["bash", str(DEPLOY / "gpu_check.sh")], env=env, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.skipif(torch.version.cuda is None, reason="a CPU-only torch build has no CUDA version to match")
def test_gpu_check_refuses_an_nvcc_of_another_cuda_major_before_building(tmp_path):
    major = int(torch.version.cuda.split(".")[0])
    other = _gpu_check_with_nvcc(tmp_path, f"{major - 1}.4")
    assert other.returncode == 2
    assert f"is CUDA {major - 1}.4, torch is built for CUDA {torch.version.cuda}" in other.stderr
    same = _gpu_check_with_nvcc(tmp_path, f"{major}.0")  # past the checks; no stage asked for
    assert same.returncode == 0, same.stderr
