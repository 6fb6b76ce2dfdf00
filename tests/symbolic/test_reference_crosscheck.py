"""The fast (Pinocchio) path vs the references the symbolic path stored in tests/data/reference_terms.npz.

Relative error of a term at a state: max |fast - reference| / max(max |reference|, 1),
(the floor of 1 in SI units only matters for all-zero terms, e.g. C u at rest).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

krang = pytest.importorskip("krang")
pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).resolve().parents[1] / "data" / "reference_terms.npz"
TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(DATA) as f:
        return {k: f[k] for k in f.files}


def fast_terms(robot, coords: dict[str, float], u: np.ndarray) -> dict[str, np.ndarray]:
    q = robot.configuration(coords)
    return {
        "A": robot.mass_matrix(q),
        "Cu": robot.coriolis_matrix(q, u) @ u,
        "Q": robot.gravity(q),
        "B": robot.input_matrix(q),
        "J_L": robot.ee_jacobian(q, "left", reference="world"),
        "J_R": robot.ee_jacobian(q, "right", reference="world"),
        "Cu_nle": robot.nonlinear_effects(q, u) - robot.gravity(q),
    }


def worst_errors(robot, reference: dict[str, np.ndarray]) -> dict[str, tuple[float, str]]:
    """Largest relative error of every term over the stored states, with the state's name."""
    names = list(reference["coordinate_names"])
    worst: dict[str, tuple[float, str]] = {}
    for i, state in enumerate(reference["state_names"]):
        coords = dict(zip(names, map(float, reference["coords"][i])))
        fast = fast_terms(robot, coords, reference["u"][i])
        for key, value in fast.items():
            ref = reference["Cu" if key == "Cu_nle" else key][i]
            err = float(np.abs(value - ref).max() / max(np.abs(ref).max(), 1.0))
            if err >= worst.get(key, (-1.0, ""))[0]:
                worst[key] = (err, str(state))
    return worst


def test_reference_file_is_small_and_complete(reference):
    assert DATA.stat().st_size < 2e6
    n = len(reference["state_names"])
    assert n >= 52 and reference["state_names"][0] == "zero/rest"
    assert reference["A"].shape == (n, 19, 19) and reference["B"].shape == (n, 19, 18)
    assert reference["J_L"].shape == reference["J_R"].shape == (n, 6, 19)
    assert tuple(reference["speed_names"]) == krang.SPEED_NAMES
    assert tuple(reference["torque_names"]) == krang.TORQUE_NAMES


def test_fast_path_matches_symbolic_references(reference):
    worst = worst_errors(krang.load(), reference)
    bad = {k: v for k, v in worst.items() if v[0] > TOLERANCE}
    assert not bad, f"relative errors above {TOLERANCE}: {bad}"


def test_cross_check_detects_a_one_percent_inertia_error(reference):
    """Perturb I_xx of the torso (about its com) by 1 % in the fast path's model: the check must fail."""
    robot = krang.load()
    model = robot.model
    joint = model.getJointId("torso_joint")
    inertia = model.inertias[joint]
    tensor = np.array(inertia.inertia)
    tensor[0, 0] *= 1.01
    model.inertias[joint] = pin.Inertia(inertia.mass, np.array(inertia.lever), tensor)
    assert model.inertias[joint].inertia[0, 0] == pytest.approx(tensor[0, 0])
    if hasattr(robot, "rebuild"):  # the fast path derives other models from ``model``
        robot.rebuild()
    worst = worst_errors(robot, reference)
    assert worst["A"][0] > 1e-6  # far above the tolerance
    assert worst["Cu"][0] > 1e-6
    assert worst["Q"][0] < TOLERANCE  # a rotational inertia does not change gravity
