"""Simulator: energy conservation, power balance, convergence order, events, hold, files."""

from __future__ import annotations

import csv

import numpy as np
import pinocchio as pin
import pytest

import krang
from krang_dyn.viz.plots import plot_result
from krang_dyn.errors import InvalidInputError, InvalidTypeError, SimulationError
from krang_dyn.sim.simulate import simulate


def _passive_start(robot):
    # Tilted away from the hanging (stable) pitch: the passive arms swing but stay smooth for
    # 5 s.  From an upright tilt they whip up to 400 rad/s and no 1 ms scheme keeps 1e-6.
    q = robot.configuration({**krang.POSES["zero"], "q_imu": np.pi - 0.3})
    u = np.zeros(robot.n_speeds)
    u[0], u[1] = 0.3, 0.5  # rolling and turning: exercises the planar root's chart
    return q, u


def _drift(result) -> float:
    energy = result.energy
    return float(np.abs(energy - energy[0]).max() / result.kinetic.max())


@pytest.fixture(scope="module")
def passive(robot):
    q, u = _passive_start(robot)
    # Hanging below the axle the rolling model is not Krang on the ground (a fall), but its
    # equations still conserve energy: record the events, do not stop at them.
    return simulate(robot, q, u, duration=5.0, dt=1e-3, progress=False, stop_on=())


def test_passive_energy_is_conserved(passive):
    # Relative to the largest kinetic energy (stricter than to E0, which holds ~1000 J of potential).
    assert _drift(passive) <= 1e-6
    assert np.abs(passive.work_actuators).max() == 0.0
    assert passive.kinetic.max() > 50.0  # the motion is not trivial


def test_a_wrong_inertia_in_the_dynamics_breaks_energy_conservation(robot, passive):
    """The energy is measured on the full model, the dynamics run on the speed model: 5 % more
    inertia of the torso in the latter alone must show as drift, or the check could not fail."""
    wrong = krang.load()
    speed = wrong.speed_model.model
    torso = speed.getJointId("torso_joint")
    inertia = speed.inertias[torso]
    speed.inertias[torso] = pin.Inertia(inertia.mass * 1.05, inertia.lever, inertia.inertia * 1.05)
    q, u = _passive_start(robot)
    result = simulate(wrong, q, u, duration=2.0, dt=1e-3, progress=False, stop_on=())
    assert _drift(result) > 100 * 1e-6


def test_power_balance_with_torques_and_push(robot):
    rng = np.random.default_rng(3)
    amplitude, frequency = 5 * rng.random(robot.n_torques), 1 + 3 * rng.random(robot.n_torques)

    def controller(t, q, u):
        # Sinusoids plus joint damping (torque k drives speed k + 1 for the tree joints).
        return amplitude * np.sin(frequency * t) - 2.0 * np.concatenate(([0.0, 0.0], u[3:]))

    push = {
        "torso": lambda t: np.array([30.0, -10.0, 5.0, 0.0, 1.0, 0.0]) if 0.3 <= t < 0.5 else np.zeros(6),
        "left": lambda t: np.array([0.0, 5.0 * np.sin(t), 0.0, 0.0, 0.0, 0.0]),
    }
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.1})
    result = simulate(robot, q, duration=1.5, dt=1e-3, controller=controller, wrenches=push, progress=False, stop_on=())
    work = result.work_actuators + result.work_external
    assert np.abs(result.work_external).max() > 0.1 and np.abs(result.work_actuators).max() > 1.0
    assert np.abs(result.energy_balance_error).max() <= 1e-6 * max(np.abs(work).max(), result.kinetic.max())


def test_rk4_is_fourth_order_while_turning(robot):
    q = robot.configuration({**krang.POSES["home"], "q_imu": 0.3})
    u = np.zeros(robot.n_speeds)
    u[0], u[1], u[3] = 0.5, 2.0, 1.0
    finals = [simulate(robot, q, u, duration=0.2, dt=dt, progress=False, stop_on=()) for dt in (4e-3, 2e-3, 1e-3)]
    reference = simulate(
        robot, q, u, duration=0.2, dt=1e-3, method="adaptive", rtol=1e-12, atol=1e-13, progress=False, stop_on=()
    )
    errors = [np.abs(r.coordinates[-1] - reference.coordinates[-1]).max() for r in finals]
    assert 10 < errors[0] / errors[1] < 22 and 10 < errors[1] / errors[2] < 22
    assert errors[2] < 1e-8


def test_adaptive_conserves_energy(robot):
    q, u = _passive_start(robot)
    result = simulate(
        robot, q, u, duration=0.5, dt=1e-2, method="adaptive", rtol=1e-10, atol=1e-12, progress=False, stop_on=()
    )
    assert _drift(result) <= 1e-7


def test_joint_limit_crossing_is_an_event_and_stops_the_run(robot):
    q = robot.configuration({**krang.POSES["home"], "q_w": 0.02})
    u = np.zeros(robot.n_speeds)
    u[robot.speed_names.index("q_w")] = -1.0  # towards its lower limit, 0
    result = simulate(robot, q, u, duration=0.05, dt=1e-3, progress=False)
    (event,) = result.events
    assert event.kind == "joint_limit" and event.subject == "q_w" and not result.ok and result.stopped
    # 0.02 rad + 1 mrad tolerance at about 1 rad/s, located inside the step that detected it
    assert 0.015 < event.t < 0.03 and result.t[-2] < event.t <= result.t[-1]
    assert result.coordinate("q_w")[-1] < -1e-3 <= result.coordinate("q_w")[-2]


def test_controller_is_held_between_samples(robot):
    calls = []

    def controller(t, q, u):
        calls.append(t)
        return np.full(robot.n_torques, float(len(calls)))

    result = simulate(
        robot,
        krang.load().configuration(krang.POSES["home"]),
        duration=0.02,
        dt=1e-3,
        controller=controller,
        control_period=5e-3,
        progress=False,
        stop_on=(),
    )
    np.testing.assert_allclose(calls, [0.0, 0.005, 0.01, 0.015], atol=1e-12)
    np.testing.assert_array_equal(result.tau[:5, 0], 1.0)
    np.testing.assert_array_equal(result.tau[5:10, 0], 2.0)


def test_files_and_plots(robot, tmp_path):
    result = simulate(robot, robot.configuration(krang.POSES["home"]), duration=0.05, dt=1e-3, progress=False)
    data = np.load(result.save_npz(tmp_path / "run.npz"))
    np.testing.assert_array_equal(data["u"], result.u)
    assert tuple(data["coordinate_names"]) == result.coordinate_names
    with result.save_csv(tmp_path / "run.csv").open() as stream:
        rows = list(csv.reader(stream))
    assert len(rows) == len(result.t) + 1 and "normal_left" in rows[0] and "u_q_imu" in rows[0]
    assert float(rows[-1][rows[0].index("q_imu")]) == pytest.approx(result.coordinate("q_imu")[-1])
    paths = plot_result(result, tmp_path / "plots", pitch=robot.speed_names[robot.unactuated_speed])
    assert {p.name for p in paths} == {
        "pitch.png",
        "position.png",
        "heading.png",
        "torques.png",
        "energy.png",
        "reactions.png",
    }
    assert all(p.stat().st_size > 1000 for p in paths)
    # Without a pitch name (a robot's own names, no default) there is no pitch figure.
    assert "pitch.png" not in {p.name for p in plot_result(result, tmp_path / "plots-no-pitch")}


def test_bad_input(robot):
    q = robot.configuration({})
    for argument, kwargs in (
        ("control_period", {"control_period": 1.5e-3}),
        ("u0", {"u0": np.zeros(3)}),
        ("wrenches", {"wrenches": {"nose": lambda t: np.zeros(6)}}),
        ("method", {"method": "euler"}),
        ("duration", {"duration": -1.0}),
        ("duration", {"duration": 1e9, "dt": 1e-6}),
        ("stop_on", {"stop_on": ("fall", "crash")}),
    ):
        with pytest.raises(InvalidInputError) as caught:
            simulate(robot, q, **{"duration": 0.01, **kwargs})
        assert caught.value.argument == argument
    # what the controller returns is checked at each call: the run ends there, the cause named
    with pytest.raises(SimulationError) as stopped:
        simulate(robot, q, duration=0.01, controller=lambda t, q, u: np.zeros(2))
    assert isinstance(stopped.value.__cause__, InvalidInputError)
    assert stopped.value.__cause__.argument == "controller output" and stopped.value.t == 0.0
    for argument, kwargs in (
        ("wrenches['torso']", {"wrenches": {"torso": np.zeros(6)}}),
        ("controller", {"controller": "lqr"}),
        ("stop_on", {"stop_on": "fall"}),
        ("environment", {"environment": {"wall": 1}}),
        ("environment[0]", {"environment": [object()]}),
        ("robot", {"robot": "krang"}),
    ):
        with pytest.raises(InvalidTypeError) as caught:
            simulate(**{"robot": robot, "q0": q, "duration": 0.01, **kwargs})
        assert caught.value.argument == argument
