"""`colmar bench splat-scaling`: how the default 3DGS fit scales with the scene (issue 22).

For each scene: a frontier team (N agents, `--budget-per-room` steps per room, every step taken) saves its
episode; the default fit (`colmar reconstruct`) runs in a fresh process pinned to one core, so its peak resident
memory is its own. Up to `--parallel` fits run at once, each on a core of its own (one thread each, as a default
fit). The table gives, per scene: the mesh and observed areas, the Gaussian budget and count, fit seconds, peak
memory, train and held-out PSNR. "Linear in area" is read off the cost per observed m² of each scene against
the smallest one's (the baseline measured in the same run): <= 1 is at most linear.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from colmar.app.bench.common import machine_description, on_single_cores, peak_rss_mib, report
from colmar.errors import ColmarError

DEFAULT_SCENES = ("procedural:7:rooms=1", "procedural:7:rooms=2", "procedural:7:rooms=4", "procedural:7:rooms=6",
                  "../shared/scenes/living-room.ply:up=y", "../shared/scenes/bathroom.ply:up=y")


def _available(spec: str) -> bool:
    """A default scene is measured where it is present (the shared rooms sit beside the repository)."""
    path = spec.split(":")[0]
    if spec.startswith("procedural") or Path(path).exists():
        return True
    print(f"skipping {spec}: {path} not found", flush=True)
    return False


def rooms_of(source) -> int:
    return source.rooms or 1


def save_frontier_episode(spec: str, folder: Path, agents: int, budget_per_room: int, seed: int) -> dict:
    """The frontier team's episode of `spec` in `folder` (all budget steps: every view a fit can use)."""
    from colmar.config import load_config
    from colmar.env import EnvConfig
    from colmar.rollout import run_episode
    from colmar.scenes.spec import parse_one_scene

    source = parse_one_scene(spec, "bench splat-scaling")
    budget = budget_per_room * rooms_of(source)
    config = load_config(EnvConfig, None, [f"num_agents={agents}", f"budget={budget}", "end_without_frontier=false"])
    row = run_episode("frontier", [source], config, seed, save_episode=folder)
    return {"spec": spec, "scene": row["scene"], "rooms": rooms_of(source), "budget": budget,
            "coverage": row["coverage"], "mesh_area_m2": round(float(source.load().mesh.area), 1)}


def fit_and_measure(episode: str, out: str, iterations: int, overrides=()) -> dict:
    """The default fit of `episode` in this (fresh, pinned) process, with its peak resident memory: through the
    fit (read when scoring starts) and overall (scoring renders and scores every test view at once)."""
    from colmar.splat.reconstruct import reconstruct_episode

    peaks = {}

    def progress(step, record):
        if record.get("phase") == "scoring":
            peaks["fit"] = peak_rss_mib()

    result = reconstruct_episode(episode, out, backend="cpu", iterations=iterations, progress=progress,
                                 overrides=overrides)
    fit = json.loads((Path(out) / "metrics.json").read_text())["fit"]
    return {**result, "fit_seconds": round(fit["seconds"], 1), "fit_peak_rss_mib": round(peaks["fit"], 1),
            "peak_rss_mib": round(peak_rss_mib(), 1)}


def run_splat_scaling_benchmark(args) -> int:
    from colmar.scenes.spec import parse_one_scene
    from colmar.splat.reconstruct import fit_config

    if args.parallel < 1:
        raise ColmarError(f"--parallel {args.parallel}: at least one fit at a time")
    if args.budget_per_room < 1:
        raise ColmarError(f"--budget-per-room {args.budget_per_room}: at least one step")
    specs = list(args.scenes) if args.scenes else [spec for spec in DEFAULT_SCENES if _available(spec)]
    for spec in specs:
        parse_one_scene(spec, "bench splat-scaling")  # a bad spec or fit setting stops here, before minutes of work
    overrides = tuple(args.overrides or ())
    fit_config(args.iterations, None, overrides)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    scenes = []
    for index, spec in enumerate(specs):
        print(f"[{index + 1}/{len(specs)}] episode of {spec} (frontier, {args.agents} agents)", flush=True)
        scenes.append(save_frontier_episode(spec, out / f"episode_{index}", args.agents, args.budget_per_room,
                                            args.seed))
    # Largest first: with fits running side by side, the long ones start early.
    order = sorted(range(len(specs)), key=lambda i: -scenes[i]["mesh_area_m2"])
    print(f"fitting {len(specs)} episodes, {args.parallel} at a time (one core each)", flush=True)
    fits = on_single_cores([(fit_and_measure, (str(out / f"episode_{i}"), str(out / f"fit_{i}"), args.iterations,
                                               overrides)) for i in order], cores=args.parallel)
    rows = []
    for i, fit in zip(order, fits):
        rows.append({**scenes[i], **{key: fit[key] for key in (
            "observed_area_m2", "gaussian_budget", "gaussians", "views", "fit_seconds", "seconds", "fit_peak_rss_mib",
            "peak_rss_mib", "train_psnr", "psnr", "psnr_surface", "ssim", "lpips", "depth_l1_cm")}})
    rows.sort(key=lambda row: specs.index(row["spec"]))
    smallest = min(rows, key=lambda row: row["observed_area_m2"])
    for row in rows:  # cost per observed m², relative to the smallest scene's: <= 1 is at most linear
        row["seconds_per_m2_vs_smallest"] = round(
            (row["fit_seconds"] / row["observed_area_m2"]) / (smallest["fit_seconds"] / smallest["observed_area_m2"]), 3)
    (out / "scaling.json").write_text(json.dumps(rows, indent=2) + "\n")
    if args.figure:
        from colmar.app.bench.figures import scaling_figure

        scaling_figure(rows, args.figure)
    payload = {"scenes": rows, "iterations": args.iterations, "parallel": args.parallel,
               "fit_overrides": list(overrides),
               "max_seconds_per_m2_vs_smallest": max(row["seconds_per_m2_vs_smallest"] for row in rows),
               "wall_seconds": round(time.perf_counter() - started, 1), **machine_description()}
    table = [(row["scene"], f"{row['mesh_area_m2']:6.1f} m² mesh, {row['observed_area_m2']:6.1f} m² seen "
                            f"({row['coverage']:.1f} %), {row['gaussians']:7,d} Gaussians (budget "
                            f"{row['gaussian_budget']:,}), fit {row['fit_seconds']:6.1f} s "
                            f"({row['seconds_per_m2_vs_smallest']:.2f}x per m²), {row['fit_peak_rss_mib']:6.0f} MiB "
                            f"(scoring {row['peak_rss_mib']:.0f}), "
                            f"train {row['train_psnr']:.2f} dB, held-out {row['psnr']:.2f} dB") for row in rows]
    if args.figure:
        table.append(("figure", str(args.figure)))
    report(f"3DGS fit scaling ({args.iterations} steps, CPU, {args.parallel} fit(s) at a time, one core each)",
           table, payload, args.json)
    return 0

