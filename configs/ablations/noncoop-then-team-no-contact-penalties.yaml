# noncoop-then-team.yaml without the two penalties a teammate can trigger (issue 18): no penalty for a blocked
# move (p_col, scene or teammate) and none for crowding (p_crowd); the stagnation penalty stays. Trained on
# beside a teammate, noncoop-400 learns to stand and turn: whether these penalties teach it (an agent that
# moves can be blocked, one that turns cannot) or the gains on a map the teammate also fills.
# Run: colmar train --config configs/ablations/noncoop-then-team-no-contact-penalties.yaml --run-dir runs/ablations/noncoop-then-team-no-contact-penalties
base: noncoop-then-team.yaml
env:
  reward: {p_col: 0.0, p_crowd: 0.0}
