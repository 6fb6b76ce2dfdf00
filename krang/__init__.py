"""Golem Krang: its URDF, names and poses, and :func:`load`.

>>> import krang
>>> robot = krang.load()
>>> q = robot.configuration(krang.POSES["home"])
>>> robot.mass_matrix(q).shape
(19, 19)
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from krang_dyn import WheeledRobot, load_robot


def _urdf_path() -> Path:
    """Krang's URDF as a file path.

    Installed from the wheel it is package data of this very package, ``krang/urdf/krang.urdf``
    (the wheel maps the repository's ``urdf/`` there); in a source tree (a clone, an editable
    install) it is the repository's ``urdf/krang.urdf`` beside ``krang/``.  Both are looked up
    from the ``krang`` that is imported, never from another copy on the path.
    """
    packaged = resources.files(__name__).joinpath("urdf", "krang.urdf")
    if packaged.is_file():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[1] / "urdf" / "krang.urdf"


URDF_PATH: Path = _urdf_path()
"""Path of Krang's URDF (a file), package data of :mod:`krang` (``urdf/krang.urdf`` in the
repository, written by ``scripts/generate_urdf.py`` from ``krang/parameters.toml``)."""

WHEEL_JOINTS = ("wheel_left_joint", "wheel_right_joint")
END_EFFECTOR_FRAMES = {"left": "left_ee", "right": "right_ee"}

JOINT_COORDINATES: dict[str, str] = {
    "base_joint": "q_imu",
    "waist_joint": "q_w",
    "torso_joint": "q_torso",
    **{f"left_arm_{k}_joint": f"q_{k}l" for k in range(1, 8)},
    **{f"right_arm_{k}_joint": f"q_{k}r" for k in range(1, 8)},
}
"""URDF joint name -> the report's coordinate name."""

SPEED_NAMES = (
    "x",
    "psi",
    "q_imu",
    "q_w",
    "q_torso",
    *(f"q_{k}l" for k in range(1, 8)),
    *(f"q_{k}r" for k in range(1, 8)),
)
TORQUE_NAMES = (
    "tau_l",
    "tau_r",
    "tau_w",
    "tau_torso",
    *(f"tau_{k}l" for k in range(1, 8)),
    *(f"tau_{k}r" for k in range(1, 8)),
)

POSES: dict[str, dict[str, float]] = {
    # All report coordinates zero: base and spine upright (y1 up), arms straight out sideways.
    "zero": {},
    # Arms hanging straight down beside the torso; the spine 0.1 rad off its
    # lower limit (0, upright), so that holding it does not sit on the limit.
    "home": {"q_w": 0.1, "q_1l": 1.5708, "q_2l": 1.5708, "q_1r": 1.5708, "q_2r": 1.5708},
    # Both arms stretched forward, horizontal.
    "arms_forward": {"q_2l": -1.5708, "q_2r": 1.5708},
    # Spine leaning forward, arms down: the centre of mass moves ahead of the base.
    "lean": {"q_w": 0.6, "q_1l": 1.5708, "q_2l": 1.5708, "q_1r": 1.5708, "q_2r": 1.5708},
}
"""Named joint poses (report coordinates, radians); missing coordinates are 0."""


def load(evaluation: str | None = None) -> WheeledRobot:
    """Krang's reduced whole-body model (19 speeds, 18 torques).

    ``evaluation``: ``None`` (the quasi-velocity model), or any evaluator of
    :func:`krang_dyn.load_robot` (``"projection"``, ``"rolling-contacts"``).
    """
    return load_robot(
        URDF_PATH,
        WHEEL_JOINTS,
        end_effector_frames=END_EFFECTOR_FRAMES,
        name="krang",
        joint_coordinates=JOINT_COORDINATES,
        motor_mount_joint="base_joint",
        evaluation=evaluation,
    )
