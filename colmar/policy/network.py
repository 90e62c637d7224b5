"""The shared actor-critic (DESIGN.md, Policy).

    spatial stack (C, S, S) ──CNN──────────────► h_sp ─┐
    pose history (H, 7) ──GRU──┐                      ├─ transformer encoder over
    current pose (7) ──────────┴─concat─MLP──► h_vec ─┘   [cls, h_sp, h_vec] ──► h
    h ──► actor head: logits over the primitives;   h ──► critic head: V

With `hint` (policy.hint, colmar.baselines.hints) a map-only planner's suggested primitive, one-hot,
joins the vector token's input and adds a learned prior to the logits (`hint_init` on the suggested
primitive at initialisation), so the policy can learn to follow the planner where it pays and deviate
where it does not.

With `actions: frontier-goals` the actions are the frontier planner's top-K candidate goals instead of
primitives (colmar.baselines.hints.FrontierGoals): each candidate's features (K, F) are scored against h by
a pointer head, logit_k = w . relu(Q h + E f_k) + b_k (b starts at `hint_init` on the planner's own choice,
0 elsewhere), invalid goals masked out (`goal_mask`); the flattened candidates also join the vector token,
so the critic sees them too.

With `view_gains` each primitive's map-only view gain (colmar.baselines.hints.view_gain_features: the unknown
cells its view's ray fan passes) is scored by one linear layer shared by the primitives and added to its logit.
The layer starts at zero, so a policy fine-tuned with it (train.init_from a policy without it) starts as that
policy and learns how much the gain should count; its output is scaled by GAIN_LOGIT_SCALE because Adam moves a
weight by at most about the learning rate per step: unscaled, two features in [0, 1] would need ~5,000 full
steps (~600 updates at 3e-4, 8 minibatches each) to reach the hint prior's scale (3).

One set of parameters serves every agent of every environment: the batch
dimension is (environments x agents). The GRU runs over the pose window only
and keeps no state between steps. The input ablations zero the masked channels
before the CNN, so the network shape never changes between ablations.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.distributions import Categorical

from colmar.config import option
from colmar.baselines.hints import GOAL_FEATURES, VIEW_GAIN_FEATURES
from colmar.env.observations import GLOBAL_CHANNELS, LOCAL_CHANNELS, NUM_SPATIAL_CHANNELS, POSE_SIZE, TEAMMATE_CHANNEL


GAIN_LOGIT_SCALE = 16.0


@dataclass(frozen=True)
class PolicyConfig:
    cnn_channels: tuple[int, ...] = option((32, 64, 64), "output channels of the stride-2 conv layers")
    hidden_size: int = option(128, "token width of the fusion transformer (h_sp, h_vec, h)", low=8, high=2048)
    gru_size: int = option(64, "GRU hidden size over the pose window", low=4, high=1024)
    transformer_layers: int = option(2, "transformer encoder layers", low=1, high=12)
    transformer_heads: int = option(4, "attention heads (must divide hidden_size)", low=1, high=32)
    inputs: str = option("all", "spatial inputs the policy sees (input ablation; no-teammates: all but the "
                                "teammates' positions)", choices=("all", "local", "global", "no-teammates"))
    action_masking: bool = option(False, "never pick moves known to collide (needs env.action_mask: true)")
    hint: str = option("none", "a map-only planner's suggested primitive as an extra input (the planner reads "
                               "the team map, never ground truth; the policy learns when to follow it)",
                       choices=("none", "frontier", "greedy"))
    hint_init: float = option(3.0, "initial logit bonus of the suggested primitive (with actions: frontier-goals, "
                                   "of the planner's own goal): at 3 with 10 primitives the untrained policy "
                                   "follows the planner 69 % of the time; with 4 goals, 87 %", low=0.0, high=20.0)
    actions: str = option("primitives", "what the policy picks: a motion primitive each step, or (frontier-goals) "
                                        "which of the frontier planner's top goal_candidates clusters each agent "
                                        "heads for whenever the planner replans; the planner drives there",
                          choices=("primitives", "frontier-goals"))
    view_gains: bool = option(False, "each primitive's map-only view gain (the unknown cells its view's ray fan "
                                     "passes, as the greedy planner counts them) as an extra input, scored per "
                                     "primitive by a linear layer that starts at zero")
    goal_candidates: int = option(4, "candidate goals per decision (actions: frontier-goals)", low=2, high=16)


def _channel_mask(inputs: str) -> torch.Tensor:
    keep = {"all": range(NUM_SPATIAL_CHANNELS), "local": LOCAL_CHANNELS, "global": GLOBAL_CHANNELS,
            "no-teammates": [c for c in range(NUM_SPATIAL_CHANNELS) if c != TEAMMATE_CHANNEL]}[inputs]
    mask = torch.zeros(NUM_SPATIAL_CHANNELS)
    mask[list(keep)] = 1.0
    return mask.view(1, -1, 1, 1)


def _init(layer: nn.Module, gain: float) -> nn.Module:
    # Orthogonal weights and zero biases, the PPO convention (small gain on the actor head).
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


class ColmarPolicy(nn.Module):
    def __init__(self, config: PolicyConfig, map_size: int, pose_history: int, num_actions: int):
        super().__init__()
        if config.hidden_size % config.transformer_heads:
            raise ValueError(f"policy.hidden_size {config.hidden_size} is not divisible by "
                             f"policy.transformer_heads {config.transformer_heads}")
        self.config, self.num_actions = config, num_actions
        layers, channels, size = [], NUM_SPATIAL_CHANNELS, map_size
        for out_channels in config.cnn_channels:
            layers += [_init(nn.Conv2d(channels, out_channels, 3, stride=2, padding=1), 2 ** 0.5), nn.ReLU()]
            channels, size = out_channels, (size + 1) // 2
        self.cnn = nn.Sequential(*layers, nn.Flatten(),
                                 _init(nn.Linear(channels * size * size, config.hidden_size), 2 ** 0.5), nn.ReLU())
        self.gru = nn.GRU(POSE_SIZE, config.gru_size, batch_first=True)
        hint_size = num_actions if config.hint != "none" else 0
        self.goals = config.actions == "frontier-goals"
        goal_size = num_actions * (GOAL_FEATURES + 1) if self.goals else 0
        self.vector_mlp = nn.Sequential(
            _init(nn.Linear(config.gru_size + POSE_SIZE + hint_size + goal_size, config.hidden_size), 2 ** 0.5),
            nn.ReLU())
        self.hint_prior = nn.Linear(num_actions, num_actions, bias=False) if hint_size else None
        if self.hint_prior is not None:
            with torch.no_grad():
                self.hint_prior.weight.copy_(config.hint_init * torch.eye(num_actions))
        self.gain_score = nn.Linear(VIEW_GAIN_FEATURES, 1) if config.view_gains else None
        if self.gain_score is not None:
            nn.init.zeros_(self.gain_score.weight)
            nn.init.zeros_(self.gain_score.bias)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, config.hidden_size))
        self.modality_embedding = nn.Parameter(torch.zeros(1, 3, config.hidden_size))
        encoder_layer = nn.TransformerEncoderLayer(config.hidden_size, config.transformer_heads,
                                                   dim_feedforward=2 * config.hidden_size, dropout=0.0,
                                                   batch_first=True, norm_first=True)
        self.fusion = nn.TransformerEncoder(encoder_layer, config.transformer_layers, enable_nested_tensor=False)
        self.fusion_norm = nn.LayerNorm(config.hidden_size)
        if self.goals:
            self.goal_query = _init(nn.Linear(config.hidden_size, config.hidden_size), 1.0)
            self.goal_key = _init(nn.Linear(GOAL_FEATURES, config.hidden_size), 1.0)
            self.goal_score = _init(nn.Linear(config.hidden_size, 1), 0.01)
            self.goal_bias = nn.Parameter(torch.zeros(num_actions))
            with torch.no_grad():
                self.goal_bias[0] = config.hint_init
        else:
            self.actor = _init(nn.Linear(config.hidden_size, num_actions), 0.01)
        self.critic = _init(nn.Linear(config.hidden_size, 1), 1.0)
        self.register_buffer("channel_mask", _channel_mask(config.inputs), persistent=False)

    def zero_started_keys(self) -> set[str]:
        """State-dict keys of the layers that start at zero (the view gains' scorer): a policy without them is this
        policy with them at zero, so `train.init_from` may start from it."""
        return {key for key in self.state_dict() if key.startswith("gain_score.")}

    def features(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        spatial = observations["spatial"]
        if spatial.dtype == torch.uint8:  # rollouts store [0, 1] channels as bytes
            spatial = spatial.float() / 255.0
        h_sp = self.cnn(spatial * self.channel_mask)
        _, last_hidden = self.gru(observations["pose_history"])
        vector = [last_hidden[-1], observations["pose"]]
        if self.hint_prior is not None:
            vector.append(self._hint(observations))
        if self.goals:
            features, mask = self._goals(observations)
            vector += [features.flatten(1), mask]
        h_vec = self.vector_mlp(torch.cat(vector, dim=-1))
        tokens = torch.stack([h_sp, h_vec], dim=1)
        tokens = torch.cat([self.cls_token.expand(len(tokens), -1, -1), tokens], dim=1) + self.modality_embedding
        return self.fusion_norm(self.fusion(tokens)[:, 0])

    def _hint(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        if "hint" not in observations:
            raise ValueError(f"policy.hint: {self.config.hint} needs the planner's 'hint' observation "
                             "(colmar.baselines.hints.PlannerHints)")
        return observations["hint"]

    def _goals(self, observations: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """The candidates' features (B, K, F) and mask (B, K)."""
        if "goal_features" not in observations:
            raise ValueError("policy.actions: frontier-goals needs the planner's 'goal_features' and 'goal_mask' "
                             "observations (colmar.baselines.hints.FrontierGoals)")
        return observations["goal_features"], observations["goal_mask"]

    def policy_logits(self, h: torch.Tensor, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """Logits (B, A) from fused features h (B, hidden): the actor (or the goal pointer), the hint's prior,
        the action mask."""
        if self.goals:
            features, mask = self._goals(observations)
            scores = self.goal_score(torch.relu(self.goal_query(h)[:, None] + self.goal_key(features)))
            return (scores.squeeze(-1) + self.goal_bias).masked_fill(mask < 0.5, -1e9)
        logits = self.actor(h)
        if self.hint_prior is not None:
            logits = logits + self.hint_prior(self._hint(observations))
        if self.gain_score is not None:
            if "view_gains" not in observations:
                raise ValueError("policy.view_gains needs the 'view_gains' observation "
                                 "(colmar.baselines.hints.PlannerHints)")
            logits = logits + GAIN_LOGIT_SCALE * self.gain_score(observations["view_gains"]).squeeze(-1)
        if self.config.action_masking:
            if "action_mask" not in observations:
                raise ValueError("policy.action_masking needs the env's action_mask observation (env.action_mask: true)")
            logits = logits.masked_fill(observations["action_mask"] < 0.5, -1e9)
        return logits

    def value(self, h: torch.Tensor) -> torch.Tensor:
        """Values (B,) from fused features h (B, hidden)."""
        return self.critic(h).squeeze(-1)

    def forward(self, observations: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Logits (B, A) and values (B,), float32 even when the trunk runs under autocast (ppo.autocast): in
        bfloat16 a log-probability near -2 would be resolved to 1/64 and PPO's ratio would carry that noise."""
        h = self.features(observations)
        with torch.autocast(h.device.type, enabled=False):
            h = h.float()
            return self.policy_logits(h, observations), self.value(h)

    def evaluate(self, observations, actions: torch.Tensor):
        """Log-probabilities of `actions`, entropies and values: what the PPO loss needs."""
        logits, values = self(observations)
        distribution = Categorical(logits=logits)
        return distribution.log_prob(actions), distribution.entropy(), values

    @torch.inference_mode()  # not only no_grad: no version counters either, -8 % on a rollout forward at batch 8
    def act(self, observations, generator: torch.Generator | None = None, greedy: bool = False):
        """Sampled (or greedy) actions, their log-probabilities and the values, for a rollout step."""
        logits, values = self(observations)
        probabilities = torch.softmax(logits, dim=-1)
        actions = probabilities.argmax(-1) if greedy else torch.multinomial(probabilities, 1, generator=generator).squeeze(-1)
        return actions, Categorical(logits=logits).log_prob(actions), values
