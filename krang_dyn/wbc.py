"""Stable import path; the code lives in :mod:`krang_dyn.control.wbc`."""

from krang_dyn.control.wbc import Tick, WholeBodyController

__all__ = ["Tick", "WholeBodyController"]
