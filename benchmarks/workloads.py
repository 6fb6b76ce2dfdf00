"""The gated ratios: each is our call against its Pinocchio floor, both at new states.

A :class:`Ratio` names a numerator (ours) and a denominator (the floor), each a
set of zero-argument workloads built by a function of this module; every call
of a workload evaluates the next of :data:`STATES` seeded random states of the
robot (``q``, ``u``, ``tau`` and the full-model ``v = S u``, ``B_full tau``),
numerator and denominator in the same sequence.  ``bench_ratios.py`` times
them with :class:`interleave.Runner`.  Every ratio is a cost: lower is better.

``KRANG_BENCH_SLOWDOWN`` (e.g. ``mass_matrix=3``) makes our calls of that
robot method (on every robot) repeat that many times: a deliberate slow-down
to show that the gate fails.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass

import models
import numpy as np
import pinocchio as pin
from interleave import cycle

import krang

SLOWDOWN_ENV = "KRANG_BENCH_SLOWDOWN"
SEED = 20261213
STATES = 64
Workloads = dict[str, Callable[[], object]]


@dataclass(frozen=True)
class Ratio:
    """``cost(numerator) / cost(denominator)`` for ``make bench`` and the gate.

    Attributes:
        build: ``() -> (numerator workloads, denominator workloads)``.
        description: what is compared, for the page.
        goal: the target, e.g. ``1.25`` (the ratio must stay at or below it), or None.
        rounds: interleaved rounds.
        per_call: items per call of (numerator, denominator), e.g. ``(1000, 1)``
            for a batch of 1000 states against one state per call.
        robot: name in :func:`models.robots` (for the size table), or "".
        extra: the optional extra of krang-dyn the workloads need (a key of :data:`EXTRAS`), or "":
            without it the benchmark skips, naming the extra, and the gate says it did not gate it.
    """

    build: Callable[[], tuple[Workloads, Workloads]]
    description: str
    goal: float | None = None
    rounds: int = 400
    per_call: tuple[int, int] = (1, 1)
    robot: str = ""
    extra: str = ""


EXTRAS = {"ocp": "crocoddyl", "bench": "mujoco"}
"""The module that tells whether an optional extra of krang-dyn (pyproject) is installed."""


def extra_missing(ratio: Ratio) -> str:
    """Why ``ratio`` cannot be measured here (its extra is not installed), or "" if it can."""
    import importlib.util

    if not ratio.extra or importlib.util.find_spec(EXTRAS[ratio.extra]) is not None:
        return ""
    return f"needs the {ratio.extra} extra ({EXTRAS[ratio.extra]}): pip install 'krang-dyn[{ratio.extra}]'"


@dataclass
class Pool:
    """Seeded states of one robot, as cyclers: each call returns the next state's array."""

    robot: object
    q: Callable[[], np.ndarray]
    u: Callable[[], np.ndarray]
    tau: Callable[[], np.ndarray]
    v: Callable[[], np.ndarray]
    tau_full: Callable[[], np.ndarray]
    rows: dict[str, np.ndarray]


@functools.cache
def pool(name: str = "krang") -> Pool:
    """:data:`STATES` states of robot ``name``: Krang leaning, or a synthetic tree,
    with every tree joint offset so that no term is accidentally sparse or zero."""
    robot = models.robots()[name]
    _slow_down(robot)
    rng = np.random.default_rng(SEED)
    base = dict(krang.POSES["lean"]) if name == "krang" else {}
    q, u, tau = [], [], []
    for _ in range(STATES):
        coordinates = dict(base)
        for speed_name in robot.speed_names[2:]:
            coordinates[speed_name] = coordinates.get(speed_name, 0.0) + float(rng.uniform(-0.3, 0.3))
        coordinates.update(
            x0=rng.uniform(-1, 1),
            y0=rng.uniform(-1, 1),
            psi=rng.uniform(-3, 3),
            theta_l=rng.uniform(-3, 3),
            theta_r=rng.uniform(-3, 3),
        )
        q.append(robot.configuration(coordinates))
        u.append(rng.uniform(-1.0, 1.0, robot.n_speeds))
        tau.append(rng.uniform(-5.0, 5.0, robot.n_torques))
    v = [robot.speed_map(robot.configuration()) @ speeds for speeds in u]
    tau_full = [robot.full_input_matrix @ torques for torques in tau]
    rows = {"q": np.array(q), "u": np.array(u), "tau": np.array(tau)}
    return Pool(robot, cycle(q), cycle(u), cycle(tau), cycle(v), cycle(tau_full), rows)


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


def _slow_down(robot) -> None:
    for name, count in _slowdowns().items():
        method = getattr(robot, name, None)
        if not callable(method):
            raise ValueError(f"{SLOWDOWN_ENV}: the robot has no method {name!r}")

        def slowed(*args, _method=method, _count=count, **kwargs):
            for _ in range(_count - 1):
                _method(*args, **kwargs)
            return _method(*args, **kwargs)

        robot.__dict__[name] = slowed


def _raw(p: Pool):
    model = p.robot.model
    return model, model.createData()


# -- the workloads ------------------------------------------------------------------------


def mass_and_nonlinear(name: str = "krang") -> tuple[Workloads, Workloads]:
    """``mass_matrix`` and ``nonlinear_effects`` at one new state vs ``crba`` and ``nonLinearEffects``."""
    p = pool(name)
    robot, (model, data) = p.robot, _raw(p)

    def ours():
        q = p.q()
        return robot.mass_matrix(q), robot.nonlinear_effects(q, p.u())

    return {"mass_matrix+nonlinear_effects": ours}, {"crba+nonLinearEffects": _crba_and_nle(p, model, data)}


def _crba_and_nle(p: Pool, model: pin.Model, data: pin.Data) -> Callable[[], object]:
    """The floor of ``mass_matrix`` + ``nonlinear_effects``: ``crba`` and ``nonLinearEffects`` at one new state."""

    def floor():
        q = p.q()
        return pin.crba(model, data, q), pin.nonLinearEffects(model, data, q, p.v())

    return floor


def core_calls(name: str = "krang") -> tuple[Workloads, Workloads]:
    """``robot.core`` (the unchecked core that the simulator and the controllers call) for
    ``forward_dynamics`` (with ``F = B tau`` given) and ``mass_matrix`` + ``nonlinear_effects``,
    vs ``aba`` and ``crba`` + ``nonLinearEffects`` on the full model: what the public
    methods' ratios would be without the checks at the edge."""
    p = pool(name)
    robot, (model, data) = p.robot, _raw(p)
    core = robot.core
    forces = cycle([robot.input_matrix(robot.configuration()) @ tau for tau in p.rows["tau"]])

    def mass_and_nonlinear():
        q = p.q()
        return core.mass_matrix(q), core.nonlinear_effects(q, p.u())

    return (
        {
            "core.forward_dynamics": lambda: core.forward_dynamics(p.q(), p.u(), forces()),
            "core.mass_matrix+nonlinear_effects": mass_and_nonlinear,
        },
        {
            "pin.aba": lambda: pin.aba(model, data, p.q(), p.v(), p.tau_full()),
            "crba+nonLinearEffects": _crba_and_nle(p, model, data),
        },
    )


def single(ours_name: str, floor_name: str, name: str = "krang") -> tuple[Workloads, Workloads]:
    """One of our methods against one Pinocchio call on the full model, each at a new state."""
    p = pool(name)
    robot, (model, data) = p.robot, _raw(p)
    frame = model.getFrameId(robot.end_effector_frames["left"]) if robot.end_effector_frames else 0
    derivatives = _derivatives()  # resolved here: an import statement per call would be charged to ours
    ours = {
        "mass_matrix": lambda: robot.mass_matrix(p.q()),
        "nonlinear_effects": lambda: robot.nonlinear_effects(p.q(), p.u()),
        "gravity": lambda: robot.gravity(p.q()),
        "coriolis_matrix": lambda: robot.coriolis_matrix(p.q(), p.u()),
        "ee_jacobian": lambda: robot.ee_jacobian(p.q(), "left"),
        "forward_dynamics": lambda: robot.forward_dynamics(p.q(), p.u(), p.tau()),
        "forward_dynamics_derivatives": lambda: derivatives(robot, p.q(), p.u(), p.tau()),
    }
    floors = {
        "crba": lambda: pin.crba(model, data, p.q()),
        "nonLinearEffects": lambda: pin.nonLinearEffects(model, data, p.q(), p.v()),
        "computeGeneralizedGravity": lambda: pin.computeGeneralizedGravity(model, data, p.q()),
        "computeCoriolisMatrix": lambda: pin.computeCoriolisMatrix(model, data, p.q(), p.v()),
        "computeFrameJacobian": lambda: pin.computeFrameJacobian(model, data, p.q(), frame, pin.LOCAL_WORLD_ALIGNED),
        "aba": lambda: pin.aba(model, data, p.q(), p.v(), p.tau_full()),
        "computeABADerivatives": lambda: pin.computeABADerivatives(model, data, p.q(), p.v(), p.tau_full()),
    }
    return {ours_name: ours[ours_name]}, {"pin." + floor_name: floors[floor_name]}


def _derivatives():
    from krang_dyn.analysis.derivatives import forward_dynamics_derivatives

    return forward_dynamics_derivatives


def _batches(p: Pool, states: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Four different batches of ``states`` rows ``(q, u, tau)`` of the pool, to take in turn."""
    rng = np.random.default_rng(SEED)
    picks = [rng.integers(0, STATES, states) for _ in range(4)]
    return [(p.rows["q"][i], p.rows["u"][i], p.rows["tau"][i]) for i in picks]


def batch(states: int = 1000, num_threads: int = 1) -> tuple[Workloads, Workloads]:
    """``forward_dynamics_batch`` of ``states`` states in one call vs a loop of
    ``forward_dynamics`` (per state: ``per_call = (states, 1)``)."""
    p = pool("krang")
    robot = p.robot
    batches = cycle(_batches(p, states))

    def ours():
        q, u, tau = batches()
        return robot.forward_dynamics_batch(q, u, tau, num_threads=num_threads)

    return (
        {f"forward_dynamics_batch[{states}]": ours},
        {"forward_dynamics loop": lambda: robot.forward_dynamics(p.q(), p.u(), p.tau())},
    )


def batch_floor(states: int = 1000) -> tuple[Workloads, Workloads]:
    """``forward_dynamics_batch`` vs the Pinocchio call inside it, ``abaInParallel`` (1 thread) on
    the batch model (:mod:`krang_dyn.model.batch`), with its inputs already laid out."""
    p = pool("krang")
    robot = p.robot
    batch_dynamics = robot.core._workspace().batch
    pinocchio_pool = pin.ModelPool(batch_dynamics.model, 1)
    batches = _batches(p, states)
    laid_out = [
        (
            batch_dynamics._configurations(q),
            batch_dynamics._velocities(u),
            batch_dynamics._velocities(tau @ robot.input_matrix(robot.configuration()).T),
        )
        for q, u, tau in batches
    ]
    ours_next, floor_next = cycle(batches), cycle(laid_out)

    def ours():
        q, u, tau = ours_next()
        return robot.forward_dynamics_batch(q, u, tau)

    def floor():
        q, v, tau = floor_next()
        return pin.abaInParallel(1, pinocchio_pool, q, v, tau)

    return ({f"forward_dynamics_batch[{states}]": ours}, {f"abaInParallel[{states}]": floor})


SIMULATED_STEPS = 1000
"""Steps of one ``simulate`` call in :func:`simulation_step`: 1 s of Krang balancing."""


def simulation_step() -> tuple[Workloads, Workloads]:
    """``simulate`` as the README sets it up (RK4 at 1 ms, BalanceController at 2 ms),
    per step, vs the floor: per step 4 x ``pin.aba`` and one ``pin.integrate`` in a Python loop.

    One call runs :data:`SIMULATED_STEPS` = 1000 steps (the README runs 4000), so that what
    ``simulate`` pays once per call (input checks, a ``pinocchio.Data``, the watches, the
    result's coordinate series: about 0.4 ms) weighs on a step as it does in a real run,
    well under 1 %.  With 100 steps it was charged as about 4 us a step, some 3-4 % of it.
    """
    from krang_dyn.control.balance import BalanceController
    from krang_dyn.sim.simulate import simulate

    p = pool("krang")
    robot, (model, data) = p.robot, _raw(p)
    controller = BalanceController(robot, krang.POSES["home"])
    q0, dt = controller.equilibrium.q, 1e-3

    def ours():
        return simulate(
            robot, q0, duration=SIMULATED_STEPS * dt, dt=dt, controller=controller, control_period=2e-3, progress=False
        )

    def floor():
        q = q0
        for _ in range(SIMULATED_STEPS):
            for _ in range(4):
                pin.aba(model, data, p.q(), p.v(), p.tau_full())
            q = pin.integrate(model, q, p.v() * dt)
        return q

    return {"simulate step": ours}, {"4 aba + integrate": floor}


PEER_STEPS = 250
"""Simulated steps (ms) of one call of the peers' ratios: the first 0.25 s of :func:`peers.drive`."""


def _mujoco():
    """MuJoCo (the ``bench`` extra), or a skip saying how to install it."""
    import pytest

    return pytest.importorskip("mujoco", reason="MuJoCo is the bench extra: pip install 'krang-dyn[bench]'")


def versus_peer(peer: str, dt: float | None = 1e-3) -> tuple[Workloads, Workloads]:
    """``simulate`` of the peers' manoeuvre (:mod:`peers`: the balance controller at 2 ms, RK4 at
    ``dt``) vs ``peer`` on the same robot and manoeuvre: ``"mujoco-rk4"``, ``"mujoco-implicitfast"``
    (MuJoCo at 1 ms) or ``"kkt"`` (Pinocchio's KKT ``forwardDynamics`` in an RK4 loop at 1 ms)."""
    import peers

    robot, controller, q0 = peers.setup()
    duration = PEER_STEPS * 1e-3
    if peer.startswith("mujoco"):
        _mujoco()
        runner = peers.MuJoCoPeer(robot, controller, q0, "RK4" if peer == "mujoco-rk4" else "implicitfast")
    else:
        runner = peers.KKTPeer(robot, controller, q0)
    name = {"mujoco-rk4": "MuJoCo RK4", "mujoco-implicitfast": "MuJoCo implicitfast", "kkt": "Pinocchio KKT RK4"}[peer]
    label = "simulate" if dt is not None else "simulate dt=None"
    return (
        {label: lambda: peers.ours(robot, controller, q0, dt, duration)},
        {name: lambda: runner.run(duration)},
    )


BATCH_RUNS = 64
"""Runs of :func:`batch_simulation`."""
BATCH_STEPS = 50
"""Steps of one call of :func:`batch_simulation`."""


def _batch_starts():
    from krang_dyn.control.balance import BalanceController

    robot = pool("krang").robot
    controller = BalanceController(robot, krang.POSES["home"])
    rng = np.random.default_rng(SEED)
    q = np.array(
        [
            robot.configuration({**controller.equilibrium.coordinates, "psi": rng.uniform(-0.05, 0.05)})
            for _ in range(64)
        ]
    )
    u = np.zeros((BATCH_RUNS, robot.n_speeds))
    u[:, robot.layout.forward] = rng.uniform(-0.05, 0.05, BATCH_RUNS)
    return robot, controller, q[:BATCH_RUNS], u


def batch_simulation(against: str = "floor") -> tuple[Workloads, Workloads]:
    """``simulate_batch`` of :data:`BATCH_RUNS` runs (README setup: RK4 1 ms, the balance controller
    at 2 ms, 1 thread), per run and step, vs ``"floor"``: per step 4 x Pinocchio's ``abaInParallel``
    on the batch model at the batch's states and one ``pin.integrate`` per run; or vs
    ``"sequential"``: one ``simulate`` of one of the runs, per step."""
    from krang_dyn.sim.batch import simulate_batch
    from krang_dyn.sim.simulate import simulate

    robot, controller, q, u = _batch_starts()
    duration = BATCH_STEPS * 1e-3

    def ours():
        return simulate_batch(robot, q, u, duration=duration, controller=controller, control_period=2e-3)

    if against == "sequential":
        starts = cycle(list(zip(q, u)))

        def sequential():
            q0, u0 = starts()
            return simulate(
                robot, q0, u0, duration=duration, controller=controller, control_period=2e-3, progress=False
            )

        return {f"simulate_batch[{BATCH_RUNS}]": ours}, {"simulate": sequential}
    batch = robot.core._workspace().batch
    pinocchio_pool = pin.ModelPool(batch.model, 1)
    forces = (np.zeros((BATCH_RUNS, robot.n_torques)) @ robot.input_matrix(robot.configuration()).T).copy()
    laid_out = (batch._configurations(q), batch._velocities(u), batch._velocities(forces))
    model = robot.model
    v = np.array([robot.velocity(qk, uk) for qk, uk in zip(q, u, strict=True)]) * 1e-3

    def floor():
        for _ in range(BATCH_STEPS):
            for _ in range(4):
                pin.abaInParallel(1, pinocchio_pool, *laid_out)
            for qk, vk in zip(q, v, strict=True):
                pin.integrate(model, qk, vk)

    return {f"simulate_batch[{BATCH_RUNS}]": ours}, {f"4 abaInParallel[{BATCH_RUNS}] + integrate": floor}


def wbc_tick(states: int = 100) -> tuple[Workloads, Workloads]:
    """One whole-body controller tick (task assembly and the warm-started QP) vs
    ``pin.aba`` on the full model, at the ``states`` consecutive states of a simulated
    reach (the left hand to 0.35 m forward and 0.25 m up, from 0.3 s in), in turn: each
    tick warm-starts from the previous state's QP, as in a run.  Goal: <= 25 ABA calls a
    tick (a tick for 1 kHz)."""
    from krang_dyn.control.wbc.controller import WholeBodyController
    from krang_dyn.sim.simulate import simulate

    robot = pool("krang").robot
    controller = WholeBodyController(robot, posture=krang.POSES["home"])
    q0 = controller.equilibrium.q
    target = robot.frame_placement(q0, "left_ee").translation + np.array([0.35, 0.0, 0.25])
    controller.reach("left_ee", target, duration=2.0)
    result = simulate(robot, q0, duration=0.3 + states * 1e-3, controller=controller, progress=False)
    samples = [
        (float(result.t[i]), result.q[i].copy(), result.u[i].copy(), result.tau[i].copy())
        for i in range(len(result.t) - states, len(result.t))
    ]
    floor_states = [(q, robot.velocity(q, u), robot.full_input_matrix @ tau) for _, q, u, tau in samples]
    ticks, states = cycle(samples), cycle(floor_states)  # one each: the ticks walk the reach in order
    model = robot.model
    data = model.createData()

    def tick():
        t, q, u, _ = ticks()
        return controller(t, q, u)

    def dynamics():
        q, v, tau_full = states()
        return pin.aba(model, data, q, v, tau_full)

    return {"WholeBodyController tick": tick}, {"pin.aba": dynamics}


def upkie_wbc_tick(states: int = 60) -> tuple[Workloads, Workloads]:
    """One whole-body controller tick on Upkie (rolling contacts with ``S(q)``: its terms, the
    set-aside rolling row, the model's ground-force map, the warm-started QP) vs ``pin.aba`` on its
    free-flyer model, at the ``states`` consecutive states of a simulated drive at 0.3 m/s while
    the root link goes down 5 cm (200 Hz, from 0.5 s in), in turn as in a run.  No goal yet."""
    from krang_dyn.control.wbc.controller import WholeBodyController
    from krang_dyn.sim.simulate import simulate
    from tests.third_party import UPKIE_CROUCH, load_upkie

    robot = load_upkie()
    period = 5e-3
    controller = WholeBodyController(robot, posture=UPKIE_CROUCH, period=period)
    q0 = controller.start_configuration
    controller.drive(0.3, 0.0)
    controller.base_height(robot.frame_placement(q0, robot.model.names[1]).translation[2] - 0.05, duration=1.0)
    result = simulate(robot, q0, duration=0.5 + states * period, dt=period, controller=controller, progress=False)
    samples = [
        (float(result.t[i]), result.q[i].copy(), result.u[i].copy(), result.tau[i].copy())
        for i in range(len(result.t) - states, len(result.t))
    ]
    floor_states = [(q, robot.velocity(q, u), robot.full_input_matrix @ tau) for _, q, u, tau in samples]
    ticks, following = cycle(samples), cycle(floor_states)
    model, data = robot.model, robot.model.createData()

    def tick():
        t, q, u, _ = ticks()
        return controller(t, q, u)

    def dynamics():
        q, v, tau_full = following()
        return pin.aba(model, data, q, v, tau_full)

    return {"Upkie WholeBodyController tick": tick}, {"pin.aba (free flyer)": dynamics}


def symbolic_terms() -> tuple[Workloads, Workloads]:
    """Ours for A, C u, Q, B, J_L, J_R at one state vs the SymPy reference (compiled, cached on disk)."""
    from krang import symbolic  # Krang's tree for the reference (krang_dyn.symbolic)

    p = pool("krang")
    robot = p.robot
    reference = symbolic.numeric_model("a")
    q, u = p.rows["q"][0], p.rows["u"][0]
    coordinates, speeds = [robot.coordinates(q)], u[None, :]

    def ours():
        q = p.q()
        return (
            robot.mass_matrix(q),
            robot.nonlinear_effects(q, p.u()),
            robot.gravity(q),
            robot.input_matrix(q),
            robot.ee_jacobian(q, "left"),
            robot.ee_jacobian(q, "right"),
        )

    return {"reduced terms": ours}, {"symbolic reference": lambda: reference.terms(coordinates, speeds)}


def upkie() -> tuple[Workloads, Workloads]:
    """Upkie's reduced forward dynamics (:mod:`krang_dyn.model.rolling_contacts`: the rolling
    contacts, their drift, ``S^T M S``) vs ``pin.aba`` on its free-flyer model, at 16 crouched states."""
    from tests.third_party import UPKIE_CROUCH, load_upkie

    robot = load_upkie()
    rng = np.random.default_rng(SEED)
    states = []
    for _ in range(16):
        pose = {name: value + rng.uniform(-0.1, 0.1) for name, value in UPKIE_CROUCH.items()}
        q = robot.on_ground(robot.configuration({**pose, "pitch": rng.uniform(-0.05, 0.05)}))
        u = robot.admissible_speeds(q, rng.standard_normal(robot.n_speeds))
        tau = rng.uniform(-1, 1, robot.n_torques)
        states.append((q, u, tau, robot.velocity(q, u), robot.full_input_matrix @ tau))
    model, data = robot.model, robot.model.createData()
    following = cycle(states)

    def ours():
        q, u, tau, _, _ = following()
        return robot.forward_dynamics(q, u, tau)

    def floor():
        q, _, _, v, tau_full = following()
        return pin.aba(model, data, q, v, tau_full)

    return {"upkie forward_dynamics": ours}, {"pin.aba (free flyer)": floor}


def _ratios() -> dict[str, Ratio]:
    ratios = {
        "mass_nonlinear_over_crba_nle": Ratio(
            mass_and_nonlinear, "mass_matrix + nonlinear_effects (one new q) / crba + nonLinearEffects", 1.25
        ),
        "fd_over_aba": Ratio(
            functools.partial(single, "forward_dynamics", "aba"), "forward_dynamics / aba on the full model", 1.25
        ),
        "coriolis_over_pin": Ratio(
            functools.partial(single, "coriolis_matrix", "computeCoriolisMatrix"),
            "coriolis_matrix / computeCoriolisMatrix",
            1.7,
        ),
        "ee_jacobian_over_pin": Ratio(
            functools.partial(single, "ee_jacobian", "computeFrameJacobian"),
            "ee_jacobian / computeFrameJacobian (world-aligned)",
            2.0,
        ),
        "derivatives_over_pin": Ratio(
            functools.partial(single, "forward_dynamics_derivatives", "computeABADerivatives"),
            "forward_dynamics_derivatives / computeABADerivatives on the full model",
            2.0,
        ),
        "core_over_pin": Ratio(
            core_calls,
            "robot.core (unchecked): forward_dynamics + mass_matrix + nonlinear_effects "
            "/ aba + crba + nonLinearEffects",
        ),
        "mass_matrix_over_crba": Ratio(functools.partial(single, "mass_matrix", "crba"), "mass_matrix / crba"),
        "nle_over_pin": Ratio(
            functools.partial(single, "nonlinear_effects", "nonLinearEffects"), "nonlinear_effects / nonLinearEffects"
        ),
        "gravity_over_pin": Ratio(
            functools.partial(single, "gravity", "computeGeneralizedGravity"), "gravity / computeGeneralizedGravity"
        ),
        "simulation_step_over_floor": Ratio(
            simulation_step,
            "simulate per step / (4 aba + 1 integrate) per step",
            3.0,
            rounds=40,
            per_call=(SIMULATED_STEPS, SIMULATED_STEPS),
        ),  # the times per call on the page: per step
        "simulation_over_mujoco_rk4": Ratio(
            functools.partial(versus_peer, "mujoco-rk4"),
            "simulate (RK4 1 ms, balance controller at 2 ms, the peers' drive) / MuJoCo RK4 1 ms, same "
            "robot, controller and drive, per simulated ms",
            1.0,
            rounds=15,
            extra="bench",
        ),
        "simulation_at_period_over_mujoco_implicitfast": Ratio(
            functools.partial(versus_peer, "mujoco-implicitfast", None),
            "simulate dt=None (RK4 at the 2 ms control period) / MuJoCo implicitfast 1 ms, per simulated ms",
            1.0,
            rounds=15,
            extra="bench",
        ),
        "simulation_over_pinocchio_kkt": Ratio(
            functools.partial(versus_peer, "kkt"),
            "simulate (RK4 1 ms) / Pinocchio's KKT forwardDynamics in an RK4 loop (1 ms), per simulated ms",
            rounds=15,
        ),
        "batch64_simulation_over_floor": Ratio(
            batch_simulation,
            "simulate_batch of 64 runs (README setup, 1 thread) per run and step / 4 abaInParallel + "
            "integrate per run and step",
            1.3,
            rounds=10,
            per_call=(BATCH_RUNS * BATCH_STEPS, BATCH_RUNS * BATCH_STEPS),
        ),
        "batch64_simulation_over_sequential": Ratio(
            functools.partial(batch_simulation, "sequential"),
            "simulate_batch of 64 runs per run and step / one simulate per step",
            1.0,
            rounds=10,
            per_call=(BATCH_RUNS * BATCH_STEPS, BATCH_STEPS),
        ),
        "batch1000_over_loop": Ratio(
            batch,
            "forward_dynamics_batch of 1000 states, 1 thread, per state / forward_dynamics per state "
            "(throughput gain = 1 / ratio)",
            1 / 1.5,
            rounds=60,
            per_call=(1000, 1),
        ),
        "batch1000_over_parallel_aba": Ratio(
            batch_floor,
            "forward_dynamics_batch of 1000 states, 1 thread / Pinocchio's abaInParallel on the "
            "batch model at the same states (what the batch adds to Pinocchio's own)",
            1.15,
            rounds=60,
        ),
        "wbc_tick_over_aba": Ratio(
            wbc_tick, "WholeBodyController tick (tasks + warm-started QP) / aba", 25.0, rounds=60
        ),
        "tiago_fd_over_aba": Ratio(
            functools.partial(single, "forward_dynamics", "aba", "tiago_no_hand"),
            "TIAGo (projection path: constrained forwardDynamics) forward_dynamics / aba",
        ),
        "upkie_fd_over_aba": Ratio(upkie, "Upkie (wheel-legged, rolling contacts) forward_dynamics / aba", 3.0),
        "upkie_wbc_tick_over_aba": Ratio(
            upkie_wbc_tick,
            "Upkie WholeBodyController tick (rolling contacts, tasks + warm-started QP) / aba",
            rounds=30,
        ),
        "symbolic_ours_over_reference": Ratio(
            symbolic_terms, "ours / SymPy reference (compiled) for A, C u, Q, B, J_L, J_R", 0.01, rounds=10
        ),
    }
    for name in models.ROBOT_NAMES:
        ratios[f"size_fd_over_aba[{name}]"] = Ratio(
            functools.partial(single, "forward_dynamics", "aba", name),
            f"{name}: forward_dynamics / aba",
            rounds=200,
            robot=name,
        )
        ratios[f"size_mass_nonlinear[{name}]"] = Ratio(
            functools.partial(mass_and_nonlinear, name),
            f"{name}: mass_matrix + nonlinear_effects / crba + nonLinearEffects",
            rounds=200,
            robot=name,
        )
        ratios[f"size_derivatives[{name}]"] = Ratio(
            functools.partial(single, "forward_dynamics_derivatives", "computeABADerivatives", name),
            f"{name}: forward_dynamics_derivatives / computeABADerivatives",
            rounds=200,
            robot=name,
        )
    from workloads_general import ratios as general_ratios  # the general rolling path's (S(q)) ratios

    ratios.update(general_ratios())
    from workloads_mpc import ratios as mpc_ratios  # the MPC's (the ocp extra)

    ratios.update(mpc_ratios())
    return ratios


RATIOS = _ratios()
"""Every ratio ``make bench`` measures and ``make bench-check`` gates, by name."""
