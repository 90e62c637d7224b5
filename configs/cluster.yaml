# A Ray cluster made with `ray up deploy/<provider>.yaml`: the paper's setting with
# many workers; the learner uses the head node's GPU when it has one.
env:
  num_agents: 4
  budget: 300
scenes:
  train: procedural-train:512
  eval: procedural-eval:16
train:
  iterations: 2000
  workers: 16
  slots_per_worker: 2
  device: auto
  checkpoint_every: 25
  eval_every: 50
