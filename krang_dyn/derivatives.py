"""Stable import path; the code lives in :mod:`krang_dyn.analysis.derivatives`."""

from krang_dyn.analysis.derivatives import (
    ForwardDerivatives,
    InverseDerivatives,
    forward_dynamics_derivatives,
    inverse_dynamics_derivatives,
)

__all__ = ["ForwardDerivatives", "InverseDerivatives", "forward_dynamics_derivatives", "inverse_dynamics_derivatives"]
