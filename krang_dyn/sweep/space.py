"""Parameter spaces of a sweep: a grid, or seeded random draws.

A space turns into a list of :class:`Run`: a run number, the values of the
varied parameters and the run's own seed (for whatever the scenario draws
during the run, e.g. sensor noise).  The list depends only on the space, so
the same space always gives the same runs: a sweep can be resumed, and any
run rerun alone.

Seeds come from :class:`numpy.random.SeedSequence`: run ``k`` of a space
seeded ``s`` uses child ``k`` of ``SeedSequence(s)``, whose draws are
independent of every other run's.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from krang_dyn import checks
from krang_dyn.errors import InvalidInputError, InvalidTypeError

Value = float | int
"""A parameter value: a float, or an int for counts (e.g. delays in control periods)."""


@dataclass(frozen=True)
class Run:
    """One run of a sweep.

    Attributes:
        run: its number in the space, 0 to ``len(space) - 1`` (the results' key).
        seed: the run's own seed, an integer in ``[0, 2**32)``.
        params: varied parameter name -> value (the scenario fills in its defaults).
    """

    run: int
    seed: int
    params: Mapping[str, Value]


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high)``."""

    low: float
    high: float

    def __post_init__(self) -> None:
        low, high = checks.real(self.low, "low"), checks.real(self.high, "high")
        if not high > low:
            raise InvalidInputError("high", f"a number > low = {low}", high)

    def draw(self, rng: np.random.Generator) -> float:
        """One value drawn from ``rng``."""
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class Normal:
    """Gaussian of mean ``mean`` and standard deviation ``std`` (> 0)."""

    mean: float
    std: float

    def __post_init__(self) -> None:
        checks.real(self.mean, "mean")
        checks.positive(self.std, "std")

    def draw(self, rng: np.random.Generator) -> float:
        """One value drawn from ``rng``."""
        return float(rng.normal(self.mean, self.std))


@dataclass(frozen=True)
class Choice:
    """One of ``values``, each equally likely (ints stay ints)."""

    values: tuple[Value, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", _values(self.values, "values"))

    def draw(self, rng: np.random.Generator) -> Value:
        """One value drawn from ``rng``."""
        return self.values[int(rng.integers(len(self.values)))]


Distribution = Uniform | Normal | Choice


def _values(values: Sequence[Value], name: str) -> tuple[Value, ...]:
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Sequence | np.ndarray):
        raise InvalidTypeError(name, "a sequence of numbers", type(values).__name__)
    if len(values) == 0:
        raise InvalidInputError(name, "at least one value", "none")
    out: list[Value] = []
    for k, value in enumerate(values):
        if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
            out.append(int(value))
        else:
            out.append(checks.real(value, f"{name}[{k}]"))
    return tuple(out)


def _names(names: Mapping[str, object], what: str) -> None:
    checks.mapping(names, what)
    for name in names:
        if not isinstance(name, str) or not name.isidentifier():
            raise InvalidInputError(what, "parameter names that are identifiers", repr(name))


def _check_seed(seed: int) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError("seed", "an integer >= 0", repr(seed))
    return int(seed)


def _run_seeds(seed: int, n: int) -> list[tuple[int, np.random.SeedSequence]]:
    children = np.random.SeedSequence(seed).spawn(n)
    return [(int(child.generate_state(1)[0]), child) for child in children]


@dataclass(frozen=True)
class Grid:
    """Every combination of the listed values (the last parameter varies fastest).

    Args:
        values: parameter name -> the values it takes.
        seed: root of the runs' seeds.
    """

    values: Mapping[str, Sequence[Value]]
    seed: int = 0

    def __post_init__(self) -> None:
        _names(self.values, "values")
        object.__setattr__(self, "values", {name: _values(v, f"values[{name!r}]") for name, v in self.values.items()})
        object.__setattr__(self, "seed", _check_seed(self.seed))

    def __len__(self) -> int:
        return math.prod(len(v) for v in self.values.values())

    def runs(self) -> list[Run]:
        """The runs, in order."""
        names = list(self.values)
        combinations = itertools.product(*self.values.values())
        seeds = _run_seeds(self.seed, len(self))
        return [
            Run(k, seed, dict(zip(names, combination, strict=True)))
            for k, (combination, (seed, _)) in enumerate(zip(combinations, seeds, strict=True))
        ]

    def describe(self) -> dict:
        """A JSON-able description (stored with the results to recognise the sweep on resume)."""
        return {"kind": "grid", "seed": self.seed, "values": {k: list(v) for k, v in self.values.items()}}


@dataclass(frozen=True)
class RandomSpace:
    """``n`` runs, each parameter drawn from its distribution (or fixed to a number).

    Run ``k``'s values are drawn, in the order the parameters are listed, from a
    generator seeded by child ``k`` of ``SeedSequence(seed)``; so the first
    ``m`` runs of ``n`` are the ``m`` runs of a space of size ``m``.

    Args:
        distributions: parameter name -> :class:`Uniform`, :class:`Normal`,
            :class:`Choice` or a fixed number.
        n: number of runs (> 0).  seed: root of the draws.
    """

    distributions: Mapping[str, Distribution | Value]
    n: int
    seed: int = 0

    def __post_init__(self) -> None:
        _names(self.distributions, "distributions")
        for name, distribution in self.distributions.items():
            if not isinstance(distribution, (Uniform, Normal, Choice)):
                checks.real(distribution, f"distributions[{name!r}]")
        if isinstance(self.n, (bool, np.bool_)) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise InvalidInputError("n", "an integer >= 1", repr(self.n))
        object.__setattr__(self, "seed", _check_seed(self.seed))

    def __len__(self) -> int:
        return int(self.n)

    def runs(self) -> list[Run]:
        """The runs, in order."""
        runs = []
        for k, (seed, child) in enumerate(_run_seeds(self.seed, len(self))):
            rng = np.random.default_rng(child)
            params = {
                name: (d.draw(rng) if isinstance(d, (Uniform, Normal, Choice)) else d)
                for name, d in self.distributions.items()
            }
            runs.append(Run(k, seed, params))
        return runs

    def describe(self) -> dict:
        """A JSON-able description (stored with the results to recognise the sweep on resume)."""

        def one(d: Distribution | Value) -> object:
            if isinstance(d, Uniform):
                return {"uniform": [d.low, d.high]}
            if isinstance(d, Normal):
                return {"normal": [d.mean, d.std]}
            if isinstance(d, Choice):
                return {"choice": list(d.values)}
            return d

        return {
            "kind": "random",
            "seed": self.seed,
            "n": int(self.n),
            "distributions": {k: one(d) for k, d in self.distributions.items()},
        }


Space = Grid | RandomSpace
