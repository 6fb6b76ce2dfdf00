"""Wheel-legged robots on :mod:`krang_dyn.model.rolling_contacts`: a simulation loop.

They balance with the one control stack (:mod:`krang_dyn.control.balance`).
"""
