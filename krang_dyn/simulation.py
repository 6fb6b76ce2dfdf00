"""Stable import path; the code lives in :mod:`krang_dyn.sim.simulation`."""

from krang_dyn.sim.simulation import JointLimitEvent, SimulationResult, simulate

__all__ = ["JointLimitEvent", "SimulationResult", "simulate"]
