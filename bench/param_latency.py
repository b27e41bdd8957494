"""How long the flutter monitor takes to answer SetParameters under load (issue 13, item 9).

The attack run saw one SetParameters answered after 5.1 s. This starts the five nodes as the
main job does (``launcher.start_nodes``, config/default.yaml at 1 kHz, a 0.02 blast every
``--period`` s so the monitor's sweep worker identifies decay after decay), optionally beside CPU
hogs (one busy loop each), and calls ``/flutter_monitor/set_parameters`` (``zeta_threshold``,
two valid values in turn) every 0.5 s, timing each answer; the baseline, in the same run and
the same way, is a bare rclpy node's ``set_parameters`` (``use_sim_time``; no work of its own).

    python -m bench.param_latency [--seconds 60] [--hogs 2] [--out bench/results/param_latency.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BARE = "import rclpy, rclpy.node; rclpy.init(); n = rclpy.node.Node('bare_node'); rclpy.spin(n)"
HOG = "while True: pass"


def _client(node, name: str):
    from rcl_interfaces.srv import SetParameters

    cli = node.create_client(SetParameters, f"/{name}/set_parameters")
    if not cli.wait_for_service(timeout_sec=60.0):
        raise RuntimeError(f"{name}: no set_parameters service")
    return cli


def _call(node, cli, name: str, value: float | bool) -> float:
    """Seconds until the answer (30 s at most: then inf)."""
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    req = SetParameters.Request()
    if isinstance(value, bool):
        v = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    else:
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    req.parameters = [Parameter(name=name, value=v)]
    t0 = time.monotonic()
    fut = cli.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=30.0)
    if not fut.done() or not fut.result().results[0].successful:
        return float("inf")
    return time.monotonic() - t0


def stats(x: list[float]) -> dict:
    a = np.array(x)
    return {"calls": len(a), "p50_ms": round(1e3 * float(np.median(a)), 1),
            "p99_ms": round(1e3 * float(np.percentile(a, 99)), 1),
            "max_ms": round(1e3 * float(a.max()), 1)}  # fmt: skip


def run(seconds: float, hogs: int, period: float, domain: int, work: Path) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(work / "ros_log"), PYTHONUNBUFFERED="1")  # fmt: skip
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    import rclpy

    from aeroelastic_ros.launcher import start_nodes

    args = {"pulse_injector": [f"period_s:={period}", "periodic_amplitude:=0.02"],
            "recorder": [f"output:={work / 'bag'}"],
            "rerun_bridge": ["mode:=save", f"rrd_path:={work / 'run.rrd'}"]}  # fmt: skip
    args = {n: [x for a in v for x in ("-p", f"{n}:{a}")] for n, v in args.items()}
    log = open(work / "launch.log", "w")
    launch = start_nodes(ROOT / "config" / "default.yaml", extra_args=args, env=env, output=log)
    side = [subprocess.Popen([sys.executable, "-c", BARE], env=env)]
    side += [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(hogs)]
    rclpy.init()
    node = rclpy.create_node("param_latency")
    try:
        mon, bare = _client(node, "flutter_monitor"), _client(node, "bare_node")
        time.sleep(5.0)  # sim time running, the first decays on their way
        got = {"flutter_monitor": [], "bare rclpy node": []}
        end, i = time.monotonic() + seconds, 0
        while time.monotonic() < end:
            value = 0.003 if i % 2 else 0.004
            got["flutter_monitor"].append(_call(node, mon, "zeta_threshold", value))
            got["bare rclpy node"].append(_call(node, bare, "use_sim_time", False))
            i += 1
            time.sleep(0.5)
        alive = launch.alive()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in side:
            p.kill()
        launch.stop()
        log.close()
    return {"seconds": seconds, "hogs": hogs, "blast_period_s": period, "nodes_alive": alive,
            **{k: stats(v) for k, v in got.items()}}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.param_latency", description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--hogs", type=int, default=0, help="CPU hogs beside the nodes")
    ap.add_argument("--period", type=float, default=1.5, help="seconds between two blasts")
    ap.add_argument("--domain", type=int, default=230)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="param-latency-") as d:
        res = run(a.seconds, a.hogs, a.period, a.domain, Path(d))
    for k in ("flutter_monitor", "bare rclpy node"):
        s = res[k]
        print(f"{k:16} {s['calls']} calls: p50 {s['p50_ms']} ms, p99 {s['p99_ms']} ms, "
              f"max {s['max_ms']} ms")  # fmt: skip
    ratio = res["flutter_monitor"]["p99_ms"] / max(res["bare rclpy node"]["p99_ms"], 1e-3)
    print(f"p99 ratio monitor / bare: {ratio:.1f}x ({a.hogs} hogs; nodes alive: "
          f"{res['nodes_alive']})")  # fmt: skip
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
