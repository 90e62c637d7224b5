# A variant of the shipped policy's stage 1 (issue 16): configs/colmar.yaml's recipe (N = 2, T = 100, the
# frontier planner's hint, pure PPO, lr 3e-4, 2 epochs) with a weaker prior on the planner's suggestion and
# marginal credit from the first update. At hint_init 3 the untrained policy follows the planner 69 % of the
# time and, acting by argmax, the prior decided on 17 of 24 held-out episodes: no deviation the residual
# learned ever outweighed it. At 1.5 it follows 33 % of the time, so PPO must earn the prior it keeps and a
# learned deviation needs half the margin to win the argmax. Marginal credit (each agent paid for what its
# own frame adds) beat DESIGN.md's shared credit by 6.9 points from scratch (docs/results.md).
# Outcome (session 26): a miss. Held out by argmax 35.4 %, sampled 48.3 % (frontier 66.5; stage 1 at hint_init 3:
# 64.6 / 56.6); the follow rate rose only to 0.46 in 400 updates. Kept in docs/runs/colmar-soft-prior/.
# Run: colmar train --config configs/colmar-soft-prior.yaml --run-dir runs/colmar-soft-prior
# Resumable: `colmar train --resume runs/colmar-soft-prior` continues from the last checkpoint.
base: colmar.yaml
env:
  reward: {credit: marginal}
policy:
  hint_init: 1.5
