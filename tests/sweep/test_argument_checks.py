"""Bad input to a scenario is a named error naming the argument; a failing controller is a defect."""

from __future__ import annotations

import math

import numpy as np
import pytest

import krang
from krang_dyn.errors import InvalidInputError, InvalidTypeError, SimulationError
from krang_dyn.sweep.scenario import Control, Scenario, evaluate
from krang_dyn.sweep.watch import Watchdog


def _scenario(controller, **changes):
    robot = krang.load()
    q0 = robot.configuration(krang.POSES["home"])
    fields = {
        "name": "probe",
        "defaults": {"gain": 1.0},
        "robot": lambda params: robot,
        "controller": lambda plant, params, rng: Control(controller(plant), q0, 1e-3),
        "disturbance": lambda plant, params: {},
        "verdict": lambda result, plant, params: {"samples": len(result.t)},
        "failure": lambda error, plant, params: {"failed": type(error).__name__},
        "duration": 0.01,
        **changes,
    }
    return Scenario(**fields)


def _zero(plant):
    return lambda t, q, u: np.zeros(plant.n_torques)


@pytest.mark.parametrize(
    ("error_type", "argument", "changes"),
    [
        (InvalidTypeError, "name", {"name": 3}),
        (InvalidInputError, "defaults['gain']", {"defaults": {"gain": math.nan}}),
        (InvalidInputError, "defaults", {"defaults": {"not a name": 1.0}}),
        (InvalidTypeError, "verdict", {"verdict": None}),
        (InvalidInputError, "duration", {"duration": -1.0}),
        (InvalidInputError, "dt", {"dt": 0.0}),
        (InvalidInputError, "options", {"options": {"dt": 1e-4}}),  # the scenario's own
        (InvalidInputError, "options", {"options": {"rtoll": 1e-6}}),  # a typo
    ],
)
def test_a_scenario_refuses_by_name(error_type, argument, changes):
    with pytest.raises(error_type) as caught:
        _scenario(_zero, **changes)
    assert caught.value.argument == argument


def test_a_control_refuses_by_name():
    with pytest.raises(InvalidTypeError) as caught:
        Control("lqr", np.zeros(3), 1e-3)
    assert caught.value.argument == "Control.controller"
    with pytest.raises(InvalidInputError) as caught:
        Control(lambda t, q, u: None, np.zeros(3), math.nan)
    assert caught.value.argument == "Control.control_period"


def test_a_controller_that_stops_the_run_is_a_verdict_and_one_that_breaks_is_not():
    assert evaluate(_scenario(_zero), {}, seed=0) == {"samples": 11}  # negative control: 0.01 s at 1 ms
    # a watchdog stopping a fallen run: the failure verdict, from the watchdog's own error
    fallen = _scenario(lambda plant: Watchdog(_zero(plant), plant, upright_pitch=1.0, fall_angle=0.1))
    assert evaluate(fallen, {}, seed=0) == {"failed": "RunStopped"}

    def broken(plant):
        def controller(t, q, u):
            raise KeyError("gain")

        return controller

    with pytest.raises(SimulationError) as caught:
        evaluate(_scenario(broken), {}, seed=0)
    assert isinstance(caught.value.__cause__, KeyError)
