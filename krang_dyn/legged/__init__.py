"""Wheel-legged robots on :mod:`krang_dyn.model.rolling_contacts`: balancing (they run through :mod:`krang_dyn.sim`)."""
