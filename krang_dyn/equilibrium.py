"""Stable import path; the code lives in :mod:`krang_dyn.analysis.equilibrium`."""

from krang_dyn.analysis.equilibrium import Equilibrium, NoEquilibriumError, find_equilibrium, holding_torques

__all__ = ["Equilibrium", "NoEquilibriumError", "find_equilibrium", "holding_torques"]
