"""Simulation of the reduced dynamics: integrators, events, results."""
