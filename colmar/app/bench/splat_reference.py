"""`colmar bench splat-reference`: our fit's defaults against gsplat's reference trainer, one difference at a time
(issue 22).

gsplat's `examples/simple_trainer.py` (with its `DefaultStrategy`) is the field's reference 3DGS trainer. Where our
defaults (`SplatFitConfig`) differ from it, each difference is put back to gsplat's value alone, then all at once,
on the same saved episode, and scored on the same held-out test views. gsplat's schedules are for 30,000 steps; its
`steps_scaler` scales them with the step count, and so do the variants here. A difference earns its place when
putting gsplat's value back costs held-out PSNR. The same command again (with --overwrite) reuses every fit it
finished in --out with the same episode and settings, so a stopped run continues.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from colmar.app.bench.common import machine_description, on_single_cores, report
from colmar.app.bench.splat_scaling import fit_and_measure, save_frontier_episode
from colmar.errors import ColmarError

GSPLAT_STEPS = 30_000  # simple_trainer's max_steps, for which its schedules are set
DEFAULT_SCENE = "../shared/scenes/living-room.ply:up=y"
FALLBACK_SCENE = "procedural:7"


def reference_variants(iterations: int) -> dict[str, tuple[str, tuple[str, ...]]]:
    """name -> (what gsplat does, the fit overrides that do it), gsplat's schedules scaled to `iterations` steps
    as its steps_scaler scales them."""
    def scaled(steps: int) -> int:
        return max(1, round(steps * iterations / GSPLAT_STEPS))

    variants = {
        "gsplat-lrs": ("learning rates of simple_trainer (means 1.6e-4 x scale, scales 5e-3, opacities 5e-2, "
                       "colours 2.5e-3)", ("lr_means=1.6e-4", "lr_scales=5e-3", "lr_opacities=5e-2",
                                          "lr_sh0=2.5e-3", "lr_shN=1.25e-4")),
        "gsplat-eps2d": ("rasterization's eps2d 0.3 px^2", ("eps2d=0.3",)),
        "no-depth-loss": ("no depth supervision (simple_trainer's depth_loss is off)", ("depth_weight=0",)),
        "gsplat-init-opacity": ("initial opacity 0.1", ("init_opacity=0.1",)),
        "gsplat-sh-degree": ("SH degree 3, one band more every 1,000 of 30k steps",
                             ("sh_degree=3", f"sh_degree_interval={scaled(1000)}")),
        "gsplat-densify-schedule": ("DefaultStrategy's refine start 500, stop 15k, every 100, reset 3k (of 30k)",
                                    (f"refine_start_iter={scaled(500)}", f"refine_stop_iter={scaled(15_000)}",
                                     f"refine_every={scaled(100)}", f"reset_every={scaled(3000)}")),
        "gsplat-grow-grad2d": ("DefaultStrategy's grow_grad2d 2e-4 at any resolution", ("grow_grad2d=0.0002",)),
        "no-gaussian-budget": ("no budget from the observed area (gsplat has none; max_gaussians still caps)",
                               ("gaussians_per_m2=1e9", "pixels_per_gaussian=0.001")),
    }
    every = tuple(override for _, overrides in variants.values() for override in overrides)
    variants["gsplat-all"] = ("every difference above at once: simple_trainer scaled to these steps", every)
    return variants


def _episode_identity(episode: Path) -> tuple:
    """(scene, views, coverage) of a saved episode, as a fit's metrics.json records them; loading it also stops
    a missing or broken episode here, naming the file."""
    from colmar.splat.reconstruct import load_episode

    meta, views, _, _ = load_episode(episode)
    return meta["metrics"].get("scene"), len(views), meta["metrics"].get("coverage")


def _finished_fit(folder: Path, episode_identity: tuple, config) -> dict | None:
    """A fit this bench finished earlier in `folder`, of the same episode with the same settings (a long run that
    was stopped is continued by the same command, without refitting what it finished); else None. Its peak memory
    was not kept."""
    path = folder / "metrics.json"
    if not path.is_file():
        return None
    metrics = json.loads(path.read_text())
    same_episode = (metrics.get("scene"), metrics.get("views"), metrics.get("episode_coverage")) == episode_identity
    if metrics.get("fit_config") != json.loads(json.dumps(config.resolved())) or not same_episode:
        return None
    return {**metrics, "fit_seconds": round(metrics["fit"]["seconds"], 1), "fit_peak_rss_mib": None}


def _default_scene() -> str:
    if Path(DEFAULT_SCENE.split(":")[0]).exists():
        return DEFAULT_SCENE
    print(f"{DEFAULT_SCENE.split(':')[0]} not found: using {FALLBACK_SCENE}", flush=True)
    return FALLBACK_SCENE


def run_splat_reference_benchmark(args) -> int:
    from colmar.scenes.spec import parse_one_scene
    from colmar.splat.reconstruct import fit_config

    if args.parallel < 1:
        raise ColmarError(f"--parallel {args.parallel}: at least one fit at a time")
    variants = reference_variants(args.iterations)
    chosen = list(args.variants) if args.variants else list(variants)
    unknown = [name for name in chosen if name not in variants]
    if unknown:
        raise ColmarError(f"--variants {unknown[0]}: not a reference variant (choose from {', '.join(variants)})")
    names = ["ours", *chosen]
    overrides = {"ours": (), **{name: variants[name][1] for name in chosen}}
    # every variant's settings are valid before minutes of fitting
    configs = {name: fit_config(args.iterations, None, overrides[name]) for name in names}
    out = Path(args.out)
    started = time.perf_counter()
    if args.episode:
        episode = Path(args.episode)
        episode_identity = _episode_identity(episode)
        source = {"episode": str(episode)}
    else:
        spec = args.scene or _default_scene()
        parse_one_scene(spec, "bench splat-reference")
        out.mkdir(parents=True, exist_ok=True)
        print(f"episode of {spec} (frontier, {args.agents} agents, {args.budget} steps)", flush=True)
        episode = out / "episode"
        source = save_frontier_episode(spec, episode, args.agents, args.budget, args.seed)
        episode_identity = _episode_identity(episode)
    out.mkdir(parents=True, exist_ok=True)
    fits = {name: _finished_fit(out / f"fit_{name}", episode_identity, configs[name]) for name in names}
    todo = [name for name in names if fits[name] is None]
    print(f"fitting {len(todo)} variants, {args.parallel} at a time (one core each)"
          + (f"; {len(names) - len(todo)} reused from {out}" if len(todo) < len(names) else ""), flush=True)
    fits.update(zip(todo, on_single_cores([(fit_and_measure, (str(episode), str(out / f"fit_{name}"), args.iterations,
                                                              overrides[name])) for name in todo], cores=args.parallel)))
    fits = [fits[name] for name in names]
    ours = fits[0]
    rows = []
    for name, fit in zip(names, fits):
        rows.append({"variant": name, "gsplat": variants[name][0] if name in variants else "our defaults",
                     "overrides": list(overrides[name]),
                     **{key: fit[key] for key in ("views", "gaussians", "fit_seconds", "fit_peak_rss_mib", "train_psnr", "psnr",
                                                  "psnr_surface", "ssim", "lpips", "depth_l1_cm")},
                     "psnr_vs_ours": round(fit["psnr"] - ours["psnr"], 2)})
    (out / "reference.json").write_text(json.dumps(rows, indent=2) + "\n")
    if args.figure:
        from colmar.app.bench.figures import difference_bars

        difference_bars({row["variant"]: row["psnr_vs_ours"] for row in rows[1:]}, args.figure,
                        f"held-out PSNR with gsplat's setting, minus ours ({ours['psnr']:.2f} dB)", "dB")
    payload = {"source": source, "iterations": args.iterations, "views": ours["views"], "variants": rows,
               "wall_seconds": round(time.perf_counter() - started, 1), **machine_description()}
    table = [(row["variant"], f"held-out {row['psnr']:6.2f} dB ({row['psnr_vs_ours']:+5.2f}), train "
                              f"{row['train_psnr']:6.2f} dB, SSIM {row['ssim']:.3f}, LPIPS {row['lpips']:.3f}, depth L1 "
                              f"{row['depth_l1_cm']:5.1f} cm, {row['gaussians']:7,d} Gaussians, fit "
                              f"{row['fit_seconds']:6.1f} s") for row in rows]
    if args.figure:
        table.append(("figure", str(args.figure)))
    report(f"3DGS fit: our defaults vs gsplat's reference trainer ({args.iterations} steps, {ours['views']} views, CPU, "
           f"{args.parallel} fit(s) at a time, one core each)", table, payload, args.json)
    return 0
