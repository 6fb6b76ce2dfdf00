"""Write ``tests/data/reference_terms.npz`` from the symbolic path (route (a) of krang_dyn.symbolic).

    python tests/data/make_reference.py            # or: make reference

Contents (N states; names in ``speed_names``, ``torque_names``, ``coordinate_names``):
``state_names`` (N,), ``coords`` (N, 22) report coordinates, ``u`` (N, 19),
``A`` (N, 19, 19), ``Cu`` (N, 19), ``Q`` (N, 19), ``B`` (N, 19, 18),
``J_L``/``J_R`` (N, 6, 19) world-aligned, rows (linear; angular).
States: the named poses (all-zero first, then ``krang.POSES``) at u = 0 and at
one seeded random u each, then ``COUNT`` seeded random states.  Krang's tree
(which joint is which report frame) is ``krang.symbolic.TREE``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import krang  # noqa: E402
from krang.symbolic import TREE  # noqa: E402
from krang_dyn import symbolic  # noqa: E402

OUT = Path(__file__).with_name("reference_terms.npz")
COUNT = 60
SEED = 20240611


def named_poses() -> dict[str, dict[str, float]]:
    # only data is taken from krang: the pose table and the tree description
    return {"zero": {}, **{k: dict(v) for k, v in krang.POSES.items()}}


def states() -> tuple[list[str], list[dict[str, float]], np.ndarray]:
    rng = np.random.default_rng(SEED)
    names, coords, speeds = [], [], []
    for name, pose in named_poses().items():
        for label, u in ((f"{name}/rest", np.zeros(19)), (f"{name}/moving", rng.normal(size=19))):
            names.append(label)
            coords.append({c: float(pose.get(c, 0.0)) for c in TREE.coordinates})
            speeds.append(u)
    rand_coords, rand_u = symbolic.random_states(TREE, COUNT, SEED)
    names += [f"random/{i}" for i in range(COUNT)]
    return names, coords + rand_coords, np.vstack([np.array(speeds), rand_u])


def reference(route: str = "a") -> dict[str, np.ndarray]:
    """The arrays of the reference file, computed now by the given symbolic route."""
    names, coords, u = states()
    terms = symbolic.numeric_model(TREE, route).terms(coords, u)
    return {
        "state_names": np.array(names),
        "coordinate_names": np.array(TREE.coordinates),
        "speed_names": np.array(TREE.speeds),
        "torque_names": np.array(TREE.torques),
        "coords": np.array([[c[k] for k in TREE.coordinates] for c in coords]),
        "u": u,
        **terms,
    }


def main() -> None:
    data = reference()
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e3:.0f} kB, {len(data['state_names'])} states)")


if __name__ == "__main__":
    main()
