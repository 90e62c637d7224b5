"""The shipped policy: the checkpoint `--method colmar` runs, packaged with COLMAR.

`colmar/policy/pretrained/colmar.pt` holds the weights and the training config of one recorded run
(its model card, README.md beside it, names the command and commit). `export_policy` writes such a
file from a training checkpoint: the model and config only (no optimizer), loadable with
`torch.load(weights_only=True)` like every checkpoint, and how it acts (sampled, as in training, or
argmax: a deployment choice, recorded in the file).
"""

from __future__ import annotations

from pathlib import Path

from colmar.errors import ColmarError

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
SHIPPED = {"colmar": "colmar.pt"}  # method name -> file in PRETRAINED_DIR


def pretrained_path(name: str = "colmar") -> Path:
    path = PRETRAINED_DIR / SHIPPED[name]
    if not path.is_file():
        raise ColmarError(f"method {name!r}: the shipped policy {path} is missing from this install (reinstall "
                          f"COLMAR, or train one: `colmar train --config configs/colmar.yaml`, then "
                          f"`colmar export-policy RUN_DIR --out {path}`)")
    return path


ACTS = ("sample", "argmax")


def export_policy(checkpoint: str | Path, out: str | Path, act: str = "sample", mask_actions: bool = False) -> Path:
    """Write the model and config of training checkpoint `checkpoint` (a file, or a run directory: its
    latest; a policy file works too) to `out`, atomically. `act` is how the policy file picks actions
    wherever it runs: `sample` from its categorical distribution (as in training), or its `argmax`.
    `mask_actions` turns the env's action mask on in the file's config (`env.action_mask`,
    `policy.action_masking`): moves known to hit the scene get no probability; the weights are the same."""
    import json

    from colmar.train.checkpoint import latest_checkpoint, load_checkpoint

    source = Path(checkpoint)
    if source.is_dir():
        source = latest_checkpoint(source)
    payload = load_checkpoint(source)
    config = json.loads(payload["config"])
    if mask_actions:
        config["env"]["action_mask"] = config["policy"]["action_masking"] = True
    return write_policy_file(out, json.dumps(config), payload["learner"]["model"], payload["iteration"],
                             payload["env_steps"], act)


def write_policy_file(out: str | Path, config_json: str, model_state: dict, iteration: int, env_steps: int,
                      act: str = "sample") -> Path:
    """A policy file (what `ckpt:PATH` and the shipped policy load) at `out`, written atomically: the
    experiment config as JSON, the `ColmarPolicy` state dict, the counters it was trained to, and `act`."""
    if act not in ACTS:
        raise ColmarError(f"act {act!r}: expected one of {', '.join(ACTS)}")
    import os
    import tempfile

    import torch

    from colmar.train.checkpoint import FORMAT

    slim = {"format": FORMAT, "config": config_json, "iteration": int(iteration), "env_steps": int(env_steps),
            "learner": {"model": model_state}, "act": act}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            torch.save(slim, handle)
        os.chmod(tmp, 0o644)  # it ships in the package: readable by every user
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out
