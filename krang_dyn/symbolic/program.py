"""Straight-line programs: ordered assignments, derivatives through them, NumPy source.

Expression swell is avoided the way Khalil and Dombre's customized Newton-Euler
does it: every per-link intermediate (rotation entries, velocities, …) is an
assignment ``t_i = f_i(inputs, t_<i)``; symbolic checks on small sub-models
inline the program, numeric evaluation compiles it to NumPy source.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping, Sequence

import sympy as sp
from sympy.printing.numpy import NumPyPrinter


def _trivial(expr: sp.Expr) -> bool:
    if expr.is_Atom:
        return True
    if isinstance(expr, (sp.sin, sp.cos)) and expr.args[0].is_Symbol:
        return True
    return expr.is_Mul and len(expr.args) == 2 and expr.args[0].is_Number and expr.args[1].is_Atom


class Program:
    """An ordered list of assignments ``t_i = f_i(inputs, t_<i)`` (a straight-line program).

    ``let`` stores an expression under a fresh symbol unless it is trivial
    (numbers, symbols, ``sin(q)``), so that zeros and constants propagate.
    ``derivative`` differentiates expressions along a direction given by
    seeds (input symbol -> its derivative) with the chain rule through the
    assignments, storing every derivative as a new assignment.
    """

    def __init__(self, prefix: str = "t") -> None:
        self.prefix = prefix
        self.defs: dict[sp.Symbol, sp.Expr] = {}
        self.index: dict[sp.Symbol, int] = {}

    def let(self, expr) -> sp.Expr:
        """``expr`` itself if trivial, else a fresh symbol assigned to it."""
        expr = sp.sympify(expr)
        if _trivial(expr):
            return expr
        s = sp.Symbol(f"{self.prefix}{len(self.defs)}", real=True)
        self.index[s] = len(self.defs)
        self.defs[s] = expr
        return s

    def let_matrix(self, m: sp.Matrix) -> sp.Matrix:
        """:meth:`let` entrywise (same shape)."""
        return sp.Matrix(m.rows, m.cols, [self.let(e) for e in m])

    def _chain(self, expr: sp.Expr, seeds: Mapping[sp.Symbol, sp.Expr], memo: Mapping[sp.Symbol, sp.Expr]):
        total = sp.Integer(0)
        for x in expr.free_symbols:
            dx = memo[x] if x in self.defs else seeds.get(x, 0)
            if dx != 0:
                total += sp.diff(expr, x) * dx
        return total

    def derivative(
        self, exprs: Iterable[sp.Expr], seeds: Mapping[sp.Symbol, sp.Expr], memo: dict[sp.Symbol, sp.Expr]
    ) -> list[sp.Expr]:
        """d(expr) along ``seeds``; ``memo`` caches derivatives of program symbols for this direction."""
        exprs = [sp.sympify(e) for e in exprs]
        # the assignments the expressions depend on and whose derivative is unknown
        for s in sorted(self._closure(exprs, known=memo), key=self.index.__getitem__):
            memo[s] = self.let(self._chain(self.defs[s], seeds, memo))
        return [self._chain(e, seeds, memo) for e in exprs]

    def inline(self, exprs: Iterable[sp.Expr]) -> list[sp.Expr]:
        """Substitute all assignments back (only for small sub-models: this grows)."""
        exprs = [sp.sympify(e) for e in exprs]
        values: dict[sp.Symbol, sp.Expr] = {}
        for s in sorted(self._closure(exprs), key=self.index.__getitem__):
            values[s] = self.defs[s].xreplace(values)
        return [e.xreplace(values) for e in exprs]

    def _closure(self, exprs: Iterable[sp.Expr], known: Collection[sp.Symbol] = ()) -> set[sp.Symbol]:
        """Program symbols the expressions depend on, not looking behind those in ``known``."""
        needed: set[sp.Symbol] = set()
        stack = [s for e in exprs for s in e.free_symbols if s in self.defs]
        while stack:
            s = stack.pop()
            if s in needed or s in known:
                continue
            needed.add(s)
            stack.extend(x for x in self.defs[s].free_symbols if x in self.defs)
        return needed

    def source(self, name: str, inputs: Sequence[Sequence[sp.Symbol]], outputs: Sequence[sp.Expr]) -> str:
        """Python/NumPy source of ``def name(*inputs) -> list of outputs`` (inputs: groups of symbols)."""
        printer = NumPyPrinter({"fully_qualified_modules": True})
        args = [f"in{i}_" for i in range(len(inputs))]
        lines = [f"def {name}({', '.join(args)}):"]
        for arg, group in zip(args, inputs, strict=True):
            for i, s in enumerate(group):
                lines.append(f"    {s.name} = {arg}[{i}]")
        for s in sorted(self._closure(outputs), key=self.index.__getitem__):
            lines.append(f"    {s.name} = {printer.doprint(self.defs[s])}")
        lines.append("    return [" + ", ".join(printer.doprint(e) for e in outputs) + "]")
        return "\n".join(lines) + "\n"
