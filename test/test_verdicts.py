"""Every verdict and status name is written once (model/verdicts.py) and compared by name.

Issue 17/20: the director judged ``"limit cycle"`` while the monitor said ``"limit cycle /
centre"``, so a limit cycle was never judged. These tests fail on that literal.
"""

from __future__ import annotations

import ast
from pathlib import Path

from aeroelastic_ros import flight_director
from aeroelastic_ros.model import phase_space, verdicts
from aeroelastic_ros.model.verdicts import JUDGED, LIMIT_CYCLE, STABLE, UNSTABLE, VERDICTS

PKG = Path(__file__).resolve().parent.parent / "aeroelastic_ros"
NAMES = {*VERDICTS, verdicts.MONITOR_STATUS, verdicts.SWEEP_STATUS, verdicts.SIMULATOR_STATUS}


def test_the_director_judges_exactly_the_monitors_decisive_verdicts():
    assert set(flight_director.JUDGED) <= set(phase_space.VERDICTS)
    assert set(flight_director.JUDGED) == {STABLE, LIMIT_CYCLE, UNSTABLE} == set(JUDGED)
    assert LIMIT_CYCLE in flight_director.JUDGED


def test_no_module_spells_a_verdict_or_status_name_itself():
    found = []
    for path in PKG.rglob("*.py"):
        if path.name == "verdicts.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in NAMES:
                found.append(f"{path.relative_to(PKG)}:{node.lineno} {node.value!r}")
    assert not found, found
