"""Mission verdicts that mean one thing: CERTIFIED only when every proof holds, the
whole-mission tube proof included; the README's check-mission example certifies.

The Z-shaped corridor (three cells, a right then a left turn) is the issue's case: every
cell is certified and every R_L lies in the trailer model's interval, but the tubes cannot
prove the follower's wall clearance, so the plan must be UNKNOWN (exit 3), not CERTIFIED.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from viscert.cli.main import main
from viscert.gains.tuning import LIMIT_MARGIN
from viscert.invariance.certificate import Verdict
from viscert.mission.clearance import ClearanceProof
from viscert.mission.plan import ASSUMED, NOT_REQUIRED
from viscert.mission.tune import check_mission
from viscert.models.map_format import default_map
from viscert.models.parameters import Gains

README = Path(__file__).resolve().parents[1] / "README.md"
#: Statuses that do not stand in the way of CERTIFIED.
HOLDING = {Verdict.CERTIFIED.value, ASSUMED, NOT_REQUIRED}
#: The README prints the tuned values to 4 significant digits.
README_RTOL = 5e-4

Z_MAP = """\
name = "Z-corridor"

[workspace]
x_min_m = 0.0
x_max_m = 24.0
y_min_m = -12.0
y_max_m = 3.0

[[cells]]
name = "hall"
x_min_m = 0.0
x_max_m = 12.0
y_min_m = 0.0
y_max_m = 3.0

[[cells]]
name = "shaft"       # down: a right turn at x = 12 m
x_min_m = 12.0
x_max_m = 15.0
y_min_m = -9.0
y_max_m = 3.0

[[cells]]
name = "exit"        # east again: a left turn at y = -9 m
x_min_m = 12.0
x_max_m = 24.0
y_min_m = -12.0
y_max_m = -9.0

[plan]
sequence = ["hall", "shaft", "exit"]
goal_side = "east"
goal_stop_m = 1.0
u_L_mps = 0.3
k_L_per_s = 1.0

[start.leader]
x_m = 4.0
y_m = 1.3
theta_deg = 0.0

[start.follower]
x_m = 0.75
y_m = 0.7
theta_deg = 10.0

[robot]
r_0_m = 0.2

[sensor]
alpha_deg = 30.0
L_s_m = 4.0

[formation]
r_d_m = 1.5

[leader]
u_LM_mps = 0.5
w_LM_radps = 0.3
forward_only = true

[follower]
law = "los"
k1_per_s = 1.0
k2_per_s = 2.0
u_FM_mps = 3.0
w_FM_radps = 3.0
"""


def readme_check_mission() -> tuple[float, float, list[float]]:
    """(k1, k2, R_L) of the README's ``viscert check-mission`` example."""
    text = README.read_text(encoding="utf-8")
    match = re.search(
        r"viscert check-mission \[--map FILE\] --k1 (\S+) --k2 (\S+) --R-L ((?:[\d.]+ ?)+)", text
    )
    assert match is not None, "the README lost its check-mission example"
    return float(match[1]), float(match[2]), [float(v) for v in match[3].split()]


def readme_tune() -> tuple[float, float]:
    """(k1, k2) the README says ``viscert tune --u-fm 3 --w-fm 3`` gives."""
    text = README.read_text(encoding="utf-8")
    match = re.search(r"viscert tune --u-fm 3 --w-fm 3 +# k1 = (\S+), k2 = (\S+),", text)
    assert match is not None, "the README lost its tune example"
    return float(match[1]), float(match[2].rstrip(","))


def consistent(data: dict) -> None:
    """The JSON verdict is certified exactly when every proof holds."""
    statuses = {name: p["status"] for name, p in data["proofs"].items()}
    assert set(statuses) >= {"turns", "cells", "actuators", "tubes", "replay"}
    assert (data["verdict"] == "certified") == all(s in HOLDING for s in statuses.values())
    assert (data["verdict"] == "certified") <= (data["clearance_proof"]["verdict"] == "certified")


def test_readme_check_mission_example_certifies() -> None:
    """The README's numbers are what the tuner gives (to print precision) and certify: the
    tuned k1 keeps LIMIT_MARGIN from the speed limit, so rounding cannot refute it."""
    k1, k2, radii = readme_check_mission()
    assert (k1, k2) == readme_tune()
    m = default_map()
    peak = k1 * (m.scenario.sensor.L_s - m.scenario.formation.r_d) + m.scenario.leader.u_LM
    assert m.u_FM is not None and peak <= (1.0 - LIMIT_MARGIN) * m.u_FM * (1 + README_RTOL)
    plan = check_mission(m, gains=Gains(k1, k2), R_L=dict(enumerate(radii)))
    assert plan.verdict is Verdict.CERTIFIED, plan.reason
    assert all(p.status in HOLDING for p in plan.proofs)
    assert all(a.verdict is Verdict.CERTIFIED for a in plan.actuators)


def test_a_failed_tube_proof_makes_the_plan_unknown(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Everything else holds; the tubes fail: exit 3, verdict unknown, the reason names the
    tube proof and what would help, the JSON proofs, the text table and the report say so."""
    import viscert.mission.tune as mission_tune

    failed = ClearanceProof(
        Verdict.UNKNOWN,
        0.7,
        -0.01545,
        0.2,
        -0.1,
        100.0,
        "not proved by the tubes (conservative boxes): follower wall clearance -0.01545 m",
    )
    monkeypatch.setattr(mission_tune, "prove_clearance", lambda *_a: failed)
    k1, k2, radii = readme_check_mission()
    argv = ["check-mission", "--k1", repr(k1), "--k2", repr(k2), "--R-L", *map(repr, radii)]
    code = main([*argv, "--json", "--out", str(tmp_path / "j")])
    data = json.loads(capsys.readouterr().out)
    assert code == 3
    assert data["verdict"] == "unknown"
    assert data["reason"].startswith("whole-mission tube proof failed")
    assert "R_L" in data["reason"] and "finer tube" in data["reason"]
    assert data["proofs"]["tubes"]["status"] == "unknown"
    assert all(p["status"] in HOLDING for n, p in data["proofs"].items() if n != "tubes")
    consistent(data)
    saved = json.loads((tmp_path / "j" / "certified_params.json").read_text(encoding="utf-8"))
    assert saved["verdict"] == "unknown" and saved["proofs"] == data["proofs"]
    code = main([*argv, "--out", str(tmp_path / "t"), "--report", str(tmp_path / "r")])
    text = capsys.readouterr().out
    assert code == 3
    assert re.search(r"^tubes +unknown +not proved by the tubes", text, re.MULTILINE)
    assert "plan: UNKNOWN -- whole-mission tube proof failed" in text
    report = (tmp_path / "r" / "report.md").read_text(encoding="utf-8")
    assert "## Proofs" in report and "| tubes | unknown |" in report


def test_z_corridor_is_certified_with_the_tight_turns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's Z corridor, as a new user runs it: ``tune --map z.toml``.

    With the hand-off lower end of R_L (x_F(E) >= d) the tuner's midpoint radii left the tubes
    unable to prove the follower's wall clearance: the plan was unknown. Issue 14 replaced the
    hand-off by the exact clearance of the swept path: both lower ends drop below the old
    hand-off bound (checked here with the margin itself), the midpoints move inward, and the
    whole-mission tubes now prove the plan. (The unknown path of a failed tube proof is
    test_a_failed_tube_proof_makes_the_plan_unknown.)
    """
    from viscert.mission.turns import corner_geometry
    from viscert.models.map_format import load_map
    from viscert.models.turning import handoff_margin

    path = tmp_path / "z.toml"
    path.write_text(Z_MAP, encoding="utf-8")
    code = main(["tune", "--map", str(path), "--json", "--out", str(tmp_path / "out")])
    data = json.loads(capsys.readouterr().out)
    consistent(data)
    assert len(data["turns"]) == 2 and [t["side"] for t in data["turns"]] == ["right", "left"]
    assert data["limit_margin"] == LIMIT_MARGIN
    cellmap = load_map(str(path))
    for turn in data["turns"]:
        assert turn["min_bound_by"] == "corner"
        geom = corner_geometry(cellmap, turn["index"], turn["follower_offset"])
        assert handoff_margin(geom, turn["R_L_min"]) < 0.0  # F still in cell i at E
        assert turn["R_L_min"] < turn["R_L"] < turn["R_L_max"]
    assert all(p["status"] == "certified" for p in data["proofs"].values())
    assert data["clearance_proof"]["follower_clearance"] > 0.0
    assert code == 0 and data["verdict"] == "certified"


#: A left-turn radius of the Z corridor inside its safe interval ([2.84, 3.81] m) with
#: which the tubes prove the mission (with the tuner's midpoint 3.33 m they cannot).
Z_LEFT_R_L = 3.7
#: The gains and right-turn radius of the Z corridor's check: the tuner's for the built-in map
#: under the Z map's law, the paper's (the README's example is for the default law now).
Z_GAINS = Gains(0.9988, 1.146)
Z_RIGHT_R_L = 3.418


def test_z_corridor_with_another_radius_is_proved(tmp_path: Path) -> None:
    """The hint is actionable: the same gains with another R_L at the left turn certify."""
    from viscert.models.map_format import load_map

    path = tmp_path / "z.toml"
    path.write_text(Z_MAP, encoding="utf-8")
    plan = check_mission(load_map(str(path)), gains=Z_GAINS, R_L={0: Z_RIGHT_R_L, 1: Z_LEFT_R_L})
    assert all(t.safe for t in plan.turns)
    assert plan.clearance is not None and plan.clearance.verdict is Verdict.CERTIFIED
    assert plan.clearance.follower_clearance > 0.0
    assert plan.verdict is Verdict.CERTIFIED, plan.reason
