"""The test director of the flight test: an rclpy node that sets speeds, fires pulses and listens.

It talks to the nodes only through their public interfaces (docs/interfaces.md): the simulator's
``set_parameters`` and ``reset`` services, the injector's ``fire`` service and ``demand_*``
parameters, and the ``/diagnostics``, ``/wing/flutter_estimate``, ``/wing/config`` and ``/clock``
topics.
"""

from __future__ import annotations

import json
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from std_srvs.srv import Trigger

from .nodes import qos
from .nodes.spinner import Spinner

VERDICT_LEVEL = {b"\x00": 0, b"\x01": 1, b"\x02": 2, b"\x03": 3}


def _double(name: str, value: float) -> Parameter:
    return Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    )


class Director:
    def __init__(self, wing, alive=lambda: True):
        self.wing = wing
        self.alive = alive  # False once a node of the run has died: stop waiting
        if not rclpy.ok():
            rclpy.init()
        self.node = Node("flight_director")
        n = self.node
        self.lock = threading.Lock()
        self.sim_time = None
        self.config = None
        self.monitor = None  # (level, values dict, sim time the monitor has judged up to)
        self.judged = []  # (level, verdict) of every monitor status since the last pulse
        self.sim_status = None
        self.estimates = []
        self.prediction = None
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        n.create_subscription(Clock, "/clock", self._on_clock, qos.CLOCK)
        n.create_subscription(String, "/wing/config", self._on_config, latched)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        n.create_subscription(Vector3Stamped, "/wing/flutter_estimate", self._on_est, 100)
        n.create_subscription(Vector3Stamped, "/wing/flutter_prediction", self._on_pred, latched)
        self.set_sim = n.create_client(SetParameters, "/simulator/set_parameters")
        self.set_inj = n.create_client(SetParameters, "/pulse_injector/set_parameters")
        self.reset = n.create_client(Trigger, "/simulator/reset")
        self.fire = n.create_client(Trigger, "/pulse_injector/fire")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(n)
        self.spinner = Spinner(self.executor)

    # --- callbacks -------------------------------------------------------------------------
    def _on_clock(self, msg):
        with self.lock:
            self.sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _on_config(self, msg):
        try:
            d = json.loads(msg.data)
        except ValueError:
            return
        with self.lock:
            self.config = d

    def _on_diag(self, msg):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            level = st.level if isinstance(st.level, int) else VERDICT_LEVEL.get(st.level, 3)
            with self.lock:
                if st.name.startswith("flutter_monitor"):
                    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                    self.monitor = (level, values, stamp)
                    self.judged.append((level, values.get("verdict", ""), values))
                elif st.name.startswith("simulator"):
                    self.sim_status = (level, values)

    def _on_est(self, msg):
        with self.lock:
            self.estimates.append((msg.vector.x, msg.vector.y, msg.vector.z))

    def _on_pred(self, msg):
        with self.lock:
            self.prediction = (msg.vector.x, msg.vector.y, msg.vector.z)

    # --- actions ---------------------------------------------------------------------------
    def _call(self, client, request, timeout=10.0):
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f"service {client.srv_name} not available")
        fut = client.call_async(request)
        end = time.monotonic() + timeout
        while not fut.done():
            if time.monotonic() > end:
                raise RuntimeError(f"service {client.srv_name} did not answer")
            time.sleep(0.01)
        return fut.result()

    def _wait(self, pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if pred():
                    return
            if not self.alive():
                raise RuntimeError(f"a node exited while waiting for {what}")
            time.sleep(0.02)
        raise RuntimeError(f"timed out waiting for {what}")

    def wait_ready(self, timeout=60.0):
        self._wait(lambda: self.config is not None and self.sim_time is not None, timeout,
                   "the simulator (/wing/config and /clock)")  # fmt: skip
        for c in (self.set_sim, self.reset, self.fire, self.set_inj):
            if not c.wait_for_service(timeout_sec=timeout):
                raise RuntimeError(f"service {c.srv_name} not available")
        self._wait(lambda: self.monitor is not None, timeout, "the flutter monitor's diagnostics")

    def set_speed(self, speed: float):
        name = "speed_m_s" if self.wing.form == "dimensional" else "speed"
        req = SetParameters.Request(parameters=[_double(name, speed)])
        res = self._call(self.set_sim, req)
        if not res.results[0].successful:
            raise RuntimeError(f"simulator refused {name} = {speed}: {res.results[0].reason}")
        self._call(self.reset, Trigger.Request())

        def applied():
            p = (self.config or {}).get("params", {})
            return abs(float(p.get(name, -1)) - speed) < 1e-9 * max(1.0, speed)

        self._wait(applied, 20.0, f"the simulator to apply {name} = {speed}")

    def fire_blast(self, amplitude: float, tau_p: float):
        req = SetParameters.Request(
            parameters=[_double("demand_amplitude", amplitude), _double("demand_tau_p", tau_p)]
        )
        self._call(self.set_inj, req)
        end = time.monotonic() + 20.0
        while True:
            res = self._call(self.fire, Trigger.Request())
            # an injector that has not heard /clock yet (DDS matching after a start or restart
            # under load) is asked again; any other refusal ends the flight
            if res.success or "/clock" not in res.message or time.monotonic() > end:
                break
            time.sleep(0.2)
        if not res.success:
            raise RuntimeError(f"injector refused to fire: {res.message}")
        with self.lock:
            self.estimates.clear()
            self.judged.clear()

    JUDGED = ("stable focus", "limit cycle", "unstable focus")

    def watch(self, st, sim_seconds: float, stop_on_error: bool):
        """Until the monitor has judged ``sim_seconds`` of the response after the pulse (its
        diagnostics carry the sim time it has processed), the simulator stopped, or growth."""
        with self.lock:
            t0 = self.sim_time
        end_wall = time.monotonic() + 10.0 * sim_seconds + 30.0
        stopped_at = None
        while time.monotonic() < end_wall:
            with self.lock:
                mon, sim = self.monitor, self.sim_status
                est, judged = list(self.estimates), list(self.judged)
                st.predicted = self.prediction
            verdicts = [j for j in judged if j[1] in self.JUDGED]
            if verdicts:
                st.verdict = verdicts[-1][1]
                st.level = max(j[0] for j in verdicts)
                st.judged_values = verdicts[-1][2]
            elif mon is not None:
                st.verdict = mon[1].get("verdict", st.verdict)
            if est:
                st.damping = [e[0] for e in est]
                st.frequency = [e[1] for e in est]
            if stop_on_error and st.level >= 2:
                return
            if sim is not None and sim[0] >= 2 and not st.stopped:
                st.stopped, stopped_at = True, time.monotonic()
            if stopped_at is not None and time.monotonic() - stopped_at > 3.0:
                return  # the monitor had 3 s to judge what came before the stop
            if mon is not None and t0 is not None and mon[2] >= t0 + sim_seconds:
                return
            if not self.alive():
                raise RuntimeError("a node exited during the flight")
            time.sleep(0.05)

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
