"""Independent symbolic reference for the reduced equations of motion of a tree on two wheels (SymPy, Kane's method).

This package shares no code with the fast (Pinocchio) path and calls no
Pinocchio: it reads the robot's URDF with :mod:`xml.etree`, told by a
:class:`TreeDescription` which joint is which frame (Krang's: :mod:`krang.symbolic`),
and builds

    A(q) u̇ + C(q, u) u + Q(q) = B(q) τ + J_L(q)ᵀ f_L + J_R(q)ᵀ f_R

for the speeds ``u = (x, ψ, joint speeds…)`` (``x`` forward quasi-velocity
[m/s], the rest [rad/s]) and the torques ``τ = (τ_l, τ_r, one per actuated
joint…)`` [N m].  ``Q = +dV/dq`` sits on the left-hand side; wrenches
``f = (force [N]; torque [N m])`` act at the origins of the end-effector frames
and are expressed, like the Jacobian rows (linear; angular velocity), in
world-aligned axes.

Two routes, as in the report "Equations Of Motion of Krang", must agree:
:func:`build_route_a` (by differentiation, :mod:`.route_a`) and
:func:`build_route_b` (the report's explicit forms, :mod:`.route_b`).  Both
write a :class:`Program` (:mod:`.program`) from the URDF tree (:mod:`.tree`) for a
sub-model (:mod:`.spec`) and return a :class:`KaneModel` (:mod:`.kane`);
:func:`numeric_model` compiles one to NumPy (:mod:`.numeric`, cached in the
user's cache directory), :func:`closed_forms` inlines a small one
(:mod:`.printing`) and :func:`is_identically_zero` decides whether two closed
forms agree (:mod:`.zero_test`).  :func:`command.main` is the command a robot
package runs with its description (``python -m krang.symbolic build``).
"""

from krang_dyn import errors

try:
    import sympy  # noqa: F401  (the symbolic extra)
except ImportError as error:
    raise errors.MissingExtraError("krang_dyn.symbolic", "symbolic", "sympy") from error

from .description import BASE_FRAMES, TreeDescription
from .kane import KaneModel
from .numeric import NumericModel, cache_dir, numeric_model, random_states
from .printing import closed_forms, print_closed_forms
from .program import Program
from .rotations import axis_rotation, rotation_z, skew
from .route_a import build_route_a
from .route_b import build_route_b
from .spec import Spec, full_spec
from .tree import GRAVITY, Frame, Tree, load_tree
from .variables import (
    BASE_COORDINATES,
    BASE_SPEEDS,
    WHEEL_TORQUES,
    accel_symbol,
    coord_symbol,
    speed_symbol,
    torque_name,
)
from .zero_test import is_identically_zero, trig_normal_form

__all__ = [
    "BASE_COORDINATES",
    "BASE_FRAMES",
    "BASE_SPEEDS",
    "GRAVITY",
    "WHEEL_TORQUES",
    "Frame",
    "KaneModel",
    "NumericModel",
    "Program",
    "Spec",
    "Tree",
    "TreeDescription",
    "accel_symbol",
    "axis_rotation",
    "build_route_a",
    "build_route_b",
    "cache_dir",
    "closed_forms",
    "coord_symbol",
    "full_spec",
    "is_identically_zero",
    "load_tree",
    "numeric_model",
    "print_closed_forms",
    "random_states",
    "rotation_z",
    "skew",
    "speed_symbol",
    "torque_name",
    "trig_normal_form",
]
