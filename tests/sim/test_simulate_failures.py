"""A run that fails midway keeps what it computed.

An exception from the code the run calls (controller, wrench function, environment), or a
value it returns that the run cannot use, ends ``simulate`` with a ``SimulationError``: the
time, the cause chained, and the samples up to the last good one.  The partial result is
held to a run of the same length that did not fail (the same arithmetic on the same inputs,
computed without the failure), and it is saved, loaded and exported like any other.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate

import krang_dyn
from krang_dyn.errors import InvalidInputError, InvalidTypeError, SimulationError
from krang_dyn.sim.result import load_result
from krang_dyn.sim.simulate import simulate
from krang_dyn.viz import playback
from krang_dyn.viz.html_export import export_html

DT = 1e-3
FAIL_AT = 0.05


class Boom(Exception):
    """The user's own exception."""


def _push(t: float) -> np.ndarray:
    return np.array([5.0 * np.sin(20 * t), 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def start(robot):
    return robot.configuration({"q_imu": 0.05})


def _reference(robot, start, duration):
    """The same run, not failing, stopped at ``duration``."""
    return simulate(robot, start, duration=duration, dt=DT, wrenches={"torso": _push}, stop_on=(), progress=False)


def _failing(kind: str, robot):
    """Keyword arguments of a run whose user code fails at :data:`FAIL_AT` in the way ``kind`` says."""
    zero = np.zeros(robot.n_torques)

    def controller(t, q, u):
        if t >= FAIL_AT - 1e-12:
            if kind == "controller raises":
                raise Boom("no torques today")
            return {"controller NaN": np.full(robot.n_torques, np.nan), "controller shape": np.zeros(3)}[kind]
        return zero

    def wrench(t):
        if kind == "wrench raises" and t >= FAIL_AT - 1e-12:
            raise Boom("the pusher broke")
        if kind == "wrench complex" and t >= FAIL_AT - 1e-12:
            return _push(t).astype(complex)
        if kind == "wrench bool" and t >= FAIL_AT - 1e-12:
            return np.ones(6, dtype=bool)
        return _push(t)

    class Element:
        def wrenches(self, robot, t, q, u):
            if t >= FAIL_AT - 1e-12:
                if kind == "environment raises":
                    raise Boom("the wall fell")
                return {"nose": np.zeros(6)}  # a frame the model does not have
            return {}

    kwargs = {"wrenches": {"torso": wrench}}
    if kind.startswith("controller"):
        kwargs["controller"] = controller
        kwargs["control_period"] = DT
    if kind.startswith("environment"):
        kwargs["environment"] = [Element()]
    return kwargs


CASES = {
    # kind: (cause class, the cause's argument or None for the user's exception)
    "controller raises": (Boom, None),
    "controller NaN": (InvalidInputError, "controller output"),
    "controller shape": (InvalidInputError, "controller output"),
    "wrench raises": (Boom, None),
    "wrench complex": (InvalidTypeError, "wrenches['torso']"),
    "wrench bool": (InvalidTypeError, "wrenches['torso']"),
    "environment raises": (Boom, None),
    "environment frame": (InvalidInputError, "environment[0].wrenches(...)"),
}


@pytest.mark.parametrize("kind", sorted(CASES))
def test_a_failing_call_ends_the_run_with_its_samples(robot, start, kind):
    cause, argument = CASES[kind]
    with pytest.raises(SimulationError) as caught:
        simulate(robot, start, duration=0.2, dt=DT, stop_on=(), progress=False, **_failing(kind, robot))
    error = caught.value
    assert isinstance(error.__cause__, cause)
    if argument is not None:
        assert error.__cause__.argument.startswith(argument)
    # The controller is called at the sample it fails at; a wrench function at an RK4 stage
    # within the step from the last good sample.
    assert FAIL_AT - 1e-12 <= error.t < FAIL_AT + DT
    partial = error.result
    last = partial.t[-1]
    assert partial.stopped and last < error.t + 1e-12 and last > FAIL_AT - 2 * DT - 1e-12
    reference = _reference(robot, start, last)
    assert len(reference.t) == len(partial.t)
    np.testing.assert_array_equal(partial.t, reference.t)
    np.testing.assert_array_equal(partial.q, reference.q)
    np.testing.assert_array_equal(partial.u, reference.u)


def test_the_partial_result_is_saved_and_viewed_like_any_other(robot, start, tmp_path):
    with pytest.raises(SimulationError) as caught:
        simulate(robot, start, duration=0.2, dt=DT, stop_on=(), progress=False, **_failing("controller raises", robot))
    partial = caught.value.result
    path = partial.save_npz(tmp_path / "partial.npz")
    loaded = load_result(path, robot.model)
    np.testing.assert_array_equal(loaded.q, partial.q)
    np.testing.assert_array_equal(loaded.t, partial.t)
    assert loaded.duration == partial.duration == 0.2 and loaded.stopped
    frames = playback.load_result(path, model=robot.model)
    page = export_html(robot, robot.urdf_path, tmp_path / "partial.html", frames)
    assert page.stat().st_size > 10_000


def test_a_failure_before_the_first_sample_carries_no_result(robot, start):
    with pytest.raises(SimulationError) as caught:
        simulate(robot, start, duration=0.01, controller=lambda t, q, u: 1 / 0, progress=False)
    assert isinstance(caught.value.__cause__, ZeroDivisionError) and caught.value.t == 0.0
    assert caught.value.result is None


def test_a_run_that_does_not_fail_is_unchanged_by_the_checks(robot, start):
    """Negative control of the comparison above: a different push gives a different run."""
    plain = _reference(robot, start, 0.02)
    other = simulate(robot, start, duration=0.02, dt=DT, wrenches={"torso": lambda t: 2 * _push(t)}, progress=False)
    assert not np.array_equal(plain.u, other.u)


def test_simulation_error_is_exported_and_an_unknown_adaptive_method_is_named(robot, start):
    assert krang_dyn.SimulationError is SimulationError
    with pytest.raises(InvalidInputError) as caught:
        simulate(robot, start, duration=0.01, method="adaptive", adaptive_method="Bogus")
    assert caught.value.argument == "adaptive_method"
    with pytest.raises(InvalidTypeError) as caught:
        simulate(robot, start, duration=0.01, method="adaptive", adaptive_method=3)
    assert caught.value.argument == "adaptive_method"
    # a solver class, as solve_ivp takes it, runs like its name
    by_class = simulate(robot, start, duration=2e-3, method="adaptive", adaptive_method=scipy.integrate.RK45)
    by_name = simulate(robot, start, duration=2e-3, method="adaptive", adaptive_method="RK45")
    np.testing.assert_array_equal(by_class.q, by_name.q)
    assert by_class.t[-1] == 2e-3
