"""The test director of the flight test: an rclpy node that sets speeds, fires pulses and listens.

It talks to the nodes only through their public interfaces (docs/interfaces.md), in its own
namespace (that of the wing): the simulator's parameters (``AsyncParameterClient``) and
``simulator/reset``, the injector's ``demand_*`` parameters and ``pulse_injector/fire``, and the
``/diagnostics``, ``wing/config`` and ``wing/flutter_prediction`` topics. Every answer is
checked: a refused parameter or a refused pulse ends the flight with the node's reason.
"""

from __future__ import annotations

import json
import threading
import time

import rclpy
from aeroelastic_msgs.msg import FlutterPrediction
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import String
from std_srvs.srv import Trigger

from .contracts import parse_config
from .flutter_messages import prediction_values
from .model import verdicts
from .model.verdicts import LIMIT_CYCLE, MONITOR_STATUS, SIMULATOR_STATUS, SWEEP_STATUS
from .nodes import qos
from .nodes.spinner import Spinner

__all__ = ["Director"]

JUDGED = verdicts.JUDGED  # the monitor's decisive verdicts (model/verdicts.py), not a copy


def _seq(values: dict) -> int:
    try:
        return int(values.get("step_seq", 1))
    except ValueError:
        return 1


def _level(value) -> int:
    return value[0] if isinstance(value, bytes | bytearray) else int(value)


class Director:
    """Drives one wing (``namespace``) through its interfaces; thread-safe snapshots."""

    def __init__(self, wing, namespace: str = "", alive=lambda: True):
        self.wing, self.alive = wing, alive  # alive() False once a node has died: stop waiting
        if not rclpy.ok():
            rclpy.init()
        self.node = Node("flight_director", namespace=namespace or "/")
        n = self.node
        self.lock = threading.Lock()
        self.config = None
        self.status: dict[str, tuple[int, str, dict, float]] = {}  # task -> (level, msg, values, t)
        self.judged: list = []  # (level, verdict, values, t) of the monitor since the last pulse
        self.steps: dict[float, dict] = {}  # speed -> the monitor's sweep status at that speed
        self.prediction = None
        n.create_subscription(String, qos.CONFIG, self._on_config, qos.LATCHED)
        n.create_subscription(DiagnosticArray, qos.DIAGNOSTICS_TOPIC, self._on_diag,
                              qos.DIAGNOSTICS_IN)  # fmt: skip
        n.create_subscription(FlutterPrediction, qos.PREDICTION, self._on_pred, qos.LATCHED)
        self.sim = AsyncParameterClient(n, "simulator")
        self.inj = AsyncParameterClient(n, "pulse_injector")
        self.reset = n.create_client(Trigger, "simulator/reset")
        self.fire = n.create_client(Trigger, "pulse_injector/fire")
        ns = n.get_namespace().strip("/")
        self.prefix = f"{ns}/" if ns else ""
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(n)
        self.spinner = Spinner(self.executor, period=0.5)  # the period bounds only its stop

    # --- callbacks -------------------------------------------------------------------------
    def _on_config(self, msg):
        try:
            cfg = parse_config(msg.data)
        except ValueError:
            return
        with self.lock:
            self.config = cfg

    def _on_diag(self, msg):
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        for st in msg.status:
            if not st.name.startswith(self.prefix):
                continue
            task = st.name[len(self.prefix) :]
            values = {kv.key: kv.value for kv in st.values}
            with self.lock:
                self.status[task] = (_level(st.level), st.message, values, t)
                if task == MONITOR_STATUS:
                    self.judged.append((_level(st.level), values.get("verdict", ""), values, t))
                elif task == SWEEP_STATUS and "speed" in values:
                    self.steps[float(values["speed"])] = values  # the latest at that speed

    def _on_pred(self, msg):
        with self.lock:
            self.prediction = prediction_values(msg)

    def snapshot(self, task: str):
        with self.lock:
            return self.status.get(f"{task}")

    # --- actions ---------------------------------------------------------------------------
    def _result(self, future, what: str, timeout: float = 10.0):
        end = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > end:
                raise RuntimeError(f"{what}: no answer in {timeout:g} s")
            if not self.alive():
                raise RuntimeError(f"a node exited while waiting for {what}")
            time.sleep(0.01)
        return future.result()

    def _set(self, client: AsyncParameterClient, who: str, **values) -> None:
        params = [Parameter(k, value=float(v)) for k, v in values.items()]
        res = self._result(client.set_parameters(params), f"{who} set_parameters")
        for p, r in zip(params, res.results, strict=True):
            if not r.successful:
                raise RuntimeError(f"{who} refused {p.name} = {p.value}: {r.reason}")

    def _call(self, client, what: str) -> Trigger.Response:
        return self._result(client.call_async(Trigger.Request()), what)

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
        self._wait(lambda: self.config is not None, timeout, "the simulator's wing/config")
        for c in (self.sim, self.inj):
            if not c.wait_for_services(timeout_sec=timeout):
                raise RuntimeError(f"parameter services of {c.remote_node_name} not available")
        for c in (self.reset, self.fire):
            if not c.wait_for_service(timeout_sec=timeout):
                raise RuntimeError(f"service {c.srv_name} not available")
        self._wait(lambda: MONITOR_STATUS in self.status, timeout,
                   "the flutter monitor's diagnostics")  # fmt: skip

    def set_speed(self, speed: float) -> None:
        """The new speed, the state back to rest, and its wing/config seen."""
        name = "speed_m_s" if self.wing.form == "dimensional" else "speed"
        self._set(self.sim, "simulator", **{name: speed})
        res = self._call(self.reset, "simulator reset")
        if not res.success:
            raise RuntimeError(f"simulator refused the reset: {res.message}")

        def applied():
            p = self.config.params if self.config else {}
            return abs(float(p.get(name, -1)) - speed) < 1e-9 * max(1.0, speed)

        self._wait(applied, 20.0, f"the simulator to apply {name} = {speed}")

    def fire_blast(self, amplitude: float, tau_p: float) -> float:
        """One blast now (the injector's on-demand event); returns its sim start time (the
        event's ``t_start``; the monitor's judged time if the event has none), from which the
        step is watched: so the next speed change comes after the decay window in sim time."""
        self._set(self.inj, "pulse_injector", demand_amplitude=amplitude, demand_tau_p=tau_p)
        end = time.monotonic() + 20.0
        while True:
            res = self._call(self.fire, "pulse_injector fire")
            # an injector that has not heard /clock yet (DDS matching after a start or restart
            # under load) is asked again; any other refusal ends the flight
            if res.success or "/clock" not in res.message or time.monotonic() > end:
                break
            time.sleep(0.2)
        if not res.success:
            raise RuntimeError(f"injector refused to fire: {res.message}")
        with self.lock:
            self.judged.clear()
            mon = self.status.get(MONITOR_STATUS)
        judged = mon[3] if mon else 0.0
        try:
            t_start = json.loads(res.message).get("t_start")
        except (ValueError, AttributeError):
            t_start = None
        ok = isinstance(t_start, int | float) and not isinstance(t_start, bool)
        return max(float(t_start), judged) if ok else judged

    def watch(self, st, t_from: float, sim_seconds: float, stop_on_error: bool,
              lco: bool = False) -> None:  # fmt: skip
        """Until the monitor has judged ``sim_seconds`` after ``t_from`` (its diagnostics carry
        the sim time they refer to), the simulator stopped, or growth was flagged.

        ``lco`` (a wing with cubic stiffness past flutter): growth is watched through, as the
        cubic term may bound it, and the step ends once the monitor has judged a limit cycle
        whose amplitude has settled (:meth:`lco_settled`); ``st.lco`` then holds its amplitude
        and frequency as the monitor published them."""
        end_wall = time.monotonic() + 10.0 * sim_seconds + 30.0
        stopped_at = None
        while time.monotonic() < end_wall:
            with self.lock:
                mon = self.status.get(MONITOR_STATUS)
                sim = self.status.get(SIMULATOR_STATUS)
                judged = list(self.judged)
            verdicts = [j for j in judged if j[1] in JUDGED]
            if verdicts:
                st.verdict, st.level = verdicts[-1][1], max(j[0] for j in verdicts)
                if lco:  # the level of what it settled into, not of the growth before
                    st.level = verdicts[-1][0]
            elif mon is not None:
                st.verdict = mon[2].get("verdict", st.verdict)
            if lco:  # only what the monitor said of the time after the pulse
                settled = self.lco_settled([j for j in judged if j[3] > t_from])
                if settled is not None:
                    st.lco = settled
                    return
            elif stop_on_error and st.level >= 2:
                return
            if sim is not None and sim[0] >= 2 and not st.stopped:
                st.stopped, stopped_at = True, time.monotonic()
            if stopped_at is not None and time.monotonic() - stopped_at > 3.0:
                return  # the monitor had 3 s to judge what came before the stop
            if mon is not None and mon[3] >= t_from + sim_seconds:
                return
            if not self.alive():
                raise RuntimeError("a node exited during the flight")
            time.sleep(0.05)

    LCO_SETTLE_REL = 0.005  # a limit cycle is judged once its amplitude changes less than this
    LCO_STATUSES = 3  # over this many successive limit-cycle statuses

    @classmethod
    def lco_settled(cls, judged: list) -> dict | None:
        """The monitor's limit cycle (amplitude of ξ, frequency, sim time) once its last
        ``LCO_STATUSES`` statuses since the pulse all say limit cycle with amplitudes within
        ``LCO_SETTLE_REL`` of the last; else None."""
        tail = judged[-cls.LCO_STATUSES :]
        if len(tail) < cls.LCO_STATUSES or any(j[1] != LIMIT_CYCLE for j in tail):
            return None
        try:
            amps = [float(j[2]["lco_amplitude"]) for j in tail]
            w = float(tail[-1][2]["lco_frequency_rad_s"])
        except (KeyError, ValueError):
            return None
        a = amps[-1]
        if not (a > 0 and all(abs(x / a - 1.0) <= cls.LCO_SETTLE_REL for x in amps)):
            return None
        return {"amplitude": a, "omega_rad_s": w, "t": tail[-1][3], "statuses": len(judged)}

    def step_seq(self, speed: float) -> int:
        """The sequence number of the monitor's latest report at ``speed`` (0: none yet)."""
        with self.lock:
            hit = [v for s, v in self.steps.items() if abs(s - speed) <= 1e-6 * speed]
        return _seq(hit[0]) if hit else 0

    def step_result(self, speed: float, timeout: float, stop_grace: float | None = None,
                    newer_than: int = 0):  # fmt: skip
        """The monitor's report at ``speed`` newer than report ``newer_than`` (a dict: its
        identification, or ``result`` = refused with the ``reason``; waiting up to ``timeout``
        s, and no more than ``stop_grace`` s once the simulator has stopped, if given), or
        None."""
        end = time.monotonic() + timeout
        while time.monotonic() < end and self.alive():
            with self.lock:
                hit = [v for s, v in self.steps.items()
                       if abs(s - speed) <= 1e-6 * speed and _seq(v) > newer_than]  # fmt: skip
                sim = self.status.get(SIMULATOR_STATUS)
            if hit:
                return hit[0]
            if stop_grace is not None and sim is not None and sim[0] >= 2:
                end = min(end, time.monotonic() + stop_grace)
            time.sleep(0.05)
        return None

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
