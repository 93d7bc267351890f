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


def _targets(node, pkg: str, modules: set[str], name: str) -> set[str]:
    out = set()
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


def _imports(path: Path, name: str, modules: set[str]) -> tuple[set[str], list[tuple]]:
    """(modules of the package imported at module level, [(function, module, line)] imported
    inside functions: what runs later, which a module-level check cannot see)."""
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text())
    top = set()
    for node in tree.body:
        top |= _targets(node, pkg, modules, name)
    local = []
    for f in ast.walk(tree):
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(f):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    local += [(f.name, t, node.lineno) for t in _targets(node, pkg, modules,
                                                                         name)]
    return top, local


# The layers, lowest first (docs/architecture.md draws them): a module imports from its own
# layer or below, at module level or inside a function, never above.
LAYERS = [
    ("xhap", "xhap.errors", "xhap.activities", "xhap.numerics", "xhap.registry",
     "xhap.configschema", "xhap.recipes", "xhap.config_link", "xhap.config", "xhap.io",
     "xhap.resources", "xhap.compute", "xhap.executor", "xhap.outputs", "xhap.plotting",
     "xhap.metrics", "xhap.score_cache", "xhap.plugins", "xhap.handover"),
    ("xhap.traces",), ("xhap.windows", "xhap.features"), ("xhap.datasets",),
    ("xhap.estimators",), ("xhap.training", "xhap.evaluation"), ("xhap.restoration",),
    ("xhap.link", "xhap.coverage"), ("xhap.codec",), ("xhap.realtime",), ("xhap.loop",),
    ("xhap.report",),
    ("xhap.experiments",), ("xhap.reproduce",), ("xhap.cli", "xhap.__main__", "xhap.api"),
]


def _layer(module: str) -> int:
    best = None
    for i, group in enumerate(LAYERS):
        for pre in group:
            hit = module == pre or (pre != "xhap" and module.startswith(pre + "."))
            if hit and (best is None or len(pre) > best[1]):
                best = (i, len(pre))
    assert best is not None, f"{module} is in no layer of tests/test_architecture.py"
    return best[0]


def _graph():
    paths = {_module_name(p): p for p in SRC.rglob("*.py")}
    return {n: _imports(p, n, set(paths)) for n, p in paths.items()}


def test_imports_go_down_the_layers_at_every_level():
    up = []
    for n, (top, local) in _graph().items():
        up += [f"{n} imports {t} (module level)" for t in top if _layer(t) > _layer(n)]
        up += [f"{n}.{f} imports {t} (line {ln})" for f, t, ln in local
               if _layer(t) > _layer(n)]
    assert not up, "upward imports:\n" + "\n".join(up)


def test_no_import_cycle_inside_the_package():
    """No cycle among all imports, module level and function level alike (a cycle closed
    inside a function is still a cycle: the two modules cannot be understood apart)."""
    full = {n: top | {t for _, t, _ in local} for n, (top, local) in _graph().items()}
    state: dict = {}

    def visit(n, stack):
        state[n] = "open"
        for m in sorted(full[n]):
            if state.get(m) == "open":
                cycle = stack[stack.index(m):] + [m]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m, stack + [m])
        state[n] = "done"

    for n in sorted(full):
        if n not in state:
            visit(n, [n])
    assert "xhap.estimators.registry" not in full["xhap.config"]
    assert "xhap.config" not in full["xhap.windows"]


def test_function_level_imports_are_counted():
    """Function-level imports of the package's own modules are for import cost (torch,
    scipy, matplotlib behind a command that may not need them); the count is kept in sight
    so that a new one is a decision, not a habit (raise LIMIT in the same commit)."""
    LIMIT = 149   # +5: the hand-over (export, teleop, fixed receivers), the selection verdict
    n = sum(len(local) for _, local in _graph().values())
    assert n <= LIMIT, f"{n} function-level imports of package modules (limit {LIMIT})"


def test_modules_and_functions_stay_small():
    for p in SRC.rglob("*.py"):
        text = p.read_text()
        assert text.count("\n") <= 400, f"{p.relative_to(SRC)}: over 400 lines"
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                assert n <= 120, f"{p.relative_to(SRC)}:{node.name} is {n} lines"


@pytest.mark.slow
def test_experiment_list_is_consistent(tmp_path):
    """Names and keys are unique, and ``reproduce`` with only coverage runs what coverage
    needs first: each experiment's run replaced by a stub that records its key and what it
    was handed (no computation)."""
    import dataclasses
    from dataclasses import dataclass
    from typing import ClassVar

    from xhap.config import Config
    from xhap.experiments import EXPERIMENTS, Table
    from xhap.reproduce import run_all

    assert len({e.name for e in EXPERIMENTS}) == len(EXPERIMENTS)
    assert len({e.key for e in EXPERIMENTS}) == len(EXPERIMENTS)
    ran = []

    @dataclass(frozen=True)
    class Stub:
        key: ClassVar[str] = "stub"
        title: ClassVar[str] = "Stub"
        what: str = ""

        def to_json(self):
            return {"stub": self.what}

        def table(self):
            return Table(f"stub_{self.what}", ("what",), ((self.what,),))

        def figures(self, out):
            return []

        def section(self, ctx):
            return f"<h2>{self.what}</h2>"

    def stub(key):
        def run(rt, executor=None, done=None):
            ran.append((key, sorted(done)))
            return Stub(key)
        return run

    saved = list(EXPERIMENTS)
    try:
        EXPERIMENTS[:] = [dataclasses.replace(e, run=stub(e.key)) for e in saved]
        res = run_all(Config(), tmp_path / "out", quick=True, only={"coverage"},
                      progress=lambda m: None)
    finally:
        EXPERIMENTS[:] = saved
    assert ran == [("min_snr", []), ("coverage", ["min_snr"])]
    assert res["min_snr"] == {"stub": "min_snr"} and res["coverage"] == {"stub": "coverage"}
    assert not any(k in res for k in ("data", "model_table", "mcs", "capacity"))
