"""Kane's equations of a (sub-)model, the common output of both routes."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .program import Program
from .spec import Spec
from .tree import Tree


@dataclass
class KaneModel:
    """Kane's equations of a (sub-)model as outputs of a :class:`~krang_dyn.symbolic.program.Program`.

    ``lhs[r]`` = A u̇ + C u (generalized inertia forces, row r), ``gravity[r]``
    = Q_r, ``B`` (n × n_τ), ``J[side]`` (6 × n, world-aligned, rows linear;
    angular), all in terms of ``coords`` (name -> symbol), speed symbols ``u``,
    accelerations ``ud`` and the parameter symbols of ``tree.values``.
    """

    spec: Spec
    tree: Tree
    program: Program
    coords: dict[str, sp.Symbol]
    u: list[sp.Symbol]
    ud: list[sp.Symbol]
    lhs: list[sp.Expr]
    gravity: list[sp.Expr]
    B: sp.Matrix
    J: dict[str, sp.Matrix]

    def inlined(self) -> dict[str, sp.Matrix]:
        """Closed forms: A = ∂lhs/∂u̇, C u = lhs(u̇=0), Q, B, J with all assignments substituted."""
        n = len(self.u)
        sides = sorted(self.J)
        flat = [*self.lhs, *self.gravity, *self.B, *(e for s in sides for e in self.J[s])]
        values = self.program.inline(flat)
        lhs = sp.Matrix(values[:n])
        out = {
            "A": lhs.jacobian(self.ud),
            "Cu": lhs.subs({a: 0 for a in self.ud}),
            "Q": sp.Matrix(values[n : 2 * n]),
            "B": sp.Matrix(n, self.B.cols, values[2 * n : 2 * n + self.B.rows * self.B.cols]),
        }
        start = 2 * n + self.B.rows * self.B.cols
        for s in sides:
            out["J_" + s[0].upper()] = sp.Matrix(6, n, values[start : start + 6 * n])
            start += 6 * n
        return out
