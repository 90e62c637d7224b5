"""Checkpoints: weights, optimizer, counters, RNG states and the config, written atomically.

Files are `checkpoints/ckpt_<iteration>.pt`, loaded with `torch.load(weights_only=True)`
(no arbitrary pickles), and only the last K are kept.
"""

from __future__ import annotations

import os
import random
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch

from colmar.errors import ColmarError

FORMAT = "colmar-checkpoint-v1"
_NAME = re.compile(r"ckpt_(\d+)\.pt$")


class CheckpointError(ColmarError):
    """A checkpoint file is missing, truncated, foreign or from an incompatible run."""


def rng_states() -> dict:
    numpy_state = np.random.get_state()
    return {"python": list(random.getstate()[1]), "python_pos": random.getstate()[2],
            "numpy": torch.from_numpy(numpy_state[1].astype(np.int64)), "numpy_pos": int(numpy_state[2]),
            "torch": torch.get_rng_state()}


def restore_rng_states(states: dict) -> None:
    random.setstate((3, tuple(states["python"]), states["python_pos"]))
    np.random.set_state(("MT19937", states["numpy"].numpy().astype(np.uint32), states["numpy_pos"]))
    torch.set_rng_state(states["torch"])


def checkpoint_path(run_dir: str | Path, iteration: int) -> Path:
    return Path(run_dir) / "checkpoints" / f"ckpt_{iteration:06d}.pt"


def list_checkpoints(run_dir: str | Path) -> list[Path]:
    folder = Path(run_dir) / "checkpoints"
    if not folder.is_dir():
        return []
    return sorted((p for p in folder.iterdir() if _NAME.search(p.name)), key=lambda p: int(_NAME.search(p.name)[1]))


def save_checkpoint(run_dir: str | Path, payload: dict, keep: int) -> Path:
    path = checkpoint_path(run_dir, payload["iteration"])
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    except OSError as error:
        raise _write_error(run_dir, path, error) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            torch.save({"format": FORMAT, **payload}, handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)  # readers see the old file or the whole new one, never half
    except OSError as error:  # a full disk (ENOSPC), an I/O error (EIO), ...
        raise _write_error(run_dir, path, error) from None
    except RuntimeError as error:
        # Ctrl-C inside torch.save comes out as its zip writer failing to close ("unexpected pos"): an interrupt
        if isinstance(error.__context__, KeyboardInterrupt):
            raise KeyboardInterrupt from None
        raise
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    for old in list_checkpoints(run_dir)[:-keep]:
        old.unlink()
    return path


def _write_error(run_dir: str | Path, path: Path, error: OSError) -> CheckpointError:
    earlier = [p for p in list_checkpoints(run_dir) if p != path]
    kept = (f"the previous checkpoint {earlier[-1]} is intact; after freeing the problem continue with "
            f"`colmar train --resume {run_dir}`") if earlier else "no earlier checkpoint exists"
    return CheckpointError(f"{path}: could not write the checkpoint ({error.strerror or error}); {kept}")


def load_checkpoint(path: str | Path) -> dict:
    path = Path(path)
    if path.is_dir():
        found = list_checkpoints(path)
        raise CheckpointError(f"{path}: a folder, not a checkpoint file; pass a .pt file"
                              + (f", e.g. its latest, {found[-1]}" if found else ""))
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        with warnings.catch_warnings():  # torch warns about foreign pickles before failing on them
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # truncated zip, foreign pickle, random bytes...
        # torch's own text advises weights_only=False (an unsafe load) and runs to many lines: not passed on.
        raise CheckpointError(f"{path}: not a readable COLMAR checkpoint (corrupt, truncated or not a torch "
                              f"file: {type(error).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a COLMAR checkpoint (expected format {FORMAT!r})")
    return payload


def latest_checkpoint(run_dir: str | Path) -> Path:
    checkpoints = list_checkpoints(run_dir)
    if not checkpoints:
        raise CheckpointError(f"{run_dir}: no checkpoints in {Path(run_dir) / 'checkpoints'}")
    return checkpoints[-1]
