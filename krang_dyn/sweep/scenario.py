"""A scenario: one simulated experiment, described as functions of a run's parameters.

A :class:`Scenario` says how to build the simulated robot (the *plant*), its
controller and initial state, the disturbance, how long to simulate, and how
to judge the result (the *verdict*: a flat mapping of named numbers).  Its
``defaults`` name every parameter it takes; a sweep varies some of them.

:func:`evaluate` runs one parameter set with one seed.  Nothing in it depends
on anything but its arguments (a fresh plant and controller each time, a
generator seeded by the run's seed), so the same ``(params, seed)`` gives the
same numbers on any worker, in any order.

The callables must be picklable to go to Dask workers: module-level
functions, or :func:`functools.partial` of them, not lambdas defined in a
notebook cell that workers cannot import.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError, SimulationError
from krang_dyn.model.robot import WheeledRobot
from krang_dyn.sim.integrators import WrenchFunction
from krang_dyn.sim.result import SimulationResult
from krang_dyn.sim.simulate import Controller, simulate

Params = Mapping[str, float | int]
Metrics = dict[str, float | int | bool]


@dataclass(frozen=True)
class Control:
    """What a controller factory returns.

    Attributes:
        controller: ``(t, q, u) -> tau`` (shape ``(n_torques,)`` [N m]) for the plant.
        q0: initial configuration of the plant, shape ``(model.nq,)``.
        control_period: the controller's hold interval [s], a multiple of the scenario's ``dt``.
    """

    controller: Controller
    q0: np.ndarray
    control_period: float

    def __post_init__(self) -> None:
        if not callable(self.controller):
            raise InvalidTypeError("Control.controller", "a callable (t, q, u) -> tau", type(self.controller).__name__)
        object.__setattr__(self, "control_period", checks.positive(self.control_period, "Control.control_period"))


_SIMULATE_OPTIONS = frozenset(inspect.signature(simulate).parameters)
_SCENARIO_ARGUMENTS = frozenset(
    ("robot", "q0", "duration", "dt", "controller", "control_period", "wrenches", "progress")
)
"""The arguments of :func:`simulate` the scenario itself gives (not ``options``)."""


@dataclass(frozen=True)
class Scenario:
    """A simulated experiment as functions of a run's parameters.

    Attributes:
        name: short name (stored with the results).
        defaults: every parameter the scenario takes -> its default value.
        robot: ``params -> WheeledRobot``, the simulated plant (built per run).
        controller: ``(plant, params, rng) -> Control``; ``rng`` is the run's
            generator (sensor noise, say).
        disturbance: ``(plant, params) -> {frame: f(t) -> (6,)}``, wrenches for
            :func:`~krang_dyn.sim.simulate.simulate` (force [N]; torque [N m],
            world axes at the frame origin).
        verdict: ``(result, plant, params) -> Metrics``, flat name -> number or bool.
        failure: ``(error, plant, params) -> Metrics``: the verdict of a run whose
            simulation stopped (:class:`RuntimeError`, e.g. it diverged); same keys.
        duration: simulated time [s].  dt: simulation step [s].
        options: extra keyword arguments of :func:`simulate`.
        torque_limits: the plant's actuator limits of a run (see the attribute).
    """

    name: str
    defaults: Mapping[str, float | int]
    robot: Callable[[Params], WheeledRobot]
    controller: Callable[[WheeledRobot, Params, np.random.Generator], Control]
    disturbance: Callable[[WheeledRobot, Params], Mapping[str, WrenchFunction]]
    verdict: Callable[[SimulationResult, WheeledRobot, Params], Metrics]
    failure: Callable[[RuntimeError, WheeledRobot, Params], Metrics]
    duration: float
    dt: float = 1e-3
    options: Mapping[str, Any] = field(default_factory=dict)
    """Extra keyword arguments of :func:`simulate` (e.g. ``{"mu": 0.6}``)."""
    torque_limits: Callable[[WheeledRobot, Params], np.ndarray] | None = None
    """``(plant, params) -> (n_torques,)`` [N m]: the plant's saturating actuators
    (``simulate(..., torque_limits=...)``), per run; ``None``: none."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidTypeError("name", "a nonempty str", repr(self.name))
        checks.mapping(self.defaults, "defaults")
        for key, value in self.defaults.items():
            if not isinstance(key, str) or not key.isidentifier():
                raise InvalidInputError("defaults", "parameter names that are identifiers", repr(key))
            if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
                checks.real(value, f"defaults[{key!r}]")
        for role in ("robot", "controller", "disturbance", "verdict", "failure"):
            if not callable(getattr(self, role)):
                raise InvalidTypeError(role, "a callable", type(getattr(self, role)).__name__)
        object.__setattr__(self, "duration", checks.positive(self.duration, "duration"))
        object.__setattr__(self, "dt", checks.positive(self.dt, "dt"))
        checks.mapping(self.options, "options")
        taken = sorted(set(self.options) & _SCENARIO_ARGUMENTS)
        unknown = sorted(str(key) for key in self.options if key not in _SIMULATE_OPTIONS)
        if taken or unknown:
            raise InvalidInputError(
                "options",
                f"keyword arguments of simulate other than the scenario's own {sorted(_SCENARIO_ARGUMENTS)}",
                taken + unknown,
            )
        reserved = sorted({"run", "seed"} & set(self.defaults))
        if reserved:
            raise InvalidInputError("defaults", "parameter names other than 'run' and 'seed' (table columns)", reserved)

    def parameters(self, params: Params) -> dict[str, float | int]:
        """``params`` over the defaults; an unknown name is an error (a typo would vary nothing)."""
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise InvalidInputError("params", f"names among {sorted(self.defaults)}", unknown)
        return {**self.defaults, **params}


def evaluate(scenario: Scenario, params: Params, seed: int) -> Metrics:
    """Run ``scenario`` once with ``params`` (over its defaults) and ``seed``; return its verdict.

    The generator handed to the controller factory is ``numpy.random.default_rng(seed)``.
    """
    if not isinstance(scenario, Scenario):
        raise InvalidTypeError("scenario", "a Scenario", type(scenario).__name__)
    values = scenario.parameters(params)
    rng = np.random.default_rng(seed)
    plant = scenario.robot(values)
    control = scenario.controller(plant, values, rng)
    wrenches = scenario.disturbance(plant, values)
    options = dict(scenario.options)
    if scenario.torque_limits is not None:
        options["torque_limits"] = scenario.torque_limits(plant, values)
    try:
        result = simulate(
            plant,
            control.q0,
            duration=scenario.duration,
            dt=scenario.dt,
            controller=control.controller,
            control_period=control.control_period,
            wrenches=wrenches,
            progress=False,
            **options,
        )
    except RuntimeError as error:  # SimulationError is one: the model stopped holding
        cause = error.__cause__ if isinstance(error, SimulationError) else None
        if cause is None:
            return scenario.failure(error, plant, values)
        if isinstance(cause, RuntimeError):  # the controller stopped the run (a watchdog, an infeasible QP)
            return scenario.failure(cause, plant, values)
        raise  # a controller or wrench function that raised ValueError, TypeError, ...: a defect, not a verdict
    return scenario.verdict(result, plant, values)
