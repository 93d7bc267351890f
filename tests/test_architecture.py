"""Architecture contracts: no import cycle inside the package, small modules and functions,
and the experiment list is the one reproduce runs."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "xhap"


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _top_level_imports(path: Path, name: str, modules: set[str]) -> set[str]:
    """Modules of the package imported at module level (not inside functions or
    ``if TYPE_CHECKING``): what runs when the module is imported."""
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in modules else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m in modules and m != name}


def test_no_import_cycle_inside_the_package():
    paths = {_module_name(p): p for p in SRC.rglob("*.py")}
    graph = {n: _top_level_imports(p, n, set(paths)) for n, p in paths.items()}
    state: dict = {}

    def visit(n, stack):
        state[n] = "open"
        for m in sorted(graph[n]):
            if state.get(m) == "open":
                cycle = stack[stack.index(m):] + [m]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m, stack + [m])
        state[n] = "done"

    for n in sorted(graph):
        if n not in state:
            visit(n, [n])
    # the cycle the architecture issue named is gone
    assert "xhap.estimators.registry" not in graph["xhap.config"]
    assert "xhap.config" not in graph["xhap.windows"]


def test_modules_and_functions_stay_small():
    for p in SRC.rglob("*.py"):
        text = p.read_text()
        assert text.count("\n") <= 400, f"{p.relative_to(SRC)}: over 400 lines"
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                assert n <= 120, f"{p.relative_to(SRC)}:{node.name} is {n} lines"


def test_experiment_list_is_consistent():
    from xhap.experiments import EXPERIMENTS, plan

    keys = [e.key for e in EXPERIMENTS]
    assert keys == ["data", "model_table", "min_snr", "coverage", "fec_models", "mcs", "burst",
                    "capacity"]
    assert len({e.name for e in EXPERIMENTS}) == len(EXPERIMENTS)
    # coverage pulls in what it needs, in list order
    assert [e.key for e in plan(EXPERIMENTS, {"coverage"})] == ["min_snr", "coverage"]
