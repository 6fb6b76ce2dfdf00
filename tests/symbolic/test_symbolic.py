"""The symbolic reference (krang_dyn.symbolic): route (a) == route (b), literature, physics, stored file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import krang
from krang import symbolic as K
from krang_dyn import symbolic as S
from krang_dyn.errors import InvalidInputError, URDFError

DATA = Path(__file__).resolve().parents[1] / "data" / "reference_terms.npz"


def _assert_routes_equal(tree: S.Tree, spec: S.Spec, exact_values: bool = False) -> None:
    """Every entry of A, C u, Q, B (, J) of route (a) minus route (b) is identically zero
    in q, u, u̇ (and in the inertial parameters unless ``exact_values``: then the
    URDF figures are substituted as exact rationals, which keeps the 5-speed check short)."""
    ta = S.build_route_a(tree, spec).inlined()
    tb = S.build_route_b(tree, spec).inlined()
    if exact_values:
        values = {s: sp.Rational(repr(float(v))) for s, v in tree.values.items()}
        ta = {k: m.xreplace(values) for k, m in ta.items()}
        tb = {k: m.xreplace(values) for k, m in tb.items()}
    assert ta.keys() == tb.keys()
    for key in ta:
        diff = ta[key] - tb[key]
        bad = [i for i, e in enumerate(diff) if not S.is_identically_zero(e)]
        assert not bad, f"{spec.name}: {key} entries {bad} differ between routes (a) and (b)"


@pytest.mark.parametrize("spec", [K.WIP, K.WIP_YAW], ids=lambda s: s.name)
def test_routes_agree_symbolically_on_sub_models(tree, spec):
    _assert_routes_equal(tree, spec)


def _exact_point_differences(ta: dict, tb: dict, values: dict, seed: int) -> list:
    """Route (a) minus route (b) at one random point, in exact rational arithmetic.

    Every angle gets a rational cosine and sine, (1 - t^2, 2 t) / (1 + t^2), and
    every speed and parameter a rational value, so a difference that is not
    identically zero shows up as a nonzero rational (Schwartz-Zippel): a few
    points decide what symbolic simplification could not finish.
    """
    rng = np.random.default_rng(seed)
    free = set().union(*(m.free_symbols for m in (*ta.values(), *tb.values()))) - set(values)
    point, trig = dict(values), {}
    for symbol in free:
        t = sp.Rational(int(rng.integers(-9, 10)), int(rng.integers(1, 10)))
        point[symbol] = t
        trig[sp.cos(symbol)], trig[sp.sin(symbol)] = (1 - t**2) / (1 + t**2), 2 * t / (1 + t**2)
    return [e for key in ta for e in (ta[key] - tb[key]).xreplace(trig).xreplace(point) if e != 0]


def test_routes_agree_exactly_on_base_spine_torso(tree):
    spec = K.BASE_SPINE_TORSO
    ta, tb = S.build_route_a(tree, spec).inlined(), S.build_route_b(tree, spec).inlined()
    values = {s: sp.Rational(repr(float(v))) for s, v in tree.values.items()}
    for seed in range(3):
        assert _exact_point_differences(ta, tb, values, seed) == []
    # and the check can fail: a one-in-a-million error in one inertia entry is caught
    q_w = next(s for s in ta["A"].free_symbols if str(s) == "q_w")
    broken = dict(
        tb, A=tb["A"] + sp.Matrix(5, 5, lambda i, j: sp.Rational(1, 10**6) * sp.cos(q_w) if i == j == 3 else 0)
    )
    assert _exact_point_differences(ta, broken, values, 0) != []


def test_zero_test_is_not_vacuous():
    q = sp.Symbol("q")
    assert S.is_identically_zero(sp.sin(q) ** 2 + sp.cos(q) ** 2 - 1)
    assert not S.is_identically_zero(sp.sin(q) ** 2 - sp.cos(q) ** 2)


def test_full_model_routes_agree_numerically(route_a, route_b):
    coords, u = S.random_states(K.TREE, 6, seed=7)
    ta, tb = route_a.terms(coords, u), route_b.terms(coords, u)
    assert set(ta) == {"A", "Cu", "Q", "B", "J_L", "J_R"}
    for key in ta:
        scale = max(np.abs(tb[key]).max(), 1.0)
        assert np.abs(ta[key] - tb[key]).max() <= 1e-11 * scale, key


def test_urdf_frames_are_the_reports_transforms(tree):
    """Section 5.3.2 (^{a}T_i(q), transcribed from the report) vs the URDF's origin·Rot(axis, q)."""
    c, s = sp.cos, sp.sin
    q = sp.Symbol("q")
    L1, L2, L3, L4, L5, L6, L7, L8, L9 = (
        sp.Rational(v) for v in ("0.499", "0.091", "0.584", "0.1088", "0.0845", "0.2823", "0.328", "0.2765", "0.200")
    )
    flip_x = sp.Matrix([[-1, 0, 0], [0, -c(q), -s(q)], [0, -s(q), c(q)]])  # 4T5, 6T7, 8T9
    flip_y = sp.Matrix([[-c(q), 0, s(q)], [0, -1, 0], [s(q), 0, c(q)]])  # 5T6, 7T8
    report = {
        "1": (sp.Matrix([[0, s(q), -c(q)], [-1, 0, 0], [0, c(q), s(q)]]), [0, 0, 0]),
        "2": (sp.Matrix([[1, 0, 0], [0, c(q), s(q)], [0, -s(q), c(q)]]), [0, L1, -L2]),
        "3": (sp.Matrix([[-c(q), 0, s(q)], [0, 1, 0], [-s(q), 0, -c(q)]]), [0, L3, L4]),
        "4l": (sp.Matrix([[0, 1, 0], [c(q), 0, -s(q)], [-s(q), 0, -c(q)]]), [L6, L5, 0]),
        "4r": (sp.Matrix([[0, -1, 0], [c(q), 0, -s(q)], [s(q), 0, c(q)]]), [-L6, L5, 0]),
        "10": (sp.Matrix([[-c(q), -s(q), 0], [0, 0, -1], [s(q), -c(q), 0]]), [0, -L9, 0]),
    }
    for side in "lr":
        report.update(
            {
                f"5{side}": (flip_x, [0, 0, 0]),
                f"6{side}": (flip_y, [0, -L7, 0]),
                f"7{side}": (flip_x, [0, 0, 0]),
                f"8{side}": (flip_y, [0, -L8, 0]),
                f"9{side}": (flip_x, [0, 0, 0]),
                f"10{side}": report["10"],
            }
        )
    del report["10"]
    for key, (rot, pos) in report.items():
        f = tree.frames[key]
        mine = f.rotation(q)
        assert all(sp.simplify(e) == 0 for e in mine - rot), key
        assert list(f.P) == pos, key


def test_parameters_from_urdf(tree):
    """Report parameters about the frame origin: MS = m c, J = I_c + m(c·c I - c cᵀ) (torso)."""
    v = {s.name: x for s, x in tree.values.items()}
    m, c = 6.533, np.array([0.0, 0.076445, -0.005972])
    assert v["m_3"] == m and np.isclose(v["MY_3"], m * c[1]) and np.isclose(v["MZ_3"], m * c[2])
    assert np.isclose(v["XX_3"], 0.1003 + m * (c[1] ** 2 + c[2] ** 2))
    assert np.isclose(v["YZ_3"], -m * c[1] * c[2])
    assert v["YY_w"] == 0.102019 and v["ZZ_w"] == 0.0849 and np.isclose(v["L"], 0.715) and v["R"] == 0.2667
    assert v["g"] == 9.81


def test_planar_wheeled_pendulum_matches_literature():
    """Route (a)'s (x, q_imu) closed form vs the classical two-wheeled inverted pendulum
    (e.g. Kim, Kim & Kwak 2005, planar part with no turning):

        (m + 2 M_w + 2 I_w/R²) ẍ + m l cos θ θ̈ - m l sin θ θ̇² = (τ_L + τ_R)/R
        m l cos θ ẍ + (I + m l²) θ̈ - m g l sin θ = -(τ_L + τ_R)

    M_w, I_w: wheel mass and inertia about the axle; m, l: body mass and the
    distance of its centre of mass from the axle; I: body pitch inertia about
    its centre of mass; θ: pitch from the vertical, positive leaning forward
    (+x).  Here θ = q_imu (rotation about +y0; at q_imu = 0 the base's y1
    axis points up), the com on y1 (MY_1 = m l, MX_1 = MZ_1 = 0), and the
    pitch axis is x1 (e1 = -x1), so XX_1 = I + m l².
    """
    t = S.closed_forms(K.TREE, K.WIP, simplify=False)
    m, l, i_b, m_w, i_w, R, g = sp.symbols("m l I M_w I_w R g", positive=True)
    th, dth = sp.Symbol("q_imu", real=True), S.speed_symbol("q_imu")
    sub = {
        sp.Symbol("m_1", positive=True): m,
        sp.Symbol("MY_1", real=True): m * l,
        sp.Symbol("MX_1", real=True): 0,
        sp.Symbol("MZ_1", real=True): 0,
        sp.Symbol("XX_1", real=True): i_b + m * l**2,
        sp.Symbol("m_w", positive=True): m_w,
        sp.Symbol("YY_w", positive=True): i_w,
        sp.Symbol("R", positive=True): R,
        sp.Symbol("g", positive=True): g,
    }
    literature = {
        "A": sp.Matrix([[m + 2 * m_w + 2 * i_w / R**2, m * l * sp.cos(th)], [m * l * sp.cos(th), i_b + m * l**2]]),
        "Cu": sp.Matrix([-m * l * sp.sin(th) * dth**2, 0]),
        "Q": sp.Matrix([0, -m * g * l * sp.sin(th)]),
        "B": sp.Matrix([[1 / R, 1 / R], [-1, -1]]),
    }
    for key, expected in literature.items():
        got = t[key].xreplace(sub)
        assert all(S.is_identically_zero(e) for e in got - expected), (key, got)


def test_power_identity_route_a(route_a):
    """½ uᵀ Ȧ u = uᵀ C u (the energy balance behind Ȧ - 2C skew), Ȧ by central differences."""
    coords, u = S.random_states(K.TREE, 3, seed=3)
    h = 1e-6
    for c, v in zip(coords, u):
        rates = {
            "x0": v[0] * np.cos(c["psi"]),
            "y0": v[0] * np.sin(c["psi"]),
            "psi": v[1],
            "theta_l": 0.0,
            "theta_r": 0.0,
            **{n: v[i] for i, n in enumerate(K.SPEEDS) if i >= 2},
        }
        plus = {k: c[k] + h * rates.get(k, 0.0) for k in c}
        minus = {k: c[k] - h * rates.get(k, 0.0) for k in c}
        t = route_a.terms([plus, minus, c], np.vstack([v, v, v]))
        a_dot = (t["A"][0] - t["A"][1]) / (2 * h)
        assert np.isclose(0.5 * v @ a_dot @ v, v @ t["Cu"][2], rtol=1e-6, atol=1e-6)
        assert np.allclose(t["A"][2], t["A"][2].T, atol=1e-12)
        assert np.linalg.eigvalsh(t["A"][2]).min() > 0


def test_closed_forms_print(capsys):
    S.print_closed_forms(K.TREE, [K.WIP])
    out = capsys.readouterr().out
    assert "--- A (LaTeX)" in out and "\\cos" in out


@pytest.mark.slow
def test_regenerated_references_match_stored_file(tmp_path, monkeypatch):
    """Regenerate (without the disk cache) and compare with tests/data/reference_terms.npz."""
    import importlib.util

    monkeypatch.setenv("KRANG_SYMBOLIC_CACHE", str(tmp_path))
    spec = importlib.util.spec_from_file_location("make_reference", DATA.with_name("make_reference.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    fresh = mod.reference("a")
    stored = np.load(DATA)
    assert list(stored["state_names"]) == list(fresh["state_names"])
    for key in ("coords", "u", "A", "Cu", "Q", "B", "J_L", "J_R"):
        scale = max(np.abs(stored[key]).max(), 1.0)
        assert np.abs(stored[key] - fresh[key]).max() <= 1e-12 * scale, key
    # and route (b) gives the same file
    other = mod.reference("b")
    for key in ("A", "Cu", "Q", "B", "J_L", "J_R"):
        scale = max(np.abs(stored[key]).max(), 1.0)
        assert np.abs(stored[key] - other[key]).max() <= 1e-11 * scale, key


# --- the tree description: Krang's roles come from krang.symbolic, the reference only reads them


def test_krangs_tree_uses_the_fast_paths_names():
    assert K.TREE.joint_coordinates == tuple(krang.JOINT_COORDINATES.values())
    assert K.SPEEDS == krang.SPEED_NAMES and K.TORQUES == krang.TORQUE_NAMES
    assert K.TREE.urdf_path == krang.URDF_PATH
    assert len(K.COORDINATES) == 22 and K.FULL.speeds == K.SPEEDS


def _described(**changes) -> S.TreeDescription:
    fields = {
        "name": "test",
        "urdf_path": K.TREE.urdf_path,
        "wheel_joints": K.TREE.wheel_joints,
        "joints": dict(K.TREE.joints),
        "motor_mount_joint": K.TREE.motor_mount_joint,
        "end_effectors": dict(K.TREE.end_effectors),
    }
    return S.TreeDescription(**{**fields, **changes})


@pytest.mark.parametrize(
    "changes, argument",
    [
        ({"joints": {**K.TREE.joints, "waist_joint": ("1", "q_w")}}, "joints (frame keys)"),
        ({"joints": {**K.TREE.joints, "waist_joint": ("wl", "q_w")}}, "joints (frame keys)"),
        ({"joints": {**K.TREE.joints, "waist_joint": ("2", "q_imu")}}, "joints (coordinates)"),
        ({"joints": {**K.TREE.joints, "waist_joint": ("2", "psi")}}, "joints (coordinates)"),
        ({"motor_mount_joint": "left_ee_joint"}, "motor_mount_joint"),
        ({"motor_mount_joint": "no_such_joint"}, "motor_mount_joint"),
        ({"end_effectors": {"left": "3"}}, "end_effectors"),
        ({"wheel_joints": ("wheel_left_joint", "base_joint")}, "wheel_joints"),
    ],
)
def test_a_description_that_cannot_be_read_is_refused(changes, argument):
    with pytest.raises(InvalidInputError) as error:
        _described(**changes)
    assert error.value.argument == argument


def test_a_joint_missing_from_the_urdf_is_refused():
    with pytest.raises(URDFError) as error:
        S.load_tree(_described(joints={**K.TREE.joints, "elbow_joint": ("11l", "q_8l")}))
    assert error.value.value == ["elbow_joint"]


def test_the_motor_mount_comes_from_the_description():
    """Told that the wheel motors sit on the spine instead of the base, route (a) moves the
    wheels' reaction to the spine (B[q_w, τ_l] = -1 instead of 0) and gives the base joint a torque."""
    spec = S.Spec("base_spine", ("wl", "wr", "1", "2"), ("x", "q_imu", "q_w"))
    assert spec.torques(K.TREE) == ("tau_l", "tau_r", "tau_w")

    def joint_rows(description):  # B's rows q_imu, q_w, as in the report's base frame
        b = S.build_route_a(S.load_tree(description), spec).inlined()["B"]
        return [[sp.simplify(e) for e in b.row(r)] for r in (1, 2)]

    assert joint_rows(K.TREE) == [[-1, -1, 0], [0, 0, 1]]
    moved = _described(motor_mount_joint="waist_joint")
    assert spec.torques(moved) == ("tau_l", "tau_r", "tau_imu")
    assert joint_rows(moved) == [[-1, -1, 1], [-1, -1, 0]]


def test_the_cache_is_in_the_users_cache_directory(monkeypatch, tmp_path):
    monkeypatch.delenv("KRANG_SYMBOLIC_CACHE", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert S.cache_dir() == tmp_path / ".cache" / "krang-dyn" / "symbolic"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert S.cache_dir() == tmp_path / "xdg" / "krang-dyn" / "symbolic"
    monkeypatch.setenv("KRANG_SYMBOLIC_CACHE", str(tmp_path / "mine"))
    assert S.cache_dir() == tmp_path / "mine"


def test_the_command_builds_a_sub_model_into_the_cache(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("KRANG_SYMBOLIC_CACHE", str(tmp_path))
    assert K.main(["build", "--spec", "wip", "b"]) == 0
    assert [p.name.rsplit("_", 1)[0] for p in tmp_path.glob("*.py")] == ["krang_wip_b"]
    assert "route b wip" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        K.main(["build", "c"])


@pytest.mark.parametrize(
    "old, new, element",
    [
        ('<child link="torso"/>', "", "joint 'torso_joint'"),  # a joint without its child
        ('<parent link="spine"/>', "<parent/>", "joint 'torso_joint'"),  # a parent without its link
        ('<link name="torso">', '<link name="torso_renamed">', "link 'torso'"),  # a child link that is not there
    ],
)
def test_a_damaged_tree_is_a_urdf_error_naming_where(tmp_path, old, new, element):
    """Not Python's AttributeError or KeyError: the file, the joint or link, what is wrong."""
    text = K.TREE.urdf_path.read_text()
    assert text.count(old) == 1
    damaged = tmp_path / "damaged.urdf"
    damaged.write_text(text.replace(old, new))
    with pytest.raises(URDFError) as error:
        S.load_tree(_described(urdf_path=damaged))
    assert error.value.path == str(damaged) and error.value.element == element


def test_a_bad_origin_is_a_urdf_error(tmp_path):
    text = K.TREE.urdf_path.read_text()
    old = 'xyz="0 0.584 0.1088"'  # torso_joint's origin
    assert text.count(old) == 1
    damaged = tmp_path / "damaged.urdf"
    damaged.write_text(text.replace(old, 'xyz="0 0.584"'))
    with pytest.raises(URDFError) as error:
        S.load_tree(_described(urdf_path=damaged))
    assert error.value.element == "joint 'torso_joint'" and error.value.value == "0 0.584"


@pytest.mark.parametrize("attribute, value", [('value="', 'value="heavy'), ('ixx="', 'ixx="nan')])
def test_a_bad_number_in_an_inertia_is_a_urdf_error(tmp_path, attribute, value):
    text = K.TREE.urdf_path.read_text()
    start = text.index('<link name="torso">')
    end = text.index("</link>", start)
    link = text[start:end]
    damaged = tmp_path / "damaged.urdf"
    damaged.write_text(text[:start] + link.replace(attribute, value, 1) + text[end:])
    with pytest.raises(URDFError) as error:
        S.load_tree(_described(urdf_path=damaged))
    assert error.value.element == "link 'torso'" and error.value.value is not None
