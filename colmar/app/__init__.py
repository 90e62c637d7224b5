"""The composition root: the `colmar` CLI, the demo, the benchmarks and the training entry point.

The only part of `colmar` that wires the core (`colmar.*`) to the Ray runtime (`cluster/`) and the
evaluation service (`services/`); nothing else in `colmar` imports those or Ray
(tests/test_layers.py walks the import graph).
"""
