"""Stable import path; the code lives in :mod:`krang_dyn.sim.environment`."""

from krang_dyn.sim.environment import EnvironmentElement, Wall, with_payload

__all__ = ["EnvironmentElement", "Wall", "with_payload"]
