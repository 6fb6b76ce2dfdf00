"""Krang's tree for the symbolic reference (:mod:`krang_dyn.symbolic`), its named sub-models and the command.

``TREE`` tells the reference which URDF joint is which frame of the report
"Equations Of Motion of Krang": ``1`` base (q_imu, the passive joint carrying
the wheel motors), ``2`` spine (q_w), ``3`` torso (q_torso), ``4l`` … ``10l`` and
``4r`` … ``10r`` the arms (q_1l … q_7l, q_1r … q_7r), ``EL``/``ER`` the end
effectors.  Needs the ``symbolic`` extra (SymPy)::

    python -m krang.symbolic build [--spec NAME] [a] [b]   # fill the disk cache, print timings
    python -m krang.symbolic closed-forms [NAME …]          # wip, wip_yaw, base_spine_torso
"""

from __future__ import annotations

from collections.abc import Sequence

from krang_dyn.errors import MissingExtraError

try:
    from krang_dyn import symbolic
    from krang_dyn.symbolic import NumericModel, Spec, Tree, TreeDescription, command
except MissingExtraError as error:
    if __name__ == "__main__":  # the command: one line with the pip install that brings SymPy
        raise SystemExit(f"python -m krang.symbolic: {error}") from None
    raise

from . import URDF_PATH, WHEEL_JOINTS

TREE = TreeDescription(
    name="krang",
    urdf_path=URDF_PATH,
    wheel_joints=WHEEL_JOINTS,
    joints={  # URDF joint -> (report frame, report coordinate)
        "base_joint": ("1", "q_imu"),
        "waist_joint": ("2", "q_w"),
        "torso_joint": ("3", "q_torso"),
        **{f"left_arm_{k}_joint": (f"{k + 3}l", f"q_{k}l") for k in range(1, 8)},
        **{f"right_arm_{k}_joint": (f"{k + 3}r", f"q_{k}r") for k in range(1, 8)},
        "left_ee_joint": ("EL", None),
        "right_ee_joint": ("ER", None),
    },
    motor_mount_joint="base_joint",
    end_effectors={"left": "EL", "right": "ER"},
)
"""Krang's URDF as the symbolic reference reads it."""

SPEEDS, COORDINATES, TORQUES = TREE.speeds, TREE.coordinates, TREE.torques
"""The report's 19 speeds, 22 coordinates and 18 torques, in equation order."""

FULL = symbolic.full_spec(TREE)
WIP = Spec("wip", ("wl", "wr", "1"), ("x", "q_imu"))
"""The planar wheeled inverted pendulum: base only, no turning."""
WIP_YAW = Spec("wip_yaw", ("wl", "wr", "1"), ("x", "psi", "q_imu"))
"""The wheeled inverted pendulum that turns."""
BASE_SPINE_TORSO = Spec("base_spine_torso", ("wl", "wr", "1", "2", "3"), ("x", "psi", "q_imu", "q_w", "q_torso"))
"""Base, spine and torso; arms left out."""
SPECS: dict[str, Spec] = {s.name: s for s in (FULL, WIP, WIP_YAW, BASE_SPINE_TORSO)}


def load_tree() -> Tree:
    """Krang's tree of report frames with its URDF's parameter values."""
    return symbolic.load_tree(TREE)


def numeric_model(route: str = "a", spec: Spec = FULL, cache: bool = True, verbose: bool = False) -> NumericModel:
    """Krang's compiled reference, route ``"a"`` or ``"b"`` (see :func:`krang_dyn.symbolic.numeric_model`)."""
    return symbolic.numeric_model(TREE, route, spec, cache=cache, verbose=verbose)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m krang.symbolic build | closed-forms`` (see :func:`krang_dyn.symbolic.command.main`)."""
    return command.main(TREE, SPECS, argv, prog="python -m krang.symbolic")


if __name__ == "__main__":
    raise SystemExit(main())
