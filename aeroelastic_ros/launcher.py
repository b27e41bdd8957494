"""Start the package's nodes as child processes: ``aeroelastic-ros run [CONFIG]`` (no ROS launch).

The nodes, their parameters, namespace and remappings come from :mod:`.bringup`, as in
``launch/demo.launch.py``, with the same arguments (``--namespace``, ``--viewer``,
``--use-sim-time``, ``--rate-factor``). Each node runs its installed executable with
``--ros-args --params-file CONFIG --params-file <its launch parameters>``. Output lines are
prefixed with the node's name. Stopping sends SIGINT to each child, then SIGTERM, then SIGKILL
after timeouts.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from . import bringup
from .bringup import NODES, NodeLaunch

FASTDDS_LOCALHOST = Path(__file__).with_name("fastdds_localhost.xml")  # UDP on 127.0.0.1 only
OWN_CLOCK = {bringup.CLOCK_SOURCE}  # publishes /clock, so it runs on wall time
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}  # blocked in a child until its handlers are in
CLEAN = {0, -signal.SIGINT, 128 + signal.SIGINT}  # a child that honoured SIGINT


def default_bin_dir() -> Path:
    """The console scripts next to the running Python (the same venv/bin)."""
    return Path(sys.executable).parent


def missing(name: str, bin_dir: Path | None = None) -> str | None:
    """Why node ``name`` cannot start (None if it can)."""
    exe = Path(bin_dir or default_bin_dir()) / name
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        return f"executable {exe} not found"
    if bin_dir is None or Path(bin_dir) == default_bin_dir():
        try:
            spec = importlib.util.find_spec(f"aeroelastic_ros.nodes.{name}")
        except (ImportError, ValueError):
            spec = None
        if spec is None:
            return f"module aeroelastic_ros.nodes.{name} is not installed"
    return None


def command(name: str, config, extra_args=(), bin_dir: Path | None = None, *,
            node: NodeLaunch | None = None, overrides=None) -> list[str]:  # fmt: skip
    """The command line of one node: ``node`` (default: no namespace, sim time for all but the
    simulator) with its parameters in the file ``overrides`` (else as ``-p``); ``extra_args``
    is a list for every node or a dict of lists by node name."""
    if node is None:
        node = NodeLaunch(name, params={} if name in OWN_CLOCK else {"use_sim_time": True})
    cmd = [str(Path(bin_dir or default_bin_dir()) / name)]
    cmd += bringup.ros_args(node, str(config) if config else "", overrides)
    if isinstance(extra_args, dict):
        extra_args = extra_args.get(name, ())
    extra = list(extra_args or ())
    if extra:
        cmd += extra if extra[0] == "--ros-args" else ["--ros-args", *extra]
    return cmd


def hold_args(followers, timeout: float) -> list[str]:
    """Simulator ``-p`` arguments that hold sim time at t0 until the ``followers`` (node names)
    are on /clock and every subscription they have to the simulator's topics is matched (the
    hold :func:`.bringup.plan` writes, for a hand-made command line)."""
    names = ", ".join(f"'{n}'" for n in followers)
    return [
        "-p", f"simulator:wait_for_clock_nodes:={len(followers)}",
        "-p", f"simulator:wait_for_nodes:=[{names}]",
        "-p", f"simulator:wait_for_clock_timeout_s:={float(timeout)}",
    ]  # fmt: skip


def child_env(env=None, domain: int | None = None) -> dict:
    """The children's environment: loopback discovery unless set (and then Fast DDS's sockets on
    loopback too, unless a profiles file is set), unbuffered Python output."""
    env = dict(os.environ if env is None else env)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST":  # the sockets too, not only discovery
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_LOCALHOST))
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    env["AEROELASTIC_PARENT_PID"] = str(os.getpid())  # the nodes stop if we die (nodes/entry.py)
    if domain is not None:
        env["ROS_DOMAIN_ID"] = str(domain)
    return env


def _ours(exe: str) -> bool:
    """Whether ``exe`` is one of our console scripts (it imports the entry point, which unblocks
    the stop signals): any other program would stay deaf to them, so it starts unmasked."""
    try:
        with open(exe, "rb") as f:
            return b"aeroelastic_ros.nodes.entry" in f.read(4096)
    except OSError:
        return False


class Launch:
    """Running children; :meth:`stop` ends them all, :meth:`alive` tells if all still run."""

    def __init__(self, output=None, label: str = ""):
        self.label = label  # the namespace, in front of every node's lines
        self.tmp: str | None = None  # the nodes' launch parameters, removed by stop()
        self.procs: dict[str, subprocess.Popen] = {}
        self.skipped: dict[str, str] = {}
        self.escalated: dict[str, str] = {}  # name -> signal that finally stopped it
        self.exited_alone: dict[str, int] = {}  # exits before stop()
        self._out = output or sys.stdout
        self._lock = threading.Lock()
        self._readers: list[threading.Thread] = []
        self._stopped = False

    def say(self, name: str, line: str):
        with self._lock:
            self._out.write(f"[{self.label}{name}] {line.rstrip()}\n")
            self._out.flush()

    def _read(self, name: str, stream):
        for line in stream:
            self.say(name, line)
        stream.close()

    def _start(self, name: str, cmd: list[str], env: dict):
        # The child starts with SIGINT and SIGTERM blocked (the mask is inherited over exec, a
        # signal sent meanwhile stays pending): the node's entry point unblocks them once its
        # own handlers are in, so a stop that lands in the interpreter's start-up (before any
        # code of ours runs; "Fatal Python error: init_import_site" from a KeyboardInterrupt)
        # is taken by those handlers instead.
        old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS if _ours(cmd[0]) else set())
        try:
            proc = subprocess.Popen(
                cmd,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                errors="replace",
                bufsize=1,
                process_group=0,  # Ctrl-C reaches the launcher only; it forwards SIGINT once
            )
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        self.procs[name] = proc
        t = threading.Thread(target=self._read, args=(name, proc.stdout), daemon=True)
        t.start()
        self._readers.append(t)

    @property
    def names(self) -> list[str]:
        return list(self.procs)

    def alive(self) -> bool:
        """True while every started child is running (False if none started)."""
        return bool(self.procs) and all(p.poll() is None for p in self.procs.values())

    def returncodes(self) -> dict[str, int | None]:
        return {n: p.poll() for n, p in self.procs.items()}

    def poll_exits(self) -> dict[str, int]:
        """Children that exited by themselves since the last call, with their codes."""
        new = {}
        for n, p in self.procs.items():
            rc = p.poll()
            if rc is not None and n not in self.exited_alone and not self._stopped:
                self.exited_alone[n] = new[n] = rc
                self.say("launcher", f"{n} exited with code {rc}")
        return new

    def stop(self, sigint_timeout: float = 10.0, sigterm_timeout: float = 5.0) -> int:
        """SIGINT to each, then SIGTERM, then SIGKILL; 0 if every child ended cleanly."""
        self.poll_exits()
        self._stopped = True
        for sig, timeout in (
            (signal.SIGINT, sigint_timeout),
            (signal.SIGTERM, sigterm_timeout),
            (signal.SIGKILL, 5.0),
        ):
            running = [n for n, p in self.procs.items() if p.poll() is None]
            if not running:
                break
            if sig == signal.SIGINT:
                self.say("launcher", f"stopping {', '.join(running)}")
            else:
                self.say("launcher", f"{', '.join(running)} still running: {sig.name}")
            for n in running:
                if sig != signal.SIGINT:
                    self.escalated[n] = sig.name
                try:
                    self.procs[n].send_signal(sig)
                except ProcessLookupError:
                    pass
            end = time.monotonic() + timeout
            while time.monotonic() < end and any(self.procs[n].poll() is None for n in running):
                time.sleep(0.05)
        for t in self._readers:
            t.join(timeout=2.0)
        if self.tmp:
            shutil.rmtree(self.tmp, ignore_errors=True)
        failed = []
        for n, p in self.procs.items():
            rc = p.wait()
            if n in self.exited_alone:
                ok = rc == 0
            else:
                ok = n not in self.escalated and rc in CLEAN
            if not ok:
                why = f"needed {self.escalated[n]}" if n in self.escalated else f"code {rc}"
                failed.append(f"{n} ({why})")
        if failed:
            self.say("launcher", f"failed: {', '.join(failed)}")
        elif self.procs:
            self.say("launcher", "all stopped cleanly")
        return 1 if failed else 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if not self._stopped:
            self.stop()


@contextlib.contextmanager
def _graph_probe(env: dict, name: str):
    """A short-lived rclpy node in the children's domain (discovery range from this process's
    environment), or None without rclpy."""
    try:
        import rclpy
        from rclpy.signals import SignalHandlerOptions
    except ImportError:
        yield None
        return
    dom = env.get("ROS_DOMAIN_ID", "")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(dom) if dom.isdigit() else None,
               signal_handler_options=SignalHandlerOptions.NO)  # fmt: skip
    try:
        yield rclpy.create_node(name, context=ctx, enable_rosout=False,
                                start_parameter_services=False)  # fmt: skip
    finally:
        ctx.try_shutdown()


def foreign_wing(
    env: dict,
    topics=("/wing/phase", "/wing/config", "/wing/events", "/clock"),
    listen_s: float = 3.5,
) -> list[str]:
    """Topics of ``topics`` that already have a publisher in the children's domain (within
    ``listen_s`` of discovery: on loopback a participant that is already up may be seen only at
    its next announcement, measured up to about 3 s): another wing there would mix its messages
    with ours."""
    with _graph_probe(env, "_aeroelastic_domain_check") as node:
        if node is None:
            return []
        end = time.monotonic() + listen_s
        busy: list[str] = []
        while time.monotonic() < end and not busy:
            busy = [t for t in topics if node.count_publishers(t) > 0]
            time.sleep(0.05)
        return busy


def wait_on_graph(launch: Launch, names, env: dict, timeout: float, cancel=None,
                  namespace: str = "") -> list[str]:  # fmt: skip
    """Wait until the nodes ``names`` (in ``namespace``) are on the ROS graph (or have exited);
    returns the absent. Without rclpy nothing is waited for."""
    with _graph_probe(env, "_aeroelastic_launcher") as node:
        if node is None:
            return list(names)
        end = time.monotonic() + timeout
        while True:
            seen = {n for n, ns in node.get_node_names_and_namespaces() if ns == (namespace or "/")}
            absent = [n for n in names if n not in seen and launch.procs[n].poll() is None]
            if not absent or time.monotonic() > end or (cancel is not None and cancel.is_set()):
                return absent
            time.sleep(0.1)


def start_nodes(
    config,
    nodes=NODES,
    extra_args=None,
    env=None,
    *,
    bin_dir=None,
    output=None,
    domain: int | None = None,
    ready_timeout: float = 20.0,
    cancel: threading.Event | None = None,
    options: bringup.Options | None = None,
) -> Launch:
    """Start each node that exists as a child process; those that do not are reported, skipped.

    The nodes are :func:`bringup.plan`'s for ``options`` (namespace, viewer, sim time, rate;
    default :class:`bringup.Options`) with ``config`` as the params file ('' or None: none).
    The sim-time nodes start first; the simulator (which starts the clock) only once they are on
    the ROS graph, and it holds sim time at t0 until they all subscribe to its clock (each wait
    at most ``ready_timeout`` s; 0: all at once, no hold), so none misses the start.
    ``env`` is the base environment (default ``os.environ``); ``output`` a text stream for the
    prefixed lines (default stdout); ``bin_dir`` where the executables are (default the venv's);
    ``cancel`` an event that ends the wait early.
    """
    opts = dataclasses.replace(options or bringup.Options(), config=str(config or ""))
    launch = Launch(output, opts.namespace.strip("/") + "/" if opts.namespace else "")
    env = child_env(env, domain)
    todo = []
    for name in nodes:
        why = missing(name, bin_dir)
        if why:
            launch.skipped[name] = why
            launch.say("launcher", f"{name}: skipped: {why}")
        else:
            todo.append(name)
    plans = bringup.plan(opts, todo, ready_timeout)
    launch.tmp = tempfile.mkdtemp(prefix="aeroelastic-launch-")

    def start(node: NodeLaunch) -> None:
        import yaml

        path = Path(launch.tmp) / f"{node.name}.yaml"
        path.write_text(yaml.safe_dump(bringup.params_document(node)))
        launch._start(node.name, command(node.name, opts.config, extra_args, bin_dir, node=node,
                                         overrides=path), env)  # fmt: skip

    followers = [n for n in plans if n.name not in OWN_CLOCK]
    for node in followers:
        start(node)
    clocks = [n for n in plans if n.name in OWN_CLOCK]
    if clocks and followers and ready_timeout > 0:
        names = [n.name for n in followers]
        absent = wait_on_graph(launch, names, env, ready_timeout, cancel, opts.namespace)
        if absent:
            launch.say("launcher", f"not on the ROS graph yet: {', '.join(absent)}")
    if cancel is None or not cancel.is_set():
        for node in clocks:
            start(node)
    if launch.procs:
        launch.say("launcher", f"started {', '.join(launch.procs)}")
    return launch


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="aeroelastic-ros run",
        description="Start the nodes as separate processes; Ctrl-C stops them all.",
    )
    p.add_argument("config", nargs="?", default=None,
                   help="parameter file (default: the package's config/default.yaml; 'none': no "
                   "file, every node on its own defaults, the embedded wing)")  # fmt: skip
    for name in ("namespace", "viewer", "use_sim_time", "rate_factor", "bag"):  # demo.launch.py's
        default, text = bringup.ARGUMENTS[name]
        p.add_argument(f"--{name.replace('_', '-')}", default=default, help=text)
    p.add_argument(
        "--nodes",
        default=",".join(NODES),
        help=f"comma-separated subset of {','.join(NODES)} (default: all)",
    )
    p.add_argument("--domain", type=int, help="ROS_DOMAIN_ID for the children (0-232)")
    p.add_argument(
        "--bin-dir",
        help="where the node executables are (default: the venv's bin; "
        "for a colcon install: install/aeroelastic_ros/lib/aeroelastic_ros)",
    )
    p.add_argument(
        "--keep-going",
        action="store_true",
        help="keep the other nodes running when one fails (the exit code still says so)",
    )
    p.add_argument(
        "--ready-timeout",
        type=float,
        default=20.0,
        metavar="S",
        help="start the simulator once the other nodes are on the ROS graph, waiting at most "
        "S seconds (0: start all at once; default 20)",
    )
    return p


def main(argv=None) -> int:
    """``aeroelastic-ros run [CONFIG] [--namespace NS] [--viewer V] [--use-sim-time B]
    [--rate-factor R] [--bag DIR] [--nodes a,b] [--domain N] [--ros-args ...]`` (after run)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, extra = argv[:i], argv[i:]
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0)
    nodes = list(dict.fromkeys(n.strip() for n in args.nodes.split(",") if n.strip()))
    unknown = [n for n in nodes if n not in NODES]
    if unknown or not nodes:
        print(
            f"aeroelastic-ros run: error: unknown node '{unknown[0] if unknown else ''}', "
            f"expected some of {','.join(NODES)}",
            file=sys.stderr,
        )
        return 2
    from .model.config import load_wing, read_sections
    from .nodes.keys import check_node_sections

    try:  # the file, its wing and the nodes' sections before any node starts: file:line, key
        opts = bringup.options(args.config, args.namespace, args.viewer, args.use_sim_time,
                               args.rate_factor, args.bag)  # fmt: skip
        if opts.config and read_sections(opts.config)[0].get("/**"):
            load_wing(opts.config)
        if opts.config:
            check_node_sections(opts.config)
    except ValueError as e:
        print(f"aeroelastic-ros run: error: {e}", file=sys.stderr)
        return 2
    if args.domain is not None and not 0 <= args.domain <= 232:
        print(
            f"aeroelastic-ros run: error: --domain {args.domain} out of range [0, 232]",
            file=sys.stderr,
        )
        return 2
    if not 0.0 <= args.ready_timeout <= 3600.0:
        print(
            f"aeroelastic-ros run: error: --ready-timeout {args.ready_timeout} out of range "
            "[0, 3600]",
            file=sys.stderr,
        )
        return 2
    if args.bin_dir is not None and not Path(args.bin_dir).is_dir():
        print(
            f"aeroelastic-ros run: error: --bin-dir {args.bin_dir} is not a directory",
            file=sys.stderr,
        )
        return 2

    stop = threading.Event()
    got: list[int] = []
    handlers = {}

    def on_signal(signum, frame):
        got.append(signum)
        stop.set()

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            handlers[sig] = signal.signal(sig, on_signal)
    try:
        launch = start_nodes(
            opts.config,
            nodes,
            extra,
            bin_dir=args.bin_dir,
            domain=args.domain,
            ready_timeout=args.ready_timeout,
            cancel=stop,
            options=opts,
        )
        if not launch.procs:
            launch.say("launcher", "nothing to start")
            return 1
        failed = False
        while not stop.wait(0.1):
            exits = launch.poll_exits()
            failed = failed or any(rc != 0 for rc in exits.values())
            if failed and not args.keep_going:
                break
            if len(launch.exited_alone) == len(launch.procs):
                break
        rc = launch.stop()
        if failed or rc:
            return 1
        return 128 + got[0] if got else 0  # stopped by a signal: the shell's code (130: Ctrl-C)
    finally:
        for sig, h in handlers.items():
            signal.signal(sig, h)


if __name__ == "__main__":
    sys.exit(main())
