"""End to end, as a user runs it: `colmar train` with 2 Ray workers, whose evaluation hook queues the
final checkpoint on the evaluation service (with a tiny 3DGS fit), waits for it, and says where it is."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from colmar.splat.export import load_ply
from tests.wandb_records import history_rows, read_records

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "WANDB_MODE": "offline"}


@pytest.mark.smoke
@pytest.mark.slow  # 2 min; `make smoke` and `make test-slow` run it, `make demo` does the same job at demo size
def test_train_then_evaluation_job_with_reconstruction(tmp_path):
    run_dir = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "colmar", "train", "--config", "configs/ci.yaml", "--workers", "2", "--iterations", "2",
         "--run-dir", str(run_dir), "--quiet", "train.eval_every=2", "evaluation.baselines=random",
         "evaluation.seeds=1", "evaluation.splat_iterations=30"],
        cwd=REPO, env=ENV, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    match = re.search(r"^evaluation (train-\w+-iter000002): done, (\S+)$", done.stdout, re.M)
    assert match, done.stdout
    job_id, job_dir = match.group(1), Path(match.group(2))
    assert job_dir == run_dir / "eval-service" / "jobs" / job_id

    result = json.loads((job_dir / "result.json").read_text())
    assert [entry["label"] for entry in result["summary"]] == ["iter-2", "random"]
    rows = [json.loads(line) for line in (job_dir / "eval" / "results.jsonl").read_text().splitlines()]
    assert [row["agents"] for row in rows] == [2, 2] and all(row["budget"] == 16 for row in rows)
    (method, splat), = result["reconstructions"].items()
    assert method.startswith("ckpt:") and str(run_dir / "eval-checkpoints" / "ckpt_000002.pt") in method
    assert np.isfinite(splat["psnr"]) and splat["iterations"] == 30
    assert len(load_ply(job_dir / "splats" / "iter-2" / "gaussians.ply")["means"]) == splat["gaussians"]

    run_file, = sorted((job_dir / "wandb").glob("offline-run-*/run-*.wandb"))
    records = read_records(run_file)
    assert next(r.run for r in records if r.WhichOneof("record_type") == "run").job_type == "eval"
    assert history_rows(records)[-1]["iter-2/3dgs/psnr"] == pytest.approx(splat["psnr"])
