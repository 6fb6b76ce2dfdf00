"""One robot used from several threads gives the numbers it gives serially.

Each thread evaluates on its own Pinocchio data and its own copy of the speed
model (whose gravity carries the turning term of each call), so a thread
switch between writing that term and running the algorithm cannot mix two
states.  The reference is the same robot called serially, before any thread
touched it; the switch interval is shortened so that threads interleave inside
every call.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pinocchio as pin
import pytest

import krang
from tests.conftest import random_state

THREADS, STATES = 4, 4000


def _evaluate(robot, states, taus):
    """Per state: (udot, nonlinear effects, gravity, A, C, left Jacobian, centre of mass, torso
    velocity), concatenated to one row."""
    rows = []
    for (q, u), tau in zip(states, taus):
        rows.append(
            np.concatenate(
                [
                    robot.forward_dynamics(q, u, tau),
                    robot.nonlinear_effects(q, u),
                    robot.gravity(q),
                    robot.mass_matrix(q).ravel(),
                    robot.coriolis_matrix(q, u).ravel(),
                    robot.ee_jacobian(q, "left").ravel(),
                    robot.center_of_mass(q),
                    robot.frame_velocity(q, u, "torso"),
                ]
            )
        )
    return np.array(rows)


@pytest.fixture(scope="module")
def workload():
    robot = krang.load()  # a robot of its own: no other test has used it from this thread
    rng = np.random.default_rng(14)
    states = [random_state(robot, rng, speed=2.0) for _ in range(STATES)]
    taus = [rng.normal(scale=5.0, size=robot.n_torques) for _ in range(STATES)]
    return robot, states, taus, _evaluate(robot, states, taus)


def test_four_threads_give_the_serial_numbers(workload):
    robot, states, taus, serial = workload
    # Each thread walks the states from its own starting point, so at any time
    # the threads are at different states (different turning terms).
    orders = [np.roll(np.arange(STATES), k * STATES // THREADS) for k in range(THREADS)]

    def run(order):
        return order, _evaluate(robot, [states[i] for i in order], [taus[i] for i in order])

    for order, rows in _in_threads(run, orders):
        wrong = np.flatnonzero((rows != serial[order]).any(axis=1))
        assert wrong.size == 0, f"{wrong.size} of {STATES} states differ from the serial result"


def test_one_data_shared_by_the_threads_is_caught(workload, monkeypatch):
    """The comparison above can fail: with one Data for every thread, the two Pinocchio
    calls of ``frame_velocity`` (kinematics, then the frame's velocity) mix states.

    The threads are made to switch between those two calls (a zero sleep, which lets the
    others run): left to the scheduler, a loaded machine once ran them without a switch there."""
    robot, states, _, _ = workload
    shared = robot.model.createData()
    monkeypatch.setattr(type(robot.core), "data", property(lambda core: shared))
    serial = np.array([robot.frame_velocity(q, u, "torso") for q, u in states])
    frame_velocity = pin.getFrameVelocity

    def switching(*args):
        time.sleep(0)
        return frame_velocity(*args)

    monkeypatch.setattr(pin, "getFrameVelocity", switching)
    orders = [np.roll(np.arange(STATES), k * STATES // THREADS) for k in range(THREADS)]

    def run(order):
        return order, np.array([robot.frame_velocity(*states[i], "torso") for i in order])

    assert any((rows != serial[order]).any() for order, rows in _in_threads(run, orders))


def _in_threads(run, orders):
    """``run(order)`` for every order, one thread each, switching threads every microsecond."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        with ThreadPoolExecutor(THREADS) as pool:
            return list(pool.map(run, orders))
    finally:
        sys.setswitchinterval(interval)


def test_the_cores_two_forward_dynamics_paths_mix_safely_in_threads(workload):
    """The core sets up its ABA in C for plain arrays and in Python for views: both write the
    same per-thread speed model, so threads alternating between them must still agree with
    the serial numbers."""
    robot, states, taus, _ = workload
    core, B = robot.core, robot.input_matrix(robot.configuration())
    forces = [B @ tau for tau in taus]
    strided = [np.repeat(q, 2)[::2] for q, _ in states]  # the same values, a view the C path refuses

    def evaluate(order):
        return np.array(
            [core.forward_dynamics(strided[i] if i % 2 else states[i][0], states[i][1], forces[i]) for i in order]
        )

    serial = evaluate(range(STATES))
    orders = [np.roll(np.arange(STATES), k * STATES // THREADS) for k in range(THREADS)]
    for order, rows in _in_threads(lambda order: (order, evaluate(order)), orders):
        assert (rows == serial[order]).all()


def test_public_arrays_are_read_only(robot):
    for array in (
        robot.speed_map(robot.configuration()),
        robot.input_matrix(robot.configuration()),
        robot.full_input_matrix,
        robot.base.constraint_jacobian,
        robot.core.S,
        robot.core.B,
    ):
        assert not array.flags.writeable
        with pytest.raises(ValueError):
            array[0, 0] = 1.0


def test_results_are_fresh_arrays(robot):
    rng = np.random.default_rng(1)
    (q1, u1), (q2, u2) = random_state(robot, rng), random_state(robot, rng)
    first = robot.mass_matrix(q1), robot.nonlinear_effects(q1, u1), robot.gravity(q1)
    kept = [array.copy() for array in first]
    robot.mass_matrix(q2), robot.nonlinear_effects(q2, u2), robot.gravity(q2)
    for array, copy in zip(first, kept):
        np.testing.assert_array_equal(array, copy)


def test_a_wheel_legged_robot_in_threads_gives_the_serial_numbers():
    """The rolling-contact robot (Upkie) keeps its Data and last state per thread: four threads,
    each at different states, reproduce the serial forward dynamics and mass matrices."""
    pytest.importorskip("upkie_description")
    from tests.model.test_rolling_contacts import CROUCH, UPKIE_URDF, WHEELS, random_state
    from krang_dyn import load_robot

    robot = load_robot(UPKIE_URDF, WHEELS, stance=CROUCH, root="free_flyer")
    rng = np.random.default_rng(15)
    states = [random_state(robot, rng) for _ in range(60)]
    taus = [rng.normal(size=robot.n_torques) for _ in states]

    def evaluate(order):
        return order, np.array(
            [
                np.concatenate([robot.forward_dynamics(*states[i], taus[i]), robot.mass_matrix(states[i][0]).ravel()])
                for i in order
            ]
        )

    serial = evaluate(np.arange(len(states)))[1]
    orders = [np.roll(np.arange(len(states)), k * len(states) // THREADS) for k in range(THREADS)]
    for order, rows in _in_threads(evaluate, orders):
        assert (rows == serial[order]).all()
