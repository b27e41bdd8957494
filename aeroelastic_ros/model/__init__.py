"""The physics of aeroelastic_ros, free of ROS: parameters, modes, loads, state space, flutter."""

from .batch import History, simulate
from .loads import Blast, Gust1Cos, GustSharp, LoadSet
from .params import SPECS, Wing, make_wing
from .statespace import OUTPUTS, StateSpace, build
from .stepping import Stepper

__all__ = [
    "SPECS", "OUTPUTS", "Wing", "make_wing", "StateSpace", "build", "Stepper", "History",
    "simulate", "Blast", "Gust1Cos", "GustSharp", "LoadSet",
]  # fmt: skip
