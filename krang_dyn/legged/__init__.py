"""Wheel-legged robots on :mod:`krang_dyn.model.rolling_contacts`: simulation and balancing."""
