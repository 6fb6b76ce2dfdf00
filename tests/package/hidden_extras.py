"""Scripts run in a fresh interpreter that cannot import the extras' packages, as on the base install.

:func:`run_hidden` puts a ``sys.meta_path`` finder in front of the script that refuses every
top-level module it is told to hide (``ModuleNotFoundError``, as when the package is not
installed), runs the script and returns the JSON report the script prints last.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from krang_dyn import extras

ROOT = Path(__file__).resolve().parents[2]

HIDDEN = sorted({module for modules in extras.EXTRAS.values() for module in modules})
"""Every top-level module an extra brings."""

_PRELUDE = r"""
import json
import sys


class Hide:
    def __init__(self, hidden):
        self.hidden = hidden  # the script's HIDDEN itself: what it adds later is hidden too

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in self.hidden:
            raise ModuleNotFoundError(f"No module named {name!r} (hidden by the test)", name=name)
        return None


HIDDEN = set(json.loads(sys.argv[1]))
sys.meta_path.insert(0, Hide(HIDDEN))
ARGS = [json.loads(argument) for argument in sys.argv[2:]]
"""


def run_hidden(script: str, hidden: list[str], *args: object, cwd: Path = ROOT, timeout: float = 600) -> dict:
    """Run ``script`` with ``hidden`` refused; it reads ``HIDDEN`` and ``ARGS`` (``args``, through JSON)."""
    result = subprocess.run(
        [sys.executable, "-c", _PRELUDE + script, json.dumps(hidden), *(json.dumps(arg) for arg in args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"},
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])
