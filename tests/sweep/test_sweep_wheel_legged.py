"""Upkie (its pitch the free flyer's, its wheels at the end of its legs) through the sweep module
Krang's sweeps use: a scenario of its own, the watchdog on its pitch, the balance verdict.

The references are the physics of the runs, not this module's numbers: at rest on its
equilibrium with no push the robot stays balanced; a push of 30 N s on a 5 kg robot cannot be
recovered by wheels of 1.7 N m, and the watchdog (or the simulator's own events) stop the run.
"""

from __future__ import annotations

import numpy as np
import pytest

from krang_dyn import BalanceController, find_equilibrium
from krang_dyn.sweep.disturbances import Push
from krang_dyn.sweep.runner import run_serial
from krang_dyn.sweep.scenario import Control, Scenario
from krang_dyn.sweep.space import Grid
from krang_dyn.sweep.verdict import balance_verdict, failure_verdict
from krang_dyn.sweep.watch import RunStopped, Watchdog
from tests.third_party import UPKIE_CROUCH, load_upkie

PERIOD = 2e-3
FALL_ANGLE = 0.5


def _plant(params):
    return load_upkie()


def _controller(robot, params, rng):
    balance = BalanceController(robot, UPKIE_CROUCH, period=PERIOD)
    upright = balance.equilibrium.pitch
    return Control(Watchdog(balance, robot, upright, FALL_ANGLE), balance.equilibrium.q, PERIOD)


def _disturbance(robot, params):
    return {"base": Push(params["push_force"], 0.0, 0.1, 0.1)}


def _verdict(result, robot, params):
    upright = find_equilibrium(robot, UPKIE_CROUCH).pitch
    return balance_verdict(result, robot, upright_pitch=upright, start=0.1, end=0.2, tolerance=0.03)


def _failure(error, robot, params):
    return failure_verdict(error)


SCENARIO = Scenario(
    name="upkie-push",
    defaults={"push_force": 0.0},
    robot=_plant,
    controller=_controller,
    disturbance=_disturbance,
    verdict=_verdict,
    failure=_failure,
    duration=0.6,
    dt=PERIOD,
)


def test_a_sweep_of_upkie_pushes_recovers_the_nothing_and_not_the_blow():
    table = run_serial(SCENARIO, Grid({"push_force": [0.0, 300.0]}))
    calm, blow = table.sort_values("push_force").to_dict("records")
    assert calm["recovered"] and calm["peak_pitch"] < 1e-3
    assert not blow["recovered"]
    assert blow["fallen"] or blow["slip"] or blow["lift_off"] or blow["diverged"]


def test_the_watchdog_reads_the_free_flyers_pitch():
    upkie = load_upkie()
    upright = find_equilibrium(upkie, UPKIE_CROUCH).pitch
    watchdog = Watchdog(lambda t, q, u: np.zeros(upkie.n_torques), upkie, upright, FALL_ANGLE)
    tipped = upkie.configuration({**UPKIE_CROUCH, "pitch": upright + 0.6})
    assert watchdog.pitch(tipped) == pytest.approx(upkie.coordinate(tipped, "pitch"), abs=1e-12)
    watchdog(0.0, upkie.configuration({**UPKIE_CROUCH, "pitch": upright + 0.4}), np.zeros(upkie.n_speeds))
    with pytest.raises(RunStopped, match="fall"):
        watchdog(0.3, tipped, np.zeros(upkie.n_speeds))
