"""Numeric evaluation: a route's program compiled to NumPy source, cached on disk.

The generated source is kept in the user's cache directory (:func:`cache_dir`:
``$KRANG_SYMBOLIC_CACHE``, else ``$XDG_CACHE_HOME/krang-dyn/symbolic``, else
``~/.cache/krang-dyn/symbolic``), keyed by the URDF, the tree description, the
sources of this package and the spec, so that a change to any of them
regenerates it.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from .description import TreeDescription
from .route_a import build_route_a
from .route_b import build_route_b
from .spec import Spec, full_spec
from .tree import load_tree

PACKAGE_DIR = Path(__file__).resolve().parent


def cache_dir() -> Path:
    """Where generated sources are kept.

    ``$KRANG_SYMBOLIC_CACHE`` if set, else ``krang-dyn/symbolic`` in the user's cache directory
    (``$XDG_CACHE_HOME``, default ``~/.cache``).
    """
    if os.environ.get("KRANG_SYMBOLIC_CACHE"):
        return Path(os.environ["KRANG_SYMBOLIC_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "krang-dyn" / "symbolic"


@dataclass
class NumericModel:
    """A compiled (sub-)model: NumPy functions generated from a :class:`~krang_dyn.symbolic.kane.KaneModel`.

    ``terms`` evaluates A, C u, Q, B, J_L, J_R at a batch of states.
    """

    spec: Spec
    route: str
    coordinates: tuple[str, ...]  # every coordinate of the tree, in the generated functions' order
    values: dict[str, float]  # parameter name -> URDF value (SI units)
    param_names: list[str]  # sorted; the order of the generated functions' parameter argument
    n_torques: int
    sides: list[str]  # end effectors with a Jacobian: "left", "right"
    _lhs: Callable[..., list[np.ndarray]]  # (coordinates, speeds, accelerations, parameters) -> left-hand side
    _static: Callable[..., list[np.ndarray]]  # (coordinates, parameters) -> Q, B, J_L, J_R entries
    build_seconds: float  # time the source took to generate (when it was not cached)

    def _params(self, batch: int) -> list[np.ndarray]:
        return [np.full(batch, self.values[p]) for p in self.param_names]

    def terms(self, coords: Sequence[Mapping[str, float]], u: np.ndarray) -> dict[str, np.ndarray]:
        """Reduced terms at N states.

        Args:
            coords: N mappings of coordinates (missing ones are 0) [m, rad].
            u: speeds, shape (N, n) [m/s, rad/s].

        Returns:
            ``A`` (N, n, n), ``Cu`` (N, n), ``Q`` (N, n), ``B`` (N, n, n_τ) and
            ``J_L``/``J_R`` (N, 6, n; world-aligned, rows linear; angular) if the
            model has end effectors.
        """
        n = len(self.spec.speeds)
        u = np.atleast_2d(np.asarray(u, dtype=float))
        big_n = len(coords)
        qv = [np.array([float(c.get(name, 0.0)) for c in coords]) for name in self.coordinates]
        zero = np.zeros(big_n)
        p = self._params(big_n)
        cu = self._lhs(qv, list(u.T), [zero] * n, p)
        out = {"Cu": np.stack([np.broadcast_to(x, (big_n,)) for x in cu], axis=1)}
        # A e_s = lhs(q, 0, e_s): the left-hand side is linear in u̇ and C(q, 0) = 0
        rep = [np.repeat(x, n) for x in qv]
        eye = np.tile(np.eye(n), (big_n, 1))  # row b*n+s has u̇ = e_s
        lhs = self._lhs(rep, [np.zeros(big_n * n)] * n, list(eye.T), self._params(big_n * n))
        cols = np.stack([np.broadcast_to(x, (big_n * n,)) for x in lhs], axis=1).reshape(big_n, n, n)
        out["A"] = np.transpose(cols, (0, 2, 1))
        static = np.stack([np.broadcast_to(x, (big_n,)) for x in self._static(qv, p)], axis=1)
        out["Q"] = static[:, :n]
        k = n + n * self.n_torques
        out["B"] = static[:, n:k].reshape(big_n, n, self.n_torques)
        for side in self.sides:
            out["J_" + side[0].upper()] = static[:, k : k + 6 * n].reshape(big_n, 6, n)
            k += 6 * n
        return out


def _cache_key(description: TreeDescription, spec: Spec, route: str) -> str:
    h = hashlib.sha256()
    h.update(description.urdf_path.read_bytes())
    for source in sorted(PACKAGE_DIR.glob("*.py")):  # the generating code
        h.update(source.name.encode())
        h.update(source.read_bytes())
    roles = (
        description.wheel_joints,
        dict(description.joints),
        description.motor_mount_joint,
        dict(description.end_effectors),
    )
    h.update(repr((roles, spec, route, sp.__version__)).encode())
    return h.hexdigest()[:16]


def numeric_model(
    description: TreeDescription, route: str = "a", spec: Spec | None = None, cache: bool = True, verbose: bool = False
) -> NumericModel:
    """Build (or load from the disk cache) the compiled model of route ``"a"`` or ``"b"``.

    ``spec``: the sub-model (default: the whole tree).  The cache (:func:`cache_dir`)
    holds the generated NumPy source, keyed by the URDF, the description, this
    package's sources and the spec.
    """
    spec = full_spec(description) if spec is None else spec
    tree = load_tree(description)
    params = sorted(tree.values, key=lambda s: s.name)
    names = [s.name for s in params]
    values = {s.name: v for s, v in tree.values.items()}
    prefix = f"{description.name}_{spec.name}_{route}_"
    path = cache_dir() / f"{prefix}{_cache_key(description, spec, route)}.py"
    start = time.perf_counter()
    if cache and path.exists():
        source = path.read_text()
        seconds = float(source.splitlines()[0].split("=")[1])
    else:
        build = {"a": build_route_a, "b": build_route_b}[route]
        model = build(tree, spec)
        if verbose:
            print(
                f"route {route} {spec.name}: {len(model.program.defs)} assignments "
                f"in {time.perf_counter() - start:.1f} s",
                file=sys.stderr,
            )
        qsyms = [model.coords[c] for c in description.coordinates]
        sides = sorted(model.J)
        static = [*model.gravity, *model.B, *(e for s in sides for e in model.J[s])]
        body = model.program.source("lhs", [qsyms, model.u, model.ud, params], model.lhs) + model.program.source(
            "static", [qsyms, params], static
        )
        seconds = time.perf_counter() - start
        source = f"# build_seconds={seconds:.3f}\n# sides={','.join(sides)}\nimport numpy\n\n" + body
        if cache:
            path.parent.mkdir(parents=True, exist_ok=True)
            for stale in path.parent.glob(f"{prefix}*.py"):  # older URDF or code
                stale.unlink(missing_ok=True)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(source)
            tmp.replace(path)
    sides = [s for s in source.splitlines()[1].split("=")[1].split(",") if s]
    namespace: dict = {}
    exec(compile(source, str(path), "exec"), namespace)  # noqa: S102 - our own generated code
    return NumericModel(
        spec,
        route,
        description.coordinates,
        values,
        names,
        len(spec.torques(description)),
        sides,
        namespace["lhs"],
        namespace["static"],
        seconds,
    )


def random_states(description: TreeDescription, count: int, seed: int = 0) -> tuple[list[dict[str, float]], np.ndarray]:
    """Seeded random states: coordinates and speeds.

    Coordinates: joint angles, ψ and wheel angles in [-π, π], X0, Y0 in [-2, 2] m.
    Speeds u ~ N(0, 1), shape (count, n) with n the description's speeds.
    """
    rng = np.random.default_rng(seed)
    coords = []
    for _ in range(count):
        c = {name: float(rng.uniform(-np.pi, np.pi)) for name in description.coordinates}
        c["x0"], c["y0"] = (float(v) for v in rng.uniform(-2, 2, 2))
        coords.append(c)
    return coords, rng.normal(size=(count, len(description.speeds)))
