"""Diagnostic (session 33): can the policy network predict the per-step GT oracle from its own observations at all?
Stage 2's setting at N = 2, T = 50 (configs/colmar-t50-kickstart.yaml): the stage-1 policy acts (sampling, as in
training) while the oracle labels every agent-step read-only; the network, from stage 1's weights, is then fitted
to those labels by cross-entropy alone (supervised, no PPO) and scored on fragments it never saw, against the
planner hint's own agreement with the oracle. Where the fitted network agrees with the oracle no more often than
the hint does, the observations do not carry what the oracle reads, and no kickstart weight or schedule can teach it.
Run from the repository root: python docs/runs/colmar-t50-kickstart/imitability.py FRAGMENTS EPOCHS [OUT.json]
(FRAGMENTS of 256 agent-steps each, the last fifth held out; 18 s per fragment with the oracle on 2 cores)."""
import json
import sys
import time

import torch

from colmar.config import load_config
from colmar.train.checkpoint import load_checkpoint
from colmar.train.config import ExperimentConfig
from colmar.train.rollouts import RolloutCollector
from colmar.train.trainer import batch_from_fragments

MINIBATCH = 256
LEARNING_RATE = 3e-4  # the recipe's own


def agreement(model, batch) -> dict:
    """The network's argmax, its probability of the oracle's action and the hint's argmax, each against the
    oracle's action, over every row of `batch`."""
    with torch.inference_mode():
        logits = torch.cat([model(batch.minibatch(rows, "cpu").obs)[0]
                            for rows in torch.arange(len(batch)).split(MINIBATCH)])
    teacher = batch.teacher_actions
    return {"network_argmax": float((logits.argmax(-1) == teacher).float().mean()),
            "network_prob": float(torch.softmax(logits, -1).gather(1, teacher[:, None]).mean()),
            "cross_entropy": float(torch.nn.functional.cross_entropy(logits, teacher)),
            "hint_argmax": float((batch.obs["hint"].argmax(-1) == teacher).float().mean())}


def main() -> None:
    fragments, epochs = int(sys.argv[1]), int(sys.argv[2])
    torch.manual_seed(0)
    config = load_config(ExperimentConfig, "configs/colmar-t50-kickstart.yaml", ["train.slots_per_worker=2"])
    collector = RolloutCollector(config)
    collector.set_weights(load_checkpoint(config.train.init_from)["learner"]["model"], 0)
    started = time.perf_counter()
    collected = [collector.collect(config.ppo.rollout_steps) for _ in range(fragments)]
    held_out = max(1, fragments // 5)
    train = batch_from_fragments(collected[:-held_out], config.ppo)
    test = batch_from_fragments(collected[-held_out:], config.ppo)
    print(f"collected {len(train)} + {len(test)} agent-steps in {time.perf_counter() - started:.0f} s", flush=True)
    model = collector.model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=LEARNING_RATE)
    report = {"train_rows": len(train), "test_rows": len(test), "epochs": epochs,
              "before": {"train": agreement(model, train), "test": agreement(model, test)}, "epochs_log": []}
    print("before", report["before"], flush=True)
    for epoch in range(epochs):
        for rows in torch.randperm(len(train)).split(MINIBATCH):
            mb = train.minibatch(rows, "cpu")
            loss = torch.nn.functional.cross_entropy(model(mb.obs)[0], mb.teacher_actions)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        scores = {"epoch": epoch + 1, "train": agreement(model, train), "test": agreement(model, test)}
        report["epochs_log"].append(scores)
        print(scores, flush=True)
    report["seconds"] = round(time.perf_counter() - started)
    if len(sys.argv) > 3:
        with open(sys.argv[3], "w") as out:
            json.dump(report, out, indent=1)


if __name__ == "__main__":
    main()
