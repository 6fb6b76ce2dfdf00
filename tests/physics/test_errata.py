"""Tests behind docs/seed-errata.md: each printed equation of the report that is wrong,
checked against route (a) of krang_dyn.symbolic (differentiation, no report formula)
or against plain physics; and a few printed equations that are right although they
were suspected (eqs. 28, 37, 47, 48, 60)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from krang import symbolic as K
from krang_dyn import symbolic as S

IDX = {s: i for i, s in enumerate(K.SPEEDS)}
TAU = {s: i for i, s in enumerate(K.TORQUES)}


@pytest.fixture(scope="module")
def model(route_a) -> S.NumericModel:
    return route_a


@pytest.fixture(scope="module")
def state(model):
    coords, u = S.random_states(K.TREE, 4, seed=11)
    return coords, u, model.terms(coords, u)


@pytest.fixture(scope="module")
def wip_yaw(tree):
    return S.build_route_a(tree, K.WIP_YAW)


def _kinematics(tree: S.Tree, coords: dict[str, float]):
    """World rotation and origin of every frame (plain NumPy forward kinematics)."""
    rot = {
        "0": np.array(
            [
                [np.cos(coords["psi"]), -np.sin(coords["psi"]), 0],
                [np.sin(coords["psi"]), np.cos(coords["psi"]), 0],
                [0, 0, 1],
            ]
        )
    }
    pos = {"0": np.array([coords["x0"], coords["y0"], tree.values[tree.R]])}
    for key, f in list(tree.frames.items())[1:]:
        a0 = np.array(f.A0, dtype=float)
        if f.coordinate:
            e = np.array(f.axis, dtype=float).ravel()
            q = coords[f.coordinate]
            k = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
            a0 = a0 @ (np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * k @ k)
        p = np.array(f.P.subs(tree.values), dtype=float).ravel()
        pos[key] = pos[f.parent] + rot[f.parent] @ p
        rot[key] = rot[f.parent] @ a0
    return rot, pos


# --- table 61, wheel-torque column, psi row -----------------------------------


def test_table61_psi_row_wheel_torques(state, tree):
    """Printed L/(2R)(τ_L - τ_R); right: L/(2R)(τ_R - τ_L) (as eq. 47)."""
    _, _, t = state
    R, L = tree.values[tree.R], tree.values[tree.L]
    row = t["B"][0, IDX["psi"]]
    assert np.isclose(row[TAU["tau_r"]], L / (2 * R)) and np.isclose(row[TAU["tau_l"]], -L / (2 * R))


def test_wheel_torque_power_is_motor_power(state, tree):
    """Physics: uᵀ B τ = τ_L (θ̇_L - q̇_imu) + τ_R (θ̇_R - q̇_imu): the motors sit on the base."""
    _, u, t = state
    R, L = tree.values[tree.R], tree.values[tree.L]
    for k in range(len(u)):
        v = u[k]
        th_l, th_r = v[0] / R - L * v[1] / (2 * R), v[0] / R + L * v[1] / (2 * R)
        for c, rate in ((TAU["tau_l"], th_l), (TAU["tau_r"], th_r)):
            assert np.isclose(v @ t["B"][k][:, c], rate - v[IDX["q_imu"]])


# --- table 61, end-effector columns -------------------------------------------


def _wrench_rows(t, k, f_l, f_r):
    return t["J_L"][k].T @ f_l, t["J_R"][k].T @ f_r


def test_table61_qimu_and_qw_rows_use_the_left_force_in_the_left_column(state, tree):
    """Printed (q_imu) (r_EL × F_er)·e1 and (q_w) (r_ER × F_er)·e2 in the left-force column;
    right: (r_EL × F_el)·e_j.  Checked with distinct left/right forces against J_Lᵀ f_L."""
    coords, _, t = state
    rng = np.random.default_rng(5)
    for k, c in enumerate(coords):
        rot, pos = _kinematics(tree, c)
        f_el, f_er = rng.normal(size=3), rng.normal(size=3)
        gen_l, _ = _wrench_rows(t, k, np.r_[f_el, 0, 0, 0], np.zeros(6))
        for speed, key in (("q_imu", "1"), ("q_w", "2")):
            e = rot[key] @ np.array(tree.frames[key].axis, dtype=float).ravel()
            right = np.cross(pos["EL"] - pos[key], f_el) @ e
            printed = (
                np.cross(pos["EL"] - pos[key], f_er) @ e
                if speed == "q_imu"
                else np.cross(pos["ER"] - pos[key], f_er) @ e
            )
            assert np.isclose(gen_l[IDX[speed]], right)
            assert not np.isclose(gen_l[IDX[speed]], printed)


def test_table61_qtorso_row_swapped_torque_columns_do_not_change_the_sum(state, tree):
    """Printed τ_er·e3 under 'Left EE torque' and τ_el·e3 under 'Right': misplaced, sum unchanged."""
    coords, _, t = state
    rng = np.random.default_rng(6)
    f_l, f_r = rng.normal(size=6), rng.normal(size=6)
    rot, pos = _kinematics(tree, coords[0])
    e3 = rot["3"] @ np.array(tree.frames["3"].axis, dtype=float).ravel()
    gl, gr = _wrench_rows(t, 0, f_l, f_r)
    printed_total = (
        np.cross(pos["EL"] - pos["3"], f_l[:3]) @ e3
        + f_r[3:] @ e3
        + np.cross(pos["ER"] - pos["3"], f_r[:3]) @ e3
        + f_l[3:] @ e3
    )
    assert np.isclose(gl[IDX["q_torso"]] + gr[IDX["q_torso"]], printed_total)
    assert not np.isclose(gl[IDX["q_torso"]], np.cross(pos["EL"] - pos["3"], f_l[:3]) @ e3 + f_r[3:] @ e3)


# --- table 61 / eq. 60, gravity -------------------------------------------------


def _gravity_eq60(tree, c, joint_key, bodies, origin_key):
    rot, pos = _kinematics(tree, c)
    g = np.array([0, 0, -tree.values[tree.g]])
    e = rot[joint_key] @ np.array(tree.frames[joint_key].axis, dtype=float).ravel()
    total = 0.0
    for k in bodies:
        m, ms, _ = tree.params(k)
        mass = tree.values[m]
        com = pos[k] + rot[k] @ np.array([tree.values[s] for s in ms]) / mass
        total += np.cross(com - pos[origin_key], mass * g) @ e
    return total


def test_table61_q1r_gravity_about_O4l_is_a_harmless_index_typo(state, tree):
    """Printed Σ (r_{Gk/O_4l} × m_k g)·e_4r; meant: r_{Gk/O_4r} (eq. 60); Q = -RHS.
    The printed origin gives the same number only because O_4r - O_4l = -2 L6 x3 is
    parallel to e_4r (= x3): the moment of a shift along the axis has no axial part."""
    coords, _, t = state
    arm = [f"{i}r" for i in range(4, 11)]
    for k, c in enumerate(coords):
        q = t["Q"][k][IDX["q_1r"]]
        assert np.isclose(-_gravity_eq60(tree, c, "4r", arm, "4r"), q)
        assert np.isclose(-_gravity_eq60(tree, c, "4r", arm, "4l"), q)
        rot, pos = _kinematics(tree, c)
        e4r = rot["4r"] @ np.array(tree.frames["4r"].axis, dtype=float).ravel()
        assert np.allclose(np.cross(pos["4r"] - pos["4l"], e4r), 0)


def test_eq60_and_zero_gravity_in_x_and_psi_rows(state, tree):
    """Eq. 60 is right (q_imu row, all 17 bodies); the x and ψ rows are identically zero,
    so table 61's listing of 'imu' (= body 1) in the ψ-row sum is harmless."""
    coords, _, t = state
    bodies = [k for k, f in tree.frames.items() if f.massive and k not in ("wl", "wr")]
    for k, c in enumerate(coords):
        assert np.isclose(-_gravity_eq60(tree, c, "1", bodies, "1"), t["Q"][k][IDX["q_imu"]])
        assert t["Q"][k][IDX["x"]] == 0 and abs(t["Q"][k][IDX["psi"]]) < 1e-12


# --- eq. 21: right wheel ------------------------------------------------------------


def test_eq21_right_wheel_angular_velocity_uses_theta_R():
    """Printed -ψ̇ sin θ_L i_R + … + ψ̇ cos θ_L k_R; right: θ_R.  ω_R = ψ̇ k0 + θ̇_R j0 in x_R y_R z_R."""
    th_l, th_r, dpsi, dth = 0.4, -1.1, 0.7, 2.0
    ry = np.array([[np.cos(th_r), 0, np.sin(th_r)], [0, 1, 0], [-np.sin(th_r), 0, np.cos(th_r)]])
    w_local = ry.T @ np.array([0, dth, dpsi])
    assert np.allclose(w_local, [-dpsi * np.sin(th_r), dth, dpsi * np.cos(th_r)])
    assert not np.allclose(w_local, [-dpsi * np.sin(th_l), dth, dpsi * np.cos(th_l)])


# --- eqs. 26/27/46: 'for q_j = y' ---------------------------------------------------


def test_eqs26_27_second_case_is_psi_and_eq28(wip_yaw):
    """Eqs. 26/27 (and 46) label the second case 'q̇_j = ẏ'; there is no speed ẏ: it is ψ̇.
    With those vectors as ψ̇-partials, route (a)'s wheel terms are eq. 28 (which is right)."""
    assert "y" not in K.SPEEDS
    tree = wip_yaw.tree
    rows = wip_yaw.inlined()
    # the base reduced to a point mass at the axle: only the wheels remain in the ψ row
    base = {s: 0 for s in tree.values if s.name.endswith("_1") and s.name != "m_1"}
    a = rows["A"].xreplace(base)
    R, L = tree.R, tree.L
    m_w, yy, zz = sp.symbols("m_w YY_w ZZ_w", positive=True)
    m_1 = sp.Symbol("m_1", positive=True)
    assert sp.simplify(a[0, 0] - m_1 - (2 * m_w + 2 * yy / R**2)) == 0  # eq. 28, x
    assert sp.simplify(a[1, 1] - (m_w * L**2 / 2 + yy * L**2 / (2 * R**2) + 2 * zz)) == 0  # eq. 28, ψ
    assert sp.simplify(a[0, 1]) == 0
    assert all(sp.simplify(e) == 0 for e in rows["Cu"].xreplace(base))  # eq. 28 has no velocity terms


# --- eq. 55: Jacobian angular block --------------------------------------------------


def test_eq55_angular_part_of_column_j_is_e_j(state, tree):
    """Printed row j of Jᵀ: [(ē_{j-1} × r)ᵀ, ē_jᵀ] (and J's lower row starts at ē_1);
    right: [(ē_j × r)ᵀ, ē_jᵀ] with ē_0 = k0 under ψ (as eq. 56)."""
    coords, _, t = state
    for k, c in enumerate(coords):
        rot, pos = _kinematics(tree, c)
        jl = t["J_L"][k]
        assert np.allclose(jl[3:, IDX["psi"]], [0, 0, 1])
        e1 = rot["1"] @ np.array(tree.frames["1"].axis, dtype=float).ravel()
        assert np.allclose(jl[3:, IDX["q_imu"]], e1) and not np.allclose(jl[3:, IDX["psi"]], e1)
        assert np.allclose(jl[:3, IDX["q_imu"]], np.cross(e1, pos["EL"] - pos["1"]))
        assert np.allclose(jl[:, IDX["x"]], [np.cos(c["psi"]), np.sin(c["psi"]), 0, 0, 0, 0])  # eq. 43/54


# --- eqs. 29-31: indices --------------------------------------------------------------


def test_eq31_lever_arm_is_iPj(state, tree):
    """Printed ^jV_i = ^jA_i(^iV_i + ^iω_i × ^iP_i); right: ^jV_j = ^jA_i(^iV_i + ^iω_i × ^iP_j).
    ^iP_i (the origin of R_i in R_i) is zero: the printed form drops the lever arm."""
    coords, u, t = state
    c, v = coords[0], u[0]
    rot, pos = _kinematics(tree, c)
    R, L = tree.values[tree.R], tree.values[tree.L]
    speeds = dict(zip(K.SPEEDS, v))

    def chain_velocity(with_lever):
        w = np.array([0, 0, speeds["psi"]])
        vel = np.array([speeds["x"], 0, 0])
        for key in tree.chain("EL")[1:]:
            f = tree.frames[key]
            a_ji = (rot[f.parent].T @ rot[key]).T
            p = np.array(f.P.subs(tree.values), dtype=float).ravel() if with_lever else np.zeros(3)
            vel = a_ji @ (vel + np.cross(w, p))
            w = a_ji @ w + (speeds[f.coordinate] * np.array(f.axis, dtype=float).ravel() if f.coordinate else 0)
        return rot["EL"] @ vel

    expected = t["J_L"][0][:3] @ v
    assert np.allclose(chain_velocity(True), expected)
    assert not np.allclose(chain_velocity(False), expected)
    assert R > 0 and L > 0


# --- eq. 39 intermediate lines and eq. 37 --------------------------------------------


def test_eq39_intermediate_signs_and_eq37():
    """m a_G·(ω_k × S)_j = (m S×a - m S^×S^× α - ω×(m S^×S^× ω))·(ω_k)_j (minus signs; the printed
    lines flip them to +); adding dH_G/dt with eq. 37's J_G = J_k + m S^×S^× gives eq. 39's last line."""
    rng = np.random.default_rng(2)
    a, al, w, wj, s = rng.normal(size=(5, 3))
    m = 3.7
    jk = rng.normal(size=(3, 3))
    jk = jk @ jk.T + 3 * np.eye(3)  # inertia about the frame origin
    sx = np.array([[0, -s[2], s[1]], [s[2], 0, -s[0]], [-s[1], s[0], 0]])
    a_g = a + np.cross(al, s) + np.cross(w, np.cross(w, s))
    lhs = m * a_g @ np.cross(wj, s)
    right = (m * np.cross(s, a) - m * sx @ sx @ al - np.cross(w, m * sx @ sx @ w)) @ wj
    printed = (m * np.cross(s, a) + m * sx @ sx @ al + np.cross(w, m * sx @ sx @ w)) @ wj
    assert np.isclose(lhs, right) and not np.isclose(lhs, printed)
    # eq. 37: J_G = J_k + m S^× S^× is the parallel-axis theorem (J_k = J_G + m(SᵀS I - S Sᵀ))
    j_g = jk + m * sx @ sx
    assert np.allclose(jk, j_g + m * (s @ s * np.eye(3) - np.outer(s, s)))
    dh_g = j_g @ al + np.cross(w, j_g @ w)
    final = (m * np.cross(s, a) + jk @ al + np.cross(w, jk @ w)) @ wj
    assert np.isclose(lhs + dh_g @ wj, final)


# --- counts (sections 1, 3, 5) ----------------------------------------------------------

SECTION5_SPEEDS = [
    "x",
    "phi",
    "psi",
    "q_imu",
    "q_w",
    "q_torso",
    *(f"q_{k}l" for k in range(1, 8)),
    *(f"q_{k}r" for k in range(1, 8)),
]  # as printed in section 5


def test_counts_of_coordinates_speeds_and_dofs(state):
    """22 coordinates (X0, Y0, ψ, θ_L, θ_R, 17 joints) - 3 velocity constraints (eqs. 5-7) = 19 speeds;
    section 3's 'twenty degrees of freedom' is wrong, and section 5 lists 20 speeds (an extra φ̇)."""
    _, _, t = state
    assert len(K.COORDINATES) == 22 and len(K.SPEEDS) == 19
    assert len(K.COORDINATES) - 3 == len(K.SPEEDS) == np.linalg.matrix_rank(t["A"][0])
    assert len(SECTION5_SPEEDS) == 20 and [s for s in SECTION5_SPEEDS if s not in K.SPEEDS] == ["phi"]
    assert len(K.COORDINATES) - 1 == 21  # section 1 counts 21: ψ is eliminated by integrating eq. 5


def test_section2_unit_vector_J():
    """Printed Ẏ0 J̄ = Ẏ0 (sin ψ ī0 + cos ψ k̄0); right: sin ψ ī0 + cos ψ j̄0."""
    psi = 0.8
    rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    assert np.allclose(rz.T @ [0, 1, 0], [np.sin(psi), np.cos(psi), 0])


def test_frame0_acceleration_eq16_not_listing(tree):
    """Listing getKrangFrames sets frame 0's linAcc = [ddx;0;0] + cross(angVel, [1;0;0]) = (ẍ, ψ̇, 0);
    eq. 16 is right: a0 = ẍ i0 + ẋ ψ̇ j0.  Route (a): d/dt of the axle's world velocity, in frame-0 axes."""
    prog = S.Program("_t")
    psi, dx, dpsi, ddx, ddpsi = sp.symbols("psi dx dpsi ddx ddpsi", real=True)
    x0, y0 = sp.symbols("x0 y0", real=True)
    seeds = {x0: dx * sp.cos(psi), y0: dx * sp.sin(psi), psi: dpsi, dx: ddx, dpsi: ddpsi}
    memo: dict = {}
    vel = prog.derivative([x0, y0], seeds, memo)
    acc = prog.derivative([prog.let(v) for v in vel], seeds, memo)
    rz = S.rotation_z(psi)
    a0 = sp.simplify(rz.T * sp.Matrix(prog.inline(acc) + [0]))
    assert a0 == sp.Matrix([ddx, dx * dpsi, 0])
    assert a0 != sp.Matrix([ddx, dpsi, 0])


def test_eqs47_48_51_are_right(state, tree):
    """B rows: x (τ_l+τ_r)/R; q_imu -(τ_l+τ_r); each joint row its own motor only (eq. 51)."""
    _, _, t = state
    R = tree.values[tree.R]
    b = t["B"][0]
    assert np.allclose(b[IDX["x"]], np.r_[1 / R, 1 / R, np.zeros(16)])
    assert np.allclose(b[IDX["q_imu"]], np.r_[-1, -1, np.zeros(16)])
    assert np.allclose(b[IDX["q_w"] :], np.hstack([np.zeros((16, 2)), np.eye(16)]), atol=1e-12)
