"""Ctrl-C under ``ros2 launch`` reaches each node twice: the terminal sends SIGINT to the whole
process group, and launch forwards one more to each node, a fraction of a second later, while
the node shuts down (the recorder finishes its bag). The nodes take them as one stop
(runner.REPEAT_S), finish their work and exit 0, and a signal after the node has finished does
not kill it with -2 on its way out (before: the recorder raised KeyboardInterrupt and left its
bag without metadata.yaml, and launch reported "process has died, exit code -2").
"""

from __future__ import annotations

import os
import signal
import time

from helpers import wait_for
from test_robustness_support import Proc, ros_args

from aeroelastic_ros.bag.layout import metadata_path


def test_a_doubled_ctrl_c_stops_every_node_cleanly(tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    bag = tmp_path / "bag"
    rec = Proc("recorder", ros_args(None, f"output:={bag}"), env, tmp_path,
               start_new_session=True)  # fmt: skip
    sim = Proc("simulator", ros_args(None), env, tmp_path, start_new_session=True)
    try:
        wait_for(lambda: "recording /wing/phase" in rec.out + rec.err or rec.poll() is not None,
                 90, "the recorder to subscribe")  # fmt: skip
        time.sleep(1.0)
        for p in (rec, sim):  # the terminal's, then launch's own, while the nodes shut down
            os.killpg(p.pid, signal.SIGINT)
        time.sleep(0.3)
        for p in (rec, sim):
            if p.poll() is None:
                os.kill(p.pid, signal.SIGINT)
        codes = {p.name: p.p.wait(timeout=60) for p in (rec, sim)}
        for p in (rec, sim):  # a late one, after the node is done or on its way out
            if p.poll() is None:
                os.kill(p.pid, signal.SIGINT)
    finally:
        for p in (rec, sim):
            p.kill()
    assert codes == {"recorder": 0, "simulator": 0}, (rec.err[-2000:], sim.err[-2000:])
    assert "Traceback" not in rec.err + sim.err, rec.err[-2000:] + sim.err[-2000:]
    assert os.path.isfile(metadata_path(str(bag)))  # the bag was finished
