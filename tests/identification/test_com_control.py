"""The balance controller on com_from_balance's estimate, run on the perturbed plant it was estimated from.

The plant is the perturbed Krang of ``test_com.py`` (same seed). A :class:`BalanceController`
balances about the pitch its own model says balances the target pose. On the plant that pitch is
off by ``d = theta_plant - theta_model``, and the plant can stand still only at its own balanced
pitch (any other pitch tilts it over unless the wheels accelerate). The LQR on
``e = (s, psi, theta - theta_model, rates)`` then stands still where both wheel torques are zero:

    K_s s + K_psi psi + K_theta d = 0    (one row per wheel),

so the base does not keep driving: it rolls to a fixed offset ``s = -(K^{-1} K_theta)_s d`` from
its target and stops there. The offset is the controller's error made visible in metres.
The estimate predicts the balanced pitch within 2 mrad at held-out poses (``test_com.py``), so
its controller's offset is at most ``|(K^{-1} K_theta)_s| * 2 mrad`` (Krang: about 4 m/rad, so
8 mm); the nominal model is off by up to several mrad at these poses, and its controller stops
up to a few centimetres away.

The judge is the plant's own physics: at the end the plant is at rest, its wheel torques have
vanished, its pitch is the plant's balanced pitch (``find_equilibrium`` on the plant, which no
controller sees) at the joint angles it holds, and its offset is the one the steady-state
equation gives for that pitch. The negative control is an estimate from balanced poses of the
nominal model itself: it learns nothing about the plant, and its controller stops as far off as
the nominal one.
"""

import numpy as np
import pytest

import krang
from krang_dyn import BalanceController, find_equilibrium, simulate
from krang_dyn.identification import com_from_balance
from tests.identification.conftest import perturbed

ACCURACY = 2e-3
"""The balanced pitch the estimate predicts at held-out poses, within this of the plant's [rad] (test_com.py)."""

DURATION = 4.0
"""Long enough for the base's slowest mode to settle within a millimetre [s]."""


@pytest.fixture(scope="module")
def case():
    robot = krang.load()
    rng = np.random.default_rng(0)
    plant = perturbed(robot, rng)
    home = krang.POSES["home"]
    names = [robot.speed_names[k] for k in robot.layout.joints]
    model = robot.model
    index = [model.joints[robot.joint_coordinate_ids[name]].idx_q for name in names]
    low, high = model.lowerPositionLimit[index] + 0.05, model.upperPositionLimit[index] - 0.05

    def pose():  # within the joint limits, which the simulation enforces
        while True:
            values = np.array([home.get(name, 0.0) for name in names]) + rng.uniform(-0.4, 0.4, len(names))
            if ((values > low) & (values < high)).all():
                return dict(zip(names, values.tolist(), strict=True))

    def measured(truth, poses):
        return [
            robot.configuration({**p, "q_imu": find_equilibrium(truth, p).pitch + 1e-3 * rng.standard_normal()})
            for p in poses
        ]

    train, held_out = [pose() for _ in range(30)], [pose() for _ in range(10)]
    estimate = com_from_balance(robot, measured(plant, train), pitch_noise=1e-3)
    blind = com_from_balance(robot, measured(robot, train), pitch_noise=1e-3)  # poses of the nominal model
    models = {"nominal": robot, "estimate": estimate.robot, "blind": blind.robot}
    return plant, names, models, held_out


def _stand(plant, names, model, pose):
    """Run ``BalanceController(model, pose)`` on the plant from its balanced configuration.

    Returns ``(offset from the target [m], offset the steady-state equation gives [m], offset per rad of
    balance-pitch error [m/rad])`` after the plant's physics is checked: at rest, no wheel torque, the
    plant's own balanced pitch at the joint angles it holds.
    """
    controller = BalanceController(model, pose)
    start = find_equilibrium(plant, pose)
    run = simulate(plant, start.q, duration=DURATION, dt=None, controller=controller, progress=False)
    assert run.t[-1] == pytest.approx(DURATION), run.events  # it balanced to the end
    column = {name: k for k, name in enumerate(run.coordinate_names)}
    final = run.coordinates[-1]
    # at rest: the base (forward speed, heading and pitch rates) within 1 mm/s, the arms' last wobble within 1e-2 rad/s
    assert np.abs(run.u[-1, :3]).max() < 1e-3 and np.abs(run.u[-1]).max() < 1e-2, run.u[-1]
    wheels = run.tau[-1, list(plant.layout.wheel_torques)]
    # a 2 mrad tilt held without rolling would take m g l 2e-3, above 1 N m (162 kg, l about 0.4 m); what is left is
    # the arms' last wobble (measured up to 0.025 N m)
    assert np.abs(wheels).max() < 0.1, wheels
    held = {name: final[column[name]] for name in names}
    pitch = final[column["q_imu"]]
    assert abs(pitch - find_equilibrium(plant, held).pitch) < 1e-4  # the plant's balance, not the model's
    K = controller.gains.wheel  # rows: wheels; columns: s, psi, theta, rates
    target = controller.equilibrium.coordinates
    offset = (final[column["x0"]] - target["x0"], final[column["y0"]] - target["y0"])
    along = offset[0] * np.cos(final[column["psi"]]) + offset[1] * np.sin(final[column["psi"]])
    per_rad = -np.linalg.solve(K[:, :2], K[:, 2])[0]
    return along, per_rad * (pitch - controller.equilibrium.pitch), abs(per_rad)


def _check(plant, names, models, pose):
    offsets, bound = {}, 0.0
    for name, model in models.items():
        along, predicted, per_rad = _stand(plant, names, model, pose)
        if name == "estimate":
            bound = per_rad * ACCURACY
        # the offset is the steady-state equation's for the pitch the plant settled at (the slowest mode's
        # last millimetre aside)
        assert abs(along - predicted) < 1e-3 + 0.05 * abs(predicted), (name, along, predicted)
        offsets[name] = along
    return offsets, bound


def test_estimate_holds_position_where_the_nominal_rolls_away(case):
    plant, names, models, held_out = case
    # the held-out pose where the nominal model's balanced pitch is furthest from the plant's
    error = [abs(find_equilibrium(plant, p).pitch - find_equilibrium(models["nominal"], p).pitch) for p in held_out]
    pose = held_out[int(np.argmax(error))]
    assert max(error) > 2 * ACCURACY
    offsets, bound = _check(plant, names, models, pose)
    assert abs(offsets["estimate"]) < bound, (offsets, bound)
    assert abs(offsets["nominal"]) > 2 * bound, (offsets, bound)
    assert abs(offsets["blind"]) > 2 * bound, (offsets, bound)  # negative control


@pytest.mark.slow
def test_estimate_holds_position_at_every_held_out_pose(case):
    plant, names, models, held_out = case
    table = []
    for pose in held_out:
        offsets, bound = _check(plant, names, models, pose)
        assert abs(offsets["estimate"]) < bound, (offsets, bound)
        table.append([offsets["nominal"], offsets["estimate"], offsets["blind"]])
    nominal, estimate, blind = np.abs(np.array(table)).T
    rms = lambda v: float(np.sqrt(np.mean(v**2)))  # noqa: E731
    assert rms(nominal) > 3 * rms(estimate) and rms(blind) > 3 * rms(estimate), table
    assert nominal.max() > 2 * bound and blind.max() > 2 * bound, table
