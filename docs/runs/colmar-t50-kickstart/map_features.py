"""Diagnostic (session 34): do map-only counts of *where unseen surface is likely* carry the per-step GT oracle's
choice, where the policy's observations do not (imitability.py: 31.9-33.4 % held-out agreement, the hint's 31.3 %)?

States come from the frontier planner acting with epsilon-random valid moves (the shipped policy follows it 76-83 %
of the time) at N = 2, T = 50, stage 2's env (configs/colmar-t50-kickstart.yaml). At every agent-step, for each of
the primitives, read-only: the oracle's claim-aware gain (GT samples newly seen, agents in turn, as OraclePolicy)
and its choice (the label); from the team map only, the primitive's validity, the planner hint, and the counts of
distinct UNKNOWN cells its coarse ray fan (greedy's RayFan) passes: all of them, those 6-adjacent to an OCCUPIED
cell (surface seen to continue there), those in the floor layer, and those of each kind within 1.5 m.
A conditional-logit model and a small per-primitive MLP are fitted to the labels on 80 % of the episodes and
scored on the rest, against the hint's and the single counts' own agreement and per-step regret (oracle gain of
the best valid primitive minus the chosen one's, coverage points).
Run from the repository root: python docs/runs/colmar-t50-kickstart/map_features.py EPISODES OUT.json
(two processes; 100 episodes, 10,000 agent-steps, took 7.6 min on this machine's 2 cores)."""
import json
import sys
import time
from multiprocessing import Pool

import numpy as np
import torch
from scipy import ndimage

from colmar.baselines.frontier import FrontierPolicy
from colmar.baselines.greedy import RayFan, candidate_poses, candidate_validity
from colmar.baselines.oracle import newly_visible, unseen_samples
from colmar.config import load_config
from colmar.env import ReconstructionEnv
from colmar.mapping.occupancy import OCCUPIED, UNKNOWN
from colmar.scenes.spec import parse_scene_specs
from colmar.train.config import ExperimentConfig

EPSILON = 0.25
NEAR_M = 1.5
COUNTS = ("unknown", "surface", "floor", "unknown_near", "surface_near", "floor_near")


def surface_masks(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat bool masks over the grid: UNKNOWN cells 6-adjacent to an OCCUPIED one, UNKNOWN cells of the floor layer."""
    unknown = state == UNKNOWN
    beside = ndimage.binary_dilation(state == OCCUPIED, structure=ndimage.generate_binary_structure(3, 1))
    floor = np.zeros_like(unknown)
    floor[:, :, 0] = True
    return (unknown & beside).reshape(-1), (unknown & floor).reshape(-1)


def step_records(env, fan, hints, turn, rng):
    """Per agent: (features (A, 2 + len(COUNTS)), oracle gains (A,), label); features are valid, hint, counts."""
    masks = surface_masks(env.team_map.occupancy.state)
    points, per_sample = unseen_samples(env.coverage, 30_000)
    available = np.ones(len(points), dtype=bool)
    order = [(turn + k) % len(env.agents) for k in range(len(env.agents))]
    records = {}
    for index in order:
        candidates = candidate_poses(env, env.poses[index])
        valid = candidate_validity(env, index, candidates, {})
        seen = newly_visible(env, candidates, points) & available
        gains = seen.sum(axis=1) * per_sample
        scored = np.where(valid, gains, -np.inf)
        label = int(rng.choice(np.flatnonzero(scored == scored.max())))
        available &= ~seen[label]
        records[index] = (primitive_features(env, fan, candidates, valid, hints[env.agents[index]], masks),
                          gains, label)
    return [records[index] for index in range(len(env.agents))]


def primitive_features(env, fan, candidates, valid, hint_action, masks) -> np.ndarray:
    """(A, 2 + len(COUNTS)) from the team map only: valid, hint one-hot, the fan's counts of each kind."""
    surface, floor = masks
    counts = np.zeros((len(candidates), len(COUNTS)))
    for a, cells in enumerate(fan.visible_unknown(env.team_map.occupancy.state, candidates)):
        near = np.linalg.norm(env.scene.grid.flat_centers(cells) - candidates[a, :3], axis=1) <= NEAR_M
        kinds = (np.ones(len(cells), bool), surface[cells], floor[cells])
        counts[a] = [np.count_nonzero(kind) for kind in kinds] + [np.count_nonzero(kind & near) for kind in kinds]
    hint = np.zeros(len(candidates))
    hint[hint_action] = 1.0
    return np.column_stack([valid, hint, counts])


def episode(args):
    episode_index, config = args
    rng = np.random.default_rng([episode_index, 34])
    scenes = parse_scene_specs(config.scenes.train)
    env = ReconstructionEnv([scenes[episode_index % len(scenes)]], config.env)
    env.reset(seed=10_000 + episode_index, options={"scene_index": 0})
    planner, fan = FrontierPolicy(), RayFan(env.camera, env.scene.grid)
    planner.reset(env, episode_index)
    rows, turn = [], 0
    while env.agents:
        hints = planner.act(env, None)
        records = step_records(env, fan, hints, turn, rng)
        turn += 1
        actions = {}
        for index, agent in enumerate(env.agents):
            features, gains, label = records[index]
            rows.append((features, gains, label))
            valid = np.flatnonzero(features[:, 0] > 0)
            actions[agent] = int(rng.choice(valid)) if rng.random() < EPSILON else hints[agent]
        env.step(actions)
    return episode_index, rows


def model_inputs(features: np.ndarray) -> torch.Tensor:
    """(S, A, F) -> (S, A, F'): valid, hint, log1p of each count and each count over its per-state maximum."""
    counts = features[..., 2:]
    scaled = counts / np.maximum(counts.max(axis=1, keepdims=True), 1.0)
    return torch.tensor(np.concatenate([features[..., :2], np.log1p(counts), scaled], axis=-1), dtype=torch.float32)


def fit(model, inputs, labels, valid, epochs=300):
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
    for _ in range(epochs):
        logits = model(inputs).masked_fill(~valid, -1e9)
        loss = torch.nn.functional.cross_entropy(logits, labels)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return model


class PerPrimitive(torch.nn.Module):
    """A logit per primitive from its own features (shared weights) plus a bias per primitive."""

    def __init__(self, num_features, num_actions, hidden):
        super().__init__()
        self.score = (torch.nn.Linear(num_features, 1) if hidden == 0 else
                      torch.nn.Sequential(torch.nn.Linear(num_features, hidden), torch.nn.Tanh(),
                                          torch.nn.Linear(hidden, 1)))
        self.bias = torch.nn.Parameter(torch.zeros(num_actions))

    def forward(self, inputs):
        return self.score(inputs).squeeze(-1) + self.bias


def scores(choice: np.ndarray, labels: np.ndarray, gains: np.ndarray, valid: np.ndarray) -> dict:
    best = np.where(valid, gains, -np.inf).max(axis=1)
    chosen = gains[np.arange(len(choice)), choice]
    return {"agreement": float((choice == labels).mean()), "regret_points": float((best - chosen).mean()),
            "gain_points": float(chosen.mean())}


def argmax_valid(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    return np.where(valid, values, -np.inf).argmax(axis=1)


def main() -> None:
    episodes, out = int(sys.argv[1]), sys.argv[2]
    cache = out.removesuffix(".json") + ".npz"  # the labelled states, so a refit needs no new episodes
    started = time.perf_counter()
    try:
        saved = np.load(cache)
    except FileNotFoundError:
        config = load_config(ExperimentConfig, "configs/colmar-t50-kickstart.yaml")
        with Pool(2) as pool:
            results = sorted(pool.imap_unordered(episode, [(k, config) for k in range(episodes)]))
        rows = [(k, *row) for k, episode_rows in results for row in episode_rows]
        saved = {"episode": np.array([r[0] for r in rows]), "features": np.stack([r[1] for r in rows]),
                 "gains": np.stack([r[2] for r in rows]), "labels": np.array([r[3] for r in rows])}
        np.savez_compressed(cache, **saved)
        print(f"{episodes} episodes in {time.perf_counter() - started:.0f} s", flush=True)
    held_out = saved["episode"] % 5 == 4
    data = {}
    for name, rows in (("train", ~held_out), ("test", held_out)):
        data[name] = {key: saved[key][rows] for key in ("features", "gains", "labels")}
        data[name]["valid"] = data[name]["features"][..., 0] > 0
    torch.manual_seed(0)
    train, test = data["train"], data["test"]
    report = {"episodes": int(len(np.unique(saved["episode"]))), "train_rows": len(train["labels"]), "test_rows": len(test["labels"]),
              "epsilon": EPSILON, "near_m": NEAR_M, "test": {}, "train": {}}
    for name, column in [("hint", 1)] + [(count, 2 + k) for k, count in enumerate(COUNTS)]:
        for part, d in data.items():
            report[part][name] = scores(argmax_valid(d["features"][..., column], d["valid"]), d["labels"],
                                        d["gains"], d["valid"])
    for part, d in data.items():
        report[part]["oracle"] = scores(d["labels"], d["labels"], d["gains"], d["valid"])
    inputs = {part: model_inputs(d["features"]) for part, d in data.items()}
    columns = {"hint+counts": slice(None), "hint only": [0, 1]}
    for label, keep in columns.items():
        for hidden in (0, 32):
            model = fit(PerPrimitive(inputs["train"][..., keep].shape[-1], train["features"].shape[1], hidden),
                        inputs["train"][..., keep], torch.tensor(train["labels"]), torch.tensor(train["valid"]))
            name = f"fit {label} ({'linear' if hidden == 0 else f'mlp {hidden}'})"
            with torch.no_grad():
                for part, d in data.items():
                    logits = model(inputs[part][..., keep]).masked_fill(~torch.tensor(d["valid"]), -1e9)
                    report[part][name] = scores(logits.argmax(-1).numpy(), d["labels"], d["gains"], d["valid"])
                    report[part][name]["cross_entropy"] = float(torch.nn.functional.cross_entropy(
                        logits, torch.tensor(d["labels"])))
            if hidden == 0 and label == "hint+counts":  # the map-only chooser fitted_chooser.py plays
                report["linear_fit"] = {"weight": model.score.weight[0].tolist(), "bias_shared":
                                        model.score.bias.item(), "bias": model.bias.tolist()}
    report["seconds"] = round(time.perf_counter() - started)
    print(f"{'chooser':<32} {'test agree':>10} {'regret':>8} {'gain':>8} {'train agree':>11}")
    for name, row in report["test"].items():
        print(f"{name:<32} {row['agreement']:>10.3f} {row['regret_points']:>8.3f} {row['gain_points']:>8.3f} "
              f"{report['train'][name]['agreement']:>11.3f}")
    with open(out, "w") as handle:
        json.dump(report, handle, indent=1)


if __name__ == "__main__":
    main()
