"""The experiment config: one YAML file, strictly validated (see `colmar.config`)."""

from __future__ import annotations

from dataclasses import dataclass

from colmar.config import option, section
from colmar.env.config import EnvConfig
from colmar.policy.network import PolicyConfig
from colmar.rl.ppo import PPOConfig


@dataclass(frozen=True)
class ScenesConfig:
    train: str = option("procedural-train:64", "scene spec of the training scenes")
    eval: str = option("procedural-eval:8", "scene spec of the evaluation scenes")


@dataclass(frozen=True)
class TrainConfig:
    iterations: int = option(1000, "PPO updates to run", low=1)
    workers: int = option(2, "rollout workers (0: everything in the trainer process)", low=0, high=1024)
    slots_per_worker: int = option(2, "scene slots (environments) per worker", low=1, high=64)
    seed: int = option(0, "seeds the policy, the learner and every episode", low=0)
    device: str = option("auto", "learner device: auto (CUDA when present), cpu or cuda", choices=("auto", "cpu", "cuda"))
    worker_cpus: float = option(1.0, "CPUs reserved per rollout worker", low=0.0)
    pin_workers: bool = option(True, "each rollout worker claims ceil(worker_cpus) cores of its machine that no "
                                     "other COLMAR worker holds and stays on them (two env processes on two cores: "
                                     "14-19 % faster pinned); unpinned where too few are free")
    torch_threads: int = option(1, "torch threads of each rollout worker's policy forward", low=1, high=256)
    learner_threads: int = option(0, "torch threads of the learner's update in the trainer process (0: one per "
                                     "core; in sync mode the workers wait during the update)", low=0, high=256)
    cpu_slice_ms: float = option(50.0, "CPU time slice asked for the rollout workers' and the learner's threads "
                                       "(Linux 6.12+, colmar/scheduling.py): where the learner shares a core with "
                                       "a worker, longer turns mean fewer preemptions and cache refills; 0: the "
                                       "kernel's own (1.4 ms on 2 cores)", low=0.0, high=100.0)
    checkpoint_every: int = option(10, "write a checkpoint every N iterations (and at the end)", low=1)
    keep_checkpoints: int = option(3, "keep the last K checkpoints", low=1)
    on_worker_failure: str = option("drop", "a dead worker's fragment is dropped or re-collected",
                                    choices=("drop", "recollect"))
    worker_timeout_s: float = option(600.0, "a worker whose fragment takes longer is taken as hung: killed, "
                                            "restarted and handled as a dead one (on_worker_failure); 0: never",
                                     low=0.0)
    eval_every: int = option(0, "submit an evaluation job every N iterations (0: never)", low=0)
    max_skipped_updates: int = option(3, "stop after this many consecutive updates undone for a non-finite loss "
                                         "or gradient (each is logged as an event)", low=1)
    preload_scenes: bool = option(True, "each worker builds every training scene's in-memory state before its "
                                        "first fragment (up to env.scenes_in_memory), so no iteration pays a "
                                        "scene's first use")
    mode: str = option("sync", "sync: workers wait while the learner updates (the paper's synchronized PPO); "
                               "async: workers collect on with the last weights during the update (IMPALA-style), "
                               "the PPO ratio against the behaviour log-probs corrects the lag",
                       choices=("sync", "async"))
    max_policy_lag: int = option(1, "async: fragments collected more than this many updates ago are dropped "
                                    "(and counted in stale_fragments)", low=0)
    init_from: str | None = option(None, "start the policy's weights (not the optimizer or the counters) from "
                                         "this training checkpoint or exported policy file, e.g. "
                                         "colmar/policy/pretrained/colmar.pt (fine-tuning); its network settings "
                                         "must be this run's. A resumed run ignores it: its checkpoint holds the "
                                         "weights")


TEACHERS = ("none", "frontier", "greedy", "oracle")


@dataclass(frozen=True)
class TeacherConfig:
    """Kickstarting (Schmitt et al. 2018): the rollout workers run a privileged teacher read-only on the same
    env state, and the learner adds weight * CE(pi(.|o), a_teacher) to the PPO loss, annealed to 0. Beside it,
    or alone, `deviation_weight` pays an agent, in its reward, what leaving the planner's hint gained in GT
    coverage over following it for one step (a privileged evaluator, never an input)."""

    method: str = option("none", "teacher that labels every agent-step: none (pure PPO, the paper's setting), "
                                 "frontier, greedy (map-only heuristics) or oracle (reads the GT mesh; ~50 ms "
                                 "per agent-step; with policy.actions: frontier-goals, the GT goal chooser: of "
                                 "the candidates, the goal whose view newly sees the most)", choices=TEACHERS)
    weight: float = option(1.0, "distillation weight at iteration 0", low=0.0)
    anneal_iterations: int = option(200, "the weight falls linearly to 0 over this many iterations (0: constant)",
                                    low=0)
    deviation_weight: float = option(0.0, "a privileged per-step reward for leaving the planner's hint "
                                          "(needs policy.hint): weight x (the GT coverage points the view after "
                                          "the taken primitive would newly see - those the hint's would), "
                                          "counted where the two differ (0: off; one render per deviation)",
                                     low=0.0)

    def weight_at(self, iteration: int) -> float:
        """The distillation weight of the update that follows `iteration` completed ones."""
        if self.method == "none":
            return 0.0
        if not self.anneal_iterations:
            return self.weight
        return self.weight * max(0.0, 1.0 - iteration / self.anneal_iterations)


@dataclass(frozen=True)
class EvaluationConfig:
    seeds: int = option(2, "episodes per scene of each evaluation job: seeds 0..K-1", low=1)
    baselines: str = option("", "comma list of baselines evaluated beside each checkpoint, e.g. random,frontier")
    reconstruct: str = option("checkpoints", "3DGS fit of one episode per method: checkpoints (the learned "
                                             "policies: the run's checkpoint and colmar), all or none",
                              choices=("checkpoints", "all", "none"))
    splat_iterations: int = option(300, "3DGS optimisation steps per fit", low=1)
    workers: int = option(0, "episodes of a job as Ray tasks on this many CPUs (0: in the service's process)", low=0)
    service_dir: str | None = option(None, "folder of the evaluation service the trainer starts when none runs "
                                           "(null: RUN_DIR/eval-service)")
    wait_at_end: bool = option(True, "with a private local Ray (which ends with the trainer), wait for the "
                                     "submitted jobs after the last iteration")


@dataclass(frozen=True)
class TrackingConfig:
    wandb_mode: str = option("auto", "auto: online with an API key, else offline; or online/offline/disabled",
                             choices=("auto", "online", "offline", "disabled"))
    project: str = option("colmar", "W&B project")
    entity: str | None = option(None, "W&B entity (null: your default)")
    run_name: str | None = option(None, "W&B run name (null: the run directory's name)")
    upload_checkpoints: bool = option(True, "log checkpoints as W&B artifacts")


@dataclass(frozen=True)
class ExperimentConfig:
    env: EnvConfig = section(EnvConfig, "the environment: team, budget, sensor, maps, observations, reward")
    scenes: ScenesConfig = section(ScenesConfig, "train and eval scene specs")
    policy: PolicyConfig = section(PolicyConfig, "the shared actor-critic network")
    ppo: PPOConfig = section(PPOConfig, "PPO hyperparameters (paper defaults)")
    train: TrainConfig = section(TrainConfig, "the training loop and runtime")
    teacher: TeacherConfig = section(TeacherConfig, "a privileged teacher whose actions the policy is distilled "
                                                    "toward early in training (none: pure PPO)")
    evaluation: EvaluationConfig = section(EvaluationConfig, "the jobs the trainer submits to the evaluation "
                                                             "service every train.eval_every iterations")
    tracking: TrackingConfig = section(TrackingConfig, "Weights & Biases")

    def agent_steps_per_update(self) -> int:
        """Agent-steps one sync update learns from: each worker's (--workers 0: the one collector's) slots x
        agents x rollout_steps."""
        return max(1, self.train.workers) * self.train.slots_per_worker * self.env.num_agents * self.ppo.rollout_steps
