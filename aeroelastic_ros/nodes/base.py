"""The skeleton every node shares: parameters from a Spec table, diagnostics, bulk subscriptions.

:class:`AeroNode` is an rclpy ``Node`` that

* refuses start-up parameters it does not know (one line with FILE:LINE, :mod:`.runner`), then
  declares its :class:`~aeroelastic_ros.model.params.Spec` table with descriptors and ranges
  (:mod:`.ros_params`) and checks run-time changes against the same table;
* publishes ``/diagnostics`` statuses named ``"<node>: <task>"`` (the node's namespace in front
  when it has one), stamped with the node's clock or a given sim stamp; a consumer of the
  telemetry adds its ``"<node>: input"`` status (:meth:`AeroNode.loss_status`, the loss of every
  stream it counts: WARN at the first lost sample, ERROR past 1 %, :mod:`~..core.loss`) and a
  console line at most once a second naming what was lost;
* makes **polled** subscriptions for the 1 kHz telemetry: the executor never wakes for them;
  a timer takes every queued message at once (:meth:`AeroNode.take`) as serialized bytes, so a
  sample costs one ``rcl_take`` and no executor pass, wait-set rebuild or message decoding.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ..core.loss import LossWatch
from ..core.telemetry import StampCounter
from ..model.params import Spec
from . import qos, ros_params, runner

__all__ = ["AeroNode", "LEVEL", "stamp"]

LEVEL = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
    "stale": DiagnosticStatus.STALE,
}


def stamp(ns: int):
    """builtin_interfaces/Time of integer nanoseconds (exact, no float on the way)."""
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class _Polled(CallbackGroup):
    """A callback group the executor never runs: its subscriptions are drained by take()."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class AeroNode(Node):
    """An rclpy node with the house's parameter table, diagnostics and bulk subscriptions.

    Parameters
    ----------
    name : str
        Node name (and the status names' prefix).
    specs : mapping of name to Spec
        The node's own parameters; declared with their start-up values, validated.
    dynamic : iterable of str
        The names that may change at run time (the others are read-only).
    allowed : iterable of str
        Further start-up keys the node declares itself (e.g. the wing's).
    """

    def __init__(self, name: str, specs: Mapping[str, Spec], dynamic: Iterable[str] = (),
                 allowed: Iterable[str] = (), **node_kwargs):  # fmt: skip
        super().__init__(name, **node_kwargs)
        self.specs = dict(specs)
        refusal = runner.unknown_keys(self, {*self.specs, *allowed})
        if refusal:
            raise ValueError(refusal)
        self.p = ros_params.declare_specs(self, self.specs, dynamic)
        self._changes: list[Callable] = []
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag = self.create_publisher(DiagnosticArray, qos.DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS)
        ns = self.get_namespace().strip("/")
        self.status_prefix = f"{ns}/{name}" if ns else name
        self._polled = _Polled()

    # ---- parameters ---------------------------------------------------------------------
    def on_change(self, handler: Callable[[dict], str | None]) -> None:
        """``handler({name: checked value})`` for a run-time change of this node's specs: a
        refusal text (nothing changes) or None (accepted; :attr:`p` is then updated)."""
        self._changes.append(handler)

    def _on_set_parameters(self, params) -> SetParametersResult:
        mine = [p for p in params if p.name in self.specs]
        if not mine or not hasattr(self, "p"):  # declarations: their values are checked already
            return SetParametersResult(successful=True)
        try:
            values = {p.name: ros_params.check(self.specs[p.name], p.value) for p in mine}
        except ValueError as e:
            reason = str(e).splitlines()[0]
            self.get_logger().warning(f"parameter change refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        for handler in self._changes:
            reason = handler(values)
            if reason:
                self.get_logger().warning(f"parameter change refused: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        self.p.update(values)
        return SetParametersResult(successful=True)

    # ---- diagnostics --------------------------------------------------------------------
    def status(self, task: str, level: str, message: str, values: Mapping) -> DiagnosticStatus:
        """One status ``"<node>: <task>"``; values are stringified (no NaN: pass 'n/a')."""
        st = DiagnosticStatus(name=f"{self.status_prefix}: {task}", hardware_id="aeroelastic_ros")
        st.level, st.message = LEVEL[level], message
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        return st

    def watch_loss(self, counters: Mapping[str, StampCounter]) -> None:
        """Count these streams (topic -> counter) in :meth:`loss_status`."""
        self._loss = LossWatch(counters)

    def loss_status(self) -> tuple[str, str, DiagnosticStatus]:
        """(level, message, the ``input`` status) of the watched streams' loss now; logs the
        console line of :class:`~..core.loss.LossWatch` when it has one."""
        level, message, line = self._loss.check(time.monotonic())
        if line:
            self.get_logger().warning(line)
        values: dict = {}
        for topic, c in self._loss.counters.items():
            values.update(c.as_dict(f"{topic}_"))
        text = message or "no sample lost"
        return level, message, self.status("input", level, text, values)

    def publish_status(self, *statuses: DiagnosticStatus, stamp_ns: int | None = None) -> None:
        msg = DiagnosticArray(status=list(statuses))
        msg.header.stamp = self.get_clock().now().to_msg() if stamp_ns is None else stamp(stamp_ns)
        self._diag.publish(msg)

    # ---- bulk subscriptions -------------------------------------------------------------
    def create_polled_subscription(self, msg_type, topic: str, qos_profile):
        """A raw subscription the executor ignores; read it with :meth:`take`."""
        return self.create_subscription(
            msg_type, topic, _never, qos_profile, raw=True, callback_group=self._polled
        )

    @staticmethod
    def take(sub, limit: int = 1 << 20, info: bool = False) -> list:
        """Every message queued on a polled subscription, oldest first, as CDR bytes (with
        ``info``: (bytes, info) pairs, info holding ``source_timestamp`` and
        ``received_timestamp`` in ns and the sequence numbers)."""
        out: list = []
        with sub.handle:
            take = sub.handle.take_message
            while len(out) < limit:
                got = take(sub.msg_type, True)
                if got is None:
                    break
                out.append(got if info else got[0])
        return out


def _never(_msg) -> None:  # the callback of a polled subscription, which no executor runs
    raise AssertionError("a polled subscription was executed")
