"""The package's layout: floors that import only downwards, no import cycle, module sizes, the public API.

Imports are read with the standard library's ast module from the source files (every ``import`` and
``from ... import`` statement, at module level or inside functions, except those under ``if TYPE_CHECKING:``,
which never run), so a lazy import inside a function counts as much as one at the top.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
ROOTS = {"boompump": REPO / "boompump", "boompump.pump": REPO / "pump", "boompump.controllers": REPO / "controllers",
         "boompump.models": REPO / "models"}

# Floors, lowest first: a module may import its own floor's and the lower floors' modules, never a higher one.
FLOORS = [
    ("foundation", ["boompump._version", "boompump.errors", "boompump.io", "boompump.progress", "boompump.tables",
                    "boompump.figures", "boompump.models", "boompump.fatigue", "boompump.jit"]),
    ("subsystems", ["boompump.pump", "boompump.boom"]),
    ("coupling", ["boompump.coupling"]),
    ("controllers", ["boompump.controllers"]),
    ("co-simulation", ["boompump.cosim"]),
    ("studies and output", ["boompump.studies", "boompump.render", "boompump.envs", "boompump.motion"]),
    ("command line and API", ["boompump.cli", "boompump.api", "boompump.__main__", "boompump"]),
]
# Subsystems on one floor that must not see each other.
APART = [("boompump.pump", "boompump.boom")]
MAX_LINES = 450
LONGER = {  # module -> why it may be longer (listed in the README too)
    "boompump.pump.model": "advance_kernel is one straight-line numba kernel (~360 lines, no helper calls, so its "
                           "pure-Python fallback stays fast); tests/test_kernels.py pins it to this module, and Pump, "
                           "which calls it and is imported from here, cannot move out without an import cycle",
}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, root in ROOTS.items():
        for f in root.rglob("*.py"):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg] + parts)] = f
    return out


MODULES = _modules()


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(name: str, path: Path) -> set[str]:
    """The boompump modules that ``name`` imports (resolved to modules of this tree)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _is_type_checking(node):
            skip.update(id(n) for b in node.body for n in ast.walk(b))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            targets = [f"{base}.{a.name}" for a in node.names]
            if not all(t in MODULES for t in targets):  # names from a module, not submodules of a package
                targets.append(base)
        for t in targets:
            while t and t not in MODULES:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _floor(module: str) -> tuple[int, str]:
    best = None
    for i, (_, prefixes) in enumerate(FLOORS):
        for p in prefixes:
            if module == p or module.startswith(p + "."):
                if best is None or len(p) > len(best[1]):
                    best = (i, p)
    assert best is not None, f"{module} is on no floor: add it to FLOORS"
    return best


def test_every_module_is_on_a_floor_and_imports_only_downwards():
    bad = []
    for module, deps in GRAPH.items():
        floor, _ = _floor(module)
        for dep in deps:
            dep_floor, _ = _floor(dep)
            if dep_floor > floor:
                bad.append(f"{module} ({FLOORS[floor][0]}) imports {dep} ({FLOORS[dep_floor][0]})")
    assert not bad, "\n".join(bad)


def test_pump_and_boom_know_nothing_of_each_other():
    bad = [f"{m} imports {d}" for a, b in APART for m, deps in GRAPH.items() for d in deps
           if (m.startswith(a) and d.startswith(b)) or (m.startswith(b) and d.startswith(a))]
    assert not bad, "\n".join(bad)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """An import cycle of ``graph`` (module -> the modules it imports), or None. A package importing its own
    submodules (and a submodule its package) is not a cycle: that is how a package's ``__init__`` re-exports."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def related(a: str, b: str) -> bool:
        return a.startswith(b + ".") or b.startswith(a + ".")

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if related(m, d):
                continue
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state:
                cycle = visit(d)
                if cycle:
                    return cycle
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            cycle = visit(m)
            if cycle:
                return cycle
    return None


def test_no_import_cycle():
    cycle = find_cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_checks_can_fail():
    """The graph reader sees lazy imports and relative imports, and the cycle finder finds a planted cycle."""
    src = "def f():\n    from boompump.cosim.simulation import CoSimulation\nfrom .physics import BoomPhysics\n"
    tmp = REPO / "tests" / "_layout_probe.py"
    tmp.write_text(src, encoding="utf-8")
    try:
        deps = _imports("boompump.boom.probe", tmp)
    finally:
        tmp.unlink()
    assert deps == {"boompump.cosim.simulation", "boompump.boom.physics"}
    assert _floor("boompump.cosim.simulation")[0] > _floor("boompump.boom.physics")[0]
    planted = dict(GRAPH, **{"boompump.boom.physics": GRAPH["boompump.boom.physics"] | {"boompump.boom.modal"}})
    assert find_cycle(planted) is not None  # modal imports physics
    assert find_cycle({"a": {"a.b"}, "a.b": {"a"}}) is None


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_size_and_docstring(module):
    path = MODULES[module]
    text = path.read_text(encoding="utf-8")
    n = text.count("\n")
    assert n <= MAX_LINES or module in LONGER, f"{module}: {n} lines (at most {MAX_LINES}, or say why in LONGER)"
    doc = ast.get_docstring(ast.parse(text))
    assert doc and len(doc) > 40, f"{module}: opens with no docstring saying what it owns"


def test_public_api():
    import inspect

    import boompump

    for name in boompump.__all__:
        obj = getattr(boompump, name)
        doc = inspect.getdoc(obj)
        assert doc and len(doc) > 40, f"boompump.{name}: no docstring"
        if inspect.isfunction(obj):
            sig = inspect.signature(obj)
            assert sig.return_annotation is not inspect.Signature.empty, f"boompump.{name}: no return type"
            for p in sig.parameters.values():
                assert p.annotation is not inspect.Parameter.empty or p.kind is p.VAR_KEYWORD, \
                    f"boompump.{name}({p.name}): no type hint"
    assert (REPO / "boompump" / "py.typed").exists()
    text = __import__("pydoc").render_doc(boompump, renderer=__import__("pydoc").plaintext)
    for name in ("simulate", "open_results", "sweep", "render", "modes", "load_boom", "linearize", "BoomPhysics"):
        assert name in text
