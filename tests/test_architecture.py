"""The shape of the house: data flows one way between the subpackages, no import cycles,
libsumo in one module, small modules with a docstring each."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "rhcsumo"
# A subpackage may import at module level only from subpackages of a lower rank (lazy imports
# inside functions are for optional heavy dependencies and are not ranked).
RANK = {
    "errors": 0,
    "files": 1,  # writing results; its errors name the key (rhcsumo.errors)
    "config": 1,
    "sim": 2,  # SUMO's files, states and installation, which the network tools use too
    "network": 3,
    "demand": 4,
    "output": 5,
    "control": 6,
    "report": 7,
    "experiment": 8,
    "replay": 8,  # the trace replay: a second plant beside experiment (SUMO runs)
    "cli": 9,
    "cli_plant": 8.5,  # the plant's commands (build-network, calibrate), which cli imports
    "validate": 9,  # the validate command (cli imports it in its handler)
    "__main__": 10,
}
MAX_LINES = 450  # "about 400"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _top_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rhcsumo"):
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return found


MODULES = _modules()


def _subpackage(module: str) -> str:
    return module.split(".")[1] if "." in module else "(root)"


def test_every_subpackage_has_a_rank():
    assert {_subpackage(m) for m in MODULES if m != "rhcsumo"} <= set(RANK)


@pytest.mark.parametrize("module", [m for m in MODULES if m != "rhcsumo"])
def test_imports_flow_one_way(module: str):
    mine = RANK[_subpackage(module)]
    for target in _top_level_imports(MODULES[module]):
        sub = _subpackage(target)
        if sub != _subpackage(module) and target in MODULES:
            assert RANK[sub] < mine, f"{module} imports {target} ({sub} is downstream of it)"


def test_no_import_cycles():
    graph = {
        m: {t for t in _top_level_imports(p) if t in MODULES and t != m} for m, p in MODULES.items()
    }
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(nxt) :]))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for module in graph:
        if module not in state:
            visit(module)


def test_libsumo_is_imported_in_the_adapter_only():
    users = set()
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            if any(n.split(".")[0] in ("libsumo", "traci") for n in names):
                users.add(module)
    assert users == {"rhcsumo.sim.adapter"}


@pytest.mark.parametrize("module", list(MODULES))
def test_modules_are_small_and_say_what_they_are(module: str):
    text = MODULES[module].read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_LINES, f"{module} has {len(text.splitlines())} lines"
    if module != "rhcsumo.__main__":
        assert ast.get_docstring(ast.parse(text)), f"{module} has no docstring"


def test_tests_mirror_the_package():
    tests = Path(__file__).resolve().parent
    for sub in {_subpackage(m) for m in MODULES if m.count(".") >= 2}:
        assert (tests / sub).is_dir(), f"tests/{sub}/ is missing"
