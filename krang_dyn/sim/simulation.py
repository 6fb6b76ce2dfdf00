"""Former home of the simulator, kept as an import path.

The code lives in the modules of :mod:`krang_dyn.sim` (integrators, events, recording, result, simulate).
"""

from krang_dyn.sim.events import EVENT_KINDS, Event
from krang_dyn.sim.integrators import WrenchFunction
from krang_dyn.sim.result import SimulationResult, load_result
from krang_dyn.sim.simulate import Controller, simulate

__all__ = ["EVENT_KINDS", "Controller", "Event", "SimulationResult", "WrenchFunction", "load_result", "simulate"]
