"""Option strings are StrEnums: the strings of the API, CLI and JSON stay byte-identical, and
every if/elif chain over a member ends in ``else: raise``."""

from __future__ import annotations

import ast
import enum
import json
from pathlib import Path

import pytest
from viscert.invariance.branch_and_bound import UnresolvedReason
from viscert.invariance.methods import MethodName
from viscert.invariance.sos.putinar import SosMode
from viscert.mission.leader_tube import SpanKind
from viscert.mission.turns import OffsetSource

ROOT = Path(__file__).resolve().parents[1]
#: The strings as users, scripts and stored JSON know them (the contract the enums keep).
SPELLINGS: dict[type[enum.StrEnum], tuple[str, ...]] = {
    MethodName: ("auto", "sampling", "interval", "sos"),
    SosMode: ("margin", "least_k1", "best"),
    SpanKind: ("field", "point turn", "arc"),
    OffsetSource: (
        "assumed (--follower-offset)",
        "assumed (map)",
        "proved (reachability)",
        "anywhere in the cell (w/2)",
    ),
    UnresolvedReason: ("budget", "min_width", "singular", "arb"),
}


@pytest.mark.parametrize("kind", list(SPELLINGS), ids=lambda k: k.__name__)
def test_members_spell_the_documented_strings(kind: type[enum.StrEnum]) -> None:
    assert tuple(m.value for m in kind) == SPELLINGS[kind]
    for member in kind:
        assert member == member.value and kind(member.value) is member
        assert str(member) == f"{member}" == member.value
        assert json.dumps({"k": member}) == json.dumps({"k": member.value})


def _members(kinds: list[type[enum.StrEnum]]) -> set[str]:
    return {f"{k.__name__}.{m.name}" for k in kinds for m in k}


def _chains(tree: ast.AST) -> list[ast.If]:
    """The first ``if`` of every if/elif chain with at least one elif."""
    inner = {
        id(n.orelse[0])
        for n in ast.walk(tree)
        if isinstance(n, ast.If) and len(n.orelse) == 1 and isinstance(n.orelse[0], ast.If)
    }
    return [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.If)
        and id(n) not in inner
        and len(n.orelse) == 1
        and isinstance(n.orelse[0], ast.If)
    ]


def _over_members(chain: ast.If, names: set[str]) -> bool:
    node: ast.stmt | None = chain
    while isinstance(node, ast.If):
        tested = {ast.unparse(a) for a in ast.walk(node.test) if isinstance(a, ast.Attribute)}
        if tested & names:
            return True
        node = node.orelse[0] if len(node.orelse) == 1 else None
    return False


def _ends_in_raise(chain: ast.If) -> bool:
    node: ast.If = chain
    while len(node.orelse) == 1 and isinstance(node.orelse[0], ast.If):
        node = node.orelse[0]
    return bool(node.orelse) and isinstance(node.orelse[-1], ast.Raise)


def test_every_if_elif_chain_over_an_option_enum_ends_in_raise() -> None:
    names = _members(list(SPELLINGS))
    checked, bad = 0, []
    for path in sorted((ROOT / "verify").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for chain in _chains(tree):
            if _over_members(chain, names):
                checked += 1
                if not _ends_in_raise(chain):
                    bad.append(f"{path.relative_to(ROOT)}:{chain.lineno}")
    assert checked >= 3  # the SOS mode chains of putinar.solve and sos_search
    assert not bad, "if/elif without else: raise at " + ", ".join(bad)


def test_the_chain_check_finds_a_chain_without_raise() -> None:
    code = "if m == SosMode.BEST:\n    a = 1\nelif m == SosMode.MARGIN:\n    a = 2\n"
    (chain,) = _chains(ast.parse(code))
    assert _over_members(chain, _members([SosMode])) and not _ends_in_raise(chain)
    fixed = code + "else:\n    raise ValueError(m)\n"
    assert _ends_in_raise(_chains(ast.parse(fixed))[0])
