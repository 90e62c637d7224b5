# Issue 16, the teacher-assisted twin of the shipped recipe's stage 2 at half the budget (session 33): at
# N = 2, T = 50 the GT oracle leads the frontier planner by 7.5 points (docs/results.md, "Where a learned
# policy has room over the planner"), against 2.8 at T = 100. Stage 2 (configs/colmar-marginal.yaml) from
# stage 1's weights at env.budget=50, with kickstarting by the oracle: the workers run it read-only on the
# same env state, and the learner adds weight * CE(pi(.|o), a_oracle) to the PPO loss. The policy still acts
# from its observations alone. vf_coef 0.01: at 0.5 the value term's gradient on the shared trunk is 84-156x the
# policy term's (docs/runs/colmar-t50/grad_split.py), so the trunk would serve the critic, not the imitation.
# Its pure-PPO twin is the same setting without the teacher:
#   colmar train --config configs/colmar-marginal.yaml --run-dir runs/colmar-t50-vf001 env.budget=50 ppo.vf_coef=0.01
# Outcome (session 33): stopped by hand after 27 of 60 updates, every signal going the wrong way (CE to the
# oracle 2.40 -> 2.28, ln 10 = 2.30; entropy up; training coverage 47 -> 38). docs/results.md, docs/runs/colmar-t50-kickstart/.
# Run: colmar train --config configs/colmar-t50-kickstart.yaml --run-dir runs/colmar-t50-kickstart
# Resumable: `colmar train --resume runs/colmar-t50-kickstart` continues from the last checkpoint.
base: colmar-marginal.yaml
env:
  budget: 50
ppo:
  vf_coef: 0.01
teacher:
  method: oracle
  weight: 0.5
  anneal_iterations: 120  # 0.25 by the last of the 60 updates: the oracle's signal stays on
train:
  iterations: 60
  checkpoint_every: 20
