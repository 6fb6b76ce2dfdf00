"""Which rolling rows a speed map solves and which velocity entries are the speeds.

At a reference stance ``q_ref`` the contact Jacobian ``G`` (:mod:`.contacts`)
has ``3 n_wheels`` rows, some of them dependent: rigidly redundant (a
four-wheel table's fourth normal row, a planar root's normal rows, which
vanish) or coincident only there (two side-by-side wheels' lateral rows).
A greedy rank test keeps rows in the order forward rows, normal rows, lateral
rows; the others are *set aside* and enforced as constraints on the speeds.
The ``r`` kept rows ``G_R`` are solved for ``r`` *dependent* velocity entries,
chosen greedily in the order wheel spins, then root entries (free flyer,
root-frame axes: z, roll, pitch, y, yaw, x; planar: y, x, psi), then (if the
contacts constrain more than the root can absorb, e.g. four wheels on free
legs) one joint at a time, the one that leaves ``G_{R,d}`` best conditioned.
Every other entry is an independent speed:

    v = S(q) u,   S = P_i^T - P_d^T G_{R,d}^{-1} G_{R,i}.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from krang_dyn.errors import URDFError
from krang_dyn.model.contacts import ROW_KINDS

ROOT_DEPENDENT_ORDER = {"free_flyer": (2, 3, 4, 1, 5, 0), "planar": (1, 0, 2)}
"""Root velocity entries tried as dependent speeds, in this order."""

SINGULAR = 1e-6
"""Smallest singular value, relative to ``max(1, |G|)``, of a block counted as independent."""

SET_ASIDE_TOLERANCE = 1e-3
"""Singular value of the set-aside rows' ``E = G_D S`` below which a direction carries no force.

For two wheels side by side (Upkie) it is the fore-aft offset of their contact points [m]: the
lateral squeeze between them resists a turn through that lever only, so ideal rolling asks
(yaw moment) / offset of it, kilonewtons a few micrometres off the mirror-symmetric stance,
where a real tyre holds such moments with its contact patch (centimetres long) and no squeeze.
Below 1 mm the pair is taken as coaxial: the squeeze is undetermined (least-norm, zero), and the
contacts may scrub sideways at most this times the speeds (1 mm/s at 1 rad/s of yaw).  Above it
the row holds exactly."""


@dataclass(frozen=True)
class SpeedChoice:
    """The rows and velocity entries chosen at a reference stance.

    Attributes:
        kept_rows: rows of ``G`` the speed map solves, sorted.
        set_aside_rows: the other rows, enforced as ``E udot = -e`` on the speeds.
        dependent_velocity: velocity entries solved from the kept rows, in the order chosen.
        independent_velocity: the other velocity entries, sorted: the speeds ``u``.
    """

    kept_rows: np.ndarray
    set_aside_rows: np.ndarray
    dependent_velocity: np.ndarray
    independent_velocity: np.ndarray


def greedy_independent(G: np.ndarray, order: Sequence[int], rows: bool) -> list[int]:
    """Indices from ``order`` (rows or columns of ``G``) kept when each raises the rank."""
    chosen: list[int] = []
    scale = max(1.0, float(np.abs(G).max()))
    for index in order:
        trial = chosen + [index]
        block = G[trial] if rows else G[:, trial]
        singular_values = np.linalg.svd(block, compute_uv=False)
        if len(singular_values) == len(trial) and singular_values.min() > SINGULAR * scale:
            chosen = trial
    return chosen


def choose_speeds(
    G: np.ndarray,
    n_wheels: int,
    wheel_velocity: Sequence[int],
    root: str,
    root_nv: int,
    wheel_names: Sequence[str] = (),
) -> SpeedChoice:
    """The :class:`SpeedChoice` for ``G`` (shape ``(3 n_wheels, nv)``) at the reference stance.

    Raises:
        URDFError: the independent rolling conditions cannot be solved for any choice of entries.
    """
    nv = G.shape[1]
    order = [3 * k + ROW_KINDS.index(kind) for kind in ("forward", "normal", "lateral") for k in range(n_wheels)]
    kept = sorted(greedy_independent(G, order, rows=True))
    G_kept = G[kept]
    dependent = greedy_independent(G_kept, list(wheel_velocity) + list(ROOT_DEPENDENT_ORDER[root]), rows=False)
    others = [i for i in range(root_nv, nv) if i not in dependent and i not in wheel_velocity]
    while len(dependent) < len(kept) and others:
        # the joint that keeps the block best conditioned (largest smallest singular value)
        best = max(others, key=lambda i: np.linalg.svd(G_kept[:, dependent + [i]], compute_uv=False)[-1])
        if np.linalg.svd(G_kept[:, dependent + [best]], compute_uv=False)[-1] <= SINGULAR:
            break
        dependent.append(best)
        others.remove(best)
    if len(dependent) < len(kept):
        raise URDFError(
            "",
            f"the {len(kept)} independent rolling conditions cannot be solved for any choice of velocity entries",
            "wheel_joints",
            list(wheel_names),
        )
    return SpeedChoice(
        np.array(kept, dtype=int),
        np.array(sorted(set(range(G.shape[0])) - set(kept)), dtype=int),
        np.array(dependent, dtype=int),
        np.array([i for i in range(nv) if i not in dependent], dtype=int),
    )
