"""Every `ray up` YAML in deploy/ passes Ray's own cluster-config validation."""

import copy
from pathlib import Path

import jsonschema
import pytest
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
