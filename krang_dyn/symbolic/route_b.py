"""Route (b): the report's explicit forms (``dynamicModel2.m``), all vectors in local frames.

Local-frame recursion (eqs. 29-32, with corrected indices), tree term eq. 39,
wheels eq. 28, torques eqs. 47, 48, 51, Jacobians eqs. 55-56, gravity eq. 60.
"""

from __future__ import annotations

import sympy as sp

from .kane import KaneModel
from .program import Program
from .rotations import rotation_z
from .spec import Spec, full_spec
from .tree import Tree


def build_route_b(tree: Tree, spec: Spec | None = None) -> KaneModel:
    """The report's explicit forms (``dynamicModel2.m``), all vectors in local frames.

    Recursion (eqs. 29-32, indices as they must read: ^jω_j = ^jA_i ^iω_i + q̇_j ^je_j,
    ^jα_j = ^jA_i ^iα_i + q̈_j ^je_j + q̇_j ^jω_j × ^je_j, ^jV_j = ^jA_i(^iV_i + ^iω_i × ^iP_j),
    ^ja_j = ^jA_i(^ia_i + ^iα_i × ^iP_j + ^iω_i × (^iω_i × ^iP_j))) from frame 0 (eqs. 13-16);
    tree LHS by eq. 39 with (ω_k)_j = e_j (eq. 40) and (v_k)_j = e_j × r_{Ok/Oj} (eq. 42);
    wheels by eq. 28; B by eqs. 47, 48, 51; J by eqs. 55-56; gravity by eq. 60.
    ``spec``: the sub-model (default: the whole tree).  Eqs. 47-48 hold for a
    motor mount whose joint turns about the axle (+y0) from frame 0, as Krang's
    base joint does; route (a) makes no such assumption.
    """
    description = tree.description
    spec = full_spec(description) if spec is None else spec
    prog = Program("_b")
    coords, u, ud = spec.symbols(description)
    # keyed by coordinate; a fixed frame's coordinate, None, is not a key: its speed is 0
    speed: dict[str | None, sp.Expr] = dict(zip(spec.speeds, u, strict=True))
    accel: dict[str | None, sp.Expr] = dict(zip(spec.speeds, ud, strict=True))
    z = sp.Integer(0)
    dx, dpsi, ddx, ddpsi = speed.get("x", z), speed.get("psi", z), accel.get("x", z), accel.get("psi", z)
    R, L, g = tree.R, tree.L, tree.g
    n = len(u)
    row = {s: i for i, s in enumerate(spec.speeds)}
    i0, k0 = sp.Matrix([1, 0, 0]), sp.Matrix([0, 0, 1])

    # eqs. 13-16
    w = {"0": sp.Matrix([0, 0, dpsi])}
    al = {"0": sp.Matrix([0, 0, ddpsi])}
    v = {"0": sp.Matrix([dx, 0, 0])}
    a = {"0": sp.Matrix([ddx, dx * dpsi, 0])}
    rot0 = {"0": sp.eye(3)}  # ^0A_k
    pos0 = {"0": sp.zeros(3, 1)}  # origin of R_k in frame 0
    keys = [k for k in spec.frame_keys(tree) if k not in ("wl", "wr")]
    for key in keys[1:]:
        f = tree.frames[key]
        qd, qdd = speed.get(f.coordinate, z), accel.get(f.coordinate, z)
        e = f.axis if f.axis is not None else sp.zeros(3, 1)
        a_ij = prog.let_matrix(f.rotation(coords[f.coordinate])) if f.coordinate else f.A0  # ^iA_j
        a_ji = a_ij.T
        i = f.parent
        assert i is not None  # only the root "0" has none
        w[key] = prog.let_matrix(a_ji * w[i] + qd * e)
        al[key] = prog.let_matrix(a_ji * al[i] + qdd * e + qd * w[key].cross(e))
        v[key] = prog.let_matrix(a_ji * (v[i] + w[i].cross(f.P)))
        a[key] = prog.let_matrix(a_ji * (a[i] + al[i].cross(f.P) + w[i].cross(w[i].cross(f.P))))
        rot0[key] = prog.let_matrix(rot0[i] * a_ij)
        pos0[key] = prog.let_matrix(pos0[i] + rot0[i] * f.P)

    def joints_above(key):  # (row, e_j in frame 0, O_j in frame 0) for ψ and every joint up to key
        out = [(row["psi"], k0, pos0["0"])] if "psi" in row else []
        for k in tree.chain(key)[1:]:
            c = tree.frames[k].coordinate
            if c in row:
                out.append((row[c], rot0[k] * tree.frames[k].axis, pos0[k]))
        return out

    lhs = [sp.Integer(0)] * n
    gravity = [sp.Integer(0)] * n
    for key in keys:
        f = tree.frames[key]
        if not f.massive:
            continue
        m, ms, jo = tree.params(key)
        # eq. 39: m a_G (with eq. 35) and the moment about O_k of the inertia forces
        ma_g = m * a[key] + al[key].cross(ms) + w[key].cross(w[key].cross(ms))
        m_o = ms.cross(a[key]) + jo * al[key] + w[key].cross(jo * w[key])
        force = prog.let_matrix(rot0[key] * ma_g)
        moment = prog.let_matrix(rot0[key] * m_o)
        mr_g = prog.let_matrix(m * pos0[key] + rot0[key] * ms)  # m_k r_{Gk/O0}
        gvec = sp.Matrix([0, 0, -g])  # g⃗ in frame 0
        if "x" in row:
            lhs[row["x"]] = prog.let(lhs[row["x"]] + i0.dot(force))  # (v_k)_x = i0, (ω_k)_x = 0
        for r, e_j, o_j in joints_above(key):
            lever = pos0[key] - o_j
            lhs[r] = prog.let(lhs[r] + e_j.dot(moment + lever.cross(force)))
            # eq. 60 (RHS) moved to the left: Q_j = -(r_{Gk/Oj} × m_k g⃗)·e_j
            gravity[r] = prog.let(gravity[r] - e_j.dot((mr_g - m * o_j).cross(gvec)))

    # eq. 28: the wheels
    m_w, _, j_w = tree.params("wl")
    yy, zz = j_w[1, 1], j_w[0, 0]
    if "x" in row:
        lhs[row["x"]] = prog.let(lhs[row["x"]] + (2 * m_w + 2 * yy / R**2) * ddx)
    if "psi" in row:
        lhs[row["psi"]] = prog.let(lhs[row["psi"]] + (m_w * L**2 / 2 + yy * L**2 / (2 * R**2) + 2 * zz) * ddpsi)

    # eqs. 47, 48, 51
    actuated = description.actuated(spec.speeds)
    B = sp.zeros(n, 2 + len(actuated))
    if "x" in row:
        B[row["x"], 0] = B[row["x"], 1] = 1 / R
    if "psi" in row:
        B[row["psi"], 0], B[row["psi"], 1] = -L / (2 * R), L / (2 * R)
    mount = description.mount_coordinate
    if mount in row:
        B[row[mount], 0] = B[row[mount], 1] = -1
    for c, coordinate in enumerate(actuated, start=2):
        B[row[coordinate], c] = 1

    # eqs. 55-56 in frame-0 axes, then world-aligned: rotate by Rz(ψ)
    J = {}
    rz = rotation_z(coords["psi"])
    for side, key in description.end_effectors.items():
        if key not in keys:
            continue
        cols = [sp.zeros(6, 1) for _ in range(n)]
        if "x" in row:
            cols[row["x"]] = sp.Matrix([*i0, 0, 0, 0])
        for r, e_j, o_j in joints_above(key):
            cols[r] = sp.Matrix([*e_j.cross(pos0[key] - o_j), *e_j])
        jac = sp.Matrix.hstack(*cols)
        J[side] = sp.Matrix.vstack(prog.let_matrix(rz * jac[:3, :]), prog.let_matrix(rz * jac[3:, :]))
    return KaneModel(spec, tree, prog, coords, u, ud, lhs, gravity, B, J)
