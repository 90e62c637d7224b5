# Diagnostic of the cooperation claim (issue 18), after own-reward: trained at N = 2 on noncoop's reward and
# blind to the teammates' positions (spatial channel 10 zeroed; the shared map still carries their views).
# Against own-reward-400 it says whether the teammate channel is what a policy trained beside a teammate
# gets wrong. Run (the 400-update schedule): colmar train --config configs/ablations/own-reward-no-teammates.yaml
#   --run-dir runs/ablations/own-reward-no-teammates-400 train.iterations=400
base: own-reward.yaml
policy:
  inputs: no-teammates
