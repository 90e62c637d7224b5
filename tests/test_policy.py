"""The shared actor-critic: shapes, input ablations and action masking."""

import pytest
import torch

from colmar.env.observations import GLOBAL_CHANNELS, LOCAL_CHANNELS, TEAMMATE_CHANNEL
from colmar.policy import ColmarPolicy, PolicyConfig

SMALL = dict(cnn_channels=(8, 16), hidden_size=32, gru_size=16, transformer_layers=1, transformer_heads=2)


def observations(batch=6, size=32, history=8, masked=None):
    obs = {"spatial": torch.rand(batch, 11, size, size), "pose": torch.rand(batch, 7) * 2 - 1,
           "pose_history": torch.rand(batch, history, 7) * 2 - 1}
    if masked is not None:
        obs["action_mask"] = masked
    return obs


def test_one_batched_forward_for_any_number_of_agents():
    model = ColmarPolicy(PolicyConfig(**SMALL), 32, 8, 10)
    for batch in (1, 7):
        logits, values = model(observations(batch))
        assert logits.shape == (batch, 10) and values.shape == (batch,)
    uint8 = observations(3)
    uint8["spatial"] = (uint8["spatial"] * 255).round().to(torch.uint8)  # how rollouts store it
    assert model(uint8)[0].shape == (3, 10)


@pytest.mark.parametrize("inputs, ignored", [("local", GLOBAL_CHANNELS), ("global", LOCAL_CHANNELS),
                                             ("no-teammates", (TEAMMATE_CHANNEL,))])
def test_input_ablation_ignores_the_masked_channels(inputs, ignored):
    torch.manual_seed(0)
    model = ColmarPolicy(PolicyConfig(**SMALL, inputs=inputs), 32, 8, 10).eval()
    obs = observations()
    changed = {key: value.clone() for key, value in obs.items()}
    changed["spatial"][:, list(ignored)] = torch.rand_like(changed["spatial"][:, list(ignored)])
    torch.testing.assert_close(model(obs)[0], model(changed)[0])
    kept = [c for c in range(11) if c not in ignored]
    changed["spatial"][:, kept] = torch.rand_like(changed["spatial"][:, kept])
    assert not torch.allclose(model(obs)[0], model(changed)[0])


def test_action_masking_never_samples_a_masked_move():
    mask = torch.ones(64, 10)
    mask[:, :4] = 0
    model = ColmarPolicy(PolicyConfig(**SMALL, action_masking=True), 32, 8, 10)
    actions, logprobs, _ = model.act(observations(64, masked=mask), torch.Generator().manual_seed(0))
    assert (actions >= 4).all() and torch.isfinite(logprobs).all()
    with pytest.raises(ValueError, match="env.action_mask"):
        model(observations(2))


def test_a_planner_hint_starts_as_a_logit_bonus_and_is_required():
    torch.manual_seed(0)
    model = ColmarPolicy(PolicyConfig(**SMALL, hint="frontier", hint_init=3.0), 32, 8, 10)
    obs = observations(400)
    suggested = torch.randint(0, 10, (400,))
    obs["hint"] = torch.nn.functional.one_hot(suggested, 10).float()
    with torch.no_grad():
        probabilities = torch.softmax(model(obs)[0], -1)
    followed = probabilities.gather(1, suggested[:, None]).mean().item()
    # e^3 / (e^3 + 9) with the actor head's near-zero initial logits
    assert followed == pytest.approx(0.69, abs=0.02)
    del obs["hint"]
    with pytest.raises(ValueError, match="'hint' observation"):
        model(obs)


def test_view_gains_start_at_zero_then_favour_the_larger_gain_and_are_required():
    torch.manual_seed(0)
    plain = ColmarPolicy(PolicyConfig(**SMALL, hint="frontier"), 32, 8, 10).eval()
    model = ColmarPolicy(PolicyConfig(**SMALL, hint="frontier", view_gains=True), 32, 8, 10).eval()
    missing, unexpected = model.load_state_dict(plain.state_dict(), strict=False)
    assert sorted(missing) == ["gain_score.bias", "gain_score.weight"] and not unexpected
    obs = observations(5)
    obs["hint"] = torch.nn.functional.one_hot(torch.zeros(5, dtype=torch.long), 10).float()
    obs["view_gains"] = torch.rand(5, 10, 2)
    with torch.no_grad():
        torch.testing.assert_close(model(obs)[0], plain(obs)[0])  # the zero layer: the policy it started from
        model.gain_score.weight.fill_(0.1)
        shift = model(obs)[0] - plain(obs)[0]
    best = obs["view_gains"].sum(-1).argmax(-1)
    assert torch.equal(shift.argmax(-1), best) and shift.max() > 1.0  # scaled: reachable within a few updates
    del obs["view_gains"]
    with pytest.raises(ValueError, match="'view_gains' observation"):
        model(obs)


def test_goal_actions_score_the_valid_candidates_and_start_near_the_planners_choice():
    from colmar.baselines.hints import GOAL_FEATURES

    torch.manual_seed(0)
    model = ColmarPolicy(PolicyConfig(**SMALL, actions="frontier-goals", hint_init=3.0), 32, 8, 4)
    obs = observations(400)
    obs["goal_features"] = torch.rand(400, 4, GOAL_FEATURES) * 2 - 1
    obs["goal_mask"] = torch.ones(400, 4)
    obs["goal_mask"][200:, 2:] = 0  # half the decisions have two candidates only
    obs["goal_mask"][300:, 1:] = 0  # and a quarter none but the planner's own: a forced "keep going"
    actions, logprobs, values = model.act(obs, torch.Generator().manual_seed(0))
    assert values.shape == (400,) and (actions[200:] < 2).all() and (actions[300:] == 0).all()
    assert torch.equal(logprobs[300:], torch.zeros(100))  # a forced action costs PPO nothing
    with torch.no_grad():
        own = torch.softmax(model(obs)[0], -1)[:, 0]
    assert own[:200].mean().item() == pytest.approx(0.87, abs=0.02)  # e^3 / (e^3 + 3)
    assert own[200:300].mean().item() == pytest.approx(0.95, abs=0.02)  # e^3 / (e^3 + 1)
    # each candidate is scored from its own features
    changed = {key: value.clone() for key, value in obs.items()}
    changed["goal_features"][:, 3] += 1.0
    logits, changed_logits = model(obs)[0], model(changed)[0]
    assert not torch.allclose(logits[:200, 3], changed_logits[:200, 3])
    del obs["goal_features"]
    with pytest.raises(ValueError, match="'goal_features'"):
        model(obs)


def test_under_bfloat16_autocast_the_trunk_runs_in_bfloat16_and_the_heads_in_float32():
    """ppo.autocast: the update's forward may run in bfloat16, but log-probabilities near -2 would then be
    resolved to 1/64; the heads (and so PPO's ratio) stay float32."""
    torch.manual_seed(0)
    model = ColmarPolicy(PolicyConfig(**SMALL), 32, 8, 10).eval()
    obs = observations()
    logits32, values32 = model(obs)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert model.cnn(obs["spatial"]).dtype == torch.bfloat16
        logits, values = model(obs)
    assert logits.dtype == values.dtype == torch.float32
    torch.testing.assert_close(logits, logits32, atol=0.05, rtol=0.05)
    torch.testing.assert_close(values, values32, atol=0.05, rtol=0.05)
    assert not torch.equal(logits, logits32)
