"""The nodes' ROS-free cores: what each node does, without rclpy (the nodes are thin shells).

* :mod:`.telemetry` — the four telemetry messages as CDR bytes, their decoding, loss accounting;
* :mod:`.simulation` — the simulator: sample clock, stepper, events, amplitude limit;
* :mod:`.pacing` — wall-clock pacing of a sample loop, lateness, real-time priority;
* :mod:`.injector` — the pulse injector's schedule;
* :mod:`.monitor` — the flutter monitor's stream bookkeeping.
"""
