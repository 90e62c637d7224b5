"""PPO core: GAE, the clipped loss, a rollout batch and a learner, free of any network or environment.

Read top to bottom, in the manner of CleanRL's `ppo.py`:

1. `compute_gae` turns a time-major fragment into advantages and returns, with termination and
   truncation (time limit, bootstrapped with V(final observation)) kept apart.
2. `ppo_loss` is the clipped surrogate + value + entropy objective of one minibatch.
3. `PPOConfig` holds the paper's hyperparameters.
4. `RolloutBatch` is a flattened fragment; `Learner` runs the epochs of minibatch updates on it.

Observations are a pytree: a tensor, or a (nested) mapping of names to tensors, whose leaves all
share the leading batch dimension(s). `tree_map` and its helpers are the only code that knows this.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias

import torch
from torch import Tensor

from colmar.config import option

Observation: TypeAlias = "Tensor | Mapping[str, Observation]"

ADV_NORM_EPS = 1e-8  # advantage normalisation: (A - mean) / (std + eps)
ADAM_EPS = 1e-5  # CleanRL / openai-baselines value, larger than torch's 1e-8 default


# ----------------------------------------------------------------------------------------------
# Observation pytrees
# ----------------------------------------------------------------------------------------------


def tree_map(fn: Callable[[Tensor], Tensor], obs: Observation) -> Observation:
    """Apply `fn` to every tensor of a tensor or (nested) mapping of tensors, keeping the structure."""
    if isinstance(obs, Mapping):
        return {key: tree_map(fn, value) for key, value in obs.items()}
    return fn(obs)


def index_batch(obs: Observation, idx: Tensor) -> Observation:
    """Select rows `idx` along the leading dimension of every leaf."""
    return tree_map(lambda x: x[idx.to(x.device)], obs)


def to_device(obs: Observation, device: str | torch.device) -> Observation:
    """Move every leaf to `device`."""
    return tree_map(lambda x: x.to(device), obs)


def flatten_time_batch(obs: Observation) -> Observation:
    """Merge the leading (T, B) dimensions of every leaf into one T*B dimension (row t*B + b)."""
    return tree_map(lambda x: x.reshape(x.shape[0] * x.shape[1], *x.shape[2:]), obs)


def tree_leaves(obs: Observation) -> list[Tensor]:
    """The tensors of a tensor or (nested) mapping of tensors, in key order."""
    if isinstance(obs, Mapping):
        return [leaf for value in obs.values() for leaf in tree_leaves(value)]
    return [obs]


def _leading_dim(obs: Observation) -> int:
    sizes = {leaf.shape[0] for leaf in tree_leaves(obs)}
    if len(sizes) != 1:
        raise ValueError(f"observation leaves disagree on the batch dimension: {sorted(sizes)}")
    return sizes.pop()


# ----------------------------------------------------------------------------------------------
# Maths (pure functions)
# ----------------------------------------------------------------------------------------------


def compute_gae(
    rewards: Tensor,
    values: Tensor,
    dones_terminated: Tensor,
    truncated: Tensor,
    bootstrap_values: Tensor,
    last_values: Tensor,
    gamma: float,
    lam: float,
) -> tuple[Tensor, Tensor]:
    """Generalised advantage estimation over a time-major fragment; returns (advantages, returns).

    All per-step inputs are (T, B), `last_values` is (B,); outputs are float32 (T, B) on the
    inputs' device. The fragment is the transitions obs_t --a_t--> (r_t, obs_{t+1}), t = 0..T-1.

    - `values[t]` = V(obs_t), the value the rollout computed for the observation acted on at t.
    - `last_values[b]` = V(obs_T), the observation after the fragment; it bootstraps step T-1
      when the episode goes on past the fragment's end.
    - `dones_terminated[t]` True: the episode ended at step t by termination (a true terminal
      state). The value of what follows is 0 and nothing is bootstrapped.
    - `truncated[t]` True (and not terminated): the episode ended at step t by the time limit.
      The environment reset within the same step, so obs_{t+1} / values[t+1] belong to the
      NEW episode and are not used; the next value is `bootstrap_values[t]` = V(final observation
      of the ended episode). `bootstrap_values` is read only where `truncated & ~dones_terminated`;
      anything (e.g. 0) may stand elsewhere.
    - Termination wins when both flags are set (the state was terminal whatever the clock said).
    - Otherwise the next value is values[t+1], or last_values at t = T-1.

    With that next value V'_t:
        delta_t = r_t + gamma * V'_t - V(obs_t)
        A_t     = delta_t + gamma * lam * (1 - done_t) * A_{t+1},   done_t = terminated_t | truncated_t
        R_t     = A_t + V(obs_t)
    with A_T = 0. An episode end at t cuts the recursion, so no advantage of the next episode
    leaks into step t, whether the end was a termination or a truncation.
    lam = 1 gives discounted Monte-Carlo returns bootstrapped at the fragment end and at
    truncations; lam = 0 gives one-step TD targets R_t = r_t + gamma * V'_t.
    """
    rewards = rewards.float()
    values = values.float()
    terminated, truncated = dones_terminated.bool(), truncated.bool()
    ended = terminated | truncated
    if not (rewards.shape == values.shape == terminated.shape == truncated.shape == bootstrap_values.shape):
        raise ValueError("rewards, values, dones_terminated, truncated and bootstrap_values must all be (T, B)")
    if last_values.shape != values.shape[1:]:
        raise ValueError(f"last_values must be (B,) = {tuple(values.shape[1:])}, got {tuple(last_values.shape)}")

    # V'_t for an episode that goes on: the next row of `values`, then last_values after the fragment.
    next_values = torch.cat([values[1:], last_values.float().unsqueeze(0)])
    next_values = torch.where(truncated, bootstrap_values.float(), next_values)  # time limit: V(final obs)
    next_values = torch.where(terminated, torch.zeros_like(next_values), next_values)  # terminal: 0
    deltas = rewards + gamma * next_values - values
    carry = gamma * lam * (~ended).float()  # episode boundary: no advantage flows backwards

    advantages = torch.zeros_like(values)
    last_gae = torch.zeros_like(values[0])
    for t in reversed(range(values.shape[0])):
        last_gae = deltas[t] + carry[t] * last_gae
        advantages[t] = last_gae
    return advantages, advantages + values


def ppo_loss(
    new_logprobs: Tensor,
    old_logprobs: Tensor,
    advantages: Tensor,
    new_values: Tensor,
    returns: Tensor,
    entropy: Tensor,
    clip_coef: float,
    vf_coef: float,
    ent_coef: float,
    old_values: Tensor | None = None,
    clip_vloss: bool = False,
    normalize_advantages: bool = True,
    proximal_logprobs: Tensor | None = None,
) -> tuple[Tensor, dict[str, Tensor]]:
    """The PPO objective of one minibatch; every input is (M,). Returns (loss, detached stats).

    loss = policy_loss - ent_coef * entropy + vf_coef * value_loss, where
    - ratio = exp(new_logprobs - old_logprobs);
    - with `proximal_logprobs` (the policy at the start of this update; decoupled PPO, Hilton et al. 2021,
      for fragments collected by older weights): ratio = exp(new_logprobs - proximal_logprobs), so the clip
      holds the step from the current policy, and each sample's term is weighted by the importance weight
      exp(proximal_logprobs - old_logprobs) of that policy over the behaviour's (stats: behaviour_weight);
    - advantages are normalised per minibatch, (A - mean) / (std + 1e-8), std with Bessel's
      correction as in CleanRL (so a minibatch needs at least 2 samples), if `normalize_advantages`;
    - policy_loss = mean(max(-A * ratio, -A * clip(ratio, 1 - clip_coef, 1 + clip_coef)));
    - value_loss = 0.5 * mean((V - R)^2), or with `clip_vloss` (needs `old_values`)
      0.5 * mean(max((V - R)^2, (V_old + clip(V - V_old, -clip_coef, clip_coef) - R)^2));
    - entropy = mean(entropy).
    stats: policy_loss, value_loss, entropy, approx_kl = mean((ratio - 1) - log ratio) (the
    unbiased, non-negative k3 estimator of KL(old || new)) and clip_fraction = share of samples
    with |ratio - 1| > clip_coef.
    """
    shape = new_logprobs.shape
    for name, tensor in (("old_logprobs", old_logprobs), ("advantages", advantages), ("new_values", new_values),
                         ("returns", returns), ("entropy", entropy), ("old_values", old_values),
                         ("proximal_logprobs", proximal_logprobs)):
        # (M, 1) against (M,) would broadcast to (M, M) and train on garbage without a word.
        if tensor is not None and tensor.shape != shape:
            raise ValueError(f"{name} has shape {tuple(tensor.shape)}, expected {tuple(shape)} like new_logprobs")

    anchor = old_logprobs if proximal_logprobs is None else proximal_logprobs
    log_ratio = new_logprobs - anchor
    ratio = log_ratio.exp()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean()
        clip_fraction = ((ratio - 1).abs() > clip_coef).float().mean()

    if normalize_advantages:
        advantages = (advantages - advantages.mean()) / (advantages.std() + ADV_NORM_EPS)
    clipped = torch.max(-advantages * ratio, -advantages * ratio.clamp(1 - clip_coef, 1 + clip_coef))
    extra = {}
    if proximal_logprobs is not None:
        behaviour_weight = (proximal_logprobs - old_logprobs).detach().exp()
        clipped = behaviour_weight * clipped
        extra["behaviour_weight"] = behaviour_weight.mean()
    policy_loss = clipped.mean()

    value_error = (new_values - returns) ** 2
    if clip_vloss:
        if old_values is None:
            raise ValueError("clip_vloss needs old_values")
        clipped_values = old_values + (new_values - old_values).clamp(-clip_coef, clip_coef)
        value_error = torch.max(value_error, (clipped_values - returns) ** 2)
    value_loss = 0.5 * value_error.mean()

    entropy_mean = entropy.mean()
    loss = policy_loss - ent_coef * entropy_mean + vf_coef * value_loss
    stats = {"policy_loss": policy_loss, "value_loss": value_loss, "entropy": entropy_mean,
             "approx_kl": approx_kl, "clip_fraction": clip_fraction, **extra}
    return loss, {key: value.detach() for key, value in stats.items()}


def distillation_loss(teacher_logprobs: Tensor) -> Tensor:
    """Kickstarting's term, CE(pi(.|o), a_teacher) = mean(-log pi(a_teacher | o)) over (M,) log-probabilities
    of the teacher's actions under the current policy (Schmitt et al. 2018, with a one-hot teacher)."""
    return -teacher_logprobs.mean()


def explained_variance(values: Tensor, returns: Tensor) -> float:
    """1 - Var(R - V) / Var(R): 1 is a perfect critic, 0 no better than a constant; nan if Var(R) = 0."""
    var_returns = returns.var()
    return float("nan") if var_returns == 0 else float(1 - (returns - values).var() / var_returns)


# ----------------------------------------------------------------------------------------------
# Config, model interface, batch
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters; the defaults are the paper's. Also the `ppo:` section of the YAML config."""

    lr: float = option(1e-4, "Adam learning rate", low=0.0, high=1.0)
    clip_coef: float = option(0.1, "PPO ratio clip", low=0.0, high=1.0)
    gamma: float = option(0.99, "discount", low=0.0, high=1.0)
    gae_lambda: float = option(0.95, "GAE lambda", low=0.0, high=1.0)
    ent_coef: float = option(0.01, "entropy bonus weight", low=0.0)
    vf_coef: float = option(0.5, "value loss weight", low=0.0)
    update_epochs: int = option(2, "epochs over each batch", low=1)
    rollout_steps: int = option(128, "steps per fragment per scene slot (read by the rollout side)", low=1)
    num_minibatches: int = option(4, "minibatches per epoch", low=1)
    max_grad_norm: float = option(0.5, "gradient-norm clip", low=0.0)
    normalize_advantages: bool = option(True, "normalise advantages per minibatch")
    clip_vloss: bool = option(False, "clip the value loss like the policy ratio")
    target_kl: float | None = option(None, "stop an update's epochs once an epoch's mean approx-KL exceeds this "
                                           "(null: never)")
    anneal_lr: bool = option(False, "decay the learning rate linearly to 0 over the Learner's total_updates")
    autocast: str = option("none", "the update's forward under torch.autocast in this dtype (bfloat16: faster "
                                   "on CPUs with AVX512-BF16 or AMX; the model keeps what must stay float32, "
                                   "ColmarPolicy its heads, so log-probabilities and the loss are float32); the "
                                   "rollout side always acts in float32, and RLlib's learner "
                                   "(colmar.integrations.rllib) in its own precision",
                           choices=("none", "bfloat16"))


class ActorCritic(Protocol):
    """What the Learner needs of a model (an nn.Module); M is the batch size.

    - forward(obs) -> (logits (M, A), values (M,)): acting, used by the rollout side.
    - evaluate(obs, actions (M,)) -> (logprobs (M,), entropy (M,), values (M,)) of the given actions
      under the current parameters, with gradients: the Learner's only call. With a teacher the
      actions are (2, M), the behaviour's and the teacher's, and logprobs is (2, M): one forward.
    Values are (M,), not (M, 1).
    """

    def forward(self, obs: Observation) -> tuple[Tensor, Tensor]: ...

    def evaluate(self, obs: Observation, actions: Tensor) -> tuple[Tensor, Tensor, Tensor]: ...


@dataclass
class RolloutBatch:
    """A flattened rollout: every field has leading dimension M (obs: every leaf)."""

    obs: Observation
    actions: Tensor
    logprobs: Tensor  # log pi_old(a | s) at collection time
    values: Tensor  # V_old(s) at collection time
    advantages: Tensor
    returns: Tensor
    teacher_actions: Tensor | None = None  # a_teacher per row, for the distillation term (None: no teacher)

    def __post_init__(self) -> None:
        size = _leading_dim(self.obs)
        for name in self._row_fields():
            if getattr(self, name).shape[0] != size:
                raise ValueError(f"{name} has {getattr(self, name).shape[0]} rows, obs has {size}")

    def _row_fields(self) -> tuple[str, ...]:
        names = ("actions", "logprobs", "values", "advantages", "returns")
        return names if self.teacher_actions is None else (*names, "teacher_actions")

    def __len__(self) -> int:
        return self.actions.shape[0]

    def minibatch(self, idx: Tensor, device: str | torch.device) -> RolloutBatch:
        """Rows `idx`, moved to `device`."""
        return RolloutBatch(to_device(index_batch(self.obs, idx), device),
                            **{name: getattr(self, name)[idx].to(device) for name in self._row_fields()})

    @classmethod
    def from_time_major(
        cls,
        obs: Observation,
        actions: Tensor,
        logprobs: Tensor,
        values: Tensor,
        rewards: Tensor,
        terminated: Tensor,
        truncated: Tensor,
        bootstrap_values: Tensor,
        last_values: Tensor,
        gamma: float,
        lam: float,
        teacher_actions: Tensor | None = None,
    ) -> RolloutBatch:
        """Run `compute_gae` on a (T, B, ...) fragment (see it for the semantics) and flatten to T*B rows."""
        advantages, returns = compute_gae(rewards, values, terminated, truncated, bootstrap_values, last_values,
                                          gamma, lam)
        flat = flatten_time_batch
        return cls(flat(obs), flat(actions), flat(logprobs).float(), flat(values).float(), flat(advantages),
                   flat(returns), None if teacher_actions is None else flat(teacher_actions))


# ----------------------------------------------------------------------------------------------
# Learner
# ----------------------------------------------------------------------------------------------


class Learner:
    """Runs PPO updates on a model implementing `ActorCritic`; knows nothing of Ray or environments.

    `updates` counts completed updates: it is the policy version the weights stand for.
    `seed` seeds the learner's own minibatch shuffling (a CPU torch.Generator, checkpointed).
    `total_updates` is the horizon of `config.anneal_lr`.
    """

    def __init__(self, model: torch.nn.Module, config: PPOConfig, device: str | torch.device = "cpu",
                 seed: int = 0, total_updates: int | None = None) -> None:
        if config.anneal_lr and not total_updates:
            raise ValueError("anneal_lr needs total_updates")
        self.config = config
        self.device = torch.device(device)
        self.model = model.to(self.device)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=config.lr, eps=ADAM_EPS)
        self.generator = torch.Generator().manual_seed(seed)
        self.total_updates = total_updates
        self.updates = 0

    def current_lr(self) -> float:
        """The learning rate of the next update: lr, or with anneal_lr lr * (1 - updates / total_updates)."""
        if not self.config.anneal_lr:
            return self.config.lr
        return self.config.lr * max(0.0, 1.0 - self.updates / self.total_updates)

    def update(self, batch: RolloutBatch, distill_weight: float = 0.0, decoupled: bool = False) -> dict[str, float]:
        """`update_epochs` passes of shuffled minibatches over `batch`; returns stats averaged over minibatches.

        `decoupled`: the batch may hold fragments of older weights (async mode); the clip is then taken
        around the current policy, with an importance weight for the behaviour's (`ppo_loss`'s
        proximal_logprobs, computed here once before the first step).

        With `batch.teacher_actions` the loss adds distill_weight * distillation_loss, and the stats add
        distill_loss and teacher_prob (the mean probability the policy gives the teacher's action).
        Keys: policy_loss, value_loss, entropy, approx_kl, clip_fraction, grad_norm (before clipping),
        explained_variance (of the batch's rollout values), lr, epochs (run, < update_epochs after a
        target_kl stop), update_seconds, skipped (1.0 when a statistic was non-finite: the weights and
        the optimizer are then as they were before the call, and `updates` does not advance).
        """
        cfg = self.config
        start = time.perf_counter()
        if len(batch) < 2 * cfg.num_minibatches:
            raise ValueError(f"a batch of {len(batch)} rows cannot make {cfg.num_minibatches} minibatches of >= 2")
        lr = self.current_lr()
        for group in self.optimizer.param_groups:
            group["lr"] = lr

        self.model.train()
        proximal = self._logprobs(batch) if decoupled else None
        before = self._snapshot()  # what a non-finite update falls back to
        history: list[dict[str, Tensor]] = []  # device tensors, read once at the end
        finite = True
        for _ in range(cfg.update_epochs):
            permutation = torch.randperm(len(batch), generator=self.generator)
            epoch_history = []
            # tensor_split keeps every row even when M is not divisible (sizes differ by at most 1).
            for idx in torch.tensor_split(permutation, cfg.num_minibatches):
                mb = batch.minibatch(idx, self.device)
                if mb.teacher_actions is None:
                    new_logprobs, entropy, new_values = self._evaluate(mb.obs, mb.actions)
                else:  # one forward for the behaviour's and the teacher's actions
                    both, entropy, new_values = self._evaluate(mb.obs, torch.stack([mb.actions, mb.teacher_actions]))
                    new_logprobs, teacher_logprobs = both
                loss, stats = ppo_loss(new_logprobs, mb.logprobs, mb.advantages, new_values, mb.returns, entropy,
                                       cfg.clip_coef, cfg.vf_coef, cfg.ent_coef, old_values=mb.values,
                                       clip_vloss=cfg.clip_vloss, normalize_advantages=cfg.normalize_advantages,
                                       proximal_logprobs=None if proximal is None else proximal[idx].to(self.device))
                if mb.teacher_actions is not None:
                    distill = distillation_loss(teacher_logprobs)
                    loss = loss + distill_weight * distill
                    stats["distill_loss"] = distill.detach()
                    stats["teacher_prob"] = teacher_logprobs.detach().exp().mean()
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                stats["grad_norm"] = torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
                epoch_history.append(stats)
                # A non-finite loss or gradient (a NaN reward, an exploding step) would poison the weights and
                # Adam's moments: no step; the whole update is undone below (one host sync per minibatch).
                finite = bool(torch.isfinite(loss.detach() + stats["grad_norm"]))
                if not finite:
                    break
                self.optimizer.step()
            history += epoch_history
            if not finite:
                break
            epoch_kl = torch.stack([s["approx_kl"] for s in epoch_history]).mean()
            if cfg.target_kl is not None and epoch_kl > cfg.target_kl:  # the policy moved far enough: stop
                break
        keys = list(history[0])
        means = torch.stack([torch.stack([s[key].float() for key in keys]) for s in history]).mean(0)
        if finite:
            self.updates += 1
        else:
            self.model.load_state_dict(before["model"])
            self.optimizer.load_state_dict(before["optimizer"])
        result = dict(zip(keys, means.cpu().tolist()))
        result["skipped"] = float(not finite)
        result["explained_variance"] = explained_variance(batch.values.float().cpu(), batch.returns.float().cpu())
        result["lr"] = lr
        result["epochs"] = float(len(history) // cfg.num_minibatches)
        result["update_seconds"] = time.perf_counter() - start  # after the host sync above: honest on CUDA
        return result

    def _evaluate(self, obs: Observation, actions: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """model.evaluate under ppo.autocast (the backward runs outside it, as torch.autocast asks)."""
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.config.autocast == "bfloat16"):
            return self.model.evaluate(obs, actions)

    @torch.no_grad()
    def _logprobs(self, batch: RolloutBatch) -> Tensor:
        """(M,) log-probabilities of the batch's actions under the current weights, on the CPU."""
        parts = []
        for idx in torch.tensor_split(torch.arange(len(batch)), self.config.num_minibatches):
            mb = batch.minibatch(idx, self.device)
            parts.append(self._evaluate(mb.obs, mb.actions)[0].cpu())
        return torch.cat(parts)

    def _snapshot(self) -> dict[str, Any]:
        """Copies of the weights and the optimizer state, on their own devices."""
        return {"model": {key: value.detach().clone() for key, value in self.model.state_dict().items()},
                "optimizer": copy.deepcopy(self.optimizer.state_dict())}

    def get_weights(self) -> dict[str, Tensor]:
        """A CPU copy of the model's state_dict: what gets broadcast to the rollout workers."""
        return _cpu_snapshot(self.model.state_dict())

    def set_weights(self, weights: Mapping[str, Tensor]) -> None:
        self.model.load_state_dict(weights)

    def state_dict(self) -> dict[str, Any]:
        """Everything to resume from (model, optimizer, update counter, shuffling RNG) as a CPU snapshot.

        A snapshot, not views: torch's state_dicts alias the live tensors, and Adam's load_state_dict
        keeps same-device tensors as they are, so a learner resumed in memory would share (and see
        the other's updates of) its moments. CPU, so a checkpoint loads on a machine without a GPU.
        """
        return _cpu_snapshot({"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                              "updates": self.updates, "generator": self.generator.get_state()})

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])  # moves the moments to the parameters' device
        self.updates = int(state["updates"])
        self.generator.set_state(state["generator"])


def _cpu_snapshot(obj: Any) -> Any:
    """Deep copy of nested dicts / lists / tuples with every tensor detached, cloned and on the CPU."""
    if isinstance(obj, Tensor):
        return obj.detach().cpu().clone()
    if isinstance(obj, Mapping):
        return {key: _cpu_snapshot(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_cpu_snapshot(value) for value in obj)
    return obj
