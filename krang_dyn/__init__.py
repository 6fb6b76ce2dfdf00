"""krang-dyn: whole-body dynamics of robots on rolling wheels, from a URDF.

The public API is this package's top level: ``import krang_dyn``, then
``krang_dyn.load_robot(...)``, ``krang_dyn.simulate(...)``, ``krang_dyn.BalanceController(...)``
and so on (:data:`__all__`).  The names that need an optional extra
(``WholeBodyController``: ``wbc``; ``run_sweep``, ``run_serial``, ``rerun``,
``ResultStore``: ``sweep``; the module ``krang_dyn.symbolic``: ``symbolic``; the module
``krang_dyn.ocp``: ``ocp``) and the
viewer's are imported when first used, so ``import krang_dyn``
needs none of them; a missing extra raises :class:`~krang_dyn.errors.MissingExtraError`
with the ``pip install`` that brings it.

The data flow (:mod:`krang_dyn.model`): URDF (checked, joints locked) -> Pinocchio model
-> rolling speed map ``S`` -> reduced terms ``A``, ``C``, ``Q``, ``B``, ``J``
(:class:`WheeledRobot`); above it analysis, control, simulation, viewer and sweeps.
Errors: :mod:`krang_dyn.errors`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from krang_dyn import extras
from krang_dyn.analysis.derivatives import (
    ForwardDerivatives,
    InverseDerivatives,
    forward_dynamics_derivatives,
    inverse_dynamics_derivatives,
)
from krang_dyn.analysis.equilibrium import Equilibrium, find_equilibrium, holding_torques
from krang_dyn.analysis.ground_reactions import GroundReactions, ground_reactions
from krang_dyn.analysis.linearization import LinearModel, full_state_model, lumped_pendulum, wheel_state_model
from krang_dyn.control.balance import BalanceController, FullStateController, Reference
from krang_dyn.errors import (
    InfeasibleControlError,
    InvalidInputError,
    InvalidTypeError,
    KrangDynError,
    MissingExtraError,
    NoEquilibriumError,
    RollingContactError,
    SimulationError,
    SweepIncompleteError,
    UnstableControllerError,
    URDFError,
    ViewerError,
)
from krang_dyn.model.loader import load_robot
from krang_dyn.model.payload import with_payload
from krang_dyn.model.robot import InverseDynamics, WheeledRobot
from krang_dyn.model.summary import summary
from krang_dyn.sim.actuators import effort_limits
from krang_dyn.sim.batch import simulate_batch
from krang_dyn.sim.environment import EnvironmentElement, Wall
from krang_dyn.sim.events import EVENT_KINDS, Event
from krang_dyn.sim.result import SimulationResult, load_result
from krang_dyn.sim.simulate import simulate
from krang_dyn.sweep.disturbances import Push
from krang_dyn.sweep.scenario import Control, Scenario, evaluate
from krang_dyn.sweep.sensors import Sensed
from krang_dyn.sweep.space import Choice, Grid, Normal, RandomSpace, Run, Uniform
from krang_dyn.sweep.verdict import balance_verdict, failure_verdict

if TYPE_CHECKING:  # the lazy names, for type checkers (``X as X``: a re-export)
    from krang_dyn import ocp as ocp
    from krang_dyn import symbolic as symbolic
    from krang_dyn.control.wbc.controller import WholeBodyController as WholeBodyController
    from krang_dyn.sweep.results import ResultStore as ResultStore
    from krang_dyn.sweep.runner import rerun as rerun
    from krang_dyn.sweep.runner import run_serial as run_serial
    from krang_dyn.sweep.runner import run_sweep as run_sweep
    from krang_dyn.viz.html_export import export_html as export_html
    from krang_dyn.viz.playback import Playback as Playback
    from krang_dyn.viz.playback import make_playback as make_playback
    from krang_dyn.viz.plots import plot_result as plot_result
    from krang_dyn.viz.scene import Camera as Camera
    from krang_dyn.viz.scene import Scene as Scene
    from krang_dyn.viz.server import Viewer as Viewer

_LAZY: dict[str, tuple[str, str | None]] = {
    # name: (owning module, the extra it needs or None); a module's own name stands for the module.
    "WholeBodyController": ("krang_dyn.control.wbc.controller", "wbc"),
    "ResultStore": ("krang_dyn.sweep.results", "sweep"),
    **{name: ("krang_dyn.sweep.runner", "sweep") for name in ("rerun", "run_serial", "run_sweep")},
    "symbolic": ("krang_dyn.symbolic", "symbolic"),
    "ocp": ("krang_dyn.ocp", "ocp"),
    "identification": ("krang_dyn.identification", None),  # reads logs with SciPy's filters: on first use
    # the viewer needs no extra, but meshcat and matplotlib take a while to import
    "export_html": ("krang_dyn.viz.html_export", None),
    "Playback": ("krang_dyn.viz.playback", None),
    "make_playback": ("krang_dyn.viz.playback", None),
    "plot_result": ("krang_dyn.viz.plots", None),
    "Camera": ("krang_dyn.viz.scene", None),
    "Scene": ("krang_dyn.viz.scene", None),
    "Viewer": ("krang_dyn.viz.server", None),
}


def __getattr__(name: str) -> Any:
    """The names of :data:`_LAZY`, imported on first use (then kept in the module's namespace)."""
    try:
        module_name, extra = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'krang_dyn' has no attribute {name!r}") from None
    if extra is not None:
        extras.require(extra, f"krang_dyn.{name}")
    module = importlib.import_module(module_name)
    value = module if module_name == f"krang_dyn.{name}" else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


# Everything that works on the base install (so ``from krang_dyn import *`` needs no extra); the names
# that need an extra are attributes too (``dir(krang_dyn)``).
__all__ = [
    "EVENT_KINDS",
    "BalanceController",
    "Camera",
    "Choice",
    "Control",
    "EnvironmentElement",
    "Equilibrium",
    "Event",
    "ForwardDerivatives",
    "FullStateController",
    "Grid",
    "GroundReactions",
    "InfeasibleControlError",
    "InvalidInputError",
    "InvalidTypeError",
    "InverseDerivatives",
    "InverseDynamics",
    "KrangDynError",
    "LinearModel",
    "MissingExtraError",
    "NoEquilibriumError",
    "Normal",
    "Playback",
    "Push",
    "RandomSpace",
    "Reference",
    "RollingContactError",
    "Run",
    "Scenario",
    "Scene",
    "Sensed",
    "SimulationError",
    "SimulationResult",
    "SweepIncompleteError",
    "URDFError",
    "Uniform",
    "UnstableControllerError",
    "Viewer",
    "ViewerError",
    "Wall",
    "WheeledRobot",
    "balance_verdict",
    "effort_limits",
    "evaluate",
    "export_html",
    "failure_verdict",
    "find_equilibrium",
    "forward_dynamics_derivatives",
    "full_state_model",
    "ground_reactions",
    "holding_torques",
    "inverse_dynamics_derivatives",
    "load_result",
    "load_robot",
    "lumped_pendulum",
    "make_playback",
    "plot_result",
    "simulate",
    "simulate_batch",
    "summary",
    "wheel_state_model",
    "with_payload",
]
