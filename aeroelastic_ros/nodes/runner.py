"""What every node's ``main()`` shares: rcl's refusal of the command line, and unknown keys,
each turned into one line naming the file and line; SIGINT/SIGTERM as a flag that ends the
spin, never as an exception inside rclpy."""

from __future__ import annotations

import re
import signal
import sys
import threading
from contextlib import contextmanager

_ARGV: list[str] = []  # the arguments init() was given: a main(argv) called in-process


def _params_files(argv) -> list[str]:
    """The ``--params-file`` arguments inside ``--ros-args ... [--]``, as rcl reads them."""
    args = list(argv if argv is not None else (_ARGV or sys.argv))
    out, ros = [], False
    for a, b in zip(args, [*args[1:], None], strict=True):
        ros = (ros and a != "--") or a == "--ros-args"
        if ros and a == "--params-file" and b is not None:
            out.append(b)
    return out


def _section_matches(section: str, node: str) -> bool:
    """rcl's node-name patterns: '/**' any namespaces, '/*' one, else the literal name."""
    parts = [p for p in section.split("/") if p]
    pat = "".join(
        "(?:/[^/]+)*" if p == "**" else "/[^/]+" if p == "*" else "/" + re.escape(p) for p in parts
    )
    return re.fullmatch(pat, "/" + node.lstrip("/")) is not None


def file_line(key: str, argv=None, node: str | None = None) -> str:
    """' (FILE:LINE)' of ``key`` in a ``--params-file`` of the command line, or ''. With the
    node's (fully qualified) name, the line inside a section that applies to that node: its own
    section first, then a wildcard one such as '/**' (later files win, as in rcl)."""
    from ..model.config import param_lines

    for path in reversed(_params_files(argv)):
        sections = param_lines(path)
        if node is None:
            hits = [ln[key] for ln in sections.values() if key in ln]
        else:
            own = [s for s in sections if _section_matches(s, node)]
            own.sort(key=lambda s: "*" in s)  # a literal name before a pattern
            hits = [sections[s][key] for s in own if key in sections[s]]
        if hits:
            return f" ({path}:{min(hits) if node is None else hits[0]})"
    return ""


def rcl_error_text(e: Exception) -> str:
    """rcl's complaint in one line, with the offending line of a params file quoted."""
    text = " ".join(str(e).split())
    m = re.search(r"--params-file (\S+)'.*near line (\d+)", text)
    if m and int(m.group(2)) > 0:  # rcl says 'line 0' when it has none
        try:
            with open(m.group(1), encoding="utf-8", errors="replace") as f:
                line = f.read().splitlines()[int(m.group(2)) - 1].strip()
            text += f" [line {m.group(2)}: {line}]"
        except (OSError, IndexError):
            pass
    return text


def init(prog: str, args=None, **kwargs) -> bool:
    """``rclpy.init`` without rclpy's signal handlers (see :func:`install_stop_handlers`); False
    (one line on stderr) when a ``--params-file`` is not a params file we read
    (:func:`~aeroelastic_ros.model.config.check_file`: regular, small, UTF-8 YAML without
    aliases or deep nesting; refused before rcl reads it), or when rcl refuses the arguments.
    An empty ``--params-file`` gets a one-line warning."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from ..model.config import ConfigError, check_file

    _ARGV[:] = list(sys.argv if args is None else args)
    try:
        for path in _params_files(args):  # rcl: "Error parsing a event near line 0" and a
            if not check_file(path):  # second line "Failed to parse global arguments"
                print(f"{prog}: warning: {path}: empty params file (no parameters): running on "
                      "the defaults", file=sys.stderr, flush=True)  # fmt: skip
    except ConfigError as e:
        print(f"{prog}: error: {e}", file=sys.stderr, flush=True)
        return False
    kwargs.setdefault("signal_handler_options", SignalHandlerOptions.NO)
    try:
        rclpy.init(args=args, **kwargs)
    except Exception as e:  # RCLError: unparsable --ros-args or YAML
        print(f"{prog}: error: {rcl_error_text(e)}", file=sys.stderr, flush=True)
        return False
    return True


def unknown_keys(node, allowed, argv=None) -> str | None:
    """The one-line refusal of the first start-up parameter that ``node`` does not know (the
    wing's keys, which reach every node from a shared ``/**`` section, aside), or None."""
    from ..model.params import RENAMED, SPECS, renamed
    from .ros_params import unknown_overrides

    unknown = [k for k in unknown_overrides(node) if k not in SPECS and k not in allowed]
    if not unknown:
        return None
    key = unknown[0]
    if key in RENAMED:
        return f"{renamed(key)}{file_line(key, argv, node.get_fully_qualified_name())}"
    return (
        f"unknown parameter '{key}'{file_line(key, argv, node.get_fully_qualified_name())} "
        f"for {node.get_name()}: "
        f"allowed {', '.join(sorted(allowed))}"
    )


STOP = threading.Event()  # set by the first SIGINT/SIGTERM once the handlers are in
REPEAT_S = 2.0  # a signal this soon after the first is the same stop, asked twice
_first: list[float] = []


def _on_signal(signum, frame) -> None:
    """The first signal sets :data:`STOP`; a repeat within :data:`REPEAT_S` is ignored (Ctrl-C
    under ``ros2 launch`` reaches a node twice: from the terminal, to the whole process group,
    and forwarded by launch); a later one ends a stuck shutdown the hard way."""
    import time

    if STOP.is_set():
        if time.monotonic() - _first[0] < REPEAT_S:
            return
        raise KeyboardInterrupt
    _first[:] = [time.monotonic()]
    STOP.set()


def install_stop_handlers() -> None:
    """SIGINT and SIGTERM set :data:`STOP` instead of raising: a signal that lands while rclpy,
    a node or its executor is being built then cannot leave half-built objects behind (their
    ``__del__`` prints tracebacks, rclpy 7.1); the node sees it in :func:`spin`."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)


@contextmanager
def stop_on_signals():
    """:func:`install_stop_handlers` for one ``main()``; the previous handlers come back after
    (mains are also called in-process by tests). Yields :data:`STOP`."""
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    install_stop_handlers()
    try:
        yield STOP
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        STOP.clear()


def spin(executor, stop: threading.Event, period_s: float = 0.1) -> None:
    """``executor.spin()`` until ``stop`` is set (or rclpy is shut down); the loop of
    ``Executor.spin`` itself, with the flag looked at after each callback or ``period_s``."""
    import rclpy

    while not stop.is_set() and rclpy.ok():
        executor.spin_once(timeout_sec=period_s)


def run_node(prog, argv, make_node, *, refused=(ValueError,), describe=None, executor=None,
             on_start=None, on_stop=None, exit_code=None, main_loop=None):  # fmt: skip
    """The ``main()`` of a node: :func:`init`, ``make_node()``, an executor (``executor()``,
    default a SingleThreadedExecutor), :func:`spin` until SIGINT/SIGTERM (or
    ``main_loop(node, executor, stop)`` for a program that ends by itself, such as replay: its
    return value is the exit code), then ``on_stop(node)``, the executor's and the node's
    shutdown. A ``refused`` exception is one line on stderr (``describe(e)``, default its first
    line) and exit 2; after a clean stop the exit code is ``exit_code(node)`` (default 0).
    Returns (exit code, node or None)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    with stop_on_signals() as stop:
        if not init(prog, argv):
            return 2, None
        node = ex = None
        try:
            node = make_node()
            ex = executor() if executor else SingleThreadedExecutor()
            ex.add_node(node)
            if on_start:
                on_start(node)
            if main_loop is not None:
                rc = main_loop(node, ex, stop)
            else:
                spin(ex, stop)
                rc = None
        except refused as e:
            text = describe(e) if describe else str(e).splitlines()[0]
            print(f"{prog}: error: {text}", file=sys.stderr)
            return 2, node
        finally:
            if node is not None and on_stop:
                on_stop(node)
            if ex is not None:
                ex.shutdown(timeout_sec=1.0)
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    if rc is not None:
        return rc, node
    return (exit_code(node) if exit_code else 0), node
