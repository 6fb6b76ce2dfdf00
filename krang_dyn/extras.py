"""The optional extras of krang-dyn: which packages each brings, and the check that they are there.

``pip install 'krang-dyn[extra]'`` installs them (``pyproject.toml``,
``[project.optional-dependencies]``).  Code that needs an extra calls
:func:`require` before importing it, so that a missing package gives
:class:`~krang_dyn.errors.MissingExtraError` naming the extra rather than a bare
``ModuleNotFoundError``.
"""

from __future__ import annotations

import importlib.util

from krang_dyn.errors import MissingExtraError

EXTRAS: dict[str, tuple[str, ...]] = {
    "wbc": ("proxsuite",),
    "sweep": ("dask", "distributed", "pandas", "pyarrow"),
    "symbolic": ("sympy",),
    "ocp": ("crocoddyl", "mim_solvers"),
}
"""Extra name -> the top-level modules it brings (what ``pyproject.toml`` lists under it)."""


def installed(module: str) -> bool:
    """Whether the top-level ``module`` can be found, without importing it."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a finder that refuses it; a module in sys.modules without a spec
        return False


def require(extra: str, feature: str, modules: tuple[str, ...] | None = None) -> None:
    """Raise :class:`~krang_dyn.errors.MissingExtraError` unless every module of ``extra`` is installed.

    Args:
        extra: a key of :data:`EXTRAS`.
        feature: what needs it, for the message (e.g. ``"krang_dyn.WholeBodyController"``).
        modules: the modules of ``extra`` the feature needs (default: all of them), e.g. only
            pandas and pyarrow of the ``sweep`` extra for a table.
    """
    for module in EXTRAS[extra] if modules is None else modules:
        if not installed(module):
            raise MissingExtraError(feature, extra, module)
