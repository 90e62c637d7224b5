"""PPO core: hand-computed GAE and loss cases, the Learner's contract, and CartPole-v1 solved (slow)."""

import math
import time

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn
from torch.distributions import Categorical

from colmar.rl import (Learner, PPOConfig, RolloutBatch, compute_gae, explained_variance, index_batch, ppo_loss,
                       to_device)

# ----------------------------------------------------------------------------------------------
# compute_gae: one column, T = 3, gamma = lam = 0.5 (gamma * lam = 0.25), exact in binary.
# r = [1, 2, 3], V = [1, 2, 3], V(obs_T) = 4.
# ----------------------------------------------------------------------------------------------

R = [1.0, 2.0, 3.0]
V = [1.0, 2.0, 3.0]


def gae(rewards=R, values=V, terminated=(0, 0, 0), truncated=(0, 0, 0), bootstrap=(0.0, 0.0, 0.0), last=4.0,
        gamma=0.5, lam=0.5):
    col = lambda xs, dtype=torch.float32: torch.tensor(xs, dtype=dtype).unsqueeze(1)  # (T,) -> (T, 1)
    adv, ret = compute_gae(col(rewards), col(values), col(terminated, torch.bool), col(truncated, torch.bool),
                           col(bootstrap), torch.tensor([last]), gamma, lam)
    assert adv.dtype == ret.dtype == torch.float32 and adv.shape == (3, 1)
    return adv[:, 0].tolist(), ret[:, 0].tolist()


def test_gae_plain():
    # delta = [1 + .5*2 - 1, 2 + .5*3 - 2, 3 + .5*4 - 3] = [1, 1.5, 2]
    # A2 = 2, A1 = 1.5 + .25*2 = 2, A0 = 1 + .25*2 = 1.5; R = A + V
    assert gae() == ([1.5, 2.0, 2.0], [2.5, 4.0, 5.0])


def test_gae_termination_in_the_middle():
    # t=1 terminal: delta1 = 2 + 0 - 2 = 0, and A2 does not flow into A1. A0 = 1 + .25*0.
    assert gae(terminated=(0, 1, 0)) == ([1.0, 0.0, 2.0], [2.0, 2.0, 5.0])


def test_gae_truncation_in_the_middle_bootstraps_and_does_not_leak():
    # t=1 truncated with V(final obs) = 10, not V(obs_2) = 3 (that is the next episode):
    # delta1 = 2 + .5*10 - 2 = 5, A1 = 5 (no A2), A0 = 1 + .25*5 = 2.25.
    adv, ret = gae(truncated=(0, 1, 0), bootstrap=(0.0, 10.0, 0.0))
    assert (adv, ret) == ([2.25, 5.0, 2.0], [3.25, 7.0, 5.0])
    # Whatever the next episode earns or is worth changes nothing before the boundary.
    adv2, _ = gae(rewards=(1.0, 2.0, -50.0), values=(1.0, 2.0, 30.0), truncated=(0, 1, 0), bootstrap=(0.0, 10.0, 0.0),
                  last=-7.0)
    assert adv2[:2] == adv[:2]


def test_gae_truncation_at_the_last_step_uses_bootstrap_not_last_values():
    # delta2 = 3 + .5*10 - 3 = 5; A1 = 1.5 + .25*5 = 2.75; A0 = 1 + .25*2.75 = 1.6875.
    assert gae(truncated=(0, 0, 1), bootstrap=(0.0, 0.0, 10.0), last=4.0) == ([1.6875, 2.75, 5.0],
                                                                              [2.6875, 4.75, 8.0])
    assert gae(truncated=(0, 0, 1), bootstrap=(0.0, 0.0, 10.0), last=-99.0)[0] == [1.6875, 2.75, 5.0]


def test_gae_termination_wins_over_truncation_and_bootstrap_is_read_only_where_truncated():
    nan = float("nan")
    assert gae(terminated=(0, 1, 0), truncated=(0, 1, 0), bootstrap=(nan, 10.0, nan)) == gae(terminated=(0, 1, 0))
    assert gae(bootstrap=(nan, nan, nan)) == gae()


def test_gae_lambda_one_is_monte_carlo_with_bootstrap():
    # R2 = 3 + .5*4 (fragment end), R1 = 2 + .5*10 (truncation), R0 = 1 + .5*R1; independent of V.
    for values in (V, [0.0, -5.0, 8.0]):
        adv, ret = gae(values=values, truncated=(0, 1, 0), bootstrap=(0.0, 10.0, 0.0), lam=1.0)
        assert ret == [4.5, 7.0, 5.0]
        assert adv == [r - v for r, v in zip(ret, values)]


def test_gae_lambda_zero_is_one_step_td():
    # R_t = r_t + gamma * V'_t with V' = [V1, bootstrap 10, V(obs_T)] = [2, 10, 4].
    assert gae(truncated=(0, 1, 0), bootstrap=(0.0, 10.0, 0.0), lam=0.0)[1] == [2.0, 7.0, 5.0]
    # gamma = 0: returns are the rewards.
    assert gae(gamma=0.0) == ([0.0, 0.0, 0.0], R)


def test_gae_columns_are_independent():
    # Column 0 plain, column 1 terminated at t=1: each equals its single-column result.
    two = lambda a, b, dtype=torch.float32: torch.tensor([a, b], dtype=dtype).T
    adv, ret = compute_gae(two(R, R), two(V, V), two((0, 0, 0), (0, 1, 0), torch.bool),
                           torch.zeros(3, 2, dtype=torch.bool), torch.zeros(3, 2), torch.tensor([4.0, 4.0]), 0.5, 0.5)
    assert adv.T.tolist() == [gae()[0], gae(terminated=(0, 1, 0))[0]]
    assert ret.T.tolist() == [gae()[1], gae(terminated=(0, 1, 0))[1]]


def test_gae_rejects_mismatched_shapes():
    with pytest.raises(ValueError):
        compute_gae(torch.zeros(3, 2), torch.zeros(3, 2), torch.zeros(3, 2), torch.zeros(3, 2), torch.zeros(3, 2),
                    torch.zeros(3), 0.99, 0.95)


# ----------------------------------------------------------------------------------------------
# ppo_loss
# ----------------------------------------------------------------------------------------------

# clip 0.2; per sample (A, ratio) -> policy term max(-A r, -A clip(r)):
#   ( 2, 1.1) inside          -> -2.2      ( -1, 1.5) above, A<0 -> +1.5 (unclipped: pessimistic)
#   ( 2, 1.5) above, A>0      -> -2.4 clip ( -1, 0.5) below, A<0 -> +0.8 clip
#   ( 2, 0.5) below, A>0      -> -1.0      ( -1, 0.9) inside     -> +0.9
ADV = [2.0, 2.0, 2.0, -1.0, -1.0, -1.0]
RATIO = [1.1, 1.5, 0.5, 1.5, 0.5, 0.9]
CLIPPED = [False, True, False, False, True, False]  # the max took the constant clipped branch: no gradient


def loss_inputs():
    new_logprobs = torch.tensor([math.log(r) for r in RATIO], requires_grad=True)
    return dict(new_logprobs=new_logprobs, old_logprobs=torch.zeros(6), advantages=torch.tensor(ADV),
                new_values=torch.tensor([1.0, 2.0, 3.0, 0.0, 0.0, 0.0]),
                returns=torch.tensor([0.0, 2.0, 5.0, 0.0, 0.0, 1.0]), entropy=torch.full((6,), 0.5))


def test_ppo_loss_hand_computed():
    inputs = loss_inputs()
    loss, stats = ppo_loss(**inputs, clip_coef=0.2, vf_coef=0.5, ent_coef=0.01, normalize_advantages=False)
    policy_loss = (-2.2 - 2.4 - 1.0 + 1.5 + 0.8 + 0.9) / 6  # = -0.4
    value_loss = 0.5 * (1 + 0 + 4 + 0 + 0 + 1) / 6  # 0.5 * MSE = 0.5
    assert stats["policy_loss"].item() == pytest.approx(policy_loss)
    assert stats["value_loss"].item() == pytest.approx(value_loss)
    assert stats["entropy"].item() == pytest.approx(0.5)
    assert loss.item() == pytest.approx(policy_loss - 0.01 * 0.5 + 0.5 * value_loss)  # -0.155
    assert stats["approx_kl"].item() == pytest.approx(np.mean([(r - 1) - math.log(r) for r in RATIO]))
    assert stats["clip_fraction"].item() == pytest.approx(4 / 6)  # |r - 1| > 0.2: 1.5, 0.5, 1.5, 0.5
    assert all(not value.requires_grad for value in stats.values())

    # d loss / d log pi_i = -A_i r_i / M where the unclipped branch is active, 0 where clipped.
    loss.backward()
    expected = [0.0 if clipped else -a * r / 6 for a, r, clipped in zip(ADV, RATIO, CLIPPED)]
    assert inputs["new_logprobs"].grad.tolist() == pytest.approx(expected)


def test_decoupled_ppo_clips_around_the_proximal_policy_and_weights_by_the_behaviours():
    """Async fragments: behaviour pi_b (old_logprobs), proximal pi_prox (the weights at the update's start)."""
    inputs = loss_inputs()
    # pi_prox = pi_b: the plain loss, exactly
    plain, plain_stats = ppo_loss(**inputs, clip_coef=0.2, vf_coef=0.5, ent_coef=0.01, normalize_advantages=False)
    same, same_stats = ppo_loss(**inputs, clip_coef=0.2, vf_coef=0.5, ent_coef=0.01, normalize_advantages=False,
                                proximal_logprobs=inputs["old_logprobs"].clone())
    assert same.item() == pytest.approx(plain.item()) and same_stats["behaviour_weight"].item() == pytest.approx(1.0)
    # the current policy is the proximal one (the update's first step), the behaviour was log 2 less likely:
    # nothing is clipped (ratio 1) and every term is weighted by pi_prox / pi_b = 2
    new = torch.log(torch.tensor(RATIO))
    _, stats = ppo_loss(new, new - math.log(2.0), torch.tensor(ADV), torch.zeros(6), torch.zeros(6), torch.zeros(6),
                        clip_coef=0.2, vf_coef=0.5, ent_coef=0.0, normalize_advantages=False, proximal_logprobs=new)
    assert stats["clip_fraction"].item() == 0.0 and stats["approx_kl"].item() == pytest.approx(0.0)
    assert stats["behaviour_weight"].item() == pytest.approx(2.0)
    assert stats["policy_loss"].item() == pytest.approx(2.0 * -np.mean(ADV))


def test_ppo_loss_normalises_advantages_per_minibatch():
    # A = [1, 3]: mean 2, unbiased std sqrt(2) -> [-1/sqrt2, 1/sqrt2]; ratios 1.1, 0.9 inside the clip:
    # policy_loss = mean(1.1/sqrt2, -0.9/sqrt2) = 0.1/sqrt2.
    _, stats = ppo_loss(torch.log(torch.tensor([1.1, 0.9])), torch.zeros(2), torch.tensor([1.0, 3.0]), torch.zeros(2),
                        torch.zeros(2), torch.zeros(2), clip_coef=0.2, vf_coef=0.5, ent_coef=0.0)
    assert stats["policy_loss"].item() == pytest.approx(0.1 / math.sqrt(2), rel=1e-5)


def test_ppo_loss_clipped_value_loss_is_pessimistic():
    # clip 0.2, V_old = 0, V = 1 -> V_clipped = 0.2.
    #   R = 0: max((1-0)^2, (0.2-0)^2) = 1;   R = 1: max(0, (0.2-1)^2) = 0.64
    _, stats = ppo_loss(torch.zeros(2), torch.zeros(2), torch.zeros(2), torch.ones(2), torch.tensor([0.0, 1.0]),
                        torch.zeros(2), clip_coef=0.2, vf_coef=0.5, ent_coef=0.0, old_values=torch.zeros(2),
                        clip_vloss=True, normalize_advantages=False)
    assert stats["value_loss"].item() == pytest.approx(0.5 * (1 + 0.64) / 2)
    with pytest.raises(ValueError, match="old_values"):
        ppo_loss(torch.zeros(2), torch.zeros(2), torch.zeros(2), torch.ones(2), torch.zeros(2), torch.zeros(2),
                 clip_coef=0.2, vf_coef=0.5, ent_coef=0.0, clip_vloss=True)


def test_ppo_loss_rejects_column_values():
    inputs = loss_inputs()
    inputs["new_values"] = inputs["new_values"].unsqueeze(1)  # (M, 1) would silently broadcast to (M, M)
    with pytest.raises(ValueError, match="new_values"):
        ppo_loss(**inputs, clip_coef=0.2, vf_coef=0.5, ent_coef=0.01)


def test_explained_variance():
    returns = torch.tensor([1.0, 2.0, 3.0])
    assert explained_variance(returns, returns) == 1.0
    assert explained_variance(torch.full((3,), 2.0), returns) == 0.0
    assert math.isnan(explained_variance(returns, torch.ones(3)))


# ----------------------------------------------------------------------------------------------
# Pytree helpers, RolloutBatch, Learner on a tiny dict-observation model
# ----------------------------------------------------------------------------------------------


class TinyActorCritic(nn.Module):
    """Nested dict observations {"state": (M, 3), "extra": {"flag": (M, 1)}}, 3 actions."""

    def __init__(self):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(4, 16), nn.Tanh())
        self.actor = nn.Linear(16, 3)
        self.critic = nn.Linear(16, 1)

    def forward(self, obs):
        hidden = self.body(torch.cat([obs["state"], obs["extra"]["flag"]], dim=-1))
        return self.actor(hidden), self.critic(hidden).squeeze(-1)

    def evaluate(self, obs, actions):
        logits, values = self(obs)
        dist = Categorical(logits=logits)
        return dist.log_prob(actions), dist.entropy(), values


def tiny_obs(*lead):
    return {"state": torch.randn(*lead, 3), "extra": {"flag": torch.randn(*lead, 1)}}


def tiny_batch(seed=0, T=8, B=4):
    """A time-major fragment collected by a fresh TinyActorCritic, with a termination and a truncation."""
    torch.manual_seed(seed)
    model = TinyActorCritic()
    obs = tiny_obs(T, B)
    with torch.no_grad():
        logits, values = model(obs)
        dist = Categorical(logits=logits)
        actions = dist.sample()
        logprobs = dist.log_prob(actions)
        _, last_values = model(tiny_obs(B))
    terminated = torch.zeros(T, B, dtype=torch.bool)
    truncated = torch.zeros(T, B, dtype=torch.bool)
    terminated[3, 0] = True
    truncated[5, 1] = True
    return dict(obs=obs, actions=actions, logprobs=logprobs, values=values, rewards=torch.randn(T, B),
                terminated=terminated, truncated=truncated, bootstrap_values=torch.randn(T, B),
                last_values=last_values, gamma=0.99, lam=0.95)


def test_pytree_helpers():
    obs = tiny_obs(5)
    idx = torch.tensor([4, 0])
    picked = index_batch(obs, idx)
    assert torch.equal(picked["state"], obs["state"][idx])
    assert torch.equal(picked["extra"]["flag"], obs["extra"]["flag"][idx])
    assert torch.equal(index_batch(obs["state"], idx), obs["state"][idx])
    moved = to_device(obs, "cpu")
    assert moved.keys() == obs.keys() and moved["extra"]["flag"].device.type == "cpu"


def test_rollout_batch_from_time_major_runs_gae_and_flattens_row_t_times_b_plus_b():
    fragment = tiny_batch()
    batch = RolloutBatch.from_time_major(**fragment)
    advantages, returns = compute_gae(fragment["rewards"], fragment["values"], fragment["terminated"],
                                      fragment["truncated"], fragment["bootstrap_values"], fragment["last_values"],
                                      0.99, 0.95)
    assert len(batch) == 32
    t, b = 5, 1
    row = t * 4 + b
    assert batch.advantages[row] == advantages[t, b] and batch.returns[row] == returns[t, b]
    assert torch.equal(batch.obs["extra"]["flag"][row], fragment["obs"]["extra"]["flag"][t, b])
    assert batch.actions[row] == fragment["actions"][t, b] and batch.values[row] == fragment["values"][t, b]
    with pytest.raises(ValueError, match="rows"):
        RolloutBatch(batch.obs, batch.actions[:-1], batch.logprobs, batch.values, batch.advantages, batch.returns)


def make_learner(seed=0, learner_seed=0, **overrides):
    torch.manual_seed(seed)
    return Learner(TinyActorCritic(), PPOConfig(**overrides), seed=learner_seed)


def flat_params(model):
    return torch.cat([p.detach().flatten() for p in model.parameters()])


def test_learner_update_changes_weights_and_reports_finite_stats():
    learner = make_learner()
    before = flat_params(learner.model)
    stats = learner.update(RolloutBatch.from_time_major(**tiny_batch()))
    assert not torch.equal(before, flat_params(learner.model))
    assert set(stats) == {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction", "explained_variance",
                          "grad_norm", "lr", "epochs", "update_seconds", "skipped"}
    assert all(isinstance(v, float) and math.isfinite(v) for v in stats.values())
    assert stats["lr"] == 1e-4 and stats["epochs"] == 2 and learner.updates == 1


def test_distillation_moves_the_policy_toward_the_teacher_and_is_zero_when_disabled():
    from dataclasses import replace

    fragment = tiny_batch(seed=3)
    teacher = torch.full_like(fragment["actions"], 2)  # a teacher that always picks action 2
    batch = RolloutBatch.from_time_major(**fragment, teacher_actions=teacher)
    probe = tiny_obs(64)

    def teacher_probability(model):
        with torch.no_grad():
            return torch.softmax(model(probe)[0], dim=-1)[:, 2].mean().item()

    # Weight 0: exactly the update without a teacher (the term only adds statistics).
    plain, labelled = make_learner(), make_learner()
    plain.update(replace(batch, teacher_actions=None))
    stats = labelled.update(batch, distill_weight=0.0)
    assert torch.equal(flat_params(plain.model), flat_params(labelled.model))
    assert stats["distill_loss"] > 0 and 0 < stats["teacher_prob"] < 1

    # Weight 1 on a fixed batch: the policy's probability of the teacher's action rises, its CE falls.
    learner = make_learner(lr=1e-2)
    before = teacher_probability(learner.model)
    first = learner.update(batch, distill_weight=1.0)
    for _ in range(5):
        last = learner.update(batch, distill_weight=1.0)
    assert teacher_probability(learner.model) > before + 0.2
    assert last["distill_loss"] < first["distill_loss"] and last["teacher_prob"] > first["teacher_prob"]


def test_a_non_finite_update_is_undone_weights_and_optimizer_untouched():
    learner = make_learner()
    learner.update(RolloutBatch.from_time_major(**tiny_batch(seed=1)))  # Adam has moments now
    weights, moments = flat_params(learner.model), learner.optimizer.state_dict()
    fragment = tiny_batch(seed=2)
    fragment["rewards"][4, 2] = float("nan")  # one poisoned reward
    stats = learner.update(RolloutBatch.from_time_major(**fragment))
    assert stats["skipped"] == 1.0 and learner.updates == 1
    assert torch.equal(weights, flat_params(learner.model))
    after = learner.optimizer.state_dict()
    for key, state in moments["state"].items():
        assert torch.equal(state["exp_avg"], after["state"][key]["exp_avg"]) and state["step"] == after["state"][key]["step"]
    assert learner.update(RolloutBatch.from_time_major(**tiny_batch(seed=3)))["skipped"] == 0.0 and learner.updates == 2


def test_learner_update_is_reproducible_and_depends_on_its_seed():
    batch = RolloutBatch.from_time_major(**tiny_batch())
    a, b, c = make_learner(), make_learner(), make_learner(learner_seed=1)
    stats_a, stats_b = a.update(batch), b.update(batch)
    c.update(batch)
    assert torch.equal(flat_params(a.model), flat_params(b.model))
    assert {k: v for k, v in stats_a.items() if k != "update_seconds"} == \
           {k: v for k, v in stats_b.items() if k != "update_seconds"}
    assert not torch.equal(flat_params(a.model), flat_params(c.model))  # the shuffling order matters


def test_learner_handles_a_batch_not_divisible_by_num_minibatches():
    full = RolloutBatch.from_time_major(**tiny_batch())
    idx = torch.arange(30)  # 30 rows into 4 minibatches of 8, 8, 7, 7
    batch = RolloutBatch(index_batch(full.obs, idx), *(getattr(full, k)[idx] for k in
                                                         ("actions", "logprobs", "values", "advantages", "returns")))
    assert math.isfinite(make_learner().update(batch)["policy_loss"])
    with pytest.raises(ValueError, match="minibatches"):
        make_learner().update(full.minibatch(torch.arange(7), "cpu"))


def test_learner_target_kl_stops_early_and_anneal_lr_decays():
    batch = RolloutBatch.from_time_major(**tiny_batch())
    assert make_learner(update_epochs=4, target_kl=0.0, lr=1e-2).update(batch)["epochs"] == 1
    torch.manual_seed(0)
    learner = Learner(TinyActorCritic(), PPOConfig(lr=1e-3, anneal_lr=True), total_updates=4)
    assert [learner.update(batch)["lr"] for _ in range(4)] == pytest.approx([1e-3, 7.5e-4, 5e-4, 2.5e-4])
    with pytest.raises(ValueError, match="total_updates"):
        Learner(TinyActorCritic(), PPOConfig(anneal_lr=True))


def test_learner_state_dict_round_trip_resumes_identically():
    batch = RolloutBatch.from_time_major(**tiny_batch())
    learner = make_learner()
    learner.update(batch)
    resumed = make_learner(seed=123, learner_seed=99)  # different init and RNG: all of it must be restored
    resumed.load_state_dict(learner.state_dict())
    assert resumed.updates == 1 and torch.equal(flat_params(resumed.model), flat_params(learner.model))
    learner.update(batch)
    resumed.update(batch)  # same Adam moments and same shuffling order -> the same next step
    assert torch.equal(flat_params(resumed.model), flat_params(learner.model))


def test_learner_weights_are_a_cpu_copy():
    learner = make_learner()
    weights = learner.get_weights()
    assert all(w.device.type == "cpu" and not w.requires_grad for w in weights.values())
    with torch.no_grad():
        learner.model.actor.weight.add_(1.0)
    assert not torch.equal(weights["actor.weight"], learner.model.actor.weight)
    other = make_learner(seed=5)
    other.set_weights(learner.get_weights())
    assert torch.equal(flat_params(other.model), flat_params(learner.model))


# ----------------------------------------------------------------------------------------------
# CartPole-v1 with this Learner (slow)
# ----------------------------------------------------------------------------------------------


def layer(n_in, n_out, std=math.sqrt(2)):
    linear = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(linear.weight, std)
    nn.init.zeros_(linear.bias)
    return linear


class MLPActorCritic(nn.Module):
    """CleanRL's CartPole agent: separate 64-64 tanh actor and critic, orthogonal init."""

    def __init__(self, obs_dim, n_actions):
        super().__init__()
        self.actor = nn.Sequential(layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, n_actions, 0.01))
        self.critic = nn.Sequential(layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0))

    def forward(self, obs):
        return self.actor(obs), self.critic(obs).squeeze(-1)

    def evaluate(self, obs, actions):
        logits, values = self(obs)
        dist = Categorical(logits=logits)
        return dist.log_prob(actions), dist.entropy(), values


def evaluate_cartpole(model, episodes, seed):
    """Mean undiscounted return of `episodes` fresh episodes with the stochastic (sampling) policy."""
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * episodes)
    obs, _ = envs.reset(seed=seed)
    returns, alive = np.zeros(episodes), np.ones(episodes, dtype=bool)
    while alive.any():
        with torch.no_grad():
            actions = Categorical(logits=model(torch.as_tensor(obs))[0]).sample()
        obs, reward, terminated, truncated, _ = envs.step(actions.numpy())
        returns += reward * alive
        alive &= ~(terminated | truncated)
    envs.close()
    return float(returns.mean())


def train_cartpole(config, num_envs, max_steps, target, seed=0):
    """PPO on CartPole-v1 until a 10-episode evaluation after an update reaches `target`.

    Returns (env steps trained when solved or None, last evaluation). Environments reset within the
    step (SAME_STEP autoreset): a truncated episode is bootstrapped with V(info["final_obs"]).
    """
    torch.manual_seed(seed)
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * num_envs,
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    model = MLPActorCritic(4, 2)
    T, B = config.rollout_steps, num_envs
    total_updates = max_steps // (T * B)
    learner = Learner(model, config, seed=seed, total_updates=total_updates)
    obs = torch.as_tensor(envs.reset(seed=seed)[0])
    score = float("nan")
    for update in range(total_updates):
        fragment = {key: [] for key in ("obs", "actions", "logprobs", "values", "rewards", "terminated", "truncated",
                                        "bootstrap_values")}
        for _ in range(T):
            with torch.no_grad():
                logits, values = model(obs)
                dist = Categorical(logits=logits)
                actions = dist.sample()
            next_obs, reward, terminated, truncated, info = envs.step(actions.numpy())
            bootstrap = torch.zeros(B)
            if truncated.any():  # CartPole's 500-step limit; terminated episodes are not bootstrapped
                final = torch.as_tensor(np.stack(info["final_obs"][truncated]))
                with torch.no_grad():
                    bootstrap[torch.as_tensor(truncated)] = model(final)[1]
            for key, value in (("obs", obs), ("actions", actions), ("logprobs", dist.log_prob(actions)),
                               ("values", values), ("rewards", torch.as_tensor(reward, dtype=torch.float32)),
                               ("terminated", torch.as_tensor(terminated)), ("truncated", torch.as_tensor(truncated)),
                               ("bootstrap_values", bootstrap)):
                fragment[key].append(value)
            obs = torch.as_tensor(next_obs)
        with torch.no_grad():
            last_values = model(obs)[1]
        batch = RolloutBatch.from_time_major(**{k: torch.stack(v) for k, v in fragment.items()},
                                             last_values=last_values, gamma=config.gamma, lam=config.gae_lambda)
        learner.update(batch)
        score = evaluate_cartpole(model, episodes=10, seed=10_000 + update)
        if score >= target:
            return (update + 1) * T * B, score
    return None, score


@pytest.mark.slow
def test_ppo_solves_cartpole():
    torch.set_num_threads(1)  # small MLPs: threading overhead dominates
    config = PPOConfig(lr=1e-3, clip_coef=0.2, gamma=0.99, gae_lambda=0.95, ent_coef=0.0, vf_coef=0.5,
                       update_epochs=10, rollout_steps=128, num_minibatches=4, max_grad_norm=0.5, anneal_lr=True)
    start = time.perf_counter()
    steps, score = train_cartpole(config, num_envs=8, max_steps=150_000, target=475.0)
    print(f"\nCartPole-v1: {steps} env steps, eval mean return {score:.1f}, {time.perf_counter() - start:.1f} s")
    assert steps is not None, f"not solved within 150k steps: last 10-episode evaluation {score:.1f}"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_learner_on_cuda_matches_cpu_and_checkpoints_to_cpu():
    batch = RolloutBatch.from_time_major(**tiny_batch())  # stays on the CPU: minibatches move
    cpu, gpu = make_learner(), make_learner()
    gpu = Learner(gpu.model, gpu.config, device="cuda")
    cpu_stats, gpu_stats = cpu.update(batch), gpu.update(batch)
    assert gpu_stats["policy_loss"] == pytest.approx(cpu_stats["policy_loss"], rel=1e-3, abs=1e-5)
    assert torch.allclose(flat_params(gpu.model).cpu(), flat_params(cpu.model), atol=1e-5)
    assert all(w.device.type == "cpu" for w in gpu.get_weights().values())
    resumed = make_learner(seed=1)
    resumed.load_state_dict(gpu.state_dict())  # a GPU learner's checkpoint resumes on the CPU
    assert torch.allclose(flat_params(resumed.model), flat_params(gpu.model).cpu())


def test_a_bfloat16_autocast_update_tracks_the_float32_one():
    """ppo.autocast: bfloat16 on the COLMAR policy: the same statistics to within bfloat16's precision, weights
    moved the same way and kept in float32, and not the same bits (it did run in bfloat16)."""
    import copy

    from colmar.policy import ColmarPolicy, PolicyConfig
    from tests.test_policy import SMALL, observations

    torch.manual_seed(0)
    model = ColmarPolicy(PolicyConfig(**SMALL), 32, 8, 10)
    obs = observations(64)
    with torch.no_grad():
        logits, values = model(obs)
        distribution = Categorical(logits=logits)
        actions = distribution.sample()
        logprobs = distribution.log_prob(actions)
    batch = RolloutBatch(obs, actions, logprobs, values, torch.randn(64), values + torch.randn(64))
    start = flat_params(model)
    runs = {}
    for autocast in ("none", "bfloat16"):
        learner = Learner(copy.deepcopy(model), PPOConfig(lr=1e-3, autocast=autocast), seed=0)
        runs[autocast] = learner.update(batch), flat_params(learner.model)
    (float32, weights32), (bfloat16, weights16) = runs["none"], runs["bfloat16"]
    assert weights16.dtype == torch.float32 and not torch.equal(weights16, weights32)
    for key in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"):
        assert bfloat16[key] == pytest.approx(float32[key], rel=0.1, abs=2e-3), key
    assert torch.nn.functional.cosine_similarity(weights16 - start, weights32 - start, dim=0) > 0.9
