"""The public surface of ``viscert``: every name resolves to its home module's object, and
``import viscert`` stays cheap (no solver, plotting or integrator library at import)."""

from __future__ import annotations

import ast
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
import viscert

#: Libraries that must not be imported by ``import viscert`` (each costs 0.4-3 s).
HEAVY = ("scipy", "cvxpy", "casadi", "matplotlib")
INIT = Path(__file__).resolve().parents[1] / "verify" / "__init__.py"


def _fresh_modules(code: str) -> set[str]:
    """Top-level names of the modules loaded by ``code`` in a new interpreter."""
    listing = "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    probe = f"{code}\nimport json, sys\n{listing}"
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120
    )
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("name", viscert.__all__)
def test_every_public_name_is_its_home_modules_object(name: str) -> None:
    home = viscert._HOME[name]
    assert home.startswith("viscert.")
    assert getattr(viscert, name) is getattr(importlib.import_module(home), name)


def test_all_and_the_home_table_list_the_same_names_once() -> None:
    assert len(viscert.__all__) == len(set(viscert.__all__))
    assert set(viscert.__all__) == set(viscert._HOME)
    assert set(viscert.__all__) <= set(dir(viscert))


def test_type_checking_imports_match_the_home_table() -> None:
    """The eager imports under TYPE_CHECKING (for type checkers) name the same homes."""
    tree = ast.parse(INIT.read_text(encoding="utf-8"))
    guarded = next(n for n in tree.body if isinstance(n, ast.If))
    assert ast.unparse(guarded.test) == "TYPE_CHECKING"
    eager = {
        alias.name: node.module
        for node in guarded.body
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }
    assert eager == viscert._HOME


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'certfy'"):
        _ = viscert.certfy  # type: ignore[attr-defined]


def test_import_viscert_loads_no_heavy_library() -> None:
    loaded = _fresh_modules("import viscert")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)
    # The probe can see them: the same check after using the surface finds the integrator.
    used = _fresh_modules("import viscert\nviscert.tune_mission")
    assert "scipy" in used


def test_cli_parser_and_method_registry_load_no_heavy_library() -> None:
    """``viscert --help`` builds every subcommand's parser; none needs a heavy library."""
    loaded = _fresh_modules(
        "import viscert.cli.main as m\nm.build_parser()\nimport viscert.invariance.methods"
    )
    assert not loaded & {*HEAVY, "sympy"}, loaded & {*HEAVY, "sympy"}


def test_the_certifier_loads_neither_scipy_nor_casadi_until_needed() -> None:
    """scipy comes with the counterexample simulator, CasADi with FaceModel.casadi_parts."""
    loaded = _fresh_modules("import viscert.invariance.certify")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)
    used = _fresh_modules(
        "from viscert.models.numeric import face_models\n"
        "from viscert.models.parameters import LawKind\n"
        "face_models(LawKind.LOS)[0].casadi_parts"
    )
    assert "casadi" in used


def test_readme_python_api_example_runs(capsys: pytest.CaptureFixture[str]) -> None:
    """The README's example is executed as written (it asserts its own verdict)."""
    readme = (INIT.parents[1] / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Python API", 1)[1].split("\n## ", 1)[0]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "README.md", "exec"), {})
    assert json.loads(capsys.readouterr().out)["schema_version"] == 1
