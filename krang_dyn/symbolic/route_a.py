"""Route (a): Kane's equations by differentiation (the report's ``dynamicModel.m`` idea).

World-frame forward kinematics, then velocities, partial velocities and
accelerations *by differentiation* (chain rule through the assignment list),
then Kane's ``Σ m a_G·v_G,r + (I_G α + ω × I_G ω)·ω_r``.  Nothing from the
report's closed forms is used; the only model inputs are the URDF tree and the
rolling constraints (eqs. 8-11).
"""

from __future__ import annotations

import sympy as sp

from .kane import KaneModel
from .program import Program
from .rotations import rotation_z
from .spec import Spec, full_spec
from .tree import Tree


def build_route_a(tree: Tree, spec: Spec | None = None) -> KaneModel:
    """Kane's equations by differentiation, in the world (Newtonian) frame.

    World kinematics of every frame (rotation ``R_k``, origin ``p_k``) from the
    URDF joints; R0 = Rz(ψ) at (X0, Y0, R).  The coordinate rates follow from the
    speeds by the rolling constraints (eqs. 8-11): Ẋ0 = ẋ cos ψ, Ẏ0 = ẋ sin ψ,
    θ̇_L,R = ẋ/R ∓ L ψ̇/(2R).  Velocities are time derivatives, ω from Ṙ Rᵀ,
    partial velocities are derivatives with respect to the speeds.  ``spec``:
    the sub-model (default: the whole tree).
    """
    description = tree.description
    spec = full_spec(description) if spec is None else spec
    prog = Program("_a")
    coords, u, ud = spec.symbols(description)
    speed = dict(zip(spec.speeds, u, strict=True))
    sp0 = sp.Integer(0)
    dx, dpsi = speed.get("x", sp0), speed.get("psi", sp0)
    R, L, g = tree.R, tree.L, tree.g
    psi = coords["psi"]
    rates = {
        coords["x0"]: dx * sp.cos(psi),
        coords["y0"]: dx * sp.sin(psi),
        psi: dpsi,
        coords["theta_l"]: dx / R - L * dpsi / (2 * R),
        coords["theta_r"]: dx / R + L * dpsi / (2 * R),
    }
    rates.update({coords[c]: speed.get(c, sp0) for c in description.joint_coordinates})
    time_seeds = {**rates, **dict(zip(u, ud, strict=True))}
    d_memo: dict = {}

    def ddt(exprs):
        return prog.derivative(exprs, time_seeds, d_memo)

    partial_memos: list[dict] = [dict() for _ in u]

    def partial(exprs, r):
        return prog.derivative(exprs, {u[r]: 1}, partial_memos[r])

    rot: dict[str, sp.Matrix] = {"0": prog.let_matrix(rotation_z(psi))}
    pos: dict[str, sp.Matrix] = {"0": sp.Matrix([coords["x0"], coords["y0"], R])}
    omega, omega_r = {}, {}
    keys = spec.frame_keys(tree)
    for key in keys[1:]:
        f = tree.frames[key]
        local = f.rotation(coords[f.coordinate]) if f.coordinate else f.A0
        parent = f.parent
        assert parent is not None  # only the root "0" has none
        rot[key] = prog.let_matrix(rot[parent] * local)
        pos[key] = prog.let_matrix(pos[parent] + rot[parent] * f.P)
    for key in keys:
        rdot = prog.let_matrix(sp.Matrix(3, 3, ddt(rot[key])))
        w = rdot * rot[key].T  # = ω^× (world axes)
        omega[key] = prog.let_matrix(sp.Matrix([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / 2)
        omega_r[key] = [prog.let_matrix(sp.Matrix(partial(omega[key], r))) for r in range(len(u))]

    n = len(u)
    lhs = [sp.Integer(0)] * n
    gravity = [sp.Integer(0)] * n
    for key in keys:
        if not tree.frames[key].massive:
            continue
        m, ms, jo = tree.params(key)
        s = ms / m
        p_g = prog.let_matrix(pos[key] + rot[key] * s)
        v_g = prog.let_matrix(sp.Matrix(ddt(p_g)))
        a_g = prog.let_matrix(sp.Matrix(ddt(v_g)))
        alpha = prog.let_matrix(sp.Matrix(ddt(omega[key])))
        # inertia about the com (parallel axis), then in world axes
        j_g = jo - (ms.dot(ms) * sp.eye(3) - ms * ms.T) / m
        i_w = prog.let_matrix(rot[key] * j_g * rot[key].T)
        w = omega[key]
        h_dot = prog.let_matrix(i_w * alpha + w.cross(i_w * w))
        for r in range(n):
            v_r = sp.Matrix(partial(v_g, r))
            lhs[r] = prog.let(lhs[r] + m * a_g.dot(v_r) + h_dot.dot(omega_r[key][r]))
            gravity[r] = prog.let(gravity[r] + m * g * v_r[2])  # Q = -Σ m g⃗·v_G,r, g⃗ = -g Z

    actuated = description.actuated(spec.speeds)
    B = sp.zeros(n, 2 + len(actuated))
    j0 = rot["0"][:, 1]  # wheel axle (+y0) in world axes
    for c, wheel in ((0, "wl"), (1, "wr")):  # τ on the wheel, -τ on the base that carries the motor
        for r in range(n):
            B[r, c] = prog.let((omega_r[wheel][r] - omega_r[tree.mount][r]).dot(j0))
    for c, coordinate in enumerate(actuated, start=2):
        key = next(k for k in keys if tree.frames[k].coordinate == coordinate)
        f = tree.frames[key]
        axis_w = rot[key] * f.axis
        parent = f.parent
        assert parent is not None  # a jointed frame, not the root
        for r in range(n):
            B[r, c] = prog.let((omega_r[key][r] - omega_r[parent][r]).dot(axis_w))

    J = {}
    for side, key in description.end_effectors.items():
        if key not in keys:
            continue
        v_e = prog.let_matrix(sp.Matrix(ddt(pos[key])))
        cols = [sp.Matrix([*partial(v_e, r), *omega_r[key][r]]) for r in range(n)]
        J[side] = sp.Matrix.hstack(*cols)
    return KaneModel(spec, tree, prog, coords, u, ud, lhs, gravity, B, J)
