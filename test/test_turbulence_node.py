"""Turbulence switched on, strengthened and off while the real simulator runs (``ros2 param set``
through the SetParameters service), over DDS.

The simulator flies config/default.yaml in still air; a probe subscribes to ``wing/gust`` and
``/clock`` (not to the 1 kHz telemetry: on a loaded machine a probe flooded by two 1 kHz topics
answered its service calls tens of seconds late). Expected: no gust messages in still air;
after ``sigma_w_m_s = 2`` (set in still air) and ``turbulence = dryden``, one ``wing/gust`` per
sample whose values are exactly 2 × the seeded unit field started at the sample before the
first gust message (the sample already published when the change landed; the same
:class:`GustGenerator` offline); after
``sigma_w_m_s = 4``, 4 × the same field (the field kept); after ``turbulence = none`` no more
gust messages while the telemetry goes on. A bad value is refused and changes nothing.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import Vector3Stamped
from helpers import wait_for
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from test_robustness_support import CONFIG, Probe, Proc, call, ros_args

from aeroelastic_ros.model.turbulence import SCALE_LENGTH_M, GustGenerator, Turbulence
from aeroelastic_ros.nodes import qos

DT = 1e-3


def ns(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


@pytest.fixture
def sim(tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    rclpy.init()
    probe = Probe("turb_probe")
    probe.subscribe("/wing/gust", Vector3Stamped, qos.TELEMETRY_IN)
    probe.subscribe("/clock", Clock, qos.SENSOR)
    p = Proc("simulator", ros_args(CONFIG / "default.yaml", "simulator:rate_factor:=1.0",
                                   "simulator:turbulence_seed:=7"), env, tmp_path)  # fmt: skip
    try:
        wait_for(lambda: probe.count("/clock") > 5 or p.poll() is not None, 60, "/clock")
        assert p.poll() is None, p.err[-2000:]
        yield p, probe
    finally:
        probe_node = probe
        rc = p.stop()
        probe_node.close()
        rclpy.try_shutdown()
        assert rc == 0 and "Traceback" not in p.err, p.err[-2000:]


def set_params(probe, **values):
    client = AsyncParameterClient(probe.node, "simulator")
    assert client.wait_for_services(10.0)
    res = call(client.set_parameters([Parameter(k, value=v) for k, v in values.items()]), 60.0)
    return [(r.successful, r.reason) for r in res.results]


def test_turbulence_on_stronger_and_off_while_running(sim):
    p, probe = sim
    assert probe.count("/wing/gust") == 0  # still air: no gust messages
    assert set_params(probe, sigma_w_m_s=2.0) == [(True, "")]  # still air: kept for later
    assert set_params(probe, turbulence="dryden") == [(True, "")]
    wait_for(lambda: probe.count("/wing/gust") > 500, 60, "gust messages")
    assert set_params(probe, sigma_w_m_s=4.0) == [(True, "")]
    n4 = probe.count("/wing/gust")
    wait_for(lambda: probe.count("/wing/gust") > n4 + 500, 60, "gust messages at 4 m/s")
    bad = set_params(probe, turbulence="gaussian")
    assert bad[0][0] is False and "turbulence" in bad[0][1]
    assert set_params(probe, turbulence="none") == [(True, "")]
    n_off = probe.count("/wing/gust")
    c_off = probe.count("/clock")
    wait_for(lambda: probe.count("/clock") > c_off + 10, 60, "sim time going on after off")
    gust = probe.msgs("/wing/gust")
    assert len(gust) <= n_off + 5  # a few samples in flight when it was switched off

    k = np.array([round(ns(m) / (DT * 1e9)) for m in gust])
    w = np.array([m.vector.z for m in gust])
    assert (np.diff(k) == 1).all(), "a gap: gust samples lost or out of order"
    # the field started at the sample before the first gust message (k0 - 1: already published)
    unit = GustGenerator(Turbulence("dryden", 1.0, SCALE_LENGTH_M["dryden"], 7), DT, 100.0,
                         start=int(k[0]) - 1).samples(len(k) + 1)[1:]  # fmt: skip
    ratio = w / unit
    assert np.isclose(ratio[0], 2.0, rtol=1e-12)
    assert np.isclose(ratio[-1], 4.0, rtol=1e-12)
    two, four = np.isclose(ratio, 2.0, rtol=1e-9), np.isclose(ratio, 4.0, rtol=1e-9)
    assert (two | four).all()  # every sample is the same field at one of the two intensities
    switch = int(np.argmax(four))
    assert two[:switch].all() and four[switch:].all() and switch > 300
