"""The one compiled module, krang_dyn.model._edge (C, against CPython's and NumPy's C API only).

Everything else is in pyproject.toml; this file exists because the extension
needs NumPy's header folder, which only NumPy itself can tell.

The extension is optional: without a C compiler or the Python headers the build
warns and installs the package without it, and the robots' public methods then
check and evaluate in Python alone (the same results, somewhat slower; importing
``krang_dyn`` says so once).
"""

import sys

import numpy
from setuptools import Extension, setup

# No fused multiply-adds: the edge's B tau and turning term then round as NumPy's and Python's do.
FLAGS = [] if sys.platform == "win32" else ["-ffp-contract=off"]

setup(
    ext_modules=[
        Extension(
            "krang_dyn.model._edge",
            ["krang_dyn/model/_edge.c"],
            include_dirs=[numpy.get_include()],
            extra_compile_args=FLAGS,
            optional=True,
        )
    ]
)
