"""The timed calls shared by the pytest-benchmark files and the ratio runner.

Every workload is a zero-argument callable evaluated at one fixed, seeded state
of Krang (``q`` a leaning pose with every tree joint offset, random speeds
``u`` [m/s, rad/s] and torques ``tau`` [N m]); the raw-Pinocchio baselines get
the same state on the full model (``v = S u``, ``tau_full = B_full tau``).

Ratios are what the regression gate compares, because absolute times on a
shared machine drift by tens of percent while the ratio of two calls timed
back to back does not.  :data:`RATIOS` lists them: each is a numerator and a
denominator, both sums of workload names.

``KRANG_BENCH_SLOWDOWN`` (e.g. ``mass_matrix=3``) makes a workload repeat its
call that many times: a deliberate slow-down to show the gate fails.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

import krang
import krang_dyn

SLOWDOWN_ENV = "KRANG_BENCH_SLOWDOWN"
SEED = 20261212


@dataclass(frozen=True)
class Ratio:
    """A gated ratio: ``sum(time of numerator) / sum(time of denominator)``.

    Attributes:
        numerator, denominator: workload names.
        higher_is_better: True for "reference over ours" ratios (a slow-down of
            ours makes them shrink); the gate then watches the inverse.
        target: the goal, as ``(comparison, value)``, e.g. ``("<=", 1.5)``.
        description: what is compared, for the report.
        rounds: interleaved rounds for slow workloads (None: the runner's default).
        per_call: (items per numerator call, items per denominator call): the
            times are divided by these, e.g. ``(100, 1)`` for a batch of 100 states.
    """

    numerator: tuple[str, ...]
    denominator: tuple[str, ...]
    higher_is_better: bool = False
    target: tuple[str, float] | None = None
    description: str = ""
    rounds: int | None = None
    per_call: tuple[int, int] = (1, 1)


def state(robot=None) -> dict:
    """The benchmark state: ``robot``, ``q`` (nq,), ``u`` (n_speeds,), ``v`` (nv,),
    ``tau`` (n_torques,), ``tau_full`` (nv,), a second Pinocchio ``data`` for the baselines."""
    robot = krang.load() if robot is None else robot
    for name, count in _slowdowns().items():
        method = getattr(robot, name, None)
        if callable(method):  # slow the method itself, so every workload that calls it slows down
            robot.__dict__[name] = _repeat_method(method, count)
    rng = np.random.default_rng(SEED)
    coordinates = dict(krang.POSES["lean"])
    # Offsets on every tree joint so that no term is accidentally sparse or zero.
    for name in robot.speed_names[2:]:
        coordinates[name] = coordinates.get(name, 0.0) + float(rng.uniform(-0.3, 0.3))
    coordinates.update(x0=0.4, y0=-0.2, psi=0.3, theta_l=0.5, theta_r=-0.7)
    q = robot.configuration(coordinates)
    u = rng.uniform(-1.0, 1.0, robot.n_speeds)
    tau = rng.uniform(-5.0, 5.0, robot.n_torques)
    return {"robot": robot, "q": q, "u": u, "v": robot.speed_map @ u, "tau": tau,
            "tau_full": robot.full_input_matrix @ tau, "raw_data": robot.model.createData()}


def _slowdowns() -> dict[str, int]:
    text = os.environ.get(SLOWDOWN_ENV, "").strip()
    result = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, _, count = item.partition("=")
        try:
            result[name.strip()] = int(count)
        except ValueError:
            raise ValueError(f"{SLOWDOWN_ENV}: expected name=count entries, got {item!r}") from None
        if result[name.strip()] < 1:
            raise ValueError(f"{SLOWDOWN_ENV}: count for {name!r} must be >= 1, got {count}")
    return result


def _repeat_method(method: Callable, count: int) -> Callable:
    def slowed(*args, **kwargs):
        for _ in range(count - 1):
            method(*args, **kwargs)
        return method(*args, **kwargs)
    return slowed


def _repeat(function: Callable[[], object], count: int) -> Callable[[], object]:
    def slowed():
        for _ in range(count - 1):
            function()
        return function()
    return slowed


def _alternating(q: np.ndarray) -> Callable[[], np.ndarray]:
    """Two equal copies of ``q`` in turn: each call gets another array than the last.

    A controller hands every step a new configuration, so the robot's memo of
    the last checked ``q`` must not help a workload that repeats one call; the
    baselines get the same helper, so its cost appears on both sides.
    """
    arrays, turn = (q.copy(), q.copy()), [0]

    def next_q() -> np.ndarray:
        turn[0] ^= 1
        return arrays[turn[0]]
    return next_q


def dynamics_workloads(s: dict | None = None) -> dict[str, Callable[[], object]]:
    """Our reduced terms and Pinocchio's raw full-model calls at the same state.

    Names without a prefix are ours (:class:`krang_dyn.WheeledRobot` methods);
    ``pin_*`` are raw Pinocchio on the full model with its own ``Data``.  Every
    call gets a fresh configuration array (:func:`_alternating`).  The ``*_pair``
    workloads are what a controller does each step: the mass matrix and the
    nonlinear effects at one new configuration.
    """
    s = state() if s is None else s
    robot, q, u, tau = s["robot"], s["q"], s["u"], s["tau"]
    model, data, v, tau_full = robot.model, s["raw_data"], s["v"], s["tau_full"]
    frame = robot.model.getFrameId(robot.end_effector_frames["left"])
    next_q = _alternating(q)

    def reduced_pair():
        configuration = next_q()
        return robot.mass_matrix(configuration), robot.nonlinear_effects(configuration, u)

    def raw_pair():
        configuration = next_q()
        return pin.crba(model, data, configuration), pin.nonLinearEffects(model, data, configuration, v)

    workloads = {
        "mass_matrix": lambda: robot.mass_matrix(next_q()),
        "nonlinear_effects": lambda: robot.nonlinear_effects(next_q(), u),
        "reduced_pair": reduced_pair,
        "coriolis_matrix": lambda: robot.coriolis_matrix(next_q(), u),
        "gravity": lambda: robot.gravity(next_q()),
        "ee_jacobian": lambda: robot.ee_jacobian(next_q(), "left"),
        "forward_dynamics": lambda: robot.forward_dynamics(next_q(), u, tau),
        "pin_crba": lambda: pin.crba(model, data, next_q()),
        "pin_nonLinearEffects": lambda: pin.nonLinearEffects(model, data, next_q(), v),
        "raw_pair": raw_pair,
        "pin_computeCoriolisMatrix": lambda: pin.computeCoriolisMatrix(model, data, next_q(), v),
        "pin_computeGeneralizedGravity": lambda: pin.computeGeneralizedGravity(model, data, next_q()),
        "pin_computeFrameJacobian": lambda: pin.computeFrameJacobian(model, data, next_q(), frame,
                                                                     pin.LOCAL_WORLD_ALIGNED),
        "pin_aba": lambda: pin.aba(model, data, next_q(), v, tau_full),
    }
    return _slowed(workloads)


def all_workloads(s: dict | None = None) -> dict[str, Callable[[], object]]:
    """:func:`dynamics_workloads`, :func:`derivative_workloads` and :func:`symbolic_workloads`."""
    s = state() if s is None else s
    workloads = {**dynamics_workloads(s), **derivative_workloads(s), **symbolic_workloads(s)}
    unknown = sorted(set(_slowdowns()) - set(workloads))
    if unknown:
        raise ValueError(f"{SLOWDOWN_ENV}: unknown workload(s) {unknown}; known: {sorted(workloads)}")
    return workloads


def _slowed(workloads: dict[str, Callable[[], object]]) -> dict[str, Callable[[], object]]:
    robot_methods = set(dir(krang_dyn.WheeledRobot))  # those are slowed on the robot (see state())
    for name, count in _slowdowns().items():
        if name in workloads and name not in robot_methods:
            workloads[name] = _repeat(workloads[name], count)
    return workloads


def derivative_workloads(s: dict) -> dict[str, Callable[[], object]]:
    """Derivatives of our forward dynamics and Pinocchio's ``computeABADerivatives``,
    once ``krang_dyn/derivatives.py`` exists (empty otherwise)."""
    try:
        from krang_dyn.analysis import derivatives
    except ImportError:
        return {}
    robot, q, u, tau = s["robot"], s["q"], s["u"], s["tau"]
    model, data, v, tau_full = robot.model, s["raw_data"], s["v"], s["tau_full"]
    function = _find_callable(derivatives, ("forward_dynamics_derivatives", "fd_derivatives",
                                            "forward_dynamics_jacobians"))
    if function is None:
        return {}
    return _slowed({"forward_dynamics_derivatives": lambda: function(robot, q, u, tau),
                    "pin_computeABADerivatives": lambda: pin.computeABADerivatives(model, data, q, v, tau_full)})


def symbolic_workloads(s: dict) -> dict[str, Callable[[], object]]:
    """The SymPy reference's compiled terms next to ours for the same terms, once
    ``krang_dyn/symbolic/`` exists (empty otherwise).

    ``symbolic_terms``: ``numeric_model("a").terms`` at the one benchmark state
    (A, C u, Q, B, J_L, J_R); ``symbolic_terms_batch100``: the same for 100
    states in one vectorized call (its time is divided by 100, per state);
    ``reduced_terms``: ours for the same six terms (``mass_matrix``,
    ``nonlinear_effects``, ``gravity``, ``input_matrix``, both ``ee_jacobian``).
    The reference is compiled once, outside the timing (SymPy derivation takes
    seconds; its generated code is cached on disk).
    """
    try:
        from krang import symbolic  # Krang's tree for the reference (krang_dyn.symbolic)
    except ImportError:
        return {}
    build = getattr(symbolic, "numeric_model", None)
    if not callable(build):
        return {}
    reference = build("a")
    robot, q, u = s["robot"], s["q"], s["u"]
    coordinates, speeds = [robot.coordinates(q)], u[None, :]
    batch_coordinates, batch_speeds = coordinates * 100, np.repeat(speeds, 100, axis=0)

    def reduced_terms():
        return (robot.mass_matrix(q), robot.nonlinear_effects(q, u), robot.gravity(q), robot.input_matrix(q),
                robot.ee_jacobian(q, "left"), robot.ee_jacobian(q, "right"))

    def batch():
        reference.terms(batch_coordinates, batch_speeds)

    return _slowed({"symbolic_terms": lambda: reference.terms(coordinates, speeds),
                    "symbolic_terms_batch100": batch, "reduced_terms": reduced_terms})


def _find_callable(module, names: tuple[str, ...]):
    for name in names:
        function = getattr(module, name, None)
        if callable(function):
            return function
    return None


RATIOS: dict[str, Ratio] = {
    "reduced_over_raw": Ratio(("reduced_pair",), ("raw_pair",), target=("<=", 1.5),
                              description="(mass_matrix + nonlinear_effects) / (crba + nonLinearEffects), "
                                          "both at one new configuration"),
    "reduced_over_raw_separate": Ratio(("mass_matrix", "nonlinear_effects"), ("pin_crba", "pin_nonLinearEffects"),
                                       description="the same, each call at its own new configuration"),
    "fd_over_aba": Ratio(("forward_dynamics",), ("pin_aba",), target=("<=", 2.0),
                         description="forward_dynamics / aba"),
    "mass_matrix_over_crba": Ratio(("mass_matrix",), ("pin_crba",), description="mass_matrix / crba"),
    "nle_over_pin": Ratio(("nonlinear_effects",), ("pin_nonLinearEffects",),
                          description="nonlinear_effects / nonLinearEffects"),
    "coriolis_over_pin": Ratio(("coriolis_matrix",), ("pin_computeCoriolisMatrix",),
                               description="coriolis_matrix / computeCoriolisMatrix"),
    "gravity_over_pin": Ratio(("gravity",), ("pin_computeGeneralizedGravity",),
                              description="gravity / computeGeneralizedGravity"),
    "ee_jacobian_over_pin": Ratio(("ee_jacobian",), ("pin_computeFrameJacobian",),
                                  description="ee_jacobian / computeFrameJacobian"),
    "derivatives_over_pin": Ratio(("forward_dynamics_derivatives",), ("pin_computeABADerivatives",),
                                  description="forward_dynamics_derivatives / computeABADerivatives"),
    "symbolic_over_ours": Ratio(("symbolic_terms",), ("reduced_terms",), higher_is_better=True,
                                target=(">=", 100.0), rounds=15,
                                description="SymPy reference (compiled) / ours, for A, C u, Q, B, J_L, J_R "
                                            "at one state"),
    "symbolic_batch_over_ours": Ratio(("symbolic_terms_batch100",), ("reduced_terms",), higher_is_better=True,
                                      rounds=15, per_call=(100, 1),
                                      description="the same per state, the reference vectorized over "
                                                  "100 states in one call"),
}
"""Every ratio the runner reports; those whose workloads are missing are skipped."""
