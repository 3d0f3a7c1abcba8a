"""The direction of the house: every floor looks down, and no import circle exists.

Walks the AST of every module in ``src/uvms`` and counts every import
statement (module level and inside functions; ``if TYPE_CHECKING:`` blocks
aside). ``from pkg import name`` counts as importing ``pkg.name`` when that is
a module, else ``pkg``. A package's ``__init__`` importing its own
submodules (re-exports) is not an edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC / "uvms"

#: the stages and the plant stand under these (old and new names of the upper floors)
ABOVE_STAGES = (
    "uvms.sim", "uvms.scenarios", "uvms.studies", "uvms.runs", "uvms.cli", "uvms.commands",
    "uvms.sweep", "uvms.tuning", "uvms.runner", "uvms.rundir", "uvms.api", "uvms.analysis",
    "uvms.stability", "uvms.viz", "uvms.plotting",
)  # fmt: skip
STAGES = ("uvms.control", "uvms.sensing", "uvms.actuation", "uvms.model")


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES.get(name, Path()).name == "__init__.py"


def _type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(name: str, path: Path) -> set[str]:
    """The uvms modules that module ``name`` imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if _is_package(name) else name.rpartition(".")[0]
    found: set[str] = set()

    def resolve(mod: str) -> str | None:
        while mod and mod not in MODULES:
            mod = mod.rpartition(".")[0]
        return mod or None

    def visit(node):
        if isinstance(node, ast.If) and _type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "uvms":
                    found.add(resolve(alias.name))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] == "uvms":
                for alias in node.names:
                    sub = f"{mod}.{alias.name}"
                    found.add(sub if sub in MODULES else resolve(mod))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    found.discard(None)
    found.discard(name)
    if _is_package(name):  # an __init__ re-exporting its own submodules
        found = {m for m in found if not m.startswith(name + ".")}
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _under(mod: str, prefixes) -> bool:
    return any(mod == p or mod.startswith(p + ".") for p in prefixes)


def _circles() -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(GRAPH.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    import sys

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(GRAPH):
        if v not in index:
            strong(v)
    return out


def test_the_walk_sees_imports():
    # the walk must find what is plainly there, or the tests below cannot fail
    assert "uvms.framework.stages" in GRAPH["uvms.control.base"]
    assert "uvms.control.dtde" in GRAPH["uvms.sim.compiled"]
    assert "uvms.framework.forms" in GRAPH["uvms.control.tdc"]


def test_stages_do_not_look_up():
    bad = sorted(
        f"{mod} imports {dep}"
        for mod, deps in GRAPH.items()
        if _under(mod, STAGES)
        for dep in deps
        if _under(dep, ABOVE_STAGES)
    )
    assert not bad, "a stage or the plant imports a floor above it:\n" + "\n".join(bad)


def test_framework_stands_under_the_stages():
    bad = sorted(
        f"{mod} imports {dep}"
        for mod, deps in GRAPH.items()
        if _under(mod, ("uvms.framework",))
        for dep in deps
        if _under(dep, STAGES[:3] + ABOVE_STAGES)
    )
    assert not bad, "the framework floor imports a stage or a floor above:\n" + "\n".join(bad)


#: files the "core" helper owns on this branch; circles elsewhere are the upper floors'
LOWER_FLOORS = ("uvms.framework", "uvms.errors", "uvms._checks", *STAGES, "uvms.sim",
                "uvms.scenarios")  # fmt: skip


def test_no_circle_through_the_lower_floors():
    circles = [c for c in _circles() if any(_under(m, LOWER_FLOORS) for m in c)]
    assert not circles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in circles)


def test_no_import_circle():
    circles = _circles()
    assert not circles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in circles)


def test_old_import_paths_keep_working():
    import uvms.control
    import uvms.model
    import uvms.scenarios.schema as schema
    import uvms.sim
    from uvms.control.stages import FirstOrderFilter
    from uvms.sim.simulator import simulate

    assert uvms.control.DTDE.__module__ == "uvms.control.dtde"
    assert schema.DTDEConfig is uvms.control.DTDEConfig
    assert uvms.sim.simulate is simulate
    assert callable(uvms.model.load) and uvms.model.UVMS.__name__ == "UVMS"
    assert FirstOrderFilter.__module__ == "uvms.actuation.filters"
