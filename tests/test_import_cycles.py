"""No import cycles among cnmpc's modules, counting imports inside functions too.

A cycle works only as long as one side imports lazily or late; it also means neither module can
be understood (or tested) without the other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import cnmpc

SRC = Path(cnmpc.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The cnmpc modules that module ``name`` imports (``from pkg import sub`` → ``pkg.sub``)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    typing_only = {id(n) for block in _type_checking_blocks(tree) for n in ast.walk(block)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for a in node.names:
                sub = f"{base}.{a.name}"
                found.add(sub if sub in known else base)
    return {m for m in found if m in known and m != name}


def _type_checking_blocks(tree: ast.Module) -> list[ast.stmt]:
    """The statements under ``if TYPE_CHECKING:``: imports for annotations only, which are
    never executed, so they are no dependency at run time (a lower layer may name a type of a
    higher one in its annotations)."""
    out: list[ast.stmt] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
            if name == "TYPE_CHECKING":
                out.extend(node.body)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(name, path, set(mods)) for name, path in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected component with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_the_import_parser_sees_function_level_and_submodule_imports() -> None:
    graph = _graph()
    # ``from cnmpc.robot import transforms as tf`` names the submodule, not the package.
    assert "cnmpc.robot.transforms" in graph["cnmpc.robot.model"]
    # RobotModel.from_dh imports the DH helpers inside the method.
    assert "cnmpc.robot.dh" in graph["cnmpc.robot.model"]


def test_no_import_cycles() -> None:
    assert _cycles(_graph()) == []


def test_imports_for_annotations_only_are_left_out(tmp_path) -> None:
    """An ``if TYPE_CHECKING:`` import is no edge; the same import outside it is one."""
    mod = tmp_path / "m.py"
    mod.write_text(
        "from typing import TYPE_CHECKING\n"
        "import cnmpc.robot.dh\n"
        "if TYPE_CHECKING:\n"
        "    from cnmpc.robot.model import RobotModel\n"
    )
    known = {"cnmpc.robot.dh", "cnmpc.robot.model", "x.m"}
    assert _imports("x.m", mod, known) == {"cnmpc.robot.dh"}
