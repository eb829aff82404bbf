"""The layout tells the architecture: rooms, no import circles, one import package.

Every module under verify/ and models/ is parsed with ``ast`` (nothing is imported), its
imports resolved to ``viscert.*`` module names (relative imports included), and checked:

(a) no circle among module-level imports (those that run when the module is imported;
    ``if TYPE_CHECKING:`` blocks excluded);
(b) rooms, over every import (module level, function level, TYPE_CHECKING):
    arithmetic, invariance, gains, mission, reachability, convoy never import viscert.report or
    viscert.cli; report and sweep never import viscert.cli; viscert.models imports nothing
    of viscert outside itself; argparse is imported only under verify/cli;
(c) no source, test, benchmark or notebook imports the top-level names ``models``/``verify``;
(d) pyproject's package list is the set of folders with __init__.py (as viscert names).
"""

from __future__ import annotations

import ast
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Source folder -> the package name it is installed as (pyproject's package-dir).
SOURCE_ROOTS = {"verify": "viscert", "models": "viscert.models"}
#: Rooms that prove things: they never import the report or the CLI.
PROOF_ROOMS = ("arithmetic", "invariance", "gains", "mission", "reachability", "convoy")


@dataclass(frozen=True)
class Import:
    """One import statement's target module, where it stands in its file."""

    target: str
    line: int
    module_level: bool  # runs when the importing module is imported
    type_only: bool  # inside ``if TYPE_CHECKING:``


def module_name(path: Path) -> str:
    """The viscert name of a source file (verify/a/b.py -> viscert.a.b)."""
    rel = path.relative_to(ROOT)
    parts = [SOURCE_ROOTS[rel.parts[0]], *rel.parts[1:]]
    parts[-1] = parts[-1].removesuffix(".py")
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_files() -> list[Path]:
    return sorted(p for root in SOURCE_ROOTS for p in (ROOT / root).rglob("*.py"))


MODULES: dict[str, Path] = {module_name(p): p for p in source_files()}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _targets(node: ast.Import | ast.ImportFrom, name: str, is_package: bool) -> list[str]:
    """Module names an import statement loads (``from p import m`` loads p.m if m is one)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.level:  # relative: resolve against the importing module's package
        package = name if is_package else name.rpartition(".")[0]
        base = package.split(".")
        if node.level > 1:
            base = base[: len(base) - (node.level - 1)]
        module = ".".join(base + ([node.module] if node.module else []))
    else:
        module = node.module or ""
    subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in MODULES]
    return [module, *subs] if module else subs


def imports_of(path: Path, name: str | None = None) -> list[Import]:
    """Every import in ``path``, flagged module-level / TYPE_CHECKING-only."""
    name = name if name is not None else path.stem
    is_package = path.name == "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[Import] = []

    def walk(nodes: list[ast.stmt], module_level: bool, type_only: bool) -> None:
        for node in nodes:
            if isinstance(node, ast.Import | ast.ImportFrom):
                for target in _targets(node, name, is_package):
                    found.append(Import(target, node.lineno, module_level, type_only))
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                walk(node.body, False, type_only)
            elif isinstance(node, ast.If) and _is_type_checking(node.test):
                walk(node.body, module_level, True)
                walk(node.orelse, module_level, type_only)
            else:  # class bodies, if/try/with/for/match blocks: the level of their parent
                for child in ast.iter_child_nodes(node):
                    if isinstance(child, ast.stmt):
                        walk([child], module_level, type_only)
                    elif isinstance(child, ast.ExceptHandler | ast.match_case):
                        walk(child.body, module_level, type_only)

    walk(tree.body, True, False)
    return found


IMPORTS: dict[str, list[Import]] = {m: imports_of(p, m) for m, p in MODULES.items()}


def _inside(target: str, package: str) -> bool:
    return target == package or target.startswith(package + ".")


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` as [a, b, ..., a], or None (iterative DFS)."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    for start in sorted(graph):
        if state.get(start):
            continue
        path, stack = [start], [iter(sorted(graph[start]))]
        state[start] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph.get(nxt, ()))))
    return None


def runtime_graph() -> dict[str, set[str]]:
    return {
        m: {i.target for i in imps if i.module_level and not i.type_only and i.target in MODULES}
        - {m}
        for m, imps in IMPORTS.items()
    }


def test_the_walk_sees_the_whole_tree() -> None:
    """A guard for the checks below: they look at every module and at function imports."""
    assert {"viscert", "viscert.models", "viscert.cli.main", "viscert.invariance.sos"} <= set(
        MODULES
    )
    certify_imports = IMPORTS["viscert.cli.certify"]
    assert any(not i.module_level for i in certify_imports)
    assert any(i.target == "viscert.invariance.certify" for i in certify_imports)


def test_find_cycle_reports_a_circle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_relative_imports_are_resolved() -> None:
    pkg = ROOT / "verify" / "invariance" / "sos" / "__init__.py"
    node = ast.parse("from . import exact\nfrom ..certificate import Verdict").body
    assert isinstance(node[0], ast.ImportFrom) and isinstance(node[1], ast.ImportFrom)
    name = module_name(pkg)
    assert _targets(node[0], name, True) == [
        "viscert.invariance.sos",
        "viscert.invariance.sos.exact",
    ]
    assert _targets(node[1], name, True) == ["viscert.invariance.certificate"]
    assert _targets(node[1], "viscert.invariance.sos.exact", False) == [
        "viscert.invariance.certificate"
    ]


def test_no_import_circle_among_module_level_imports() -> None:
    cycle = find_cycle(runtime_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


def _room_violations() -> list[str]:
    bad = []
    for m, imps in IMPORTS.items():
        for i in imps:
            where = f"{MODULES[m].relative_to(ROOT)}:{i.line} imports {i.target}"
            room = m.split(".")[1] if m.count(".") >= 1 else ""
            if room in PROOF_ROOMS and (
                _inside(i.target, "viscert.report") or _inside(i.target, "viscert.cli")
            ):
                bad.append(f"proof room {room}: {where}")
            if room in ("report", "sweep") and _inside(i.target, "viscert.cli"):
                bad.append(f"{room}: {where}")
            if (
                room == "models"
                and _inside(i.target, "viscert")
                and not _inside(i.target, "viscert.models")
            ):
                bad.append(f"models: {where}")
            if _inside(i.target, "argparse") and room != "cli":
                bad.append(f"argparse outside cli: {where}")
    return bad


def test_rooms() -> None:
    bad = _room_violations()
    assert not bad, "\n".join(bad)


def _python_sources() -> list[tuple[str, str]]:
    """(label, code) of every source, test, benchmark file and notebook code cell."""
    out = [
        (str(p.relative_to(ROOT)), p.read_text(encoding="utf-8"))
        for folder in ("verify", "models", "tests")
        for p in sorted((ROOT / folder).rglob("*.py"))
    ]
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(nb.read_text(encoding="utf-8"))["cells"]
        for k, cell in enumerate(cells):
            if cell["cell_type"] == "code":
                lines = "".join(cell["source"]).splitlines()
                code = "\n".join(ln for ln in lines if not ln.lstrip().startswith(("%", "!")))
                out.append((f"{nb.relative_to(ROOT)} cell {k}", code))
    return out


def test_sources_tests_and_notebooks_are_all_seen() -> None:
    labels = [label for label, _ in _python_sources()]
    assert any(label.startswith("notebooks/") for label in labels)
    assert any(label.startswith("tests/bench/") for label in labels)


def _is_import_module_call(node: ast.AST) -> bool:
    """``importlib.import_module("a.b")`` or ``import_module("a.b")`` with a literal name."""
    if not isinstance(node, ast.Call) or not node.args:
        return False
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    first = node.args[0]
    return (
        name == "import_module" and isinstance(first, ast.Constant) and isinstance(first.value, str)
    )


def test_import_module_calls_are_seen() -> None:
    tree = ast.parse("import importlib\nimportlib.import_module('models.parameters')")
    assert sum(_is_import_module_call(n) for n in ast.walk(tree)) == 1


@pytest.mark.parametrize("label,code", _python_sources(), ids=lambda v: str(v)[:60])
def test_nothing_imports_the_top_level_source_folders(label: str, code: str) -> None:
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names = [node.module or ""]
        elif _is_import_module_call(node):  # importlib.import_module("...") by name
            names = [node.args[0].value]  # type: ignore[attr-defined]
        else:
            continue
        for n in names:
            line = getattr(node, "lineno", 0)
            assert n.split(".")[0] not in SOURCE_ROOTS, f"{label}:{line} imports {n}"


def test_pyproject_packages_are_the_folders_with_init() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    setuptools = config["tool"]["setuptools"]
    assert setuptools["package-dir"] == SOURCE_ROOTS_AS_PACKAGE_DIR
    folders = {module_name(p) for root in SOURCE_ROOTS for p in (ROOT / root).rglob("__init__.py")}
    assert set(setuptools["packages"]) == folders
    assert len(setuptools["packages"]) == len(folders)


#: pyproject's package-dir: the inverse of SOURCE_ROOTS.
SOURCE_ROOTS_AS_PACKAGE_DIR = {package: folder for folder, package in SOURCE_ROOTS.items()}
