"""Weights & Biases tracking; offline unless an API key is configured, never required.

Runs write W&B's own offline files under `<run_dir>/wandb/`; `wandb sync` uploads
them later. A resumed training run continues the same W&B run id.
"""

from __future__ import annotations

import netrc
import os
from pathlib import Path

from colmar.train.config import TrackingConfig


def has_api_key() -> bool:
    if os.environ.get("WANDB_API_KEY"):
        return True
    try:
        return netrc.netrc().authenticators("api.wandb.ai") is not None
    except (FileNotFoundError, netrc.NetrcParseError, OSError):
        return False


def resolve_mode(config: TrackingConfig) -> str:
    if os.environ.get("WANDB_MODE") in ("offline", "disabled", "online") and config.wandb_mode == "auto":
        return os.environ["WANDB_MODE"]
    if config.wandb_mode == "auto":
        return "online" if has_api_key() else "offline"
    return config.wandb_mode


class Tracker:
    """A thin wrapper so the trainer logs the same way whatever the mode."""

    def __init__(self, config: TrackingConfig, run_dir: Path, run_id: str, resolved_config: dict,
                 job_type: str = "train"):
        import wandb

        self.mode = resolve_mode(config)
        self.config = config
        self._wandb = wandb
        self.run = wandb.init(project=config.project, entity=config.entity, name=config.run_name or run_dir.name,
                              id=run_id, resume="allow", dir=str(run_dir), mode=self.mode,
                              config=resolved_config, job_type=job_type,
                              settings=wandb.Settings(console="off", silent=True, x_disable_stats=True))

    def log(self, metrics: dict, step: int) -> None:
        self.run.log({k: v for k, v in metrics.items() if isinstance(v, (int, float)) and v == v}, step=step)

    def log_media(self, images: dict[str, Path], tables: dict[str, list[dict]], step: int) -> None:
        """Figures as W&B images and lists of rows as W&B tables (evaluation jobs)."""
        media = {key: self._wandb.Image(str(path)) for key, path in images.items() if Path(path).is_file()}
        for key, rows in tables.items():
            if rows:
                columns = list(rows[0])
                media[key] = self._wandb.Table(columns=columns, data=[[row[c] for c in columns] for row in rows])
        if media:
            self.run.log(media, step=step)

    def log_checkpoint(self, path: Path, iteration: int) -> None:
        if self.mode == "disabled" or not self.config.upload_checkpoints:
            return
        artifact = self._wandb.Artifact(f"checkpoint-{self.run.id}", type="model", metadata={"iteration": iteration})
        artifact.add_file(str(path))
        self.run.log_artifact(artifact, aliases=["latest", f"iteration-{iteration}"])

    def finish(self) -> None:
        self.run.finish()
