"""Closed forms of small sub-models (inlined route (a)): SymPy matrices, printed as plain text and LaTeX.

(Not ``closed_forms.py``: the package re-exports the function :func:`closed_forms`,
which would shadow a submodule of that name.)
"""

from __future__ import annotations

from collections.abc import Iterable

import sympy as sp

from .description import TreeDescription
from .route_a import build_route_a
from .spec import Spec
from .tree import load_tree
from .variables import accel_symbol, speed_symbol


def closed_forms(description: TreeDescription, spec: Spec, simplify: bool = True) -> dict[str, sp.Matrix]:
    """Closed forms of a small sub-model from route (a), in the report's symbols.

    A (n×n), C u (n×1), Q (n×1), B (n×n_τ) (and J_L, J_R: 6×n).
    """
    model = build_route_a(load_tree(description), spec)
    terms = model.inlined()
    if simplify:
        for k, m in terms.items():
            terms[k] = m.applyfunc(lambda e: sp.factor_terms(sp.trigsimp(sp.expand(e))))
    return terms


def _tex_name(s: str) -> str:
    if s.startswith("q_"):
        return "q_{" + s[2:] + "}"
    return {"psi": r"\psi"}.get(s, s)


def _latex(expr, speeds: Iterable[str]) -> str:
    names = {}
    for s in speeds:
        names[speed_symbol(s)] = rf"\dot{{{_tex_name(s)}}}"
        names[accel_symbol(s)] = rf"\ddot{{{_tex_name(s)}}}"
    return sp.latex(expr, symbol_names=names)


def print_closed_forms(description: TreeDescription, specs: Iterable[Spec], simplify_up_to: int = 3) -> None:
    """Print each sub-model's terms as plain text and LaTeX (stdout).

    Simplified for sub-models of at most ``simplify_up_to`` speeds (beyond, simplification
    takes minutes).
    """
    for spec in specs:
        terms = closed_forms(description, spec, simplify=len(spec.speeds) <= simplify_up_to)
        print(f"===== {spec.name}: speeds {', '.join(spec.speeds)}; torques {', '.join(spec.torques(description))}")
        for key in ("A", "Cu", "Q", "B"):
            print(f"--- {key} (plain)")
            sp.pprint(terms[key], use_unicode=False, wrap_line=False)
            print(f"--- {key} (LaTeX)")
            print(_latex(terms[key], spec.speeds))
