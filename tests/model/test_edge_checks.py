"""The public methods' checks: a NaN, an infinity or a magnitude beyond the limit in any single
entry of any argument gives the named error, although ``forward_dynamics``, ``nonlinear_effects``,
``coriolis_matrix`` and ``inverse_dynamics`` test finiteness on their result."""

from __future__ import annotations

import numpy as np
import pytest

from krang_dyn.errors import InvalidInputError
from tests.conftest import random_state


@pytest.fixture(scope="module")
def arguments(robot):
    q, u = random_state(robot, np.random.default_rng(3))
    return {
        "q": q,
        "u": u,
        "tau": np.linspace(-2.0, 2.0, robot.n_torques),
        "udot": np.linspace(1.0, -1.0, robot.n_speeds),
    }


CALLS = {
    "forward_dynamics": (("q", "u", "tau"), lambda robot, a: robot.forward_dynamics(a["q"], a["u"], a["tau"])),
    "nonlinear_effects": (("q", "u"), lambda robot, a: robot.nonlinear_effects(a["q"], a["u"])),
    "coriolis_matrix": (("q", "u"), lambda robot, a: robot.coriolis_matrix(a["q"], a["u"])),
    "inverse_dynamics": (("q", "u", "udot"), lambda robot, a: robot.inverse_dynamics(a["q"], a["u"], a["udot"])),
    "mass_matrix": (("q",), lambda robot, a: robot.mass_matrix(a["q"])),
    "gravity": (("q",), lambda robot, a: robot.gravity(a["q"])),
    "ee_jacobian": (("q",), lambda robot, a: robot.ee_jacobian(a["q"], "left")),
}


@pytest.mark.filterwarnings("error")  # the named error alone: no numpy warning before it
@pytest.mark.parametrize("bad", [np.nan, np.inf, 1.01e100])  # and beyond the magnitude limit (krang_dyn.checks)
@pytest.mark.parametrize("method", list(CALLS))
def test_every_entry_of_every_argument_is_checked(robot, arguments, method, bad):
    names, call = CALLS[method]
    for name in names:
        for index in range(len(arguments[name])):
            spoiled = dict(arguments)
            spoiled[name] = arguments[name].copy()
            spoiled[name][index] = bad
            with pytest.raises(InvalidInputError) as caught:
                call(robot, spoiled)
            assert caught.value.argument == name, (method, name, index)


def test_clean_arguments_pass(robot, arguments):
    for names, call in CALLS.values():
        assert np.isfinite(
            np.asarray(getattr(call(robot, arguments), "generalized_forces", call(robot, arguments)))
        ).all()
