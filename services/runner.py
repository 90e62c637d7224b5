"""What the service does with one job, in one function (`run_job`), in the service's process.

1. the evaluation protocol over the job's methods x scenes x N x T x seeds (`colmar.eval`);
2. for each method in `reconstruct`, one episode (first scene, N, T and seed) saved with its
   128x96 RGB-D views, TSDF mesh and map figures, a 3DGS fit to it, scored on the
   scene's held-out test views;
3. everything logged to W&B as a run of job type "eval", and to files:

    JOB_DIR/eval/                results.jsonl, summary.csv, tables.md, figures/ (as `colmar evaluate`)
    JOB_DIR/episodes/<method>/   views.npz, tsdf_points.npz, tsdf_mesh.ply, map_progress.png, trajectories.png
    JOB_DIR/splats/<method>/     gaussians.ply, test_views.png, metrics.json
    JOB_DIR/wandb/               the W&B run files
    JOB_DIR/result.json          what `colmar service show` prints
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from colmar import jsonout
from services.jobs import JobSpec

# the 3DGS metrics of a job, with the digits its table shows
PHOTOMETRIC = {"psnr": 2, "psnr_observed": 2, "ssim": 3, "lpips": 3, "depth_l1_cm": 1, "unseen_error_pct": 1,
               "tsdf_mesh_psnr": 2, "train_psnr": 2, "nearest_view_m": 2}


def photometric_line(metrics: dict, keys=tuple(PHOTOMETRIC)) -> str:
    """`psnr 24.1, ...` of a fit's metrics as read back from the store (null: undefined, e.g. nothing observed)."""
    return ", ".join(f"{key} {'n/a' if metrics.get(key) is None else metrics[key]}" for key in keys)


def reconstruct_method(spec: JobSpec, method: str, env_config, job_dir: Path) -> dict:
    from colmar.eval.plan import Episode, episode_config, method_file_name
    from colmar.rollout import run_episode
    from colmar.scenes.spec import parse_scene_specs
    from colmar.splat.reconstruct import reconstruct_episode

    # The episode `fit_title` names: the job's first scene, N, T and seed, as the protocol runs it.
    first = Episode(method, parse_scene_specs(spec.scenes)[0], spec.agents[0], spec.budgets[0], spec.seeds[0])
    name = method_file_name(method)
    episode, splat = job_dir / "episodes" / name, job_dir / "splats" / name
    run_episode(method, [first.source], episode_config(env_config, first), first.seed, save_episode=episode,
                figures=episode)
    return reconstruct_episode(episode, splat, iterations=spec.splat_iterations, score_tsdf_mesh=True)


def fit_title(spec: JobSpec, test_views: int) -> str:
    """What a job's 3DGS fits are scored on and fitted to (the table's and the figure's title)."""
    return (f"3DGS on {test_views} held-out test views (N = {spec.agents[0]}, T = {spec.budgets[0]}, "
            f"seed {spec.seeds[0]}, first scene; {spec.splat_iterations} steps)")


def splat_table(spec: JobSpec, reconstructions: dict[str, dict]) -> str:
    """The photometric columns of the main comparison: one 3DGS fit per method, on held-out test views."""
    from colmar.baselines import method_label
    from colmar.eval.report import markdown_table

    header = ["method", "PSNR (dB) ↑", "PSNR observed (dB) ↑", "SSIM ↑", "LPIPS ↓", "depth L1 (cm) ↓",
              "error on unseen surfaces (%)", "the team's TSDF mesh: PSNR (dB)",
              "PSNR on the episode's own views (dB)", "test view to nearest episode camera (m)", "Gaussians"]
    rows = [[method_label(method), *(f"{metrics[key]:.{digits}f}" for key, digits in PHOTOMETRIC.items()),
             str(metrics["gaussians"])] for method, metrics in reconstructions.items()]
    test_views = next(iter(reconstructions.values()))["test_views"]
    return "\n".join([f"## {fit_title(spec, test_views)}", "", *markdown_table(header, rows)])


def wandb_metrics(summary: list[dict], reconstructions: dict[str, dict]) -> dict[str, float]:
    """Flat W&B keys: `<label>/N2_T100/coverage_mean`, `<label>/3dgs/psnr`, ..."""
    from colmar.baselines import method_label
    from colmar.eval.statistics import METRICS

    flat = {}
    for entry in summary:
        prefix = f"{entry['label']}/N{entry['agents']}_T{entry['budget']}"
        for metric in METRICS:
            flat[f"{prefix}/{metric}_mean"] = entry[f"{metric}_mean"]
            flat[f"{prefix}/{metric}_se"] = entry[f"{metric}_se"]
    for method, metrics in reconstructions.items():
        for key in (*PHOTOMETRIC, "gaussians", "seconds"):
            flat[f"{method_label(method)}/3dgs/{key}"] = metrics[key]
    return flat


def plot_splat_comparison(spec: JobSpec, reconstructions: dict[str, dict], job_dir: Path) -> None:
    """splats/photometric.png (the fitted methods' PSNR and where their colour error lies) and
    splats/psnr_by_distance.png (each test view's PSNR against its distance to the episode's cameras)."""
    from colmar.baselines import method_label
    from colmar.eval.figures import plot_photometric
    from colmar.eval.plan import method_file_name
    from colmar.splat.figures import plot_psnr_by_distance

    fits = {method_label(method): json.loads((job_dir / "splats" / method_file_name(method) / "metrics.json")
                                             .read_text()) for method in reconstructions}
    title = fit_title(spec, next(iter(fits.values()))["test_views"])
    plot_photometric(fits, job_dir / "splats" / "photometric.png", title)
    plot_psnr_by_distance(fits, job_dir / "splats" / "psnr_by_distance.png", title)


def job_figures(job_dir: Path, reconstructions: dict[str, dict]) -> dict[str, Path]:
    """W&B keys of the job's figures: coverage curves, and per fitted method its map progress and test views."""
    from colmar.baselines import method_label
    from colmar.eval.plan import method_file_name

    figures = {f"coverage/{path.stem}": path for path in sorted((job_dir / "eval" / "figures").glob("*.png"))}
    for method in reconstructions:
        name, label = method_file_name(method), method_label(method)
        figures[f"{label}/map_progress"] = job_dir / "episodes" / name / "map_progress.png"
        figures[f"{label}/3dgs/test_views"] = job_dir / "splats" / name / "test_views.png"
    if reconstructions:
        figures["3dgs/photometric"] = job_dir / "splats" / "photometric.png"
        figures["3dgs/psnr_by_distance"] = job_dir / "splats" / "psnr_by_distance.png"
    return figures


def run_job(job_id: str, spec: JobSpec, job_dir: str | Path, tracking: dict) -> dict:
    """Run `spec`, write its files under `job_dir` and its W&B run; return the result `show` prints."""
    from cluster.evaluation import ray_executor
    from colmar.config import from_dict
    from colmar.env import EnvConfig
    from colmar.eval import run_evaluation
    from colmar.train.config import TrackingConfig
    from colmar.train.tracking import Tracker

    started = time.perf_counter()
    job_dir = Path(job_dir)
    # An attempt killed with its service left files (and perhaps a W&B run) of its own: a job's folder holds
    # one attempt only, and result.json, written last, is what makes it a finished job.
    shutil.rmtree(job_dir, ignore_errors=True)
    job_dir.mkdir(parents=True)
    env_config = from_dict(EnvConfig, spec.env)
    evaluation = run_evaluation(spec.methods, spec.scenes, spec.agents, spec.budgets, spec.seeds, job_dir / "eval",
                                executor=ray_executor(spec.workers), config=env_config, show_progress=False)
    reconstructions = {method: reconstruct_method(spec, method, env_config, job_dir) for method in spec.reconstruct}
    tables = job_dir / "eval" / "tables.md"
    if reconstructions:
        tables.write_text(tables.read_text().rstrip("\n") + "\n\n" + splat_table(spec, reconstructions))
        plot_splat_comparison(spec, reconstructions, job_dir)
    result = {"job": job_id, "out": str(job_dir.resolve()), "summary": evaluation["summary"],
              "reconstructions": reconstructions, "tables": tables.read_text(),
              "seconds": round(time.perf_counter() - started, 1)}
    tracker = Tracker(from_dict(TrackingConfig, {**tracking, "upload_checkpoints": False}), job_dir,
                      run_id=f"eval-{job_id}", resolved_config={"job": job_id, **json.loads(spec.to_json())},
                      job_type="eval")
    step = int(spec.origin.get("iteration", 0))
    try:
        tracker.log(wandb_metrics(evaluation["summary"], reconstructions), step=step)
        tracker.log_media(job_figures(job_dir, reconstructions), {"summary": evaluation["summary"]}, step=step)
    finally:
        tracker.finish()
    (job_dir / "result.json").write_text(jsonout.dumps(result, indent=2) + "\n")
    return result
