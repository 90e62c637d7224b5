"""One evaluation episode: a policy drives a team through one scene; the result is one results row."""

from __future__ import annotations

from colmar.baselines import make_policy
from colmar.env import EnvConfig, ReconstructionEnv
from colmar.metrics import coverage_curve_auc

# A row depends only on (method, scene, config, seed): no timings, so reruns are identical.
ROW_KEYS = ("method", "scene", "agents", "budget", "seed", "coverage", "coverage_all", "accuracy", "chamfer_cm",
            "collision_rate", "coverage_auc", "steps")


def run_episode(method: str, scenes, config: EnvConfig, seed: int, progress=None) -> dict:
    """Run one episode with fixed start poses for (scene, seed); returns the evaluation row."""
    return run_episode_with_curve(method, scenes, config, seed, progress)[0]


def run_episode_with_curve(method: str, scenes, config: EnvConfig, seed: int, progress=None) -> tuple[dict, list]:
    """`run_episode`, plus the episode's coverage curve (coverage % after each step, 4 decimals)."""
    policy = make_policy(method)
    env = ReconstructionEnv(scenes, config)
    observations, _ = env.reset(seed=seed, options={"scene_index": 0})
    policy.reset(env, seed)
    while env.agents:
        observations, *_ = env.step(policy.act(env, observations))
        if progress is not None:
            progress()
    metrics = env.episode_metrics()
    row = {"method": method, "scene": env.scene.name, "agents": config.num_agents, "budget": config.budget,
           "seed": seed, **{k: metrics[k] for k in ("coverage", "coverage_all", "accuracy", "chamfer_cm",
                                                    "collision_rate")},
           "coverage_auc": coverage_curve_auc(env.coverage_curve), "steps": env.step_count}
    curve = [round(float(value), 4) for value in env.coverage_curve]
    env.close()
    return {key: (round(float(value), 4) if isinstance(value, float) else value) for key, value in row.items()}, curve
