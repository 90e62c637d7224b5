# The paper's tables on our scenes, from the checkpoints kept in the repository (`make tables`, i.e.
# `colmar tables --out docs/tables --workers 2`; no training, no GPU). Paths are relative to the repository
# root, where make runs. A trained variant joins its table by adding its kept file to `methods` (the
# ablation tables appear in a table's section as soon as two checkpoints differ in that factor only).
# The ablations (docs/runs/ablations/, trained by configs/ablations/*.yaml) act as trained, without the action
# mask, so that their collision rates can differ; the shipped policy's tables keep the mask it ships with.
tables:
  - name: main
    title: "Main table: held-out procedural scenes"
    note: "`colmar` is the shipped policy (colmar/policy/pretrained/colmar.pt); the oracle reads ground truth and is a reference, not a baseline."
    methods: [random, greedy, frontier, colmar, oracle]
    scenes: procedural-eval:8
    agents: [2]
    budgets: [100]
    seeds: 3
  - name: transfer
    title: "Zero-shot transfer to the two real rooms"
    note: "The same policies on ../shared/scenes (living room, bathroom; y-up), never trained on."
    methods: [random, greedy, frontier, colmar, oracle]
    scenes: ../shared/scenes/living-room.ply:up=y,../shared/scenes/bathroom.ply:up=y
    agents: [2]
    budgets: [100]
    seeds: 3
  - name: cooperation
    title: "Cooperative vs non-cooperative"
    note: "noncoop: the shipped recipe trained with env.num_agents=1 (docs/runs/colmar-noncoop/policy.pt, argmax, masked), run by each agent of the team on its own."
    methods: [colmar, "ckpt:docs/runs/colmar-noncoop/policy.pt@noncoop"]
    scenes: procedural-eval:8
    agents: [2, 4]
    budgets: [100]
    seeds: 3
    overrides: [action_mask=true]
  - name: ablations
    title: "Ablations (pure PPO, one schedule)"
    note: "Every variant trained with configs/ablations/base.yaml's schedule (the shipped recipe without the planner hint, 60 updates, training seed 0) and one factor changed (configs/ablations/*.yaml); each acts as trained: by sampling, without the action mask (the penalties' effect on collisions must be able to show). Kept in docs/runs/ablations/. marginal-credit is the full model with env.reward.credit=marginal (each agent paid only for what its own frame adds; the first 60 updates of `colmar train --config configs/ablations/base.yaml --iterations 400 env.reward.credit=marginal`, whose learning rate is constant). The rows ending -s1 are each variant trained again with train.seed=1 (full-s1 and noncoop-s1 as in the cooperation-seed1 table; the others in session 30, `colmar train --config configs/ablations/NAME.yaml --run-dir runs/ablations/NAME-s1 train.seed=1`), exported the same way."
    methods: ["ckpt:docs/runs/ablations/base/policy.pt@full", "ckpt:docs/runs/ablations/noncoop/policy.pt@noncoop", "ckpt:docs/runs/ablations/no-team-bonus/policy.pt@no-team-bonus", "ckpt:docs/runs/ablations/no-unique-coverage/policy.pt@no-unique-coverage", "ckpt:docs/runs/ablations/no-penalties/policy.pt@no-penalties", "ckpt:docs/runs/ablations/local-only/policy.pt@local-only", "ckpt:docs/runs/ablations/global-only/policy.pt@global-only", "ckpt:docs/runs/ablations/marginal-credit/policy.pt@marginal-credit",
              "ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1", "ckpt:docs/runs/ablations/noncoop-s1/policy.pt@noncoop-s1", "ckpt:docs/runs/ablations/no-team-bonus-s1/policy.pt@no-team-bonus-s1", "ckpt:docs/runs/ablations/no-unique-coverage-s1/policy.pt@no-unique-coverage-s1", "ckpt:docs/runs/ablations/no-penalties-s1/policy.pt@no-penalties-s1", "ckpt:docs/runs/ablations/local-only-s1/policy.pt@local-only-s1", "ckpt:docs/runs/ablations/global-only-s1/policy.pt@global-only-s1", "ckpt:docs/runs/ablations/marginal-credit-s1/policy.pt@marginal-credit-s1"]
    scenes: procedural-eval:8
    agents: [2]
    budgets: [100]
    seeds: 3
  - name: cooperation-n4
    title: "Cooperative vs non-cooperative at N = 4 (pure PPO, the ablations' schedule)"
    note: "The full model and the non-cooperative variant of the ablations (configs/ablations/base.yaml and noncoop.yaml, trained at N = 2 and N = 1), run by a team of 4, and marginal-credit (base.yaml with env.reward.credit=marginal, 60 updates at N = 2); each acts as trained: by sampling, without the action mask."
    methods: ["ckpt:docs/runs/ablations/base/policy.pt@full", "ckpt:docs/runs/ablations/noncoop/policy.pt@noncoop", "ckpt:docs/runs/ablations/marginal-credit/policy.pt@marginal-credit"]
    scenes: procedural-eval:8
    agents: [4]
    budgets: [100]
    seeds: 3
  - name: cooperation-seed1
    title: "Cooperative vs non-cooperative, second training seed (pure PPO, the ablations' schedule)"
    note: "configs/ablations/base.yaml and noncoop.yaml trained again with train.seed=1 (docs/runs/ablations/base-s1, noncoop-s1); each acts as trained: by sampling, without the action mask, as the seed-0 rows of the ablations and cooperation-n4 tables."
    methods: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1", "ckpt:docs/runs/ablations/noncoop-s1/policy.pt@noncoop-s1"]
    scenes: procedural-eval:8
    agents: [2, 4]
    budgets: [100]
    seeds: 3
  - name: cooperation-400
    title: "Cooperative vs non-cooperative at 400 updates (pure PPO)"
    note: "The full model at 400 updates is the hint-free twin (docs/runs/colmar-nohint/, configs/colmar.yaml with policy.hint=none, trained at N = 2); noncoop-400 is the ablations' noncoop.yaml continued from its 60-update checkpoint to the same 400 updates (trained at N = 1), run by each agent of the team on its own. no-team-bonus-400 is the ablations' no-team-bonus.yaml continued from its 60-update checkpoint to 400 updates (trained at N = 2, each agent's reward its own unique coverage and penalties: the credit-assignment test). own-reward-400 is configs/ablations/own-reward.yaml trained from scratch for 400 updates at N = 2 on the reward noncoop-400 trains on alone (its own plain coverage gain, no overlap division, no team bonus): what is left between it and noncoop-400 is the teammate's presence in training. own-reward-no-teammates-400 is the same with the teammates' positions zeroed in the observation (configs/ablations/own-reward-no-teammates.yaml): whether the teammate channel is what a policy trained beside a teammate gets wrong. own-reward-masked-400 is own-reward with the action mask on in training too (configs/ablations/own-reward-masked.yaml: no move into the scene or within 2r of a teammate is ever taken, so the collision penalty never fires): whether learning to keep away from a teammate is what costs coverage. noncoop-then-team is noncoop-400 trained on for 200 more updates beside a teammate (configs/ablations/noncoop-then-team.yaml: N = 2, the full reward): whether training at N = 2 undoes what N = 1 learned; noncoop-longer is its budget-matched twin, the same 200 more updates alone (configs/ablations/noncoop-longer.yaml); noncoop-then-team-own-reward is noncoop-then-team on the reward noncoop trained on (configs/ablations/noncoop-then-team-own-reward.yaml); noncoop-then-team-no-contact-penalties is noncoop-then-team without the collision and crowding penalties (configs/ablations/noncoop-then-team-no-contact-penalties.yaml); noncoop-then-team-marginal-credit is noncoop-then-team with reward.credit marginal (configs/ablations/noncoop-then-team-marginal-credit.yaml: an agent is paid only for what its own frame adds). marginal-credit-400 is the full model trained from scratch for 400 updates with reward.credit marginal (configs/ablations/marginal-credit.yaml with --iterations 400): the full-400 twin with each agent paid only for what its own frame adds. marginal-credit-400-s1 and noncoop-400-s1 are the second training seeds of marginal-credit-400 and noncoop-400 (the same configs with train.seed=1, each trained from scratch for 400 updates; the learning rate is constant, so noncoop-400's resume at 60 updates is the same schedule). full-400-s1 is full-400's second training seed (configs/colmar.yaml with policy.hint=none train.seed=1, docs/runs/colmar-nohint-s1/). no-team-bonus-400-s1 and own-reward-400-s1 are the second training seeds of no-team-bonus-400 and own-reward-400 (their configs with train.iterations=400 train.seed=1, from scratch); own-reward-no-teammates-400-s1 and own-reward-masked-400-s1 likewise. noncoop-then-team-s1, noncoop-longer-s1, noncoop-then-team-marginal-credit-s1, noncoop-then-team-own-reward-s1 and noncoop-then-team-no-contact-penalties-s1 are noncoop-then-team, noncoop-longer, noncoop-then-team-marginal-credit, noncoop-then-team-own-reward and noncoop-then-team-no-contact-penalties from noncoop-400-s1's weights with train.seed=1. All sample with the action mask, as the twin was first evaluated."
    methods: ["ckpt:docs/runs/colmar-nohint/policy.pt@full-400", "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400",
              "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400",
              "ckpt:docs/runs/ablations/no-team-bonus-400-s1/policy.pt@no-team-bonus-400-s1",
              "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400",
              "ckpt:docs/runs/ablations/own-reward-400-s1/policy.pt@own-reward-400-s1",
              "ckpt:docs/runs/ablations/own-reward-no-teammates-400/policy.pt@own-reward-no-teammates-400",
              "ckpt:docs/runs/ablations/own-reward-masked-400/policy.pt@own-reward-masked-400",
              "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team",
              "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer",
              "ckpt:docs/runs/ablations/noncoop-then-team-own-reward/policy.pt@noncoop-then-team-own-reward",
              "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties/policy.pt@noncoop-then-team-no-contact-penalties",
              "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit",
              "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400",
              "ckpt:docs/runs/ablations/marginal-credit-400-s1/policy.pt@marginal-credit-400-s1",
              "ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1",
              "ckpt:docs/runs/colmar-nohint-s1/policy.pt@full-400-s1",
              "ckpt:docs/runs/ablations/own-reward-no-teammates-400-s1/policy.pt@own-reward-no-teammates-400-s1",
              "ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1",
              "ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1",
              "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit-s1/policy.pt@noncoop-then-team-marginal-credit-s1",
              "ckpt:docs/runs/ablations/noncoop-then-team-own-reward-s1/policy.pt@noncoop-then-team-own-reward-s1",
              "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties-s1/policy.pt@noncoop-then-team-no-contact-penalties-s1",
              "ckpt:docs/runs/ablations/own-reward-masked-400-s1/policy.pt@own-reward-masked-400-s1"]
    scenes: procedural-eval:8
    agents: [2, 4]
    budgets: [100]
    seeds: 3
    overrides: [action_mask=true]
  - name: scaling-agents
    title: "Team size: the shipped policy at N = 1, 2, 4 (T = 100)"
    note: "The same shipped checkpoint (trained at N = 2) and the frontier planner, for teams of 1, 2 and 4 agents."
    methods: [frontier, colmar]
    scenes: procedural-eval:8
    agents: [1, 2, 4]
    budgets: [100]
    seeds: 3
  - name: scaling-budget
    title: "Budget: the shipped policy at T = 50 and 200 (N = 2; T = 100 is the main table)"
    note: "The same shipped checkpoint (trained at T = 100) and the frontier planner, with half and twice the steps."
    methods: [frontier, colmar]
    scenes: procedural-eval:8
    agents: [2]
    budgets: [50, 200]
    seeds: 3
claims:
  - table: main
    claim: "COLMAR beats the frontier baseline"
    paper: "82.6 vs 67.6 % coverage on Replica"
    better: colmar
    worse: frontier
  - table: main
    claim: "COLMAR beats greedy"
    paper: "82.6 vs 63.9 %"
    better: colmar
    worse: greedy
  - table: transfer
    claim: "COLMAR beats the frontier baseline on real rooms"
    paper: "82.6 vs 67.6 % coverage on Replica"
    better: colmar
    worse: frontier
  - table: cooperation
    claim: "cooperative training beats a single-agent policy shared at test (N = 2)"
    paper: "80.9 vs 73.8 % coverage"
    better: colmar
    worse: "ckpt:docs/runs/colmar-noncoop/policy.pt@noncoop"
  - table: cooperation
    claim: "cooperative training beats a single-agent policy shared at test (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N)"
    better: colmar
    worse: "ckpt:docs/runs/colmar-noncoop/policy.pt@noncoop"
    agents: 4
  - table: ablations
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO (N = 2)"
    paper: "80.9 vs 73.8 % coverage"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/noncoop/policy.pt@noncoop"
  - table: cooperation-n4
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N)"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/noncoop/policy.pt@noncoop"
    agents: 4
  - table: ablations
    claim: "removing unique coverage (the overlap division) lowers coverage"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-unique-coverage/policy.pt@no-unique-coverage"
  - table: ablations
    claim: "removing the team bonus lowers coverage"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-team-bonus/policy.pt@no-team-bonus"
  - table: ablations
    claim: "removing the penalties lowers coverage"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-penalties/policy.pt@no-penalties"
  - table: ablations
    claim: "without the penalties collisions rise"
    paper: "without the penalties, collisions rise most"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-penalties/policy.pt@no-penalties"
    metric: collision_rate
  - table: ablations
    claim: "local + global inputs beat local inputs alone"
    paper: "local + global beats either alone"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/local-only/policy.pt@local-only"
  - table: ablations
    claim: "local + global inputs beat the global map alone"
    paper: "local + global beats either alone"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/global-only/policy.pt@global-only"
  - table: cooperation-seed1
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO, training seed 1 (N = 2)"
    paper: "80.9 vs 73.8 % coverage"
    better: "ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"
    worse: "ckpt:docs/runs/ablations/noncoop-s1/policy.pt@noncoop-s1"
  - table: cooperation-seed1
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO, training seed 1 (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N)"
    better: "ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"
    worse: "ckpt:docs/runs/ablations/noncoop-s1/policy.pt@noncoop-s1"
    agents: 4
  - table: cooperation-400
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO at 400 updates (N = 2)"
    paper: "80.9 vs 73.8 % coverage"
    better: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
  - table: cooperation-400
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO at 400 updates (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N)"
    better: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    agents: 4
  - table: cooperation-400
    claim: "cooperative training without the team bonus beats a single-agent policy shared at test, 400 updates (N = 2)"
    paper: "(not in the paper: the credit-assignment test of the cooperation claim)"
    better: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
  - table: cooperation-400
    claim: "cooperative training without the team bonus beats a single-agent policy shared at test, 400 updates (N = 4)"
    paper: "(not in the paper: the credit-assignment test of the cooperation claim)"
    better: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    agents: 4
  - table: cooperation-400
    claim: "removing the team bonus lowers coverage, 400 updates (N = 2)"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    worse: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
  - table: cooperation-400
    claim: "cooperative training without the team bonus beats a single-agent policy shared at test, 400 updates, both training seeds (N = 2)"
    paper: "(not in the paper: the credit-assignment test of the cooperation claim)"
    better: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/no-team-bonus-400-s1/policy.pt@no-team-bonus-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
  - table: cooperation-400
    claim: "cooperative training without the team bonus beats a single-agent policy shared at test, 400 updates, both training seeds (N = 4)"
    paper: "(not in the paper: the credit-assignment test of the cooperation claim)"
    better: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/no-team-bonus-400-s1/policy.pt@no-team-bonus-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "removing the team bonus lowers coverage, 400 updates, both training seeds (N = 2)"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    worse: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
    better_seeds: ["ckpt:docs/runs/colmar-nohint-s1/policy.pt@full-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/no-team-bonus-400-s1/policy.pt@no-team-bonus-400-s1"]
  - table: cooperation-400
    claim: "training beside a teammate, on the non-cooperative reward, beats a single-agent policy shared at test, 400 updates (N = 2)"
    paper: "(not in the paper: the teammate's presence in training, with noncoop's own reward)"
    better: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
  - table: cooperation-400
    claim: "training beside a teammate, on the non-cooperative reward, beats a single-agent policy shared at test, 400 updates (N = 4)"
    paper: "(not in the paper: the teammate's presence in training, with noncoop's own reward)"
    better: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    agents: 4
  - table: cooperation-400
    claim: "removing the unique-coverage term (the overlap division) lowers coverage, without the team bonus, 400 updates (N = 2)"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
    worse: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
  - table: cooperation-400
    claim: "training beside a teammate, on the non-cooperative reward, beats a single-agent policy shared at test, 400 updates, both training seeds (N = 2)"
    paper: "(not in the paper: the teammate's presence in training, with noncoop's own reward)"
    better: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-400-s1/policy.pt@own-reward-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
  - table: cooperation-400
    claim: "training beside a teammate, on the non-cooperative reward, beats a single-agent policy shared at test, 400 updates, both training seeds (N = 4)"
    paper: "(not in the paper: the teammate's presence in training, with noncoop's own reward)"
    better: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-400-s1/policy.pt@own-reward-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "removing the unique-coverage term (the overlap division) lowers coverage, without the team bonus, 400 updates, both training seeds (N = 2)"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/no-team-bonus-400/policy.pt@no-team-bonus-400"
    worse: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    better_seeds: ["ckpt:docs/runs/ablations/no-team-bonus-400-s1/policy.pt@no-team-bonus-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/own-reward-400-s1/policy.pt@own-reward-400-s1"]
  - table: cooperation-400
    claim: "blind to the teammates' positions, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates (N = 2)"
    paper: "(not in the paper: the teammate channel of the observation)"
    better: "ckpt:docs/runs/ablations/own-reward-no-teammates-400/policy.pt@own-reward-no-teammates-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
  - table: cooperation-400
    claim: "blind to the teammates' positions, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates (N = 4)"
    paper: "(not in the paper: the teammate channel of the observation)"
    better: "ckpt:docs/runs/ablations/own-reward-no-teammates-400/policy.pt@own-reward-no-teammates-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    agents: 4
  - table: cooperation-400
    claim: "seeing the teammates' positions helps a policy trained beside them, 400 updates (N = 2)"
    paper: "(not in the paper: the teammate channel of the observation)"
    better: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    worse: "ckpt:docs/runs/ablations/own-reward-no-teammates-400/policy.pt@own-reward-no-teammates-400"
  - table: cooperation-400
    claim: "with collisions masked in training, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates (N = 2)"
    paper: "(not in the paper: what the collision penalty teaches near a teammate)"
    better: "ckpt:docs/runs/ablations/own-reward-masked-400/policy.pt@own-reward-masked-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
  - table: cooperation-400
    claim: "with collisions masked in training, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates (N = 4)"
    paper: "(not in the paper: what the collision penalty teaches near a teammate)"
    better: "ckpt:docs/runs/ablations/own-reward-masked-400/policy.pt@own-reward-masked-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    agents: 4
  - table: cooperation-400
    claim: "masking collisions in training helps a policy trained beside a teammate, 400 updates (N = 2)"
    paper: "(not in the paper: what the collision penalty teaches near a teammate)"
    better: "ckpt:docs/runs/ablations/own-reward-masked-400/policy.pt@own-reward-masked-400"
    worse: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
  - table: cooperation-400
    claim: "with collisions masked in training, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates, both training seeds (N = 2)"
    paper: "(not in the paper: what the collision penalty teaches near a teammate)"
    better: "ckpt:docs/runs/ablations/own-reward-masked-400/policy.pt@own-reward-masked-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-masked-400-s1/policy.pt@own-reward-masked-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
  - table: cooperation-400
    claim: "with collisions masked in training, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates, both training seeds (N = 4)"
    paper: "(not in the paper: what the collision penalty teaches near a teammate)"
    better: "ckpt:docs/runs/ablations/own-reward-masked-400/policy.pt@own-reward-masked-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-masked-400-s1/policy.pt@own-reward-masked-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "masking collisions in training helps a policy trained beside a teammate, 400 updates, both training seeds (N = 2)"
    paper: "(not in the paper: what the collision penalty teaches near a teammate)"
    better: "ckpt:docs/runs/ablations/own-reward-masked-400/policy.pt@own-reward-masked-400"
    worse: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-masked-400-s1/policy.pt@own-reward-masked-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/own-reward-400-s1/policy.pt@own-reward-400-s1"]
  - table: cooperation-400
    claim: "training on beside a teammate keeps what a policy learned alone: noncoop-400 + 200 updates at N = 2 beats noncoop-400 (N = 2)"
    paper: "(not in the paper: whether the shared map's non-stationary return undoes single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
  - table: cooperation-400
    claim: "training on beside a teammate keeps what a policy learned alone: noncoop-400 + 200 updates at N = 2 beats noncoop-400 (N = 4)"
    paper: "(not in the paper: whether the shared map's non-stationary return undoes single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    agents: 4
  - table: cooperation-400
    claim: "the same 200 more updates help more beside a teammate than alone: noncoop-then-team beats noncoop-longer (N = 2)"
    paper: "(not in the paper: the budget-matched form of the cooperation claim)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
  - table: cooperation-400
    claim: "the same 200 more updates help more beside a teammate than alone: noncoop-then-team beats noncoop-longer (N = 4)"
    paper: "(not in the paper: the budget-matched form of the cooperation claim)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    agents: 4
  - table: cooperation-400
    claim: "on the reward it trained on alone, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-own-reward beats noncoop-longer (N = 2)"
    paper: "(not in the paper: whether the team's reward terms or the teammate itself undo single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-own-reward/policy.pt@noncoop-then-team-own-reward"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
  - table: cooperation-400
    claim: "on the reward it trained on alone, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-own-reward beats noncoop-longer (N = 4)"
    paper: "(not in the paper: whether the team's reward terms or the teammate itself undo single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-own-reward/policy.pt@noncoop-then-team-own-reward"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    agents: 4
  - table: cooperation-400
    claim: "without the penalties a teammate can trigger, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-no-contact-penalties beats noncoop-longer (N = 2)"
    paper: "(not in the paper: whether the collision and crowding penalties teach standing still beside a teammate)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties/policy.pt@noncoop-then-team-no-contact-penalties"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
  - table: cooperation-400
    claim: "without the penalties a teammate can trigger, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-no-contact-penalties beats noncoop-longer (N = 4)"
    paper: "(not in the paper: whether the collision and crowding penalties teach standing still beside a teammate)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties/policy.pt@noncoop-then-team-no-contact-penalties"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    agents: 4
  - table: cooperation-400
    claim: "with marginal credit, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-marginal-credit beats noncoop-longer (N = 2)"
    paper: "(not in the paper: whether being paid for the teammate's gains teaches standing still)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
  - table: cooperation-400
    claim: "with marginal credit, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-marginal-credit beats noncoop-longer (N = 4)"
    paper: "(not in the paper: whether being paid for the teammate's gains teaches standing still)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    agents: 4
  - table: cooperation-400
    claim: "cooperative training with marginal credit beats a single-agent policy shared at test, pure PPO at 400 updates (N = 2)"
    paper: "80.9 vs 73.8 % coverage (ours with each agent paid for its own frame only)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
  - table: cooperation-400
    claim: "cooperative training with marginal credit beats a single-agent policy shared at test, pure PPO at 400 updates (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N; ours with each agent paid for its own frame only)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    agents: 4
  - table: cooperation-400
    claim: "cooperative training with marginal credit beats a single-agent policy shared at test, 400 updates, second training seed (N = 2)"
    paper: "80.9 vs 73.8 % coverage (ours with each agent paid for its own frame only)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400-s1/policy.pt@marginal-credit-400-s1"
    worse: "ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"
  - table: cooperation-400
    claim: "cooperative training with marginal credit beats a single-agent policy shared at test, 400 updates, second training seed (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N; ours with each agent paid for its own frame only)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400-s1/policy.pt@marginal-credit-400-s1"
    worse: "ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"
    agents: 4
  - table: cooperation-400
    claim: "cooperative training with marginal credit beats a single-agent policy shared at test, 400 updates, both training seeds (N = 2)"
    paper: "80.9 vs 73.8 % coverage (ours with each agent paid for its own frame only)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/marginal-credit-400-s1/policy.pt@marginal-credit-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
  - table: cooperation-400
    claim: "cooperative training with marginal credit beats a single-agent policy shared at test, 400 updates, both training seeds (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N; ours with each agent paid for its own frame only)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/marginal-credit-400-s1/policy.pt@marginal-credit-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "marginal credit beats shared credit for cooperative training from scratch, 400 updates (N = 2)"
    paper: "(not in the paper: whether paying each agent for what its teammate fused is what makes cooperation lose)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400"
    worse: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
  - table: cooperation-400
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO at 400 updates, both training seeds (N = 2)"
    paper: "80.9 vs 73.8 % coverage"
    better: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/colmar-nohint-s1/policy.pt@full-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
  - table: cooperation-400
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO at 400 updates, both training seeds (N = 4)"
    paper: "80.9 vs 73.8 % coverage (their N)"
    better: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/colmar-nohint-s1/policy.pt@full-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "marginal credit beats shared credit for cooperative training from scratch, 400 updates, both training seeds (N = 2)"
    paper: "(not in the paper: whether paying each agent for what its teammate fused is what makes cooperation lose)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400"
    worse: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    better_seeds: ["ckpt:docs/runs/ablations/marginal-credit-400-s1/policy.pt@marginal-credit-400-s1"]
    worse_seeds: ["ckpt:docs/runs/colmar-nohint-s1/policy.pt@full-400-s1"]
  - table: cooperation-400
    claim: "marginal credit beats shared credit for cooperative training from scratch, 400 updates, both training seeds (N = 4)"
    paper: "(not in the paper: whether paying each agent for what its teammate fused is what makes cooperation lose)"
    better: "ckpt:docs/runs/ablations/marginal-credit-400/policy.pt@marginal-credit-400"
    worse: "ckpt:docs/runs/colmar-nohint/policy.pt@full-400"
    better_seeds: ["ckpt:docs/runs/ablations/marginal-credit-400-s1/policy.pt@marginal-credit-400-s1"]
    worse_seeds: ["ckpt:docs/runs/colmar-nohint-s1/policy.pt@full-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "marginal credit beats shared credit when training on beside a teammate: noncoop-then-team-marginal-credit beats noncoop-then-team (N = 2)"
    paper: "(not in the paper: DESIGN.md's shared credit against each agent paid for its own frame)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
  - table: cooperation-400
    claim: "marginal credit beats shared credit when training on beside a teammate: noncoop-then-team-marginal-credit beats noncoop-then-team (N = 4)"
    paper: "(not in the paper: DESIGN.md's shared credit against each agent paid for its own frame)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    agents: 4
  - table: ablations
    claim: "marginal credit beats shared credit, pure PPO, 60 updates (N = 2)"
    paper: "(not in the paper: DESIGN.md's shared credit against each agent paid for its own frame)"
    better: "ckpt:docs/runs/ablations/marginal-credit/policy.pt@marginal-credit"
    worse: "ckpt:docs/runs/ablations/base/policy.pt@full"
  - table: ablations
    claim: "with marginal credit, cooperative training beats a single-agent policy shared at test, pure PPO, 60 updates (N = 2)"
    paper: "80.9 vs 73.8 % coverage"
    better: "ckpt:docs/runs/ablations/marginal-credit/policy.pt@marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop/policy.pt@noncoop"
  - table: cooperation-n4
    claim: "marginal credit beats shared credit, pure PPO, 60 updates (N = 4)"
    paper: "(not in the paper: DESIGN.md's shared credit against each agent paid for its own frame)"
    better: "ckpt:docs/runs/ablations/marginal-credit/policy.pt@marginal-credit"
    worse: "ckpt:docs/runs/ablations/base/policy.pt@full"
    agents: 4
  - table: cooperation-n4
    claim: "with marginal credit, cooperative training beats a single-agent policy shared at test, pure PPO, 60 updates (N = 4)"
    paper: "80.9 vs 73.8 % coverage"
    better: "ckpt:docs/runs/ablations/marginal-credit/policy.pt@marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop/policy.pt@noncoop"
    agents: 4
  - table: scaling-agents
    claim: "COLMAR beats the frontier baseline with one agent"
    paper: "(the paper reports no team-size sweep against frontier)"
    better: colmar
    worse: frontier
    agents: 1
  - table: scaling-agents
    claim: "COLMAR beats the frontier baseline with a team of 4"
    paper: "(the paper reports no team-size sweep against frontier)"
    better: colmar
    worse: frontier
    agents: 4
  - table: scaling-budget
    claim: "COLMAR beats the frontier baseline at half the budget (T = 50)"
    paper: "(the paper reports no budget sweep against frontier)"
    better: colmar
    worse: frontier
    budget: 50
  - table: scaling-budget
    claim: "COLMAR beats the frontier baseline at twice the budget (T = 200)"
    paper: "(the paper reports no budget sweep against frontier)"
    better: colmar
    worse: frontier
    budget: 200
  - table: cooperation-400
    claim: "blind to the teammates' positions, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates, both training seeds (N = 2)"
    paper: "(not in the paper: the teammate channel of the observation)"
    better: "ckpt:docs/runs/ablations/own-reward-no-teammates-400/policy.pt@own-reward-no-teammates-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-no-teammates-400-s1/policy.pt@own-reward-no-teammates-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
  - table: cooperation-400
    claim: "blind to the teammates' positions, training beside a teammate on the non-cooperative reward beats a single-agent policy shared at test, 400 updates, both training seeds (N = 4)"
    paper: "(not in the paper: the teammate channel of the observation)"
    better: "ckpt:docs/runs/ablations/own-reward-no-teammates-400/policy.pt@own-reward-no-teammates-400"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-no-teammates-400-s1/policy.pt@own-reward-no-teammates-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "seeing the teammates' positions helps a policy trained beside them, 400 updates, both training seeds (N = 2)"
    paper: "(not in the paper: the teammate channel of the observation)"
    better: "ckpt:docs/runs/ablations/own-reward-400/policy.pt@own-reward-400"
    worse: "ckpt:docs/runs/ablations/own-reward-no-teammates-400/policy.pt@own-reward-no-teammates-400"
    better_seeds: ["ckpt:docs/runs/ablations/own-reward-400-s1/policy.pt@own-reward-400-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/own-reward-no-teammates-400-s1/policy.pt@own-reward-no-teammates-400-s1"]
  - table: cooperation-400
    claim: "training on beside a teammate keeps what a policy learned alone: noncoop-400 + 200 updates at N = 2 beats noncoop-400, both training seeds (N = 2)"
    paper: "(not in the paper: whether the shared map's non-stationary return undoes single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
  - table: cooperation-400
    claim: "training on beside a teammate keeps what a policy learned alone: noncoop-400 + 200 updates at N = 2 beats noncoop-400, both training seeds (N = 4)"
    paper: "(not in the paper: whether the shared map's non-stationary return undoes single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-400/policy.pt@noncoop-400"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-400-s1/policy.pt@noncoop-400-s1"]
    agents: 4
  - table: cooperation-400
    claim: "the same 200 more updates help more beside a teammate than alone: noncoop-then-team beats noncoop-longer, both training seeds (N = 2)"
    paper: "(not in the paper: whether the shared map's non-stationary return undoes single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
  - table: cooperation-400
    claim: "the same 200 more updates help more beside a teammate than alone: noncoop-then-team beats noncoop-longer, both training seeds (N = 4)"
    paper: "(not in the paper: whether the shared map's non-stationary return undoes single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
    agents: 4
  - table: cooperation-400
    claim: "with marginal credit, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-marginal-credit beats noncoop-longer, both training seeds (N = 2)"
    paper: "(not in the paper: whether being paid for the teammate's gains teaches standing still)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit-s1/policy.pt@noncoop-then-team-marginal-credit-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
  - table: cooperation-400
    claim: "with marginal credit, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-marginal-credit beats noncoop-longer, both training seeds (N = 4)"
    paper: "(not in the paper: whether being paid for the teammate's gains teaches standing still)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit-s1/policy.pt@noncoop-then-team-marginal-credit-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
    agents: 4
  - table: cooperation-400
    claim: "marginal credit beats shared credit when training on beside a teammate: noncoop-then-team-marginal-credit beats noncoop-then-team, both training seeds (N = 2)"
    paper: "(not in the paper: DESIGN.md's shared credit against each agent paid for its own frame)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit-s1/policy.pt@noncoop-then-team-marginal-credit-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
  - table: cooperation-400
    claim: "marginal credit beats shared credit when training on beside a teammate: noncoop-then-team-marginal-credit beats noncoop-then-team, both training seeds (N = 4)"
    paper: "(not in the paper: DESIGN.md's shared credit against each agent paid for its own frame)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit/policy.pt@noncoop-then-team-marginal-credit"
    worse: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-marginal-credit-s1/policy.pt@noncoop-then-team-marginal-credit-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
    agents: 4
  - table: cooperation-400
    claim: "on the reward it trained on alone, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-own-reward beats noncoop-longer, both training seeds (N = 2)"
    paper: "(not in the paper: whether the team's reward terms or the teammate itself undo single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-own-reward/policy.pt@noncoop-then-team-own-reward"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-own-reward-s1/policy.pt@noncoop-then-team-own-reward-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
  - table: cooperation-400
    claim: "on the reward it trained on alone, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-own-reward beats noncoop-longer, both training seeds (N = 4)"
    paper: "(not in the paper: whether the team's reward terms or the teammate itself undo single-agent learning)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-own-reward/policy.pt@noncoop-then-team-own-reward"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-own-reward-s1/policy.pt@noncoop-then-team-own-reward-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
    agents: 4
  - table: ablations
    claim: "cooperative training beats a single-agent policy shared at test, pure PPO, both training seeds (N = 2)"
    paper: "80.9 vs 73.8 % coverage"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/noncoop/policy.pt@noncoop"
    better_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-s1/policy.pt@noncoop-s1"]
  - table: ablations
    claim: "removing unique coverage (the overlap division) lowers coverage, both training seeds"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-unique-coverage/policy.pt@no-unique-coverage"
    better_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/no-unique-coverage-s1/policy.pt@no-unique-coverage-s1"]
  - table: ablations
    claim: "removing the team bonus lowers coverage, both training seeds"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-team-bonus/policy.pt@no-team-bonus"
    better_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/no-team-bonus-s1/policy.pt@no-team-bonus-s1"]
  - table: ablations
    claim: "removing the penalties lowers coverage, both training seeds"
    paper: "removing any reward term lowers quality"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-penalties/policy.pt@no-penalties"
    better_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/no-penalties-s1/policy.pt@no-penalties-s1"]
  - table: ablations
    claim: "without the penalties collisions rise, both training seeds"
    paper: "without the penalties, collisions rise most"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/no-penalties/policy.pt@no-penalties"
    better_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/no-penalties-s1/policy.pt@no-penalties-s1"]
    metric: collision_rate
  - table: ablations
    claim: "local + global inputs beat local inputs alone, both training seeds"
    paper: "local + global beats either alone"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/local-only/policy.pt@local-only"
    better_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/local-only-s1/policy.pt@local-only-s1"]
  - table: ablations
    claim: "local + global inputs beat the global map alone, both training seeds"
    paper: "local + global beats either alone"
    better: "ckpt:docs/runs/ablations/base/policy.pt@full"
    worse: "ckpt:docs/runs/ablations/global-only/policy.pt@global-only"
    better_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/global-only-s1/policy.pt@global-only-s1"]
  - table: ablations
    claim: "marginal credit beats shared credit, pure PPO, 60 updates, both training seeds (N = 2)"
    paper: "(not in the paper: DESIGN.md's shared credit against each agent paid for its own frame)"
    better: "ckpt:docs/runs/ablations/marginal-credit/policy.pt@marginal-credit"
    worse: "ckpt:docs/runs/ablations/base/policy.pt@full"
    better_seeds: ["ckpt:docs/runs/ablations/marginal-credit-s1/policy.pt@marginal-credit-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/base-s1/policy.pt@full-s1"]
  - table: cooperation-400
    claim: "without the penalties a teammate can trigger, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-no-contact-penalties beats noncoop-longer, both training seeds (N = 2)"
    paper: "(not in the paper: whether the collision and crowding penalties teach standing still beside a teammate)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties/policy.pt@noncoop-then-team-no-contact-penalties"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties-s1/policy.pt@noncoop-then-team-no-contact-penalties-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
  - table: cooperation-400
    claim: "without the penalties a teammate can trigger, training on beside a teammate keeps what a policy learned alone: noncoop-then-team-no-contact-penalties beats noncoop-longer, both training seeds (N = 4)"
    paper: "(not in the paper: whether the collision and crowding penalties teach standing still beside a teammate)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties/policy.pt@noncoop-then-team-no-contact-penalties"
    worse: "ckpt:docs/runs/ablations/noncoop-longer/policy.pt@noncoop-longer"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties-s1/policy.pt@noncoop-then-team-no-contact-penalties-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-longer-s1/policy.pt@noncoop-longer-s1"]
    agents: 4
  - table: cooperation-400
    claim: "without the contact penalties, training on beside a teammate loses less: noncoop-then-team-no-contact-penalties beats noncoop-then-team, both training seeds (N = 2)"
    paper: "(not in the paper: the collision and crowding penalties' cost when training on beside a teammate)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties/policy.pt@noncoop-then-team-no-contact-penalties"
    worse: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties-s1/policy.pt@noncoop-then-team-no-contact-penalties-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
  - table: cooperation-400
    claim: "without the contact penalties, training on beside a teammate loses less: noncoop-then-team-no-contact-penalties beats noncoop-then-team, both training seeds (N = 4)"
    paper: "(not in the paper: the collision and crowding penalties' cost when training on beside a teammate)"
    better: "ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties/policy.pt@noncoop-then-team-no-contact-penalties"
    worse: "ckpt:docs/runs/ablations/noncoop-then-team/policy.pt@noncoop-then-team"
    better_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-no-contact-penalties-s1/policy.pt@noncoop-then-team-no-contact-penalties-s1"]
    worse_seeds: ["ckpt:docs/runs/ablations/noncoop-then-team-s1/policy.pt@noncoop-then-team-s1"]
    agents: 4
