"""rerun views of a wing run: live (nodes/rerun_bridge.py) and from a recorded bag (view.py).

``paths`` names the entities, ``chart`` draws 2-D axes, ``logging`` writes each view from arrays,
``collector`` turns ROS messages into those arrays, ``blueprint`` arranges the views.
"""
