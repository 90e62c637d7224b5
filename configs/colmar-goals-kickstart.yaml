# Issue 16, the next try after configs/colmar-goals.yaml (session 28: the learned goal choice added nothing over
# always taking the planner's goal, +0.3 [-0.8, +1.6]): the same goal policy kickstarted by the GT goal chooser
# (teacher.method: oracle with policy.actions: frontier-goals, colmar.baselines.oracle.goal_view_choices): at each
# decision, of the planner's top 4 clusters, the one whose view at the goal newly sees the most unseen GT samples.
# That chooser scored 68.1 on the main table's episodes, 1.1 above the own-goal control: the ceiling this recipe
# aims at. The policy never sees GT; the teacher labels its decisions in the workers, and the learner adds
# weight x CE to the PPO loss, annealed to 0 over 150 of its 200 updates (forced "keep going" steps add 0 to
# the CE, so the loss's mean is about a fifth of the decisions' own: hence weight 5).
# Outcome (session 28, 32 min): a miss. Held out by argmax 67.2, +0.3 [-1.6, +2.3] over always taking the planner's
# goal, equal to pure PPO's goal policy; sampled 63.2. docs/results.md, docs/runs/colmar-goals-kickstart/.
# Run: colmar train --config configs/colmar-goals-kickstart.yaml --run-dir
# runs/colmar-goals-kickstart (about 40 min on 2 cores). Resumable with `colmar train --resume RUN_DIR`.
base: colmar-goals.yaml
teacher:
  method: oracle
  weight: 5.0
  anneal_iterations: 150
train:
  iterations: 200
