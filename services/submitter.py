"""The trainer's side of the service: queue the current checkpoint every `train.eval_every` iterations.

The trainer calls `TrainingEvaluations` as its `evaluation_hook` and goes on: the
submit is one insert in the service's store. The checkpoint is copied to
RUN_DIR/eval-checkpoints/ first, because the trainer prunes its own checkpoints
while jobs may still wait for theirs. Job ids are `train-<run id>-iter<N>`, so a
resumed run that passes iteration N again queues nothing new.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from colmar.config import to_dict
from colmar.errors import ColmarError
from colmar.train.config import ExperimentConfig
from services import evaluation as service
from services.jobs import make_spec


class TrainingEvaluations:
    def __init__(self, config: ExperimentConfig, run_dir: str | Path, private_cluster: bool):
        self.config, self.run_dir = config, Path(run_dir)
        self.private_cluster = private_cluster  # the service ends with the trainer's own Ray
        settings = config.evaluation
        folder = settings.service_dir or self.run_dir / "eval-service"
        tracking = {"wandb_mode": config.tracking.wandb_mode, "project": config.tracking.project,
                    "entity": config.tracking.entity}
        self.service_folder = Path(service.start_service(folder, tracking)["folder"])
        self.submitted: list[str] = []

    def job_id(self, run_id: str, iteration: int) -> str:
        return f"train-{run_id}-iter{iteration:06d}"

    def __call__(self, trainer, checkpoint: Path) -> None:
        settings = self.config.evaluation
        kept = self.run_dir / "eval-checkpoints" / checkpoint.name
        kept.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(checkpoint, kept)
        baselines = [name.strip() for name in settings.baselines.split(",") if name.strip()]
        spec = make_spec([f"ckpt:{kept.resolve()}@iter-{trainer.iteration}", *baselines], self.config.scenes.eval,
                         [self.config.env.num_agents], [self.config.env.budget], settings.seeds,
                         to_dict(self.config.env), settings.reconstruct, settings.splat_iterations, settings.workers,
                         origin={"run_dir": str(self.run_dir.resolve()), "run_id": trainer.run_id,
                                 "iteration": trainer.iteration})
        job_id = self.job_id(trainer.run_id, trainer.iteration)
        try:
            service.submit(spec, job_id)
        except ColmarError as error:  # evaluation is a side job: training goes on without it
            print(f"colmar: warning: evaluation job {job_id} not submitted: {error}", file=sys.stderr)
            return
        self.submitted.append(job_id)

    def wait(self, show_progress: bool = True) -> list[dict]:
        """Block until every job this trainer submitted has finished (a progress bar counts them)."""
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

        from colmar.progress import progress_bar

        if not self.submitted:
            return []
        with progress_bar(TextColumn("evaluation jobs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                          TextColumn("{task.fields[current]}"), show=show_progress, transient=False) as progress:
            task = progress.add_task("eval", total=len(self.submitted), current="")

            def update(entries: list[dict]) -> None:
                running = [e["id"] for e in entries if e["state"] == "running"]
                progress.update(task, completed=sum(e["state"] in ("done", "failed") for e in entries),
                                current=f"running {running[0]}" if running else "")

            return service.wait_for(self.submitted, on_poll=update)
