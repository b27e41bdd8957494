"""The embedded default wing lives in the parameter table; config/default.yaml only states it.

A wing of one's own that leaves parameters out is refused in one line naming every one missing.
"""

from pathlib import Path

import pytest
import yaml

from aeroelastic_ros.core import bridge, injector, monitor, recording, simulation
from aeroelastic_ros.model import make_wing
from aeroelastic_ros.model.config import ConfigError, load_wing
from aeroelastic_ros.model.flutter import flutter
from aeroelastic_ros.model.params import EMBEDDED, SPECS, STRUCTURE

CONFIG = Path(__file__).resolve().parent.parent / "config"
DEFAULT = yaml.safe_load((CONFIG / "default.yaml").read_text())
NODE_DEFAULTS = {  # node -> {parameter: its default}, from each node's own table
    "simulator": {k: s.default for k, s in simulation.NODE_SPECS.items()},
    "pulse_injector": {k: s.default for k, s in injector.SPECS.items()},
    "flutter_monitor": {k: s.default for k, s in {**monitor.MONITOR_SPECS,
                                                  **monitor.NODE_SPECS}.items()},
    "recorder": {k: s.default for k, s in recording.NODE_SPECS.items()},
    "rerun_bridge": {k: s.default for k, s in bridge.NODE_SPECS.items()},
}  # fmt: skip
MAIN_JOB = {  # the main job's choices in default.yaml, each marked 'main job' there: only its
    *(("pulse_injector", k) for k in injector.SCHEDULE_KEYS),  # schedule (one blast at 2 s)
}  # fmt: skip


def test_default_yaml_states_the_embedded_wing_exactly():
    assert DEFAULT["/**"]["ros__parameters"] == EMBEDDED
    assert load_wing(str(CONFIG / "default.yaml")) == make_wing({})


def test_the_embedded_wing_is_goland_at_100_m_s():
    wing, goland = make_wing({}), load_wing(str(CONFIG / "goland.yaml"))
    assert wing.form == "dimensional" and wing.reduction == "modal"
    assert wing.values["speed_m_s"] == 100.0 and wing.U_inf == pytest.approx(100.0, rel=1e-12)
    assert wing == goland.replace(speed_m_s=100.0)
    assert flutter(wing, "statespace").U_F_m_s == pytest.approx(137.21, abs=0.005)  # README


def test_node_sections_state_defaults_or_marked_main_job_choices():
    text = (CONFIG / "default.yaml").read_text().splitlines()
    departures = set()
    for node, table in NODE_DEFAULTS.items():
        section = DEFAULT[f"/**/{node}"]["ros__parameters"]  # reaches the node in any namespace
        for key, value in section.items():
            assert key in table, (node, key)
            if value != table[key]:
                departures.add((node, key))
    assert departures == MAIN_JOB
    for _node, key in MAIN_JOB - {("pulse_injector", k) for k in injector.SCHEDULE_KEYS[1:]}:
        line = next(ln for ln in text if ln.strip().startswith(f"{key}:"))
        assert "main job" in line, line


def test_changes_on_the_embedded_wing_keep_its_structure():
    wing = make_wing({"speed_m_s": 120.0, "sweep_deg": 10.0, "lift_slope": "helmbold"})
    assert wing.values == {**EMBEDDED, "speed_m_s": 120.0, "sweep_deg": 10.0,
                           "lift_slope": "helmbold"}  # fmt: skip


def _all_named(msg: str, names) -> None:
    assert "\n" not in msg
    for n in names:
        assert f"'{n}' ({SPECS[n].description}, {SPECS[n].unit})" in msg, (n, msg)


def test_a_partial_section_wing_names_every_missing_parameter():
    with pytest.raises(ValueError) as e:
        make_wing({"mass_ratio": 10.0})
    missing = ["aspect_ratio", "elastic_axis", "frequency_ratio", "radius_of_gyration", "speed",
               "static_unbalance", "sweep_deg"]  # fmt: skip
    assert str(e.value).startswith("missing parameters 'aspect_ratio'")
    _all_named(str(e.value), missing)


def test_a_partial_dimensional_wing_names_every_missing_parameter():
    with pytest.raises(ValueError) as e:
        make_wing({"bending_stiffness": 1e6, "speed_m_s": 50.0})
    missing = [k for k in STRUCTURE if k != "bending_stiffness"] + ["sweep_deg"]
    _all_named(str(e.value), missing)
    assert "'speed_m_s'" not in str(e.value) and "embedded Goland wing" in str(e.value)


def test_a_partial_file_is_refused_in_one_line_naming_every_missing_key(tmp_path):
    lines = (CONFIG / "default.yaml").read_text().splitlines()
    drop = ("chord_m:", "torsional_stiffness:", "sweep_deg:")
    path = tmp_path / "partial.yaml"
    path.write_text("\n".join(ln for ln in lines if not ln.strip().startswith(drop)) + "\n")
    with pytest.raises(ConfigError) as e:
        load_wing(str(path))
    msg = str(e.value)
    assert msg.startswith(f"{path}: missing parameters "), msg
    _all_named(msg, ["torsional_stiffness", "chord_m", "sweep_deg"])


@pytest.mark.parametrize("old, new", [("EI", "bending_stiffness"), ("GJ", "torsional_stiffness")])
def test_the_old_stiffness_names_are_refused_with_a_pointer_to_the_new(tmp_path, old, new):
    """EI and GJ are bending_stiffness and torsional_stiffness (snake_case, as every other
    parameter); the old names get one line naming the new one, wherever they are given."""
    from aeroelastic_ros.model.flutter_map import Axis
    from aeroelastic_ros.model.params import renamed
    from aeroelastic_ros.nodes.keys import check_node_sections

    want = f"parameter '{old}' is now '{new}' ({SPECS[new].description}, N·m²): write {new}"
    assert renamed(old) == want and "\n" not in want
    with pytest.raises(ValueError) as e:
        make_wing({**EMBEDDED, old: 1e6})
    assert str(e.value) == want
    text = (CONFIG / "default.yaml").read_text().replace(f"    {new}:", f"    {old}:")
    path = tmp_path / "old.yaml"
    path.write_text(text)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip().startswith(old))
    with pytest.raises(ConfigError) as e:
        load_wing(str(path))
    assert str(e.value) == f"{path}:{line}: {want}"
    with pytest.raises(ValueError) as e:
        Axis.parse(f"{old}=1e6:2e6:2")
    assert str(e.value) == f"--grid '{old}=1e6:2e6:2': {want}"
    section = tmp_path / "node.yaml"
    section.write_text(f"/**/simulator:\n  ros__parameters:\n    {old}: 1.0e6\n")
    with pytest.raises(ValueError) as e:
        check_node_sections(str(section))
    assert str(e.value) == f"{want} ({section}:3)"
