"""The `colmar` command line: one program, one subcommand per job.

Imports of heavy libraries (Open3D, torch, Ray) happen inside each command so
that `colmar --help` answers at once.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

from colmar import jsonout
from colmar.errors import ColmarError, SceneWarning

EPILOG = """\
scene specs (rollout/bench --scene, evaluate/service submit --scenes, scenes info SPEC):
  procedural:SEED[:rooms=N]   a generated multi-room scene
  procedural-train:COUNT      the first COUNT scenes of the train split
  procedural-eval:COUNT       the first COUNT scenes of the eval split
  PATH[:up=AXIS][:scale=S]    a mesh file (PLY/OBJ/GLB), a Replica folder,
                              a GLEAM-Bench root, or a folder of meshes

examples:
  colmar scenes info ../shared/scenes/living-room.ply --up-axis y
  colmar scenes generate --seed 3 --out scene.ply
  colmar rollout --method frontier --scene procedural-eval:1 --agents 2 --budget 100 --json
  colmar train --config configs/local.yaml ppo.lr=3e-4        (2 Ray workers on this machine)
  colmar train --config configs/ci.yaml --workers 0           (one process, for debugging)
  colmar train --resume runs/20261213-101500
  colmar evaluate --methods random,greedy,frontier,ckpt:runs/x/checkpoints/ckpt_000100.pt@colmar \\
      --scenes procedural-eval:4 --agents 1,2,4 --budget 100 --seeds 3 --out eval-out
  colmar tables --out docs/tables --workers 2          (the paper's tables from kept checkpoints)
  colmar service start --dir eval-service                (on a `ray start --head` cluster)
  colmar service submit --methods frontier --scenes procedural-eval:2 --reconstruct --wait
  colmar bench env --scene ../shared/scenes/living-room.ply --up-axis y --json
  colmar demo --out demo-output
"""


def _add_scene_flags(parser: argparse.ArgumentParser, positional: bool = False) -> None:
    if positional:
        parser.add_argument("scene", help="scene spec or path (see `colmar --help`)")
    else:
        parser.add_argument("--scene", default="procedural:0", help="scene spec (default: procedural:0)")
    parser.add_argument("--up-axis", default=None, metavar="AXIS",
                        help="up axis of a mesh file: x, y, z, -x, -y, -z (negative: --up-axis=-y)")
    parser.add_argument("--scale", type=float, default=None, help="scale a mesh file to metres")


def _add_protocol_flags(parser: argparse.ArgumentParser) -> None:
    """The evaluation protocol's flags, shared by `colmar evaluate` and `colmar service submit`."""
    parser.add_argument("--methods", default="random,greedy,frontier",
                        help="comma list of random, greedy, frontier, oracle (reference, GT access), colmar (the shipped "
                             "trained policy), ckpt:PATH[@label] (default: random,greedy,frontier). colmar runs "
                             "with the inputs it was trained with. A checkpoint runs with the "
                             "inputs it was trained with (observation.*, sensor.width/height, stay_action): "
                             "give them as overrides where they differ from the defaults (e.g. the demo's "
                             "configs/local.yaml trains at 48x48; the error lists them)")
    parser.add_argument("--scenes", default="procedural-eval:4", help="scene spec (default: procedural-eval:4)")
    parser.add_argument("--agents", default="2", help="comma list of team sizes N (default 2)")
    parser.add_argument("--budget", default="100", help="comma list of budgets T, steps per agent (default 100)")
    parser.add_argument("--seeds", default="3", help="a count K (seeds 0..K-1) or a comma list (default 3)")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is >= 0, got {value}")
    return value


def _add_overwrite_flag(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--overwrite", action="store_true",
                        help=f"replace {what}; without it such a folder is refused (a finished result is never "
                             f"replaced by mistake)")


def _name_command_parsers(parser: argparse.ArgumentParser) -> None:
    """Each (sub)command's parser in its namespace as `command_parser`, so that an unknown argument
    is answered with that command's usage, not the top level's."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command in action.choices.values():
                command.set_defaults(command_parser=command)
                _name_command_parsers(command)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="colmar", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="COLMAR: cooperative multi-agent active 3D reconstruction.\n"
                    "N camera agents explore an indoor scene and fuse depth into one shared TSDF map.",
        epilog=EPILOG)
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    scenes = commands.add_parser("scenes", help="inspect and generate scenes")
    scene_commands = scenes.add_subparsers(dest="scenes_command", metavar="ACTION", required=True)
    info = scene_commands.add_parser("info", help="bounds, triangles, flight volume and GT samples of a scene")
    _add_scene_flags(info, positional=True)
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.set_defaults(handler=_scenes_info)
    prepare = scene_commands.add_parser(
        "prepare", help="precompute GT samples, flight volumes and observable sets of a split on all cores",
        description="Writes every derived artefact of each scene of SPEC to the on-disk scene cache "
                    "(COLMAR_CACHE_DIR, default ~/.cache/colmar), so that no env computes one later. They depend "
                    "on the env config (agent radius, occupancy cell size, sensor): prepare with the config that "
                    "trains. `colmar train` prepares its own training split before the first iteration.",
        epilog="examples:\n  colmar scenes prepare procedural-train:64\n"
               "  colmar scenes prepare procedural-train:16 --config configs/local.yaml --workers 2",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_scene_flags(prepare, positional=True)
    prepare.add_argument("--config", default=None, help="experiment config whose env section applies (default: built-in)")
    prepare.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                         help="processes (default: one per core)")
    prepare.add_argument("--json", action="store_true", help="print one JSON object per scene")
    prepare.add_argument("overrides", nargs="*", metavar="key.path=value", help="config overrides, e.g. env.sensor.width=48")
    prepare.set_defaults(handler=_scenes_prepare)
    generate = scene_commands.add_parser("generate", help="write a procedural scene as a PLY mesh")
    generate.add_argument("--seed", type=int, required=True)
    generate.add_argument("--rooms", type=int, default=None, help="number of rooms (default: drawn from the seed, 2-8)")
    generate.add_argument("--out", required=True, help="the mesh file to write; its extension picks the format "
                                                       "(.ply, .obj, .glb, .off, .stl)")
    generate.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    generate.set_defaults(handler=_scenes_generate)

    bench = commands.add_parser("bench", help="measure speed (prints a table; --json adds one JSON line)")
    bench_commands = bench.add_subparsers(dest="bench_command", metavar="TARGET", required=True)
    sensing = bench_commands.add_parser("sensing", help="per-frame ms of rendering, TSDF integrate/ray cast, occupancy")
    _add_scene_flags(sensing)
    sensing.add_argument("--resolution", type=int, default=64, help="square depth resolution (default 64)")
    sensing.add_argument("--frames", type=int, default=60, help="frames measured (default 60)")
    sensing.add_argument("--threads", type=int, default=1, help="CPU threads; 1 pins the process to one core")
    sensing.add_argument("--json", action="store_true")
    sensing.set_defaults(handler=_bench_sensing)

    train = commands.add_parser(
        "train", help="train the shared policy with PPO", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="overrides: key.path=value on the experiment config, e.g. ppo.lr=3e-4 env.num_agents=2\n"
               "examples:\n  colmar train --config configs/ci.yaml --workers 0 --iterations 5\n"
               "  colmar train --config configs/local.yaml\n  colmar train --resume runs/my-run")
    train.add_argument("--config", default=None, help="YAML experiment config (default: built-in paper defaults)")
    train.add_argument("--workers", type=int, default=None, help="rollout workers; 0 runs everything in one process")
    train.add_argument("--iterations", type=int, default=None, help="PPO updates to reach (overrides train.iterations)")
    train.add_argument("--run-dir", default=None, help="run directory (default: runs/<date>-<time>)")
    train.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint")
    train.add_argument("--address", default=None, help="Ray cluster address (default: start Ray locally)")
    train.add_argument("--quiet", action="store_true", help="no progress display")
    train.add_argument("overrides", nargs="*", metavar="key.path=value")
    train.set_defaults(handler=_train)

    methods = commands.add_parser("methods", help="every method name that rollout, evaluate and service take")
    methods.set_defaults(handler=_methods)

    export = commands.add_parser(
        "export-policy", help="write a training checkpoint's model and config as a policy file (what ships as colmar)",
        epilog="example:\n  colmar export-policy runs/colmar --out colmar/policy/pretrained/colmar.pt",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    export.add_argument("checkpoint", help="a checkpoint .pt file, or a run directory (its latest checkpoint)")
    export.add_argument("--out", required=True, help="the policy file to write")
    export.add_argument("--act", choices=("sample", "argmax"), default="sample",
                        help="how the policy picks its action wherever the file runs: sample its distribution "
                             "(default, as in training) or take the most likely primitive")
    export.add_argument("--mask-actions", action="store_true",
                        help="never pick a move whose swept path would hit the scene (the env's action mask on the "
                             "logits, the check greedy and frontier make; no weights change): the file's episodes "
                             "run with env.action_mask and policy.action_masking on")
    export.set_defaults(handler=_export_policy)

    config = commands.add_parser("config", help="every experiment-config key with its value and meaning",
                                 description="Prints every key of the experiment config (as `colmar train` takes it) "
                                             "with its value, bounds and meaning; with --config and overrides, "
                                             "the values they give.")
    config.add_argument("--config", default=None, help="show the values of this YAML file (default: the built-in defaults)")
    config.add_argument("overrides", nargs="*", metavar="key.path=value")
    config.set_defaults(handler=_config)

    plot = commands.add_parser("plot", help="training-dynamics figure of a run, or of several overlaid (PNG)",
                               epilog="example: colmar plot runs/a runs/b --out a-vs-b.png")
    plot.add_argument("run_dir", nargs="+", help="run directories with metrics.jsonl; several are drawn "
                                                 "on the same axes, one colour each")
    plot.add_argument("--out", default=None, help="PNG path (default: the first RUN_DIR's "
                                                  "figures/training_dynamics.png)")
    plot.set_defaults(handler=_plot)

    rollout = commands.add_parser(
        "rollout", help="run one episode of a method and print its metrics",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="One episode: a team of N agents under step budget T, from the seed's start poses,\n"
                    "fusing depth into one shared TSDF; prints coverage, accuracy, Chamfer, collision rate.\n"
                    "--save-episode keeps its RGB-D views for `colmar reconstruct`.",
        epilog="env overrides: key.path=value on the env config, e.g. sensor.width=32 reward.penalties=false\n"
               "examples:\n"
               "  colmar rollout --method frontier --scene procedural:3 --agents 2 --budget 100 --json\n"
               "  colmar rollout --method greedy --scene ../shared/scenes/living-room.ply --up-axis y "
               "--figures /tmp/figs")
    rollout.add_argument("--method", default="random",
                         help="random (default), greedy, frontier, oracle (a reference with GT access), colmar (the shipped "
                              "trained policy, run with the inputs it was trained with) or ckpt:PATH[@label]")
    _add_scene_flags(rollout)
    rollout.add_argument("--agents", type=int, default=2, help="team size N (default 2)")
    rollout.add_argument("--budget", type=int, default=100, help="steps per agent T (default 100)")
    rollout.add_argument("--seed", type=_seed, default=0, help="fixes the start poses (default 0)")
    rollout.add_argument("--json", action="store_true", help="last line: the episode's results.jsonl row")
    rollout.add_argument("--save-episode", default=None, metavar="DIR",
                         help="write the episode's 128x96 RGB-D views, poses, TSDF points and metrics to DIR "
                              "(input of `colmar reconstruct`)")
    rollout.add_argument("--figures", default=None, metavar="DIR",
                         help="write map_progress.png (team map at steps 10/100/200) and trajectories.png to DIR")
    _add_overwrite_flag(rollout, "an episode saved in --save-episode DIR")
    rollout.add_argument("overrides", nargs="*", metavar="key.path=value")
    rollout.set_defaults(handler=_rollout)

    evaluate = commands.add_parser(
        "evaluate", help="the fixed evaluation protocol: methods x scenes x N x T x seeds, tables and figures",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="writes OUT/results.jsonl (one row per episode, as `rollout --json`), curves.jsonl, summary.csv,\n"
               "tables.md, protocol.json and figures/coverage_*.png; the same command writes the same files.\n"
               "Every finished episode is kept in OUT/episodes.jsonl: after an interruption the same command\n"
               "runs only the rest; --overwrite starts over.\n"
               "env overrides: key.path=value on the env config, e.g. sensor.width=32\n"
               "example:\n  colmar evaluate --methods random,greedy,frontier --scenes procedural-eval:4 "
               "--agents 1,2,4 --budget 100 --seeds 3 --out eval")
    _add_protocol_flags(evaluate)
    evaluate.add_argument("--out", required=True, help="output folder")
    evaluate.add_argument("--workers", type=int, default=0,
                          help="0 runs in this process; K > 0 runs episodes as Ray tasks on K CPUs "
                               "(or on the cluster at RAY_ADDRESS)")
    evaluate.add_argument("--no-figures", action="store_true", help="skip the coverage figures")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_overwrite_flag(evaluate, "an evaluation in --out (its figures included)")
    evaluate.add_argument("overrides", nargs="*", metavar="key.path=value")
    evaluate.set_defaults(handler=_evaluate)

    tables = commands.add_parser(
        "tables", help="every table of the paper (main, transfer, cooperation, ablations) from kept checkpoints",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Evaluates each table of a preset (methods, scenes, N, T, seeds; the kept checkpoints as "
                    "ckpt:PATH@label) into OUT/<table>/, as `colmar evaluate` would, and writes OUT/tables.md: "
                    "every table, 95 %% bootstrap intervals (rliable), and one line per paper claim saying whether "
                    "it holds. No training, no GPU. Run again, it reuses finished tables and resumes a cut one.",
        epilog="examples:\n  colmar tables --out docs/tables --workers 2\n"
               "  colmar tables --out docs/tables --workers 2 --only cooperation-400   (one table, after a change)\n"
               "  colmar tables --preset my-tables.yaml --out runs/my-tables")
    tables.add_argument("--preset", default=None, help="tables preset YAML (default: configs/tables.yaml, the paper's)")
    tables.add_argument("--out", required=True, help="output folder (resumed if it holds an earlier run)")
    tables.add_argument("--workers", type=int, default=0,
                        help="0 runs in this process; K > 0 runs episodes as Ray tasks on K CPUs")
    tables.add_argument("--only", default=None, metavar="NAME[,NAME]",
                        help="evaluate only these tables; OUT/tables.md is rewritten once every table is finished")
    tables.add_argument("--quiet", action="store_true", help="no progress bar")
    tables.set_defaults(handler=_tables)

    env_bench = bench_commands.add_parser("env", help="agent-steps/s and the ratio to a plain-Open3D floor")
    _add_scene_flags(env_bench)
    env_bench.add_argument("--agents", type=int, default=2)
    env_bench.add_argument("--steps", type=int, default=150, help="team steps measured (default 150)")
    env_bench.add_argument("--threads", type=int, default=1, help="CPU threads; 1 pins the process to one core")
    env_bench.add_argument("--json", action="store_true")
    env_bench.add_argument("overrides", nargs="*", metavar="key.path=value",
                           help="env config overrides, e.g. reward.gain_stride=2")
    env_bench.set_defaults(handler=_bench_env)

    rollout_bench = bench_commands.add_parser("rollout", help="collection throughput of 1 vs 2 Ray workers, "
                                                            "learner time, object-store memory")
    rollout_bench.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    rollout_bench.add_argument("--iterations", type=int, default=50)
    rollout_bench.add_argument("--steps", type=int, default=32, help="fragment length (default 32)")
    rollout_bench.add_argument("--slots", type=int, default=2, help="scene slots per worker (default 2)")
    rollout_bench.add_argument("--agents", type=int, default=2)
    rollout_bench.add_argument("--address", default=None, help="Ray address (default: local)")
    rollout_bench.add_argument("--figure", default=None, metavar="PNG", help="draw where an agent-step's time goes")
    rollout_bench.add_argument("--before", default=None, metavar="JSON",
                               help="with --figure: a JSON object {label, stages_ms} of an earlier run, drawn beside")
    rollout_bench.add_argument("--json", action="store_true")
    rollout_bench.add_argument("overrides", nargs="*", metavar="key.path=value")
    rollout_bench.set_defaults(handler=_bench_rollout)

    train_bench = bench_commands.add_parser(
        "train", help="agent-steps/s of `colmar train` end to end vs the env alone on one core")
    train_bench.add_argument("--config", default="configs/local.yaml", help="experiment config (default configs/local.yaml)")
    train_bench.add_argument("--iterations", type=int, default=30, help="iterations run; the first 2 are warm-up")
    train_bench.add_argument("--address", default=None, help="Ray address (default: local)")
    train_bench.add_argument("--rllib", action="store_true",
                             help="also run RLlib's PPO on the same config (colmar.integrations.rllib; needs the "
                                  "rllib extra) and compare")
    train_bench.add_argument("--json", action="store_true")
    train_bench.add_argument("overrides", nargs="*", metavar="key.path=value")
    train_bench.set_defaults(handler=_bench_train)

    splat_bench = bench_commands.add_parser("splat", help="CPU 3DGS rasterizer forward+backward vs the dense reference")
    splat_bench.add_argument("--gaussians", type=int, default=20_000)
    splat_bench.add_argument("--width", type=int, default=128)
    splat_bench.add_argument("--height", type=int, default=96)
    splat_bench.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    splat_bench.add_argument("--json", action="store_true")
    splat_bench.set_defaults(handler=_bench_splat)

    scaling_bench = bench_commands.add_parser(
        "splat-scaling", help="3DGS fit time, memory and PSNR over scenes of growing area (frontier episodes)")
    scaling_bench.add_argument("--scenes", nargs="+", default=None, metavar="SPEC",
                               help="scene specs (default: procedural:7 with 1, 2, 4, 6 rooms and the two shared rooms)")
    scaling_bench.add_argument("--agents", type=int, default=2)
    scaling_bench.add_argument("--budget-per-room", type=int, default=100, help="episode steps per room (default 100)")
    scaling_bench.add_argument("--iterations", type=int, default=3000, help="fit steps (default 3000, the default fit)")
    scaling_bench.add_argument("--parallel", type=int, default=1, help="fits at once, one core each (default 1)")
    scaling_bench.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    scaling_bench.add_argument("--out", required=True, help="folder for the episodes, fits and scaling.json")
    scaling_bench.add_argument("--figure", default=None, metavar="PNG", help="draw cost and PSNR against the area")
    _add_overwrite_flag(scaling_bench, "a scaling run in --out (its episodes, fits and scaling.json)")
    scaling_bench.add_argument("--json", action="store_true")
    scaling_bench.add_argument("overrides", nargs="*", metavar="key=value",
                               help="fit settings for every fit, as `colmar reconstruct` takes them")
    scaling_bench.set_defaults(handler=_bench_splat_scaling)

    reference_bench = bench_commands.add_parser(
        "splat-reference", help="3DGS fit: our defaults vs gsplat's reference trainer, one difference at a time",
        description="Fits one saved episode with our defaults, then with each setting where gsplat's "
                    "examples/simple_trainer.py differs put back to gsplat's value (its schedules scaled to "
                    "--iterations as its steps_scaler does), then with all of them; scores each on the same held-out "
                    "views. A difference earns its place when gsplat's value costs held-out PSNR.")
    reference_bench.add_argument("--episode", default=None, metavar="DIR",
                                 help="a saved episode (colmar rollout --save-episode); default: a frontier episode "
                                      "of --scene, saved in --out")
    reference_bench.add_argument("--scene", default=None, metavar="SPEC",
                                 help="scene of the episode (default ../shared/scenes/living-room.ply:up=y, the room "
                                      "the defaults were tuned on; procedural:7 where it is missing)")
    reference_bench.add_argument("--agents", type=int, default=2)
    reference_bench.add_argument("--budget", type=int, default=100, help="episode steps (default 100)")
    reference_bench.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    reference_bench.add_argument("--variants", nargs="+", default=None, metavar="NAME",
                                 help="only these variants (default all: gsplat-lrs, gsplat-eps2d, no-depth-loss, "
                                      "gsplat-init-opacity, gsplat-sh-degree, gsplat-densify-schedule, "
                                      "gsplat-grow-grad2d, no-gaussian-budget, gsplat-all)")
    reference_bench.add_argument("--iterations", type=int, default=3000, help="fit steps (default 3000, the default fit)")
    reference_bench.add_argument("--parallel", type=int, default=1, help="fits at once, one core each (default 1)")
    reference_bench.add_argument("--out", required=True, help="folder for the episode, the fits and reference.json")
    reference_bench.add_argument("--figure", default=None, metavar="PNG",
                                 help="draw each variant's held-out PSNR minus ours")
    _add_overwrite_flag(reference_bench, "a reference run in --out (its fits and reference.json)")
    reference_bench.add_argument("--json", action="store_true")
    reference_bench.set_defaults(handler=_bench_splat_reference)

    reconstruct = commands.add_parser(
        "reconstruct", help="fit 3DGS to a saved episode; PSNR/SSIM/LPIPS/depth L1 on held-out test views",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Fit 3D Gaussians to an episode's 128x96 RGB-D views (initialised from its TSDF cloud) and\n"
                    "score them on the scene's held-out test views (JSON 'test_views'), which depend on the scene\n"
                    "and a seed only, never on a policy; the rollout saves them with the episode (test_views.npz),\n"
                    "so neither the scene mesh nor Open3D is needed here (but for --score-tsdf-mesh).\n"
                    "PSNR is given over all pixels and over the pixels some episode view saw (psnr_observed);\n"
                    "unseen_error_pct is the share of the squared colour error on surfaces no episode view saw:\n"
                    "what the team missed, which no fit can paint (metrics.json 'error_shares' has the split).\n"
                    "train_psnr is the fit's PSNR on 32 of the episode views it was fitted to, nearest_view_m the\n"
                    "mean distance from a test camera to the closest episode camera: a high train_psnr beside a low\n"
                    "held-out PSNR, with far test views, means views from few positions (little parallax), not a\n"
                    "failed fit.\n\n"
                    "  colmar rollout --method frontier --scene ../shared/scenes/living-room.ply --up-axis y \\\n"
                    "      --save-episode /tmp/ep end_without_frontier=false   # all T steps: ~200 views\n"
                    "  colmar reconstruct /tmp/ep --out /tmp/rec               # ~6 min on 2 CPU cores\n"
                    "  colmar reconstruct /tmp/ep --out /tmp/rec5 init_voxel=0.05 densify=false   # other fit settings\n\n"
                    "fit overrides: key=value on the fit's settings (colmar.splat.fit.SplatFitConfig: init_voxel,\n"
                    "max_gaussians, depth_weight, eps2d, lr_means, densify, seed, ...); metrics.json records them all.")
    reconstruct.add_argument("episode", help="folder written by `colmar rollout --save-episode`")
    reconstruct.add_argument("--out", required=True,
                             help="output folder (gaussians.ply, test_views.png, test_errors.png, "
                                  "test_renders.npz, metrics.json, psnr_by_distance.png)")
    reconstruct.add_argument("--backend", default="auto", choices=("auto", "cpu", "gsplat"),
                             help="auto: gsplat where there is a GPU and its kernels build, else the CPU rasterizer "
                                  "(saying why); gsplat: fail unless it can run")
    reconstruct.add_argument("--score-tsdf-mesh", action="store_true",
                             help="also render the episode's fused TSDF mesh at the test views and score it the "
                                  "same way (JSON 'tsdf_mesh_psnr', metrics.json 'tsdf_mesh', test_views_tsdf_mesh.png: "
                                  "ground truth | mesh | 3DGS; needs Open3D): what the 3DGS fit adds to the team's map")
    reconstruct.add_argument("--iterations", type=int, default=3000, help="optimisation steps (default 3000)")
    reconstruct.add_argument("--max-seconds", type=float, default=None, metavar="S",
                             help="stop the fit after S seconds whatever --iterations says (its JSON 'iterations' "
                                  "is then the steps run)")
    reconstruct.add_argument("--json", action="store_true", help="last line: the metrics as one JSON object")
    _add_overwrite_flag(reconstruct, "a fit in --out")
    reconstruct.add_argument("overrides", nargs="*", metavar="key=value", help="fit settings, e.g. init_voxel=0.05")
    reconstruct.set_defaults(handler=_reconstruct)

    view = commands.add_parser(
        "view", help="an interactive 3D viewer in the browser: a scene, a saved episode, a 3DGS fit or a job",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Serves one page (viser, offline) showing PATH:\n"
                    "  a saved episode (rollout --save-episode): the scene mesh, the team's TSDF mesh, each agent's\n"
                    "      trajectory and camera frustums, a step slider replaying it; a click on a frustum shows\n"
                    "      its RGB and depth\n"
                    "  a reconstruction (reconstruct --out): the 3DGS splats; with --episode, the held-out test\n"
                    "      cameras coloured by PSNR, a click showing the test view and its error map\n"
                    "  an evaluation job folder of the service: its methods' episodes and fits, one at a time\n"
                    "  a scene spec: the scene mesh",
        epilog="examples:\n  colmar view /tmp/ep\n  colmar view /tmp/rec --episode /tmp/ep\n"
               "  colmar view eval-service/jobs/JOB_ID\n  colmar view procedural:3 --port 8081\n"
               "docs/viewer.md has more")
    view.add_argument("path", metavar="PATH", help="episode, reconstruction or job folder, or a scene spec")
    view.add_argument("--port", type=int, default=8080, help="port to serve on (default 8080; 0: any free one)")
    view.add_argument("--host", default="127.0.0.1",
                      help="address to bind (default 127.0.0.1, this machine only; 0.0.0.0 for every interface)")
    view.add_argument("--episode", default=None, metavar="DIR",
                      help="with a reconstruction: the episode it was fitted to, whose test cameras it shows")
    view.set_defaults(handler=_view)

    service = commands.add_parser(
        "service", help="the asynchronous evaluation service (a detached Ray actor with a job store)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="The service lives on a running Ray cluster: `ray start --head --dashboard-host=127.0.0.1` here,\n"
               "`ray up deploy/aws.yaml` elsewhere. Jobs survive a restart of the service: queued and interrupted\n"
               "jobs run again, finished ones are kept, a failed job keeps its traceback.\n"
               "example:\n  ray start --head --dashboard-host=127.0.0.1\n  colmar service start --dir eval-service\n"
               "  colmar service submit --methods random,frontier --scenes procedural-eval:2 --seeds 2 --reconstruct\n"
               "  colmar service status\n  colmar service show JOB_ID")
    service_commands = service.add_subparsers(dest="service_command", metavar="ACTION", required=True)
    start = service_commands.add_parser("start", help="start the service (or confirm the running one)")
    start.add_argument("--dir", default="eval-service",
                       help="the service's folder: jobs.sqlite and one folder of outputs per job (default: eval-service)")
    start.add_argument("--cpus", type=float, default=0.0,
                       help="CPUs the service's actor reserves (default 0: it never waits behind rollout workers)")
    start.add_argument("--wandb-mode", default="auto", choices=("auto", "online", "offline", "disabled"),
                       help="W&B mode of the jobs' runs (job type eval; default auto: online with an API key)")
    start.add_argument("--project", default="colmar", help="W&B project (default colmar)")
    start.set_defaults(handler=_service, action="start")
    stop = service_commands.add_parser("stop", help="stop the service; its jobs stay in the store")
    stop.set_defaults(handler=_service, action="stop")
    submit = service_commands.add_parser(
        "submit", help="queue an evaluation job (the flags of `colmar evaluate`); prints its id",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="the job runs in the service, which owns its output: DIR/jobs/ID/ under `service start --dir DIR`\n"
               "(eval/ as `colmar evaluate --out` writes it, episodes/ and splats/ with --reconstruct, result.json),\n"
               "and the W&B run eval-ID (job type eval); `colmar service show ID` prints the folder and the tables.\n"
               "So evaluate's --out, --no-figures and --quiet have no counterpart: the figures go to W&B, and the\n"
               "service shows no progress bar (`colmar service status` shows the jobs' states).\n"
               "env overrides: key.path=value on the env config, e.g. sensor.width=32")
    _add_protocol_flags(submit)
    submit.add_argument("--workers", type=int, default=0,
                        help="0 runs the job's episodes in the service's process; K > 0 as Ray tasks on K CPUs")
    submit.add_argument("--reconstruct", action="store_true",
                        help="also fit 3DGS to one episode per method and score it on held-out test views")
    submit.add_argument("--splat-iterations", type=int, default=300, help="3DGS fit steps (default 300)")
    submit.add_argument("--id", default=None, help="job id (default: derived from the spec; same spec, same job)")
    submit.add_argument("--wait", action="store_true", help="wait for the job and print its result")
    submit.add_argument("--timeout", type=float, default=3600.0, help="seconds --wait waits (default 3600)")
    submit.add_argument("overrides", nargs="*", metavar="key.path=value")
    submit.set_defaults(handler=_service, action="submit")
    status = service_commands.add_parser("status", help="one line per job (or for job ID)")
    status.add_argument("id", nargs="?", default=None)
    status.add_argument("--json", action="store_true")
    status.set_defaults(handler=_service, action="status")
    show = service_commands.add_parser("show", help="a job's spec and result tables, or its traceback")
    show.add_argument("id")
    show.add_argument("--json", action="store_true")
    show.set_defaults(handler=_service, action="show")
    for reader in (status, show):
        reader.add_argument("--store", metavar="DIR", default=None,
                            help="read the jobs from DIR/jobs.sqlite (a `service start --dir DIR` folder), "
                                 "read-only, whether or not its service runs: no Ray needed")
    for action_parser in (start, stop, submit, status, show):
        action_parser.add_argument("--address", default=None,
                                   help="Ray cluster address (default: RAY_ADDRESS, else the local `ray start` cluster)")

    demo = commands.add_parser(
        "demo", help="the main job at demo size; prints where its results are",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="What `make demo` runs, in ~3 minutes on 2 CPU cores: a camera flight that fuses the maps\n"
                    "(overview.png, tsdf_mesh.ply), PPO training with 2 Ray rollout workers on procedural scenes\n"
                    "(configs/local.yaml, in run/), then one evaluation-service job: the checkpoint against\n"
                    "random, greedy and frontier on held-out scenes, and a 3DGS fit of one of its episodes\n"
                    "scored on held-out test views. The last line says where the results are.\n"
                    "Longer: `colmar demo train.iterations=50 --splat-iterations 3000`.")
    demo.add_argument("--out", default="demo-output", help="output folder (default: demo-output)")
    demo.add_argument("--splat-iterations", type=int, default=300, help="3DGS fit steps (default 300)")
    demo.add_argument("--scene", default="procedural:1", help="scene of the simulation overview (default: procedural:1)")
    demo.add_argument("overrides", nargs="*", metavar="key.path=value",
                      help="overrides of the training config (configs/local.yaml), e.g. train.iterations=50")
    demo.set_defaults(handler=_demo)
    _name_command_parsers(parser)
    return parser


def _check_negative_axis_form(argv: list[str]) -> None:
    # argparse reads "--up-axis -y" as a missing value followed by an unknown flag.
    for flag, value in zip(argv, argv[1:]):
        if flag == "--up-axis" and value.startswith("-"):
            raise ColmarError(f"--up-axis {value}: write negative axes with '=', as --up-axis={value}")


def _scenes_info(args) -> int:
    from colmar.scenes.spec import parse_scene_specs

    sources = parse_scene_specs(args.scene, args.up_axis, args.scale)
    infos = [source.load().info() for source in sources]
    if args.json:
        print(jsonout.dumps(infos[0] if len(infos) == 1 else infos))
        return 0
    for info in infos:
        lo, hi = info["bounds"]
        flight = info["flight_volume"]
        print(f"{info['name']}: {info['triangles']:,} triangles, "
              f"bounds {[round(v, 2) for v in lo]} .. {[round(v, 2) for v in hi]} m, "
              f"flight volume {flight['cubic_metres']} m^3 ({flight['cells']:,} cells of {flight['cell_size']} m), "
              f"{info['gt_samples']:,} GT samples")
    return 0


def _scenes_prepare(args) -> int:
    from colmar.config import load_config
    from colmar.errors import ConfigError
    from colmar.scenes.prepare import prepare_with_progress
    from colmar.scenes.spec import parse_scene_specs
    from colmar.train.config import ExperimentConfig

    if args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: need at least 1")
    config = load_config(ExperimentConfig, args.config, args.overrides)
    sources = parse_scene_specs(args.scene, args.up_axis, args.scale)
    summaries = prepare_with_progress(sources, config.env, args.workers)
    for summary in summaries:
        if args.json:
            print(jsonout.dumps(summary))
        else:
            print(f"{summary['scene']}: {summary['gt_samples']:,} GT samples, {summary['observable']:,} observable, "
                  f"{summary['flight_cells']:,} flight cells ({summary['seconds']:.1f} s)")
    return 0


def _check_output_folder(path, option: str, holds: str = "", overwrite: bool = False) -> None:
    """Before any work: `path` is a folder, or one can be made there, and holds no earlier result
    (its file `holds`) unless `overwrite`: results are never lost to a bad or repeated --out."""
    if path is None:
        return
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ColmarError(f"{option} {path}: exists and is not a folder")
    if holds and not overwrite and (path / holds).exists():
        raise ColmarError(f"{option} {path}: already holds a result ({holds}); pass --overwrite to replace it, "
                          f"or choose another folder")
    ancestor = path
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
        raise ColmarError(f"{option} {path}: cannot be written ({ancestor} is not a writable folder)")


def _scenes_generate(args) -> int:
    import trimesh

    from colmar.scenes.procedural import generate_procedural_mesh
    from colmar.staging import write_atomically

    out = Path(args.out)
    if out.is_dir():
        raise ColmarError(f"--out {out}: a folder; give the mesh file to write")
    formats = {".ply", ".obj", ".glb", ".off", ".stl"}
    if out.suffix.lower() not in formats:
        raise ColmarError(f"--out {out}: unknown mesh format {out.suffix or '(no extension)'!r}; use one of "
                          f"{', '.join(sorted(formats))}")
    if out.exists() and not args.overwrite:
        raise ColmarError(f"--out {out}: already exists; pass --overwrite to replace it")
    _check_output_folder(out.parent, "--out")
    mesh = generate_procedural_mesh(args.seed, n_rooms=args.rooms)
    out.parent.mkdir(parents=True, exist_ok=True)
    data = trimesh.exchange.export.export_mesh(mesh, None, file_type=out.suffix.lower()[1:])
    write_atomically(out, data if isinstance(data, bytes) else data.encode())  # never a half-written mesh
    print(f"wrote {out}: {len(mesh.faces):,} triangles")
    return 0


def _train(args) -> int:
    from colmar.app.train import train_from_cli

    return train_from_cli(args)


def _config(args) -> int:
    from colmar.config import describe, load_config
    from colmar.train.config import ExperimentConfig

    values = load_config(ExperimentConfig, args.config, args.overrides)
    rows = describe(ExperimentConfig, instance=values)
    width = max(len(key) for key, _, _ in rows)
    for key, value, help_text in rows:
        print(f"{key.ljust(width)}  {value:<24} {help_text}")
    return 0


def _plot(args) -> int:
    from colmar.plots import plot_training

    if len(args.run_dir) > 1 and args.out is None:
        raise ColmarError(f"plot: {len(args.run_dir)} runs overlaid need --out PNG (the figure is no one run's)")
    print(f"wrote {plot_training(args.run_dir, args.out)}")
    return 0


def _methods(args) -> int:
    from colmar.baselines import DESCRIPTIONS

    width = max(map(len, DESCRIPTIONS))
    for name, description in DESCRIPTIONS.items():
        print(f"{name:<{width}}  {description}")
    return 0


def _export_policy(args) -> int:
    from colmar.policy.pretrained import export_policy

    out = export_policy(args.checkpoint, args.out, act=args.act, mask_actions=args.mask_actions)
    print(f"{out}: {out.stat().st_size / 1e6:.2f} MB, acts by {args.act}"
          + (", colliding moves masked" if args.mask_actions else ""))
    return 0


def _rollout(args) -> int:
    from colmar.config import load_config, reject_flag_overrides
    from colmar.env import EnvConfig
    from colmar.progress import plain_line_due, progress_bar
    from colmar.rollout import run_episode
    from colmar.scenes.spec import parse_one_scene

    _check_output_folder(args.save_episode, "--save-episode", "episode.json", args.overwrite)
    _check_output_folder(args.figures, "--figures")
    reject_flag_overrides(args.overrides, {"num_agents": "--agents", "budget": "--budget"})
    overrides = [*args.overrides, f"num_agents={args.agents}", f"budget={args.budget}"]
    config = load_config(EnvConfig, None, overrides)
    source = parse_one_scene(args.scene, "rollout", args.up_axis, args.scale)
    with progress_bar() as progress:
        label = f"{args.method} on {source.name}"
        task = progress.add_task(label, total=config.budget)

        def step_done() -> None:
            progress.advance(task)
            done = int(progress.tasks[0].completed)
            if plain_line_due(progress, True, done, config.budget):  # off a terminal: a line about every 5 %
                print(f"{label}: step {done}/{config.budget}", file=sys.stderr)

        row = run_episode(args.method, [source], config, args.seed, step_done,
                          save_episode=args.save_episode, figures=args.figures)
    if not args.json:
        width = max(map(len, row))
        for key, value in row.items():
            print(f"{key.ljust(width)}  {value}")
    else:
        print(jsonout.dumps(row))
    return 0


def _evaluate(args) -> int:
    from colmar.config import load_config, reject_flag_overrides
    from colmar.env import EnvConfig
    from colmar.eval import run_evaluation

    _check_output_folder(args.out, "--out", "results.jsonl", args.overwrite)
    reject_flag_overrides(args.overrides, {"num_agents": "--agents", "budget": "--budget"})
    config = load_config(EnvConfig, None, list(args.overrides))
    if args.workers < 0:
        raise ColmarError(f"--workers must be >= 0, got {args.workers}")
    from cluster.evaluation import ray_executor
    from colmar.eval.outputs import STORE_NAME

    if args.overwrite:  # a replaced evaluation reruns every episode (the code may have changed since)
        (Path(args.out) / STORE_NAME).unlink(missing_ok=True)

    result = run_evaluation(args.methods, args.scenes, args.agents, args.budget, args.seeds, args.out,
                            executor=ray_executor(args.workers), config=config, show_progress=not args.quiet,
                            figures=not args.no_figures)
    print(result["paths"]["tables.md"].read_text())
    print(f"wrote {args.out}: {', '.join(sorted(p.name for p in result['paths'].values()))}")
    return 0


def _tables(args) -> int:
    from colmar.app.tables import DEFAULT_PRESET, run_tables

    if args.workers < 0:
        raise ColmarError(f"--workers must be >= 0, got {args.workers}")
    only = [name for name in args.only.split(",") if name] if args.only else None
    evaluated, path = run_tables(args.preset or DEFAULT_PRESET, args.out, args.workers, show_progress=not args.quiet,
                                 only=only)
    print(path.read_text() if path else evaluated)
    if path:
        print(f"wrote {path}")
    return 0


def _bench_sensing(args) -> int:
    from colmar.app.bench.sensing import run_sensing_benchmark

    return run_sensing_benchmark(args)


def _fit_progress(progress, task, total: int):
    """The 3DGS fit's progress callback: the bar on a terminal, else a plain stderr line about every 5 %;
    then the scoring phase, which takes a while on its own."""
    printed = [-total]

    def update(step: int, stats: dict) -> None:
        if stats.get("phase") == "scoring":
            progress.update(task, description="scoring on the held-out test views", completed=total)
            if progress.disable:
                print("3DGS: fitted; scoring on the held-out test views", file=sys.stderr)
            return
        done = step + 1  # steps count from 0
        progress.update(task, completed=done)
        if progress.disable and (done >= total or done - printed[0] >= max(1, total // 20)):
            printed[0] = done
            print(f"fitting 3DGS: step {done}/{total}, {stats.get('gaussians', '?')} Gaussians", file=sys.stderr)

    return update


def _reconstruct(args) -> int:
    from colmar.progress import progress_bar
    from colmar.splat.reconstruct import reconstruct_episode

    _check_output_folder(args.out, "--out", "metrics.json", args.overwrite)
    with progress_bar() as progress:
        task = progress.add_task("fitting 3DGS", total=args.iterations)
        result = reconstruct_episode(args.episode, args.out, args.backend, args.iterations,
                                     _fit_progress(progress, task, args.iterations),
                                     max_seconds=args.max_seconds, overrides=args.overrides,
                                     score_tsdf_mesh=args.score_tsdf_mesh)
    if args.json:
        print(jsonout.dumps(result))
    else:
        for key, value in result.items():
            if key == "psnr_by_nearest_view":  # {band: {psnr, views}}
                value = ", ".join(f"{band}: {entry['psnr']:.1f} dB ({entry['views']} views)"
                                  for band, entry in value.items())
            print(f"{key:>16}  {value}")
        print(f"results in {args.out}: gaussians.ply (standard 3DGS layout), test_views.png (ground truth | "
              f"render), test_errors.png (error: red to yellow; blue: surfaces no episode view saw), "
              f"test_renders.npz (their tiles, for `colmar view`), metrics.json "
              f"(with psnr_per_test_view, nearest_view_m_per_test_view and error_shares), psnr_by_distance.png "
              f"(each test view's PSNR against its distance to the closest episode camera)")
    return 0


def _view(args) -> int:
    from colmar.view.app import serve

    return serve(args.path, args.host, args.port, args.episode)


def _bench_env(args) -> int:
    from colmar.app.bench.env import run_env_benchmark

    return run_env_benchmark(args)


def _bench_rollout(args) -> int:
    from colmar.app.bench.rollout import run_rollout_benchmark

    return run_rollout_benchmark(args)


def _bench_train(args) -> int:
    from colmar.app.bench.train import run_train_benchmark

    return run_train_benchmark(args)


def _bench_splat(args) -> int:
    from colmar.app.bench.splat import run_splat_benchmark

    return run_splat_benchmark(args)


def _bench_splat_scaling(args) -> int:
    from colmar.app.bench.splat_scaling import run_splat_scaling_benchmark

    _check_output_folder(args.out, "--out", "scaling.json", args.overwrite)
    return run_splat_scaling_benchmark(args)


def _bench_splat_reference(args) -> int:
    from colmar.app.bench.splat_reference import run_splat_reference_benchmark

    _check_output_folder(args.out, "--out", "reference.json", args.overwrite)
    return run_splat_reference_benchmark(args)


def _service(args) -> int:
    from services import commands as service_commands

    return getattr(service_commands, args.action)(args)


def _demo(args) -> int:
    from colmar.app.demo import run_demo

    return run_demo(args)


def _print_scene_warning(message, category, filename, lineno, file=None, line=None) -> None:
    if issubclass(category, SceneWarning):
        print(f"colmar: warning: {message}", file=sys.stderr)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


_default_showwarning = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    return _run(build_parser(), argv)


def _run(parser: argparse.ArgumentParser, argv: list[str]) -> int:
    try:
        _check_negative_axis_form(argv)
        args, extra = parser.parse_known_args(argv)
    except ColmarError as error:
        print(f"colmar: error: {error}", file=sys.stderr)
        return error.exit_code
    # argparse hands a key=value after the options to no positional once an earlier positional
    # (reconstruct's EPISODE) was taken; they are the command's overrides all the same.
    if extra and (not hasattr(args, "overrides") or any(text.startswith("-") or "=" not in text for text in extra)):
        getattr(args, "command_parser", parser).error(f"unrecognized arguments: {' '.join(extra)}")
    if extra:
        args.overrides = [*args.overrides, *extra]
    return run_handler(args.handler, args)


def run_handler(handler, args: argparse.Namespace) -> int:
    """A command's handler as the CLI runs it (also in the supervised trainer's process): a ColmarError
    becomes one line and its exit code, Ctrl-C exit code 130, a scene warning one line."""
    with warnings.catch_warnings():
        warnings.showwarning = _print_scene_warning
        try:
            return handler(args)
        except ColmarError as error:
            print(f"colmar: error: {error}", file=sys.stderr)
            return error.exit_code
        except KeyboardInterrupt:
            print("colmar: interrupted", file=sys.stderr)
            return 130


if __name__ == "__main__":
    raise SystemExit(main())
