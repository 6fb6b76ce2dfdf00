"""Stable import path; the code lives in :mod:`krang_dyn.sim`."""

from krang_dyn.sim.events import DEFAULT_STOP, EVENT_KINDS, Event
from krang_dyn.sim.result import SimulationResult, load_result
from krang_dyn.sim.simulate import simulate

__all__ = ["DEFAULT_STOP", "EVENT_KINDS", "Event", "SimulationResult", "load_result", "simulate"]
