"""Sub-models: which bodies and speeds a model has."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .description import TreeDescription
from .tree import Tree
from .variables import accel_symbol, coord_symbol, speed_symbol


@dataclass(frozen=True)
class Spec:
    """Which bodies and speeds a (sub-)model has.

    Bodies not listed are left out (their inertia is thought of as lumped into
    the listed parents' symbolic parameters); joints of listed bodies whose
    speed is not listed are locked at their coordinate's value.
    """

    name: str
    bodies: tuple[str, ...]  # frame keys of :class:`~krang_dyn.symbolic.tree.Tree`
    speeds: tuple[str, ...]  # a subsequence of the description's speeds

    def torques(self, description: TreeDescription) -> tuple[str, ...]:
        """The wheel torques and one per actuated joint speed (columns of B)."""
        return description.torques_of(self.speeds)

    def frame_keys(self, tree: Tree) -> list[str]:
        """Keys of the model's frames in ``tree``, parents first; the axle '0' always."""
        return [k for k in tree.frames if k == "0" or k in self.bodies]

    def symbols(self, description: TreeDescription) -> tuple[dict[str, sp.Symbol], list[sp.Symbol], list[sp.Symbol]]:
        """(every coordinate: name -> symbol, speed symbols u (n), acceleration symbols u̇ (n))."""
        return (
            {c: coord_symbol(c) for c in description.coordinates},
            [speed_symbol(s) for s in self.speeds],
            [accel_symbol(s) for s in self.speeds],
        )


def full_spec(description: TreeDescription) -> Spec:
    """The whole robot: both wheels, every frame of the tree, every speed."""
    return Spec("full", ("wl", "wr", *(key for key, _ in description.joints.values())), description.speeds)
