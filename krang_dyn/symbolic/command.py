"""The symbolic reference's command for one robot: ``build`` (fill the cache) and ``closed-forms``.

A robot package runs it with its own tree, e.g. ``python -m krang.symbolic build``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Mapping, Sequence

from .description import TreeDescription
from .numeric import cache_dir, numeric_model
from .printing import print_closed_forms
from .spec import Spec


def main(
    description: TreeDescription, specs: Mapping[str, Spec], argv: Sequence[str] | None = None, prog: str | None = None
) -> int:
    """Parse ``argv`` and run: ``build [--spec NAME] [a] [b]`` or ``closed-forms [NAME …]``.

    ``specs``: the robot's named sub-models, by name; ``build`` defaults to ``"full"``
    and both routes, ``closed-forms`` to every spec except ``"full"``.
    """
    parser = argparse.ArgumentParser(prog=prog, description=f"Symbolic reference of {description.name}.")
    commands = parser.add_subparsers(dest="command", required=True)
    build = commands.add_parser("build", help="generate the NumPy source of each route (disk cache), print timings")
    build.add_argument("--spec", choices=sorted(specs), default="full", help="the sub-model (default: full)")
    build.add_argument(
        "routes",
        nargs="*",
        metavar="ROUTE",
        help="a (by differentiation), b (the report's explicit forms); default: both",
    )
    printing = commands.add_parser("closed-forms", help="print small sub-models' terms (plain text and LaTeX)")
    printing.add_argument(
        "names", nargs="*", metavar="NAME", help=f"sub-models among {', '.join(sorted(specs))}; default: all but full"
    )
    args = parser.parse_args(argv)
    # (argparse refuses an empty list for nargs="*" with choices: checked here instead)
    for given, allowed in ((getattr(args, "routes", []), ("a", "b")), (getattr(args, "names", []), tuple(specs))):
        unknown = [name for name in given if name not in allowed]
        if unknown:
            parser.error(f"unknown {unknown}: choose from {', '.join(allowed)}")
    if args.command == "closed-forms":
        names = args.names or [name for name in specs if name != "full"]
        print_closed_forms(description, [specs[name] for name in names])
        return 0
    for route in args.routes or ("a", "b"):
        start = time.perf_counter()
        model = numeric_model(description, route, specs[args.spec], cache=True, verbose=True)
        print(
            f"route {route} {args.spec}: generated in {model.build_seconds:.1f} s "
            f"(this call {time.perf_counter() - start:.1f} s; cache {cache_dir()})"
        )
    return 0
