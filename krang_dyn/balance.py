"""Stable import path; the code lives in :mod:`krang_dyn.control.balance`."""

from krang_dyn.control.balance import BalanceController, FullStateController, Reference

__all__ = ["BalanceController", "FullStateController", "Reference"]
