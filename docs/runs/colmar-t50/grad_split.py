"""Which loss term shapes the shared trunk: the norm of each term's gradient on the trunk's parameters (all
but the actor and critic heads), on one rollout batch of stage 1's weights (docs/runs/colmar/policy.pt) at
N = 2, T = 50, the first minibatch of an update (ratio 1). Run from the repository root: python docs/runs/colmar-t50/grad_split.py [vf_coef ...]"""
import sys

import torch

from colmar.config import load_config
from colmar.rl.ppo import ppo_loss
from colmar.train.checkpoint import load_checkpoint
from colmar.train.config import ExperimentConfig
from colmar.train.rollouts import RolloutCollector
from colmar.train.trainer import batch_from_fragments

config = load_config(ExperimentConfig, "configs/colmar-marginal.yaml", ["env.budget=50", "train.slots_per_worker=2"])
collector = RolloutCollector(config)
weights = load_checkpoint(config.train.init_from)["learner"]["model"]
collector.set_weights(weights, 0)
batch = batch_from_fragments([collector.collect(config.ppo.rollout_steps)], config.ppo)
model = collector.model.train()
trunk = [p for name, p in model.named_parameters() if not name.startswith(("actor.", "critic."))]
mb = batch.minibatch(torch.randperm(len(batch))[: len(batch) // config.ppo.num_minibatches], "cpu")
logprobs, entropy, values = model.evaluate(mb.obs, mb.actions)
policy_loss, stats = ppo_loss(logprobs, mb.logprobs, mb.advantages, values, mb.returns, entropy,
                              config.ppo.clip_coef, 0.0, 0.0, old_values=mb.values)
terms = {"policy": policy_loss, "value (vf_coef 1)": 0.5 * ((values - mb.returns) ** 2).mean(),
         "entropy (ent_coef 1)": -entropy.mean()}


def norm(loss):
    grads = torch.autograd.grad(loss, trunk, retain_graph=True, allow_unused=True)
    return float(torch.sqrt(sum((g ** 2).sum() for g in grads if g is not None)))


norms = {name: norm(loss) for name, loss in terms.items()}
print(f"rows {len(mb)}, returns mean {mb.returns.mean().item():.2f} std {mb.returns.std().item():.2f}, "
      f"value loss {terms['value (vf_coef 1)'].item():.2f}")
for name, value in norms.items():
    print(f"trunk gradient norm, {name}: {value:.4f}")
for vf in [float(v) for v in sys.argv[1:]] or [0.5]:
    print(f"vf_coef {vf}: value / policy = {vf * norms['value (vf_coef 1)'] / norms['policy']:.1f}, "
          f"entropy (0.01) / policy = {0.01 * norms['entropy (ent_coef 1)'] / norms['policy']:.2f}")
