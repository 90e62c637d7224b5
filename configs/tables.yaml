# The paper's tables on our scenes, from the checkpoints kept in the repository (`make tables`, i.e.
# `colmar tables --out runs/tables --workers 2`; no training, no GPU). Paths are relative to the repository
# root, where make runs. A trained variant joins its table by adding its kept file to `methods` (the
# ablation tables appear in a table's section as soon as two checkpoints differ in that factor only).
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
