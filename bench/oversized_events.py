"""Memory after refused oversized events (issue 13, item 4): does the simulator keep any?

    python -m bench.oversized_events [--batches 3] [--per-batch 300] [--mib 1.0]

Starts the installed simulator (config/default.yaml, 1 kHz) in a private ROS domain on loopback,
then publishes batches of events of ``--mib`` MiB each (valid JSON, refused for their size) on
``wing/events``, waiting between batches until the simulator's /diagnostics count every one as
received (answered, or counted past the malformed budget). Prints the
simulator's VmRSS before the first batch and after each, and its refusal count; the issue's
baseline was +53 MiB for good after 300 events of 1 MB. Not a test: it prints and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from .nodes import rss_mb  # VmRSS in MiB

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench.oversized_events")
    ap.add_argument("--batches", type=int, default=3)
    ap.add_argument("--per-batch", type=int, default=300)
    ap.add_argument("--mib", type=float, default=1.0)
    ap.add_argument("--domain", type=int, default=230)
    ap.add_argument("--out", default="")
    a = ap.parse_args(argv)
    from aeroelastic_ros import launcher

    env = launcher.child_env(domain=a.domain)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    cmd = [str(BIN / "simulator"), "--ros-args", "--params-file", str(ROOT / "config/default.yaml")]
    sim = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import String

    from aeroelastic_ros.nodes import qos

    rclpy.init()
    node = rclpy.create_node("oversized_probe")
    answers, received = [], [0]

    def on_diag(m):
        for st in m.status:
            if st.name == "simulator: integration":
                v = {kv.key: kv.value for kv in st.values}
                received[0] = int(v.get("events_received", 0))

    node.create_subscription(String, "/wing/event_feedback", answers.append, qos.EVENTS)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos.DIAGNOSTICS)
    pub = node.create_publisher(String, "/wing/events", qos.EVENTS)
    ex = EventsExecutor()
    ex.add_node(node)

    def spin_until(cond, timeout):
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        return cond()

    rows = []
    try:
        if not spin_until(lambda: pub.get_subscription_count() > 0, 30):
            raise SystemExit("the simulator never subscribed to wing/events")
        spin_until(lambda: False, 3.0)  # settle
        rows.append({"batch": 0, "sent": 0, "rss_mib": round(rss_mb(sim.pid), 1)})
        pad = "x" * int(a.mib * 1024 * 1024)
        sent = 0
        for b in range(1, a.batches + 1):
            for _ in range(a.per_batch):
                doc = {"schema": "aeroelastic_ros/event@1", "id": f"big-{sent}", "kind": "blast",
                       "amplitude": 0.01, "tau_p": 10.0, "pad": pad}  # fmt: skip
                pub.publish(String(data=json.dumps(doc)))
                sent += 1
                ex.spin_once(timeout_sec=0.0)
            spin_until(lambda s=sent: received[0] >= s, 120)  # every one taken and judged
            spin_until(lambda: False, 2.0)
            rss = round(rss_mb(sim.pid), 1)
            rows.append({"batch": b, "sent": sent, "received": received[0],
                         "answered": len(answers), "rss_mib": rss})  # fmt: skip
            print(rows[-1], flush=True)
        reasons = {json.loads(m.data).get("reason", "")[:60] for m in answers}
    finally:
        sim.send_signal(2)
        rc = sim.wait(timeout=20)
        node.destroy_node()
        rclpy.try_shutdown()
    res = {"mib_per_event": a.mib, "rows": rows, "reasons": sorted(reasons), "exit_code": rc}
    print(f"simulator RSS (MiB): {[r['rss_mib'] for r in rows]}; reasons {sorted(reasons)}")
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
