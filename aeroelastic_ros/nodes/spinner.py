"""An executor spun in a background thread that always stops.

``Executor.spin()`` in a thread, then ``Executor.shutdown()`` from another, races in rclpy 7.1:
``shutdown()`` destroys the executor's guard condition while the spinning thread may still be
waiting on it (ros2/rclpy#968, #205), and a test or a director that does this can hang. Here the
thread spins with a short timeout and checks a flag, so ``stop()`` only sets the flag, joins the
thread (bounded) and then shuts the executor down when nothing else uses it.
"""

import threading


class Spinner:
    """Spin ``executor`` in a daemon thread until :meth:`stop`."""

    def __init__(self, executor, period: float = 0.05):
        self.executor = executor
        self.period = period
        self._halt = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name="spinner")
        self.thread.start()

    def _run(self):
        context = self.executor.context
        while not self._halt.is_set() and context.ok():
            try:
                self.executor.spin_once(timeout_sec=self.period)
            except Exception:  # a handle destroyed by a shutdown elsewhere: nothing left to do
                if self._halt.is_set() or not context.ok():
                    return
                raise

    def stop(self, timeout: float = 5.0) -> bool:
        """Stop spinning; True when the thread ended within ``timeout`` seconds."""
        self._halt.set()
        self.thread.join(timeout)
        stopped = not self.thread.is_alive()
        if stopped:
            self.executor.shutdown(timeout_sec=1.0)
        return stopped
