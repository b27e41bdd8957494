"""Where a recording goes: an .rrd file, a gRPC address, a spawned viewer or a local server.

Viewers and servers this module starts bind 127.0.0.1 only (the SDK's own ``rr.spawn`` and
``rr.serve_grpc`` listen on 0.0.0.0), on the port given.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time

import rerun as rr

from ..core.bridge import MODES  # noqa: E402

LOCALHOST = "127.0.0.1"


def rerun_executable() -> str:
    """The rerun binary of the installed rerun-sdk (not its Python wrapper, which would leave
    the binary running when stopped), else ``rerun`` on PATH."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin:
        binary = os.path.join(os.path.dirname(spec.origin), "rerun")
        if os.access(binary, os.X_OK):
            return binary
    found = shutil.which("rerun")
    if not found:
        raise ValueError("the rerun command is not installed (pip install rerun-sdk)")
    return found


def proxy_url(port: int) -> str:
    return f"rerun+http://{LOCALHOST}:{port}/proxy"


def _tail(stream, lines: int = 3) -> str:
    """The last lines a process wrote to ``stream`` (a file), as one line."""
    if stream is None:
        return ""
    stream.seek(0)
    text = re.sub(r"\x1b\[[0-9;]*m", "", stream.read().decode("utf-8", "replace"))  # colours
    last = [ln.strip() for ln in text.splitlines() if ln.strip()][-lines:]
    return ": " + " | ".join(last) if last else ""


def wait_for_port(port: int, timeout_s: float, proc: subprocess.Popen | None = None,
                  stderr=None) -> None:  # fmt: skip
    """Block until something accepts TCP connections on 127.0.0.1:port; a rerun that exits
    first is reported with the last lines of its ``stderr`` (a file)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise ValueError(
                f"rerun exited with code {proc.returncode} before listening on {port}"
                f"{_tail(stderr)}"
            )
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex((LOCALHOST, port)) == 0:
                return
        time.sleep(0.1)
    raise ValueError(f"nothing listens on {LOCALHOST}:{port} after {timeout_s:.0f} s")


def start_local(kind: str, port: int, timeout_s: float = 20.0) -> subprocess.Popen:
    """Start ``rerun`` on 127.0.0.1:port: a viewer (``spawn``) or a gRPC proxy (``serve``)."""
    if not 1 <= int(port) <= 65535:
        raise ValueError(f"port = {port!r} is invalid: allowed 1-65535")
    args = [rerun_executable(), "--bind", LOCALHOST, "--port", str(int(port))]
    if kind == "serve":
        args.append("--serve-grpc")
    env = dict(os.environ, RERUN_APP_ONLY="true")
    err = tempfile.TemporaryFile()  # the viewer's own words, if it fails to start
    proc = subprocess.Popen(
        args,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=err,
        start_new_session=True,
    )
    try:
        wait_for_port(int(port), timeout_s, proc, err)
    except BaseException:  # also Ctrl-C while waiting: leave no server behind
        stop_local(proc)
        raise
    finally:
        err.close()
    return proc


def stop_local(proc: subprocess.Popen) -> None:
    """Stop a rerun process started by ``start_local`` (its whole process group)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


MIN_FREE_BYTES = 1 << 20  # rerun 0.41's save() blocks in native code, deaf to SIGINT, when the
# disk is full before its blueprint is written (a 64 KiB tmpfs: still there 40 s after SIGINT)


def open_sink(
    rec: rr.RecordingStream,
    mode: str,
    blueprint,
    *,
    url: str = "",
    rrd_path: str = "",
    port: int = 9876,
) -> subprocess.Popen | None:
    """Point ``rec`` at the sink; returns the rerun process started for spawn/serve (or None).

    Raises ValueError with a one-line reason for a bad mode, path or address."""
    if mode == "save":
        if not rrd_path:
            raise ValueError("mode 'save' needs rrd_path")
        folder = os.path.dirname(os.path.abspath(rrd_path))
        if not os.path.isdir(folder):
            raise ValueError(f"rrd_path {rrd_path!r}: folder {folder!r} does not exist")
        st = os.statvfs(folder)
        if st.f_bavail * st.f_frsize < MIN_FREE_BYTES:  # rerun's save() then blocks for good
            raise ValueError(f"rrd_path {rrd_path!r}: {st.f_bavail * st.f_frsize} bytes free in "
                             f"{folder!r}, less than the {MIN_FREE_BYTES} a recording needs "
                             "to start")  # fmt: skip
        rec.save(rrd_path, default_blueprint=blueprint)
        return None
    if mode == "grpc":
        if not url.startswith(("rerun://", "rerun+http://", "rerun+https://")):
            raise ValueError(f"url {url!r} is invalid: expected rerun+http://HOST:PORT/proxy")
        rec.connect_grpc(url, default_blueprint=blueprint)
        return None
    if mode in ("spawn", "serve"):
        proc = start_local(mode, port)
        rec.connect_grpc(proxy_url(port), default_blueprint=blueprint)
        return proc
    raise ValueError(f"mode = {mode!r} is invalid: allowed {', '.join(MODES)}")


def close_sink(rec: rr.RecordingStream, proc: subprocess.Popen | None, mode: str) -> None:
    """Flush and close the recording; stop a server we started (a spawned viewer stays open)."""
    rec.flush(timeout_sec=10.0)
    rec.disconnect()
    if proc is not None and mode == "serve":
        stop_local(proc)
