"""Fuzzing the public entry points: every input gives either a result that an independent
computation confirms, or a :class:`~krang_dyn.errors.KrangDynError`; nothing else escapes.

The independent computations: Pinocchio on the full model projected with ``S`` (mass matrix,
gravity, Jacobians, forward and inverse dynamics), the coordinates read back, the centre of mass
over the axle (equilibria), the documented ranges (CLI options), the original arrays (result files).

Above the model: URDF files made by random edits of Krang's and TIAGo's (loaded robots checked
against Pinocchio's own mass matrix, positive definite, and forward dynamics); result files with
one field edited (what loads is what the file holds and what the schema describes) and results of
random texts and events (they come back equal, or saving refuses them by name); the command line
in child processes (exit 0 with its output, or status 2 with a one-line reason; never a traceback).

Default suite: a few thousand inputs in all; ``pytest -m slow tests/package/test_fuzz.py`` runs ten times as
many.  Run with ``--hypothesis-show-statistics`` to see the counts and the share that were refused.
"""

from __future__ import annotations

import argparse
import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import krang
from krang.cli import build_parser
from krang_dyn import checks, load_robot
from krang_dyn.control.balance import BalanceController
from krang_dyn.analysis.equilibrium import find_equilibrium
from krang_dyn.errors import InvalidInputError, KrangDynError, SimulationError
from krang_dyn.sim.events import EVENT_KINDS, Event
from krang_dyn.sim.result import load_result
from krang_dyn.sim.simulate import simulate

pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
ROOT = Path(__file__).resolve().parents[2]

ROBOT = krang.load()
S = ROBOT.speed_map(ROBOT.configuration())
N, M, NQ = ROBOT.n_speeds, ROBOT.n_torques, ROBOT.model.nq
FULL = ROBOT.model.createData()


def _settings(default: int, **kwargs):
    """``default`` examples in the default suite; the slow variant multiplies them by ten."""
    return settings(
        max_examples=default,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
        **kwargs,
    )


def _valid_q(draw) -> np.ndarray:
    angles = draw(
        st.lists(st.floats(-4, 4), min_size=len(ROBOT.coordinate_names), max_size=len(ROBOT.coordinate_names))
    )
    return ROBOT.configuration(dict(zip(ROBOT.coordinate_names, angles)))


LIMIT = checks.MAGNITUDE_LIMIT
DTYPES = [
    np.int8,
    np.int64,
    np.uint8,
    np.uint64,
    np.float16,
    np.float32,
    np.longdouble,  # real: converted
    np.bool_,
    np.complex64,
    np.complex128,
    np.object_,
    "timedelta64[s]",
    "timedelta64[ns]",  # refused
    "datetime64[s]",
    "U2",
]


def _bad_array(size: int):
    """Something an array argument of shape ``(size,)`` should refuse, or not (valid ones too)."""
    finite = st.floats(-50, 50)
    return st.one_of(
        hnp.arrays(np.float64, size, elements=finite),  # valid
        hnp.arrays(np.float64, st.sampled_from([size - 1, size + 1, (1, size), ()]), elements=finite),
        # finite entries stay physical (|x| <= 1e6): beyond, the full-model reference itself overflows
        hnp.arrays(
            np.float64, size, elements=st.one_of(st.floats(-1e6, 1e6), st.sampled_from([math.nan, math.inf, -math.inf]))
        ),
        # magnitudes beyond the limit (finite, up to float64's largest): refused; beside physical entries
        hnp.arrays(
            np.float64,
            size,
            elements=st.one_of(
                st.floats(-1e6, 1e6),
                st.floats(LIMIT, 1.7976931348623157e308, exclude_min=True),
                st.floats(-1.7976931348623157e308, -LIMIT, exclude_max=True),
            ),
        ),
        st.builds(
            lambda a, dtype: a.astype(dtype),
            hnp.arrays(np.int64, size, elements=st.integers(0, 5)),
            st.sampled_from(DTYPES),
        ),
        hnp.arrays(
            st.sampled_from([np.int64, np.float32, np.complex128, np.object_]), size, elements=st.integers(-5, 5)
        ),
        hnp.arrays(np.bool_, size),
        st.builds(lambda a: np.ma.masked_array(a, mask=a > 0), hnp.arrays(np.float64, size, elements=finite)),
        st.lists(finite, min_size=size, max_size=size),
        st.sampled_from([None, "q", {"a": 1.0}, 1.0, [[1.0, 2.0], [3.0]], b"\x00"]),
    )


@st.composite
def configurations(draw):
    """A valid configuration, or a corrupted one (wrong norm of a (cos, sin) pair), or junk."""
    choice = draw(st.integers(0, 3))
    if choice == 0:
        return draw(_bad_array(NQ))
    q = _valid_q(draw)
    if choice == 1:
        q = q.copy()
        q[2:4] *= draw(st.floats(0.5, 2.0))
    return q


def _confirmed_or_refused(call, confirm):
    """Run ``call``; a result must pass ``confirm``; an error must be a KrangDynError."""
    try:
        value = call()
    except KrangDynError as error:
        event(f"refused: {type(error).__name__}")
        return
    event("result")
    confirm(value)


def _projected(q, u):
    v = S @ u
    M_full = pin.crba(ROBOT.model, FULL, q)
    M_full = np.triu(M_full) + np.triu(M_full, 1).T
    return S.T @ M_full @ S, S.T @ pin.nonLinearEffects(ROBOT.model, FULL, q, v)


def _as_vector(x, size):
    """``x`` as the float vector the API should accept, or ``None`` if it should refuse it."""
    if x is None or isinstance(x, (str, bytes, dict, np.ma.MaskedArray)):
        return None
    try:
        array = np.asarray(x)
    except ValueError:
        return None
    if array.dtype.kind not in "iuf" or array.shape != (size,):  # numbers; not bool, complex, durations, dates
        return None
    array = array.astype(np.float64)
    return array if (np.abs(array) <= LIMIT).all() else None  # finite, and within the limit


def _as_configuration(q):
    q = _as_vector(q, NQ)
    return q if q is not None and pin.isNormalized(ROBOT.model, q, 1e-6) else None


def _dynamics_case(data):
    q = data.draw(configurations())
    u = data.draw(_bad_array(N))
    tau = data.draw(_bad_array(M))
    which = data.draw(
        st.sampled_from(
            [
                "mass_matrix",
                "gravity",
                "nonlinear_effects",
                "forward_dynamics",
                "inverse_dynamics",
                "coriolis_matrix",
                "ee_jacobian",
                "integrate",
            ]
        )
    )
    uses = {"mass_matrix": "q", "gravity": "q", "ee_jacobian": "q", "forward_dynamics": "qut"}.get(which, "qu")
    q_, u_, tau_ = _as_configuration(q), _as_vector(u, N), _as_vector(tau, M)
    valid = q_ is not None and ("u" not in uses or u_ is not None) and ("t" not in uses or tau_ is not None)
    scale = 1e-9

    def confirm(value):
        assert valid, f"{which} accepted an invalid input"
        q, u, tau = q_, (u_ if u_ is not None else np.zeros(N)), tau_
        A, h = _projected(q, u)
        if which == "mass_matrix":
            np.testing.assert_allclose(value, A, atol=scale * np.abs(A).max())
        elif which == "gravity":
            g = S.T @ pin.computeGeneralizedGravity(ROBOT.model, FULL, q)
            np.testing.assert_allclose(value, g, atol=scale * max(1, np.abs(g).max()))
        elif which == "nonlinear_effects":
            np.testing.assert_allclose(value, h, atol=scale * max(1, np.abs(h).max()))
        elif which == "forward_dynamics":
            expected = np.linalg.solve(A, ROBOT.input_matrix(ROBOT.configuration()) @ tau - h)
            np.testing.assert_allclose(value, expected, atol=1e-7 * max(1, np.abs(expected).max()))
        elif which == "inverse_dynamics":
            expected = A @ u + h  # udot = u here
            np.testing.assert_allclose(value.generalized_forces, expected, atol=scale * max(1, np.abs(expected).max()))
        elif which == "coriolis_matrix":
            g = S.T @ pin.computeGeneralizedGravity(ROBOT.model, FULL, q)
            np.testing.assert_allclose(value @ u + g, h, atol=1e-8 * max(1, np.abs(h).max()))
        elif which == "ee_jacobian":
            J = (
                pin.computeFrameJacobian(
                    ROBOT.model, FULL, q, ROBOT.model.getFrameId("left_ee"), pin.LOCAL_WORLD_ALIGNED
                )
                @ S
            )
            np.testing.assert_allclose(value, J, atol=scale * max(1, np.abs(J).max()))
        else:
            np.testing.assert_allclose(value, pin.integrate(ROBOT.model, q, S @ u * 1e-3), atol=1e-12)

    call = {
        "mass_matrix": lambda: ROBOT.mass_matrix(q),
        "gravity": lambda: ROBOT.gravity(q),
        "nonlinear_effects": lambda: ROBOT.nonlinear_effects(q, u),
        "forward_dynamics": lambda: ROBOT.forward_dynamics(q, u, tau),
        "inverse_dynamics": lambda: ROBOT.inverse_dynamics(q, u, u),
        "coriolis_matrix": lambda: ROBOT.coriolis_matrix(q, u),
        "ee_jacobian": lambda: ROBOT.ee_jacobian(q, "left"),
        "integrate": lambda: ROBOT.integrate(q, u, 1e-3),
    }[which]
    _confirmed_or_refused(call, confirm)


@_settings(800)
@given(st.data())
def test_dynamics_methods(data):
    _dynamics_case(data)


@pytest.mark.slow
@_settings(8000)
@given(st.data())
def test_dynamics_methods_slow(data):
    _dynamics_case(data)


names = st.one_of(st.sampled_from(ROBOT.coordinate_names), st.text(max_size=6), st.integers(), st.none())
values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**400), 10**400),
    st.text(max_size=3),
    st.none(),
    st.booleans(),
    st.sampled_from([np.timedelta64(1, "s"), np.datetime64(1, "s"), 1j, np.float32(0.5), np.int8(2), 1e101, -1e300]),
)


def _configuration_case(coordinates):
    def confirm(q):
        given = {} if coordinates is None else coordinates  # None: every coordinate 0 (documented)
        assert isinstance(given, dict) and set(given) <= set(ROBOT.coordinate_names)
        back = ROBOT.coordinates(q)
        for name in set(ROBOT.coordinate_names) - set(given):
            assert back[name] == 0.0
        for name, value in given.items():
            assert not isinstance(value, (bool, np.bool_, np.timedelta64, complex)) and abs(value) <= LIMIT
            if name in ("x0", "y0"):
                assert back[name] == pytest.approx(value, abs=1e-12)
            else:
                joint_nq = (
                    2
                    if name in ("psi", "theta_l", "theta_r")
                    else ROBOT.model.joints[ROBOT.tree_joint_ids[ROBOT.speed_names.index(name) - 2]].nq
                )
                error = back[name] - value
                if joint_nq == 2:
                    error = math.remainder(error, 2 * math.pi)
                assert abs(error) <= 1e-9 * max(1.0, abs(value))

    _confirmed_or_refused(lambda: ROBOT.configuration(coordinates), confirm)


@_settings(600)
@given(
    st.one_of(
        st.dictionaries(names, values, max_size=4),
        st.dictionaries(st.sampled_from(ROBOT.coordinate_names), st.floats(-1e3, 1e3), max_size=6),
        st.sampled_from([None, [0.1], "home", 3.0]),
    )
)
def test_configuration(coordinates):
    _configuration_case(coordinates)


@pytest.mark.slow
@_settings(4000)
@given(st.dictionaries(names, values, max_size=4))
def test_configuration_slow(coordinates):
    _configuration_case(coordinates)


HOME = ROBOT.configuration(krang.POSES["home"])


@st.composite
def simulate_arguments(draw):
    kwargs = {
        "duration": draw(
            st.one_of(
                st.floats(1e-4, 0.006),
                st.sampled_from([0.0, -1.0, math.nan, "1", 1e12, 1e150, np.timedelta64(3, "ms")]),
            )
        ),
        "dt": draw(
            st.one_of(st.floats(5e-4, 3e-3), st.sampled_from([0.0, math.inf, None, np.timedelta64(1, "ms"), True]))
        ),
        "progress": False,
    }
    if draw(st.booleans()):
        output = draw(_bad_array(M))
        kwargs["controller"] = lambda t, q, u: output
    if draw(st.booleans()):
        wrench = draw(_bad_array(6))
        kwargs["wrenches"] = {draw(st.sampled_from(["left", "torso", "nose", 3])): lambda t: wrench}
    if draw(st.booleans()):
        kwargs["mu"] = draw(st.sampled_from([0.1, 0.0, -1.0, math.nan]))
    if draw(st.booleans()):
        kwargs["stop_on"] = draw(st.sampled_from([(), ("fall",), "fall", ("crash",), None]))
    if draw(st.booleans()):
        kwargs["u0"] = draw(_bad_array(N))
    return kwargs


def _simulate_case(kwargs):
    def confirm(result):
        duration = kwargs["duration"]
        assert result.t[0] == 0.0 and (np.diff(result.t) > 0).all()
        assert result.t[-1] == pytest.approx(duration, abs=1e-15) or result.events
        assert np.isfinite(result.q).all() and np.isfinite(result.u).all()
        for k in range(len(result.t)):  # every recorded q is a configuration
            assert pin.isNormalized(ROBOT.model, result.q[k], 1e-9)

    _confirmed_or_refused(lambda: simulate(ROBOT, HOME, **kwargs), confirm)


@_settings(60)
@given(simulate_arguments())
def test_simulate(kwargs):
    _simulate_case(kwargs)


@pytest.mark.slow
@_settings(600)
@given(simulate_arguments())
def test_simulate_slow(kwargs):
    _simulate_case(kwargs)


joint_names = st.sampled_from(ROBOT.speed_names[3:])
poses = st.one_of(
    st.dictionaries(joint_names, st.floats(-1.5, 1.5), max_size=3),
    st.dictionaries(st.sampled_from(["q_w", "q_nose", "x0"]), st.floats(allow_nan=True), max_size=2),
    st.sampled_from([None, [0.1], "home"]),
)


def _axle_com_offset(q):
    data = ROBOT.model.createData()
    com = pin.centerOfMass(ROBOT.model, data, q)
    heading = np.array([q[2], q[3], 0.0])
    return float((com - data.oMi[1].translation) @ heading)


@_settings(15)
@given(poses)
def test_find_equilibrium(pose):
    def confirm(eq):
        assert abs(_axle_com_offset(eq.q)) <= 1e-9

    _confirmed_or_refused(lambda: find_equilibrium(ROBOT, pose), confirm)


@_settings(4)
@given(
    st.dictionaries(st.sampled_from(["q_w", "q_2l", "q_4r"]), st.floats(0.0, 1.0), max_size=2),
    st.sampled_from([2e-3, 1e-3, 0.05, 1.0, -1.0]),
)
def test_balance_controller(pose, period):
    def confirm(controller):
        assert controller.spectral_radius < 1
        tau = controller(0.0, controller.equilibrium.q, np.zeros(N))
        assert tau.shape == (M,) and np.isfinite(tau).all()
        # at its equilibrium, at rest, the wheels need no torque
        assert np.abs(tau[:2]).max() <= 1e-6

    _confirmed_or_refused(lambda: BalanceController(ROBOT, pose, period=period), confirm)


@_settings(8)
@given(
    st.fixed_dictionaries(
        {},
        optional={
            "wheel_radius": st.one_of(st.floats(-1, 1), st.sampled_from([None, math.nan, "0.3"])),
            "motor_mount_joint": st.sampled_from(["base_joint", "waist_joint", "hip", None, 3]),
            "end_effector_frames": st.sampled_from([{"left": "left_ee"}, {"left": "hand"}, None, ["left_ee"]]),
            "joint_coordinates": st.sampled_from([{"waist_joint": "q_w"}, {"nose_joint": "q_n"}, None, "q"]),
        },
    )
)
def test_load_robot_keyword_arguments(kwargs):
    def confirm(robot):
        # the same dynamics as Krang's when the arguments agree with the URDF
        q = robot.configuration({})
        A = robot.mass_matrix(q)
        assert np.allclose(A, A.T) and np.linalg.eigvalsh(A).min() > 0
        assert robot.wheel_radius == pytest.approx(ROBOT.wheel_radius, rel=1e-6)

    _confirmed_or_refused(lambda: load_robot(krang.URDF_PATH, krang.WHEEL_JOINTS, **kwargs), confirm)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    result = simulate(ROBOT, HOME, duration=0.003, progress=False)
    return result, result.save_npz(tmp_path_factory.mktemp("fuzz") / "run.npz").read_bytes()


def _file_case(saved, tmp_path, edits):
    result, good = saved
    data = bytearray(good)
    for position, value, cut in edits:
        if cut:
            data = data[: position % max(1, len(data))]
        elif data:
            data[position % len(data)] = value
    path = Path(tmp_path) / "mutated.npz"
    path.write_bytes(bytes(data))

    def confirm(loaded):
        for name in ("t", "q", "u", "tau", "normal", "coordinates"):
            np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))

    _confirmed_or_refused(lambda: load_result(path), confirm)


@_settings(250)
@given(edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255), st.booleans()), max_size=3))
def test_result_files(saved, tmp_path, edits):
    _file_case(saved, tmp_path, edits)


@pytest.mark.slow
@_settings(2000)
@given(edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255), st.booleans()), max_size=3))
def test_result_files_slow(saved, tmp_path, edits):
    _file_case(saved, tmp_path, edits)


words = st.sampled_from(
    [
        "view",
        "demo",
        "summary",
        "--fps",
        "--speed",
        "--opacity",
        "--repeat",
        "--pose",
        "--html",
        "--once",
        "--short",
        "--output",
        "home",
        "zero",
        "lean",
        "0",
        "-1",
        "2",
        "1e-6",
        "30",
        "0.5",
        "nan",
        "inf",
        "out.html",
        "/nonexistent/x.html",
        "run.npz",
        "sweep",
        "push-recovery",
        "--runs",
        "--workers",
        "--seed",
        "--duration",
        "--address",
        "tcp://127.0.0.1:1",
        "4294967296",
        "--wheels",
        "--lock",
        "--wheel-radius",
    ]
)


PARSER = build_parser()


def _cli_case(argv):
    parser = PARSER
    stderr = io.StringIO()
    try:
        import contextlib

        with contextlib.redirect_stderr(stderr):
            args = parser.parse_args(argv)
    except SystemExit as exit_:
        event("refused: exit 2")
        assert exit_.code == 2 and "usage:" in stderr.getvalue()
        return
    event("parsed")
    assert isinstance(args, argparse.Namespace)
    if args.command == "view":  # the documented ranges, checked here independently of argparse
        assert 0.01 <= args.speed <= 100 and 1 <= args.fps <= 120 and 0 < args.opacity <= 1
        assert isinstance(args.repeat, int) and 1 <= args.repeat <= 1000
        assert args.html is None or Path(args.html).resolve().parent.is_dir()
    if args.command == "demo":
        assert args.pose in ("home", "lean")
    if args.command == "sweep":
        assert isinstance(args.runs, int) and 1 <= args.runs <= 10**6
        assert args.workers is None or (isinstance(args.workers, int) and 1 <= args.workers <= 256)
        assert isinstance(args.seed, int) and 0 <= args.seed < 2**32 and 0 < args.duration <= 3600
        assert args.address is None  # nothing listens at the only address the words give


@_settings(800)
@given(st.lists(words, max_size=6))
def test_cli_arguments(argv):
    _cli_case(argv)


@pytest.mark.slow
@_settings(5000)
@given(st.lists(words, max_size=8))
def test_cli_arguments_slow(argv):
    _cli_case(argv)


# -- URDF mutations: a corpus made from Krang's and TIAGo's files ------------------------------------------

URDF_SOURCES = {"krang": krang.URDF_PATH.read_text()}
NON_NUMERIC = {"name", "link", "type", "filename", "joint", "reference", "version"}


def _urdf_source(robot: str) -> str:
    if robot not in URDF_SOURCES:
        from tests.third_party import robot_path

        URDF_SOURCES[robot] = robot_path(robot).read_text()
    return URDF_SOURCES[robot]


odd_numbers = st.one_of(
    st.sampled_from(
        [
            "nan",
            "inf",
            "-inf",
            "1e300",
            "-1e300",
            "-1",
            "0",
            "",
            "x",
            "1 2",
            "1 2 3 4",
            "1e-300",
            "0 0 0",
            "nan nan nan",
            "1e7",
            "0x10",
            "1_0",
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=4).map(lambda values: " ".join(map(repr, values))),
)


@st.composite
def urdf_mutations(draw):
    """``(robot, text)``: Krang's or TIAGo's URDF after one to three random edits of its numbers or its tree."""
    import xml.etree.ElementTree as ElementTree

    robot = draw(st.sampled_from(["krang", "krang", "tiago"]))
    root = ElementTree.fromstring(_urdf_source(robot))
    for _ in range(draw(st.integers(1, 3))):
        links, joints = root.findall("link"), root.findall("joint")
        operation = draw(
            st.sampled_from(
                [
                    "number",
                    "number",
                    "number",
                    "relink",
                    "swap",
                    "duplicate",
                    "remove",
                    "drop_inertial",
                    "rename",
                    "type",
                ]
            )
        )
        if operation == "number":
            numeric = [
                (element, key)
                for element in root.iter()
                for key in element.attrib
                if key not in NON_NUMERIC and element.tag not in ("material", "color", "texture")
            ]
            element, key = numeric[draw(st.integers(0, len(numeric) - 1))]
            element.set(key, draw(odd_numbers))
        elif operation in ("relink", "swap", "type") and joints:
            joint = joints[draw(st.integers(0, len(joints) - 1))]
            if operation == "type":
                joint.set(
                    "type",
                    draw(
                        st.sampled_from(
                            ["revolute", "continuous", "prismatic", "fixed", "floating", "planar", "hinge", ""]
                        )
                    ),
                )
            elif operation == "swap" and joint.find("parent") is not None and joint.find("child") is not None:
                parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
                joint.find("parent").set("link", child)
                joint.find("child").set("link", parent)
            else:
                role = draw(st.sampled_from(["parent", "child"]))
                target = draw(st.one_of(st.sampled_from([link.get("name") for link in links]), st.text(max_size=4)))
                if joint.find(role) is not None:
                    joint.find(role).set("link", target)
        elif operation in ("duplicate", "remove", "rename"):
            elements = links + joints
            element = elements[draw(st.integers(0, len(elements) - 1))]
            if operation == "duplicate":
                root.append(ElementTree.fromstring(ElementTree.tostring(element)))
            elif operation == "remove":
                root.remove(element)
            else:
                element.set("name", draw(st.text(min_size=0, max_size=5)))
        elif operation == "drop_inertial":
            link = links[draw(st.integers(0, len(links) - 1))]
            if link.find("inertial") is not None:
                link.remove(link.find("inertial"))
    return robot, ElementTree.tostring(root, encoding="unicode")


def _urdf_case(tmp_path, robot, text):
    import faulthandler

    from tests.third_party import ROBOTS

    path = Path(tmp_path) / f"mutated-{robot}.urdf"
    path.write_text(text)
    wheels = krang.WHEEL_JOINTS if robot == "krang" else ROBOTS[robot].wheel_joints
    kwargs = {"motor_mount_joint": "base_joint"} if robot == "krang" else {}

    def call():
        loaded = load_robot(path, wheels, **kwargs)
        q = loaded.configuration({})
        return (
            loaded,
            q,
            loaded.mass_matrix(q),
            loaded.forward_dynamics(q, np.zeros(loaded.n_speeds), np.zeros(loaded.n_torques)),
        )

    def confirm(value):
        loaded, q, A, udot = value
        S_ = loaded.speed_map(loaded.configuration())
        data = loaded.model.createData()
        full = pin.crba(loaded.model, data, q)
        full = np.triu(full) + np.triu(full, 1).T
        reference = S_.T @ full @ S_
        np.testing.assert_allclose(A, reference, atol=1e-9 * np.abs(reference).max())
        assert np.linalg.eigvalsh(reference)[0] > 0, "a loaded robot's mass matrix must be positive definite"
        h = S_.T @ pin.nonLinearEffects(loaded.model, data, q, np.zeros(loaded.model.nv))
        expected = np.linalg.solve(reference, -h)
        assert np.isfinite(udot).all()
        np.testing.assert_allclose(udot, expected, atol=1e-6 * max(1.0, np.abs(expected).max()))

    # Nothing may loop (a self-loop once made Pinocchio's parser loop for good): a hang ends the run, with
    # the stacks, instead of stalling it.
    faulthandler.dump_traceback_later(300, exit=True)
    try:
        _confirmed_or_refused(call, confirm)
    finally:
        faulthandler.cancel_dump_traceback_later()


@_settings(40)
@given(mutation=urdf_mutations())
def test_urdf_mutations(tmp_path, mutation):
    _urdf_case(tmp_path, *mutation)


@pytest.mark.slow
@_settings(400)
@given(mutation=urdf_mutations())
def test_urdf_mutations_slow(tmp_path, mutation):
    _urdf_case(tmp_path, *mutation)


# -- result files: edited fields and random contents ------------------------------------------------------

FILE_FIELDS = (
    "t",
    "q",
    "coordinates",
    "u",
    "tau",
    "kinetic",
    "com",
    "normal",
    "friction_ratio",
    "duration",
    "wall_time",
    "events",
    "environment_wrenches",
    "coordinate_names",
    "method",
    "schema_version",
)
FIELD_EDITS = (
    "nan",
    "inf",
    "-inf",
    "huge",
    "negative",
    "zero",
    "drop_row",
    "drop_column",
    "bool",
    "complex",
    "text",
    "scalar",
    "empty",
    "transpose",
)


def _edit_field(array: np.ndarray, edit: str, position: int) -> np.ndarray:
    array = np.array(array)
    flat_ok = array.dtype.kind in "fi" and array.size > 0
    if edit in ("nan", "inf", "-inf", "huge", "negative", "zero") and flat_ok:
        value = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf, "huge": 1e300, "negative": -1.0, "zero": 0.0}[
            edit
        ]
        array = array.astype(np.float64)
        array.reshape(-1)[position % array.size] = value
        return array
    if edit == "drop_row" and array.ndim >= 1 and len(array) > 0:
        return np.delete(array, position % len(array), axis=0)
    if edit == "drop_column" and array.ndim >= 2 and array.shape[1] > 0:
        return np.delete(array, position % array.shape[1], axis=1)
    if edit == "bool":
        return np.asarray(array, dtype=bool) if array.dtype.kind in "fiub" else np.ones(3, dtype=bool)
    if edit == "complex" and array.dtype.kind in "fi":
        return array.astype(np.complex128)
    if edit == "text":
        return np.array(["a", "b"])
    if edit == "scalar":
        return np.array(1.0)
    if edit == "empty":
        return np.zeros((0,) + array.shape[1:], dtype=array.dtype)
    if edit == "transpose" and array.ndim >= 2:
        return array.T.copy()
    return array


def _field_case(saved, tmp_path, field, edit, position):
    result, good = saved
    source = Path(tmp_path) / "good.npz"
    source.write_bytes(good)
    with np.load(source) as archive:
        arrays = dict(archive)
    arrays[field] = _edit_field(arrays[field], edit, position)
    path = Path(tmp_path) / "edited.npz"
    np.savez(path, **arrays)

    def confirm(loaded):
        # What the loader accepts is what the file holds, and a result the schema describes.
        t = loaded.t
        assert t.size and np.isfinite(t).all() and (np.diff(t) > 0).all() and t[-1] <= loaded.duration * (1 + 1e-9)
        assert math.isfinite(loaded.duration) and loaded.duration > 0 and loaded.wall_time >= 0
        for name in ("q", "coordinates", "u", "tau", "kinetic", "com", "normal"):
            value = getattr(loaded, name)
            assert np.isfinite(value).all() and value.shape[0] == t.size
            np.testing.assert_array_equal(value, np.asarray(arrays[name], dtype=float))
        assert not np.isnan(loaded.friction_ratio).any() and (loaded.friction_ratio >= 0).all()

    def call():
        try:
            return load_result(path)
        except InvalidInputError as error:
            assert error.argument == "path" or error.argument.startswith("path["), error.argument
            raise

    _confirmed_or_refused(call, confirm)


@_settings(150)
@given(field=st.sampled_from(FILE_FIELDS), edit=st.sampled_from(FIELD_EDITS), position=st.integers(0, 10**6))
def test_result_fields(saved, tmp_path, field, edit, position):
    _field_case(saved, tmp_path, field, edit, position)


@pytest.mark.slow
@_settings(1500)
@given(field=st.sampled_from(FILE_FIELDS), edit=st.sampled_from(FIELD_EDITS), position=st.integers(0, 10**6))
def test_result_fields_slow(saved, tmp_path, field, edit, position):
    _field_case(saved, tmp_path, field, edit, position)


texts = st.text(max_size=300)
events = st.lists(
    st.builds(
        Event,
        st.sampled_from([*EVENT_KINDS, "bounce", ""]),
        st.one_of(st.floats(0, 0.003), st.sampled_from([math.nan, math.inf])),
        texts,
        st.text(max_size=80),
        st.floats(allow_nan=True, allow_infinity=True),
    ),
    max_size=4,
)


def _round_trip_case(saved, tmp_path, new_events, frames, method):
    import dataclasses

    result, _ = saved
    n = len(result.t)
    wrenches = {frame: np.full((n, 6), float(k)) for k, frame in enumerate(frames)}
    edited = dataclasses.replace(result, events=new_events, environment_wrenches=wrenches, method=method)
    path = Path(tmp_path) / "round-trip.npz"

    def confirm(written):
        loaded = load_result(written)
        assert [(e.kind, e.t, e.detail, e.subject) for e in loaded.events] == [
            (e.kind, e.t, e.detail, e.subject) for e in new_events
        ]
        for a, b in zip(loaded.events, new_events, strict=True):
            assert a.value == b.value or (math.isnan(a.value) and math.isnan(b.value))
        assert list(loaded.environment_wrenches) == list(wrenches) and loaded.method == method
        for frame in wrenches:
            np.testing.assert_array_equal(loaded.environment_wrenches[frame], wrenches[frame])
        np.testing.assert_array_equal(loaded.q, result.q)

    _confirmed_or_refused(lambda: edited.save_npz(path), confirm)


@_settings(100)
@given(new_events=events, frames=st.lists(st.text(max_size=20), max_size=3, unique=True), method=texts)
def test_result_round_trip(saved, tmp_path, new_events, frames, method):
    _round_trip_case(saved, tmp_path, new_events, frames, method)


@pytest.mark.slow
@_settings(1000)
@given(new_events=events, frames=st.lists(st.text(max_size=20), max_size=3, unique=True), method=texts)
def test_result_round_trip_slow(saved, tmp_path, new_events, frames, method):
    _round_trip_case(saved, tmp_path, new_events, frames, method)


# -- the command line in child processes --------------------------------------------------------------------


@pytest.fixture(scope="module")
def cli_files(saved, tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli-fuzz")
    result, good = saved
    (folder / "run.npz").write_bytes(good)
    (folder / "junk.npz").write_bytes(good[: len(good) // 3])
    (folder / "a-file").write_text("x")
    return folder


def _sweep_bad_option(draw):
    return draw(
        st.sampled_from(
            [
                ["--runs", "0"],
                ["--runs", "-3"],
                ["--workers", "0"],
                ["--seed", "-1"],
                ["--duration", "-1"],
                ["--duration", "nan"],
                ["--duration", "0"],
                ["--address", "tcp://127.0.0.1:1"],
                ["--address", "nowhere"],
                ["--output", "FOLDER/a-file"],
                ["--runs", "many"],
                ["--pose", "cartwheel"],
            ]
        )
    )


@st.composite
def command_lines(draw):
    """argv of a krang-dyn command that ends quickly: summary and view --html, or demo and sweep with at least
    one bad option (a good demo or sweep would run for minutes)."""
    command = draw(st.sampled_from(["summary", "view", "view", "sweep", "demo"]))
    option = st.sampled_from
    if command == "summary":
        argv = ["summary"] + draw(
            st.lists(
                st.one_of(
                    option(
                        [
                            ["--pose", "lean"],
                            ["--pose", "nope"],
                            ["--wheels", "wheel_left_joint", "wheel_right_joint"],
                            ["--lock", "waist_joint"],
                            ["--wheel-radius", "0.2667"],
                            ["--wheel-radius", "-1"],
                            ["--track-width", "nan"],
                            [str(krang.URDF_PATH)],
                            ["FOLDER/a-file"],
                        ]
                    )
                ),
                max_size=3,
            ).map(lambda parts: [word for part in parts for word in part])
        )
    elif command == "view":
        argv = ["view"] + draw(option([[], ["FOLDER/run.npz"], ["FOLDER/junk.npz"], ["FOLDER"], ["FOLDER/none.npz"]]))
        argv += ["--html", draw(option(["FOLDER/out.html", "FOLDER", "FOLDER/a-file/out.html"]))]
        argv += [
            word
            for part in draw(
                st.lists(
                    option(
                        [
                            ["--speed", "2"],
                            ["--speed", "0"],
                            ["--fps", "10"],
                            ["--fps", "1e9"],
                            ["--repeat", "2"],
                            ["--repeat", "0.5"],
                            ["--opacity", "0.5"],
                            ["--opacity", "0"],
                            ["--pose", "lean"],
                            ["--once"],
                            ["--pose", "flying"],
                        ]
                    ),
                    max_size=3,
                )
            )
            for word in part
        ]
    elif command == "sweep":
        argv = ["sweep", "push-recovery"] + _sweep_bad_option(draw)
        argv += [
            word
            for part in draw(
                st.lists(
                    option([["--runs", "3"], ["--seed", "5"], ["--duration", "0.3"], ["--workers", "1"]]), max_size=2
                )
            )
            for word in part
        ]
    else:
        argv = ["demo"] + draw(option([["--pose", "zero"], ["--output", "FOLDER/a-file"], ["--short", "--bogus"]]))
    return argv


def _cli_process_case(cli_files, argv):
    argv = [word.replace("FOLDER", str(cli_files)) for word in argv]
    (cli_files / "out.html").unlink(missing_ok=True)
    done = subprocess.run(
        [sys.executable, "-m", "krang.cli", *argv], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert "Traceback" not in done.stderr, (argv, done.stderr[-3000:])
    if done.returncode == 2:
        event("refused: exit 2")
        last = done.stderr.strip().splitlines()[-1]
        assert last.startswith("krang-dyn"), (argv, done.stderr)
        return
    event("ran")
    assert done.returncode == 0, (argv, done.returncode, done.stderr[-3000:])
    assert argv[0] in ("summary", "view"), argv  # demo and sweep always had a bad option
    if argv[0] == "view":
        assert (cli_files / "out.html").stat().st_size > 0 and "wrote" in done.stdout
    else:
        assert "eigenvalues" in done.stdout or "speeds u" in done.stdout


@_settings(6)
@given(argv=command_lines())
def test_cli_processes(cli_files, argv):
    _cli_process_case(cli_files, argv)


@pytest.mark.slow
@_settings(80)
@given(argv=command_lines())
def test_cli_processes_slow(cli_files, argv):
    _cli_process_case(cli_files, argv)


# -- controllers: the LQR helpers, the balance controllers' calls and references -------------------------

ODD_NUMBERS = st.one_of(
    st.floats(-3, 3),
    st.sampled_from([0.0, -1.0, math.nan, math.inf, -math.inf, 1e101, 1e300, "1", None, True, np.float32(0.5)]),
)


@st.composite
def lqr_systems(draw):
    """``(A, B, Q, R, period)``: a random system, valid or with one part made wrong."""
    n, m = draw(st.integers(1, 4)), draw(st.integers(1, 2))
    entries = st.floats(-3, 3)
    A = draw(hnp.arrays(np.float64, (n, n), elements=entries))
    B = draw(hnp.arrays(np.float64, (n, m), elements=entries))
    L = draw(hnp.arrays(np.float64, (n, n), elements=entries))
    G = draw(hnp.arrays(np.float64, (m, m), elements=entries))
    parts = {"A": A, "B": B, "Q": L @ L.T + 1e-3 * np.eye(n), "R": G @ G.T + 0.1 * np.eye(m)}
    period = draw(st.one_of(st.floats(1e-3, 0.1), st.sampled_from([0.0, -1e-3, math.nan, "0.01"])))
    wrong = draw(st.sampled_from([None, None, "A", "B", "Q", "R"]))
    if wrong is not None:
        part = parts[wrong]
        how = draw(
            st.sampled_from(
                ["complex", "nan", "inf", "shape", "object", "text", "none", "negate", "zero", "asymmetric"]
            )
        )
        if how == "complex":
            part = part + 1j
        elif how in ("nan", "inf"):
            part = part.copy()
            part.flat[draw(st.integers(0, part.size - 1))] = math.nan if how == "nan" else math.inf
        elif how == "shape":
            part = np.zeros((part.shape[0] + 1, part.shape[1]))
        elif how == "object":
            part = part.astype(object)
        elif how == "text":
            part = "eye"
        elif how == "none":
            part = None
        elif how == "negate":
            part = -part
        elif how == "zero":
            part = np.zeros_like(part)
        else:
            part = part.copy()
            part.flat[-1] += 1.0  # the last entry of a 1 x 1 matrix: still symmetric, then valid
        parts[wrong] = part
    return parts["A"], parts["B"], parts["Q"], parts["R"], period


def _lqr_case(system):
    from krang_dyn.control.lqr import discrete_lqr, lqr

    A, B, Q, R, period = system

    def confirm_continuous(solution):
        A_, B_, Q_, R_ = (np.asarray(x, dtype=float) for x in (A, B, Q, R))
        P, K = solution.cost, solution.gain
        residual = A_.T @ P + P @ A_ - P @ B_ @ np.linalg.solve(R_, B_.T @ P) + Q_
        assert np.abs(residual).max() <= 1e-6 * max(1.0, np.abs(P).max(), np.abs(Q_).max())
        assert np.linalg.eigvals(A_ - B_ @ K).real.max() < 0

    def confirm_discrete(solution):
        A_, B_ = (np.asarray(x, dtype=float) for x in (A, B))
        n, m = B_.shape
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = A_, B_
        sampled = scipy.linalg.expm(block * period)  # the zero-order hold, computed here
        Ad, Bd = sampled[:n, :n], sampled[:n, n:]
        assert np.abs(np.linalg.eigvals(Ad - Bd @ solution.gain)).max() < 1.0

    _confirmed_or_refused(lambda: lqr(A, B, Q, R), confirm_continuous)
    _confirmed_or_refused(lambda: discrete_lqr(A, B, Q, R, period), confirm_discrete)


@_settings(100)
@given(lqr_systems())
def test_lqr_helpers(system):
    _lqr_case(system)


@pytest.mark.slow
@_settings(1500)
@given(lqr_systems())
def test_lqr_helpers_slow(system):
    _lqr_case(system)


BALANCE = BalanceController(ROBOT, krang.POSES["home"])
BALANCE_JOINTS = [ROBOT.speed_names[k] for k in ROBOT.layout.joints]
reference_fields = st.fixed_dictionaries(
    {},
    optional={
        "position": st.one_of(
            st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
            st.sampled_from([(1.0, 2.0, 3.0), (math.nan, 0.0), None, "xy", np.array([0.1, 0.2]), (1e300, 0.0)]),
        ),
        "heading": ODD_NUMBERS,
        "speed": ODD_NUMBERS,
        "heading_rate": ODD_NUMBERS,
        "pose": st.one_of(
            st.dictionaries(st.sampled_from(["q_w", "q_2l", "q_4r"]), st.floats(-1, 1), max_size=2),
            st.dictionaries(st.sampled_from(["q_imu", "q_nose", "x0", "q_w"]), ODD_NUMBERS, max_size=2),
            st.sampled_from([[("q_w", 0.1)], "home", None]),
        ),
    },
)


def _balance_case(t, q, u, fields):
    from krang_dyn.control.balance import Reference

    controller = BALANCE
    controller.reference = lambda time_: Reference(**fields)  # built at the call: its errors come from there
    call_q = q if q is not None else controller.equilibrium.q

    def confirm(tau):
        # the joints' PD about the target pose, with the model's own gravity torques (the public, checked path)
        q_ = ROBOT.check_configuration(call_q)
        u_ = np.asarray(u, dtype=float)
        coordinates = ROBOT.coordinates(q_)
        target = {**controller.pose, **fields.get("pose", {})}
        gravity = ROBOT.gravity(q_)
        gains = controller.gains.joints
        for k, (speed, name) in enumerate(zip(ROBOT.layout.joints, BALANCE_JOINTS)):
            expected = (
                gravity[speed] + gains.kp[k] * (target.get(name, 0.0) - coordinates[name]) - gains.kd[k] * u_[speed]
            )
            assert tau[ROBOT.layout.joint_torques[k]] == pytest.approx(expected, rel=1e-9, abs=1e-6)
        assert tau.shape == (M,) and np.isfinite(tau).all()

    _confirmed_or_refused(lambda: controller(t, call_q, u), confirm)


@_settings(200)
@given(
    t=st.one_of(st.floats(0, 10), st.sampled_from([math.nan, -1.0])),
    q=st.one_of(st.none(), configurations()),
    u=st.one_of(hnp.arrays(np.float64, N, elements=st.floats(-2, 2)), _bad_array(N)),
    fields=reference_fields,
)
def test_balance_controller_calls(t, q, u, fields):
    _balance_case(t, q, u, fields)


@pytest.mark.slow
@_settings(2000)
@given(
    t=st.one_of(st.floats(0, 10), st.sampled_from([math.nan, -1.0])),
    q=st.one_of(st.none(), configurations()),
    u=st.one_of(hnp.arrays(np.float64, N, elements=st.floats(-2, 2)), _bad_array(N)),
    fields=reference_fields,
)
def test_balance_controller_calls_slow(t, q, u, fields):
    _balance_case(t, q, u, fields)


full_state_arguments = st.fixed_dictionaries(
    {},
    optional={
        name: st.one_of(st.floats(0.01, 50), ODD_NUMBERS)
        for name in ("position_scale", "angle_scale", "rate_scale", "torque_scale", "joint_bandwidth")
    },
)


def _full_state_case(kwargs):
    from krang_dyn.control.balance import FullStateController

    def confirm(controller):
        model = controller.model
        assert np.linalg.eigvals(model.A - model.B @ controller.gain).real.max() < 0
        tau = controller(0.0, controller.equilibrium.q, np.zeros(N))
        np.testing.assert_allclose(tau, controller.equilibrium.torques, atol=1e-6)  # at its equilibrium: its torques

    _confirmed_or_refused(lambda: FullStateController(ROBOT, krang.POSES["home"], **kwargs), confirm)


@_settings(6)
@given(full_state_arguments)
def test_full_state_controller_arguments(kwargs):
    _full_state_case(kwargs)


@pytest.mark.slow
@_settings(60)
@given(full_state_arguments)
def test_full_state_controller_arguments_slow(kwargs):
    _full_state_case(kwargs)


# -- tasks: the whole-body controller's arguments, commands and sensors ----------------------------------

WBC_BAD = [
    ("normal_margin", -1e9),
    ("normal_margin", -1.0),
    ("normal_margin", math.nan),
    ("mu", 0.0),
    ("mu", math.inf),
    ("limit_horizon", 0.0),
    ("reach_speed", "fast"),
    ("period", -1e-3),
    ("sensors", 3),
    ("sensors", [object()]),
    ("sensors", "wall"),
]
wbc_arguments = st.builds(
    lambda valid, bad: {**valid, **dict(bad)},
    st.fixed_dictionaries(
        {},
        optional={
            "normal_margin": st.floats(0, 40),
            "mu": st.floats(0.2, 1.5),
            "limit_horizon": st.floats(0.01, 0.2),
            "reach_speed": st.floats(0.05, 1.0),
            "torque_limits": st.one_of(st.just(np.full(M, 150.0)), _bad_array(M)),
        },
    ),
    st.one_of(st.just(()), st.sampled_from(WBC_BAD).map(lambda pair: (pair,))),  # at most one bad argument
)
frames = st.sampled_from(["left", "right", "left_ee", "torso", "nose", 3, None])
vectors3 = st.one_of(hnp.arrays(np.float64, 3, elements=st.floats(-1, 1)), _bad_array(3))
commands = st.lists(
    st.one_of(
        st.tuples(st.just("reach"), frames, vectors3, st.one_of(st.none(), st.floats(0.1, 2), ODD_NUMBERS)),
        st.tuples(st.just("push"), frames, st.one_of(hnp.arrays(np.float64, 3, elements=st.floats(-30, 30)), vectors3)),
        st.tuples(st.just("release"), frames),
        st.tuples(st.just("drive"), ODD_NUMBERS, ODD_NUMBERS),
        st.tuples(st.just("base_height"), ODD_NUMBERS),
    ),
    max_size=3,
)


class _Sensor:
    def __init__(self, reading):
        self.reading = reading

    def wrenches(self, robot, t, q, u):
        return self.reading


sensor_readings = st.one_of(
    st.just({}),
    st.dictionaries(st.sampled_from(["left_ee", "torso", "nose", 3]), _bad_array(6), max_size=2),
    st.sampled_from([None, [("left_ee", np.zeros(6))], "left_ee"]),
)


def _wbc_case(kwargs, orders, reading):
    from krang_dyn.control.wbc.controller import WholeBodyController

    def call():
        controller = WholeBodyController(ROBOT, krang.POSES["home"], **kwargs)
        if reading is not None:
            controller.sensors = (_Sensor(reading),)
        for name, *arguments in orders:
            getattr(controller, name)(*arguments)
        tau = controller(0.0, controller.equilibrium.q, np.zeros(N))
        return controller, tau

    def confirm(value):
        controller, tau = value
        # what was accepted is what the documentation allows
        assert controller.normal_margin >= 0 and controller.mu > 0
        if reading is not None:
            assert isinstance(reading, dict)
            for name, w in reading.items():
                assert isinstance(name, str) and ROBOT.model.existFrame(name)
                assert isinstance(w, np.ndarray) and w.dtype.kind in "iuf" and w.shape == (6,)
                assert not isinstance(w, np.ma.MaskedArray) and np.isfinite(w).all()
        assert tau.shape == (M,) and np.isfinite(tau).all()
        assert (np.abs(tau) <= controller.torque_limits * (1 + 1e-6) + 1e-6).all()
        # the ground forces the plant's own model gives for these torques hold the margin the QP was given
        forces = ROBOT.contact_forces(controller.equilibrium.q, np.zeros(N), tau)
        assert (forces[:, 2] >= controller.normal_margin - 1e-3 * max(1.0, controller.normal_margin)).all()

    _confirmed_or_refused(call, confirm)


@_settings(40)
@given(kwargs=wbc_arguments, orders=commands, reading=st.one_of(st.none(), sensor_readings))
def test_whole_body_controller(kwargs, orders, reading):
    pytest.importorskip("proxsuite")
    _wbc_case(kwargs, orders, reading)


@pytest.mark.slow
@_settings(400)
@given(kwargs=wbc_arguments, orders=commands, reading=st.one_of(st.none(), sensor_readings))
def test_whole_body_controller_slow(kwargs, orders, reading):
    pytest.importorskip("proxsuite")
    _wbc_case(kwargs, orders, reading)


# -- runs whose user code fails: the samples before it are kept ------------------------------------------

RUN_DT = 1e-3
RUN_DURATION = 0.03


def _run_push(t):
    return np.array([3.0 * math.sin(30 * t), 0.0, 0.0, 0.0, 0.0, 0.0])


RUN_START = ROBOT.configuration({"q_imu": 0.02})
UNFAILED = simulate(
    ROBOT, RUN_START, duration=RUN_DURATION, dt=RUN_DT, wrenches={"torso": _run_push}, stop_on=(), progress=False
)
FAILURES = [
    ("raise", ValueError("bad")),
    ("raise", KeyError("k")),
    ("raise", ZeroDivisionError()),
    ("return", np.full(6, math.nan)),
    ("return", np.zeros(6, dtype=complex)),
    ("return", np.ones(6, dtype=bool)),
    ("return", np.zeros(6, dtype=object)),
    ("return", np.zeros(5)),
    ("return", None),
    ("return", "wrench"),
]


def _failing_run_case(where, fail_at, failure):
    how, payload = failure

    def fail():
        if how == "raise":
            raise payload
        return payload  # a (6,) array is the wrong shape for the controller (n_torques entries)

    def wrench(t):
        return fail() if where == "wrench" and t >= fail_at else _run_push(t)

    def controller(t, q, u):
        return fail() if t >= fail_at else np.zeros(M)

    class Element:
        def wrenches(self, robot, t, q, u):
            return {"torso": fail()} if t >= fail_at else {}

    kwargs = {"wrenches": {"torso": wrench}}
    if where == "controller":
        kwargs.update(controller=controller, control_period=RUN_DT)
    if where == "environment":
        kwargs["environment"] = [Element()]
    try:
        result = simulate(ROBOT, RUN_START, duration=RUN_DURATION, dt=RUN_DT, stop_on=(), progress=False, **kwargs)
    except SimulationError as error:
        event(f"stopped: {where}")
        assert fail_at <= error.t < fail_at + RUN_DT  # the first call at or after it (a sample or an RK4 stage)
        if how == "raise":
            assert error.__cause__ is payload
        else:
            assert isinstance(error.__cause__, InvalidInputError)
        partial = error.result
        if partial is None:
            assert error.t == 0.0
            return
        rows = len(partial.t)
        assert partial.stopped and partial.t[-1] <= error.t
        np.testing.assert_array_equal(partial.q, UNFAILED.q[:rows])  # the run that did not fail, up to there
        np.testing.assert_array_equal(partial.u, UNFAILED.u[:rows])
        return
    event("finished")
    assert fail_at > RUN_DURATION - RUN_DT - 1e-12  # the last controller call is one step before the end
    np.testing.assert_array_equal(result.q, UNFAILED.q)


@_settings(40)
@given(
    where=st.sampled_from(["controller", "wrench", "environment"]),
    fail_at=st.one_of(st.floats(0, 0.04), st.just(0.0)),
    failure=st.sampled_from(FAILURES),
)
def test_failing_runs(where, fail_at, failure):
    _failing_run_case(where, fail_at, failure)


@pytest.mark.slow
@_settings(400)
@given(
    where=st.sampled_from(["controller", "wrench", "environment"]),
    fail_at=st.one_of(st.floats(0, 0.04), st.just(0.0)),
    failure=st.sampled_from(FAILURES),
)
def test_failing_runs_slow(where, fail_at, failure):
    _failing_run_case(where, fail_at, failure)


# -- sweeps' spaces, the scene's camera and a showing's frames ---------------------------------------------

distributions = st.one_of(
    st.builds(lambda low, high: ("uniform", low, high), ODD_NUMBERS, ODD_NUMBERS),
    st.builds(lambda mean, std: ("normal", mean, std), ODD_NUMBERS, ODD_NUMBERS),
    st.builds(
        lambda values: ("choice", values), st.one_of(st.lists(ODD_NUMBERS, max_size=3), st.sampled_from(["ab", None]))
    ),
    ODD_NUMBERS,
)


def _space_case(kind, spec, n, seed):
    from krang_dyn.sweep.space import Choice, Grid, Normal, RandomSpace, Uniform

    def build(entry):
        if isinstance(entry, tuple) and entry[0] == "uniform":
            return Uniform(entry[1], entry[2])
        if isinstance(entry, tuple) and entry[0] == "normal":
            return Normal(entry[1], entry[2])
        if isinstance(entry, tuple) and entry[0] == "choice":
            return Choice(entry[1])
        return entry

    def call():
        if kind == "grid":
            space = Grid({name: entry[1] if isinstance(entry, tuple) else entry for name, entry in spec.items()}, seed)
        else:
            space = RandomSpace({name: build(entry) for name, entry in spec.items()}, n, seed)
        return space, space.runs()

    def confirm(value):
        space, runs = value
        assert len(runs) == len(space) and [run.run for run in runs] == list(range(len(runs)))
        assert all(0 <= run.seed < 2**32 for run in runs)
        for run in runs:
            for name, entry in spec.items():
                drawn = run.params[name]
                assert math.isfinite(drawn)
                if kind == "random" and isinstance(entry, tuple) and entry[0] == "uniform":
                    assert float(entry[1]) <= drawn < float(entry[2])
                if kind == "random" and isinstance(entry, tuple) and entry[0] == "choice":
                    assert drawn in [float(v) for v in entry[1]]
        if kind == "grid":
            assert len(runs) == math.prod(len(entry[1]) for entry in spec.values())

    _confirmed_or_refused(call, confirm)


@_settings(150)
@given(
    kind=st.sampled_from(["grid", "random"]),
    spec=st.dictionaries(st.sampled_from(["a", "b", "not a name", ""]), distributions, max_size=2),
    n=st.one_of(st.integers(1, 4), st.sampled_from([0, -1, 2.5, True, None])),
    seed=st.one_of(st.integers(0, 2**32), st.sampled_from([-1, 1.5, "0", None])),
)
def test_sweep_spaces(kind, spec, n, seed):
    _space_case(kind, spec, n, seed)


def _view_case(camera, background, speed, fps):
    from krang_dyn.viz.playback import make_playback, samples
    from krang_dyn.viz.scene import Camera, view_commands

    def call():
        view = view_commands(Camera(**camera), background)
        return view, list(samples(ROBOT.model, make_playback([0.0, 0.5], [HOME, HOME]), speed, fps))

    def confirm(value):
        _, shown = value
        assert len(shown) == max(1, math.floor(0.5 / float(speed) * float(fps) + 1e-9) + 1)
        assert shown[0].wall_time == 0.0 and all(np.array_equal(s.q, HOME) for s in shown)

    _confirmed_or_refused(call, confirm)


@_settings(100)
@given(
    camera=st.fixed_dictionaries(
        {},
        optional={
            "position": st.one_of(st.tuples(*[st.floats(-3, 3)] * 3), _bad_array(3)),
            "target": st.one_of(st.tuples(*[st.floats(-3, 3)] * 3), _bad_array(3)),
            "fov_degrees": st.one_of(st.floats(1, 179), ODD_NUMBERS),
        },
    ),
    background=st.one_of(st.none(), st.tuples(*[st.floats(0, 1)] * 3), _bad_array(3)),
    speed=st.one_of(st.floats(0.1, 10), ODD_NUMBERS),
    fps=st.one_of(st.floats(1, 60), ODD_NUMBERS),
)
def test_scene_views(camera, background, speed, fps):
    _view_case(camera, background, speed, fps)
