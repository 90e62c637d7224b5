"""The import rule of the house (README, Layout): the core (`colmar`) never imports the Ray runtime
(`cluster`), the evaluation service (`services`) or Ray itself; only the composition root (`colmar.app`)
and the optional RLlib adapter (`colmar.integrations`) do. Function-local imports count too."""

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
UPPER = ("cluster", "services", "ray")
ALLOWED = ("colmar/app/", "colmar/integrations/")


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_the_core_imports_neither_ray_nor_the_layers_built_on_it():
    back_edges = []
    for path in sorted((REPO / "colmar").rglob("*.py")):
        relative = path.relative_to(REPO).as_posix()
        if relative.startswith(ALLOWED):
            continue
        back_edges += [f"{relative} imports {name}" for name in sorted(imported_modules(path))
                       if name.split(".")[0] in UPPER]
    assert not back_edges, "\n".join(back_edges)


def test_the_runtime_and_the_service_never_import_the_composition_root():
    back_edges = [f"{path.relative_to(REPO)} imports {name}"
                  for package in ("cluster", "services") for path in sorted((REPO / package).rglob("*.py"))
                  for name in sorted(imported_modules(path)) if name.startswith("colmar.app")]
    assert not back_edges, "\n".join(back_edges)


def test_the_walk_sees_function_local_imports(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    import ray\n    from services.jobs import JobStore\n")
    assert imported_modules(module) == {"ray", "services.jobs"}


def test_the_demo_finds_its_config_from_the_app_layer():
    from colmar.app.demo import DEMO_CONFIG

    assert DEMO_CONFIG == REPO / "configs" / "local.yaml" and DEMO_CONFIG.is_file()
