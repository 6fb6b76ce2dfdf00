"""The errors krang-dyn raises, one base class and data on each.

Every public entry point raises one of these for input it cannot use; each is
also the built-in exception a caller would expect (``ValueError``,
``TypeError``, ``RuntimeError``), so ``except ValueError`` keeps working.
Tests check the class and the attributes, never the wording of the message.

::

    KrangDynError
    ├── InvalidInputError (ValueError)      an argument has a wrong value
    │   └── InvalidTypeError (TypeError)    ... or a wrong type
    ├── URDFError (ValueError)              a robot description the model cannot hold
    ├── NoEquilibriumError (ValueError)     no balancing configuration found
    ├── UnstableControllerError (ValueError) the sampled closed loop is unstable
    ├── SimulationError (RuntimeError)      a run cannot go on
    ├── RollingContactError (ValueError)    ideal rolling contacts cannot hold
    ├── InfeasibleControlError (RuntimeError) a controller's QP has no solution
    ├── SweepIncompleteError (RuntimeError) some runs of a sweep did not finish
    ├── ViewerError (RuntimeError)          the live viewer's server cannot take a command
    └── MissingExtraError (ImportError)     a name needs an optional extra that is not installed
"""

from __future__ import annotations

from typing import Any


class KrangDynError(Exception):
    """Base class of every error krang-dyn raises on purpose."""


class InvalidInputError(KrangDynError, ValueError):
    """An argument has a value the function cannot use.

    Attributes:
        argument: the argument's name as the caller wrote it (e.g. ``"q"``,
            ``"wrenches['left']"``, ``"--fps"``).
        expected: what was expected, in words (e.g. ``"shape (26,)"``).
        got: what came (a short ``repr`` of the value or its shape).
    """

    def __init__(self, argument: str, expected: str, got: Any, detail: str = "") -> None:
        self.argument = argument
        self.expected = expected
        self.got = got
        message = f"{argument}: expected {expected}, got {got}"
        super().__init__(f"{message}; {detail}" if detail else message)


class InvalidTypeError(InvalidInputError, TypeError):
    """An argument has the wrong type (also a ``TypeError``)."""


class URDFError(KrangDynError, ValueError):
    """A robot description that cannot be loaded, or that the rolling model cannot hold.

    Attributes:
        path: the URDF file (``str``), or ``""`` for a model built in memory.
        element: the link or joint concerned (``"link 'wheel_left'"``), or ``""``.
        value: the offending value, or ``None``.
    """

    def __init__(self, path: Any, message: str, element: str = "", value: Any = None) -> None:
        self.path = str(path) if path is not None else ""
        self.element = element
        self.value = value
        where = ": ".join(part for part in (self.path, element) if part)
        super().__init__(f"{where}: {message}" if where else message)


class NoEquilibriumError(KrangDynError, ValueError):
    """No balancing configuration was found (the residual stayed above tolerance).

    Attributes:
        residual: the smallest residual reached [N m].
    """

    def __init__(self, message: str, residual: float = float("nan")) -> None:
        self.residual = residual
        super().__init__(message)


class UnstableControllerError(KrangDynError, ValueError):
    """A controller's closed loop is unstable when sampled at its period.

    Attributes:
        period: the control period that was asked for [s].
        spectral_radius: largest magnitude of the sampled closed loop's eigenvalues (> 1).
        stable_period: a period at which the loop is stable [s], or ``None`` if none was found.
    """

    def __init__(self, message: str, period: float, spectral_radius: float, stable_period: float | None = None) -> None:
        self.period = period
        self.spectral_radius = spectral_radius
        self.stable_period = stable_period
        super().__init__(message)


class SimulationError(KrangDynError, RuntimeError):
    """A simulation cannot go on (also a ``RuntimeError``).

    Raised by :func:`~krang_dyn.sim.simulate.simulate` when code it calls (the controller, a
    wrench function, an environment element) raises or returns what it cannot use, or the
    integrator fails; the cause is chained (``__cause__``: the user's own exception, or the
    named error about the returned value).

    Attributes:
        t: simulated time at which it stopped [s].
        result: the run up to the last good sample (a
            :class:`~krang_dyn.sim.result.SimulationResult`, saveable and viewable like any
            other; its ``stopped`` is ``True``), or ``None`` if no sample was recorded.
        results: from :func:`~krang_dyn.sim.batch.simulate_batch`, every run's result up to
            the stop, in the batch's order (``result`` is the failing run's); otherwise ``None``.
    """

    def __init__(self, message: str, t: float, result: Any = None) -> None:
        self.t = t
        self.result = result
        self.results: list[Any] | None = None
        super().__init__(f"t = {t:.6g} s: {message}")


class RollingContactError(KrangDynError, ValueError):
    """Ideal rolling contacts cannot hold at this state.

    A wheel lies flat, cannot reach the ground, or the speeds could be put back on the rolling
    rows only by an impulse (wheels leaving coaxiality while turning).

    Attributes:
        rows: indices of the rolling rows concerned (``robot.row_names`` order).
        value: the offending magnitude (a kinetic energy [J], a height [m], ...).
    """

    def __init__(self, message: str, rows: tuple[int, ...] = (), value: float = float("nan")) -> None:
        self.rows = rows
        self.value = value
        super().__init__(message)


class InfeasibleControlError(KrangDynError, RuntimeError):
    """A controller's optimization has no solution at this instant (also a ``RuntimeError``).

    E.g. a commanded force that the ground's friction cannot react.

    Attributes:
        t: time of the controller tick [s].
        status: the solver's status (e.g. ``"PROXQP_PRIMAL_INFEASIBLE"``).
        primal_residual: the largest constraint violation of the solver's last iterate.
    """

    def __init__(self, message: str, t: float, status: str, primal_residual: float) -> None:
        self.t = t
        self.status = status
        self.primal_residual = primal_residual
        super().__init__(
            f"t = {t:.6g} s: {message} (solver status {status}, constraint violation {primal_residual:.3g})"
        )


class SweepIncompleteError(KrangDynError, RuntimeError):
    """Some runs of a sweep did not finish; the finished ones are stored.

    Their tasks failed, or the sweep stopped at a deadline (no worker left, no
    run finishing).  Running the same sweep into the same folder again computes
    only the missing runs.

    Attributes:
        missing: the numbers of the runs without a result.
        results_dir: the folder holding the finished runs.
        reason: why: ``"runs failed"``, or the deadline that stopped the sweep.
    """

    def __init__(self, message: str, missing: list[int], results_dir: str, reason: str = "runs failed") -> None:
        self.missing = missing
        self.results_dir = results_dir
        self.reason = reason
        super().__init__(message)


class ViewerError(KrangDynError, RuntimeError):
    """The live viewer's server cannot take a command (also a ``RuntimeError``).

    It has ended, did not answer within the viewer's ``reply_timeout``, refused the
    command, or the viewer was closed.

    Attributes:
        url: the server's ZMQ address (``""`` if unknown).
        status: the server process's exit status once it has ended, else ``None``.
    """

    def __init__(self, message: str, url: str = "", status: int | None = None) -> None:
        self.url = url
        self.status = status
        super().__init__(f"meshcat server {url}: {message}" if url else message)


class MissingExtraError(KrangDynError, ImportError):
    """A name needs an optional extra of krang-dyn whose packages are not installed (also an ``ImportError``).

    Attributes:
        feature: what was asked for (e.g. ``"krang_dyn.WholeBodyController"``).
        extra: the extra that brings it (e.g. ``"wbc"``).
        missing: the top-level module that could not be imported (e.g. ``"proxsuite"``).
    """

    def __init__(self, feature: str, extra: str, missing: str) -> None:
        self.feature = feature
        self.extra = extra
        self.missing = missing
        super().__init__(
            f"{feature} needs the {extra!r} extra ({missing} is not installed): pip install 'krang-dyn[{extra}]'",
            name=missing,
        )
