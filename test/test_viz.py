"""rerun views: chart geometry, the view functions with the real SDK, and ``view`` on a real MCAP
bag (rclpy-serialized CDR, rosbag2's definition layout) read back from the .rrd it writes."""

import json
import math
import os
import subprocess
import sys
from collections import defaultdict

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from aeroelastic_msgs.msg import FlutterEstimate, FlutterPrediction
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from aeroelastic_ros.model.verdicts import LIMIT_CYCLE, QUIET, STABLE, UNSTABLE
from aeroelastic_ros.viz import logging as vl
from aeroelastic_ros.viz import view
from aeroelastic_ros.viz.blueprint import make_blueprint
from aeroelastic_ros.viz.chart import Chart, nice_ticks, tick_text
from aeroelastic_ros.viz.collector import TOPICS, Collector
from aeroelastic_ros.viz.colors import verdict_colors
from aeroelastic_ros.viz.diagram import flutter_diagram, speed_grid
from aeroelastic_ros.viz.paths import SERIES, STATE_COLORS

RERUN = os.path.join(os.path.dirname(sys.executable), "rerun")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SECTION = {
    "mass_ratio": 10.0,
    "frequency_ratio": 0.5,
    "radius_of_gyration": 0.5,
    "static_unbalance": 0.125,
    "elastic_axis": -0.2,
    "speed": 1.0,
    "sweep_deg": 15.0,
    "aspect_ratio": 6.0,
    "lift_slope": "helmbold",
    "reduction": "section",
    "semichord_m": 1.0,
    "omega_alpha_rad_s": 50.0,
}


# ---- helpers shared with test_rerun_bridge.py ------------------------------------------------
def rrd_contents(path):
    """Read an .rrd back with rerun's own reader: {entity: {"rows", "static", "values", "t"}}."""
    out = defaultdict(lambda: {"rows": 0, "static": 0, "values": [], "t": []})
    reader = rr.chunk.RrdReader(path)
    assert reader.blueprints(), "no blueprint stored in the .rrd"
    for chunk in reader.stream():
        e = out[chunk.entity_path]
        if chunk.is_static:
            e["static"] += chunk.num_rows
            continue
        e["rows"] += chunk.num_rows
        rb = chunk.to_record_batch()
        if "Scalars:scalars" in rb.schema.names:
            e["values"] += [v[0] for v in rb.column("Scalars:scalars").to_pylist()]
            e["t"] += [ns * 1e-9 for ns in rb.column("sim_time").cast(pa.int64()).to_pylist()]
    for e in out.values():
        if e["t"]:
            order = np.argsort(e["t"], kind="stable")
            e["t"] = list(np.asarray(e["t"])[order])
            e["values"] = list(np.asarray(e["values"])[order])
    return out


def verify(path):
    r = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]


def stamp(t):
    return Time(sec=int(math.floor(t)), nanosec=int(round((t - math.floor(t)) * 1e9)) % 10**9)


def synthetic_messages(n=400, dt=0.005, growth=0.08):
    """Interface-topic messages of a slowly growing oscillation: [(topic, msg)], sim-time order."""
    msgs = []
    cfg = String(
        data=json.dumps(
            {
                "schema": "aeroelastic_ros/config@1",
                "params": SECTION,
                "derived": {"V": 1.0, "V_F": None},
                "stamp": 0.0,
            }
        )
    )
    msgs.append(("/wing/config", cfg))
    verdicts = [QUIET, STABLE, LIMIT_CYCLE, UNSTABLE]
    for i in range(n):
        t = i * dt
        env = 0.02 * math.exp(growth * t)
        xi = env * math.sin(2 * math.pi * 3 * t)
        xip = env * math.cos(2 * math.pi * 3 * t) * 0.4
        N = 1.0 + 50 * xi
        ph = PointStamped()
        ph.header.stamp = stamp(t)
        ph.header.frame_id = "phase_space"
        ph.point.x, ph.point.y, ph.point.z = xi, xip, N
        js = JointState(name=["plunge", "pitch"])
        js.header.stamp = stamp(t)
        js.position = [xi * 1.0, 0.5 * xi]
        js.velocity = [0.0, 0.0]
        js.effort = [-100.0 * xi, 10.0 * xi]
        msgs += [("/wing/phase", ph), ("/wing/joint_states", js)]
        if i % 40 == 20:
            est = FlutterEstimate()
            est.header.stamp = stamp(t)
            est.damping_ratio, est.frequency, est.amplitude = 0.01 - 0.00005 * i, 18.8, env
            msgs.append(("/wing/flutter_estimate", est))
        if i % 100 == 50:
            st = DiagnosticStatus(
                level=DiagnosticStatus.OK,
                name="flutter_monitor: phase space",
                message="monitor running",
                values=[KeyValue(key="verdict", value=verdicts[i // 100])],
            )
            d = DiagnosticArray(status=[st])
            d.header.stamp = stamp(t)
            msgs.append(("/diagnostics", d))
    pred = FlutterPrediction()
    pred.header.stamp = stamp(n * dt)
    pred.flutter_speed, pred.lower, pred.upper = 180.0, 170.0, 190.0
    msgs.append(("/wing/flutter_prediction", pred))
    return msgs


def write_bag(path, messages, chunk_size=768 * 1024):
    """A bag written by the project's recorder writer (a folder, or a bare file for a path
    ending in .mcap; CDR from rclpy, channel QoS and type hash metadata); log time = 1e9 s +
    sim time."""
    from aeroelastic_ros.bag.writer import BagWriter

    w = BagWriter(str(path), chunk_size=chunk_size)
    channels = {}
    for topic, msg in messages:
        if topic not in channels:
            channels[topic] = w.add_channel(topic, TOPICS[topic], [QoSProfile(depth=10)])
        st = msg.header.stamp if hasattr(msg, "header") else Time()
        t_ns = 10**18 + st.sec * 10**9 + st.nanosec
        assert w.write(channels[topic], serialize_message(msg), t_ns, t_ns)
    assert w.close()


# ---- chart geometry (numpy only) ----------------------------------------------------------
def test_nice_ticks_are_round_and_cover_range():
    t = nice_ticks(-0.137, 0.021, 5)
    assert list(t) == [-0.1, -0.05, 0.0]  # step 0.05 (≥ span/4), no float residue
    assert t[0] >= -0.137 and t[-1] <= 0.021
    assert list(nice_ticks(0, 3, 4)) == [0.0, 1.0, 2.0, 3.0]
    assert tick_text(-0.0, 0.05) == "0" and tick_text(0.25, 0.05) == "0.25"
    with pytest.raises(ValueError, match="finite"):
        nice_ticks(0, math.inf)


def test_chart_maps_up_to_up_and_splits_lines_at_gaps():
    c = Chart((0.0, 2.0), (-1.0, 1.0), width=2.0, height=1.0)
    p = c.to_view([0.0, 2.0], [-1.0, 1.0])
    assert np.allclose(p, [[0.0, 1.0], [2.0, 0.0]])  # bottom-left, top-right (view y down)
    strips = c.clip_strip([0, 0.5, 1.0, 1.5, 2.0], [0, 0.5, math.nan, 0.2, 0.3])
    assert [len(s) for s in strips] == [2, 2]
    assert c.vline(5.0) is None and c.vline(1.0) is not None
    with pytest.raises(ValueError, match="x_range"):
        Chart((1.0, 1.0), (0.0, 1.0))


def test_verdict_colors_follow_latest_verdict():
    c = verdict_colors([0.5, 1.5, 3.0], [1.0, 2.0], [STABLE, UNSTABLE])
    assert tuple(c[1]) == STATE_COLORS[STABLE]
    assert tuple(c[2]) == STATE_COLORS[UNSTABLE]
    assert tuple(c[0]) not in (STATE_COLORS[STABLE], STATE_COLORS[UNSTABLE])


# ---- the view functions with the real SDK ---------------------------------------------------
def test_flutter_diagram_from_synthetic_arrays(tmp_path):
    out = tmp_path / "diagram.rrd"
    rec = rr.RecordingStream("aeroelastic_ros", recording_id="diagram")
    rec.save(str(out), default_blueprint=make_blueprint())
    V = np.linspace(0.1, 3.0, 50)
    g = np.vstack([0.05 - 0.03 * V, -0.02 - 0.01 * V])
    g[0, 20] = np.nan  # a lost root breaks the curve, it does not reach the recording
    w = np.vstack([0.5 + 0.1 * V, 1.0 - 0.1 * V])
    vl.log_flutter_diagram(rec, V, g, w, 1.67, 1.0, branch_names=["bending", "torsion"])
    with pytest.raises(ValueError, match="need"):
        vl.log_flutter_diagram(rec, V, g[:, :-1], w, 1.67, 1.0)
    with pytest.raises(ValueError, match="increasing"):
        vl.log_flutter_diagram(rec, V[::-1], g, w, 1.67, 1.0)
    rec.flush()
    rec.disconnect()
    verify(out)
    c = rrd_contents(str(out))
    for origin in ("/flutter/vg", "/flutter/vw"):
        for part in ("frame", "grid", "labels", "branches", "markers", "marker_labels"):
            assert c[f"{origin}/{part}"]["static"] == 1, (origin, part)
    strips = [
        ch
        for ch in rr.chunk.RrdReader(str(out)).stream()
        if ch.entity_path == "/flutter/vg/branches"
    ]
    lines = strips[0].to_record_batch().column("LineStrips2D:strips").to_pylist()[0]
    assert len(lines) == 3  # branch 1 split at the NaN, branch 2 whole
    assert all(np.isfinite(np.array(s)).all() for s in lines)


def test_diagram_of_the_model_crosses_zero_at_V_F():
    d = flutter_diagram(SECTION)
    assert d.names == ("torsion", "bending") or d.names == ("bending", "torsion")
    assert d.V[0] < d.V_F < d.V[-1] and d.current_V == pytest.approx(1.0)
    j = np.searchsorted(d.V, d.V_F)
    least = np.min(d.damping, axis=0)
    assert least[j - 1] > 0 > least[j + 1]  # damping ratio changes sign across V_F
    with pytest.raises(ValueError, match="mass_ratio"):
        flutter_diagram({**SECTION, "mass_ratio": -1.0})
    assert speed_grid(math.inf, 0.1)[-1] == pytest.approx(3.0)  # no flutter: a generic range
    assert speed_grid(1.68, 3.0)[-1] == pytest.approx(3.6)  # the current speed stays in view


def test_collector_logs_every_sample_and_drops_non_finite(tmp_path):
    out = tmp_path / "collector.rrd"
    rec = rr.RecordingStream("aeroelastic_ros", recording_id="collector")
    rec.save(str(out), default_blueprint=make_blueprint())
    col = Collector(phase_stride=1, seg_len=16)
    msgs = synthetic_messages(n=120)
    bad = PointStamped()
    bad.header.stamp = stamp(10.0)
    bad.point.x = math.nan
    assert col.add("/wing/config", String(data="{not json")).startswith("/wing/config is not")
    for i, (topic, m) in enumerate(msgs):
        assert col.add(topic, m) is None
        if i % 50 == 49:  # several flushes, as the live bridge does
            col.flush(rec)
    col.add("/wing/phase", bad)
    col.flush(rec)
    rec.flush()
    rec.disconnect()
    verify(out)
    c = rrd_contents(str(out))
    sent_xi = [m.point.x for tp, m in msgs if tp == "/wing/phase"]
    assert c["/" + SERIES["xi"].path]["rows"] == len(sent_xi) == 120
    assert np.allclose(c["/" + SERIES["xi"].path]["values"], sent_xi)
    lift = [-m.effort[0] for tp, m in msgs if tp == "/wing/joint_states"]
    assert np.allclose(c["/" + SERIES["lift"].path]["values"], lift)
    alpha = [math.degrees(m.position[1]) for tp, m in msgs if tp == "/wing/joint_states"]
    assert np.allclose(c["/" + SERIES["alpha"].path]["values"], alpha)
    assert c["/monitor/verdict"]["rows"] == 1 and c["/monitor/damping_ratio"]["rows"] == 3
    assert c["/phase/space/trajectory"]["rows"] >= 120 // 15
    assert c["/flutter/vg/branches"]["static"] == 1


# ---- view on a real bag -----------------------------------------------------------------------
@pytest.mark.parametrize("layout", ["folder", "mcap_in_folder", "old_bare_file"])
def test_view_converts_a_bag(tmp_path, capsys, layout):
    bag = tmp_path / ("run.mcap" if layout == "old_bare_file" else "run")
    msgs = synthetic_messages(n=400)
    write_bag(bag, msgs)
    out = tmp_path / "run.rrd"
    arg = bag / "run_0.mcap" if layout == "mcap_in_folder" else bag
    assert view.main([str(arg), "-o", str(out)]) == 0
    assert "incomplete" not in capsys.readouterr().err
    verify(out)
    c = rrd_contents(str(out))
    n_phase = sum(tp == "/wing/phase" for tp, _ in msgs)
    assert c["/response/xi"]["rows"] == n_phase == 400
    assert c["/response/load_factor"]["rows"] == 400
    assert c["/response/alpha_deg"]["rows"] == 400
    assert c["/loads/moment"]["rows"] == 400
    sent = [
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.point.x)
        for tp, m in msgs
        if tp == "/wing/phase"
    ]
    assert np.allclose(c["/response/xi"]["t"], [s[0] for s in sent], atol=1e-9)
    assert np.allclose(c["/response/xi"]["values"], [s[1] for s in sent])
    assert c["/monitor/damping_ratio"]["rows"] == 10
    assert c["/monitor/verdict"]["rows"] == 4 and c["/monitor/log"]["rows"] == 4
    assert c["/monitor/flutter_speed/predicted"]["values"] == [180.0]
    assert c["/phase/space/trajectory"]["rows"] == math.ceil(399 / 63)
    for e in ("/phase/space", "/phase/space/axes/labels", "/flutter/vg/branches"):
        assert c[e]["static"] >= 1, e


def test_view_reads_an_unfinished_bag_up_to_its_tail(tmp_path, capsys):
    from aeroelastic_ros.bag.reader import Bag

    full = tmp_path / "full.mcap"
    write_bag(full, synthetic_messages(n=400), chunk_size=4096)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"  # a recorder killed mid-run: no summary, a broken last chunk
    cut.write_bytes(data[: len(data) // 2])
    complete = sum(m.channel.topic == "/wing/phase" for m in Bag(str(cut)).messages())
    assert 0 < complete < 400
    out = tmp_path / "cut.rrd"
    assert view.main([str(cut), "-o", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "is incomplete" in err[0] and "bag reindex" in err[0], err
    verify(out)
    assert rrd_contents(str(out))["/response/xi"]["rows"] == complete


def test_view_refuses_bad_input_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x.rrd"
    assert view.main([str(tmp_path / "missing.mcap"), "-o", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
    junk = tmp_path / "junk.mcap"
    junk.write_text("not a bag")
    assert view.main([str(junk), "-o", str(out)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    other = tmp_path / "other.mcap"
    write_bag(other, [])
    assert (
        view.main([str(other), "-o", str(out)]) == 2
    )  # bad input, as docs/robustness.md says for view
    assert "none of the topics" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "x.rrd.part").exists()
