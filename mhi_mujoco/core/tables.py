"""The one CSV dialect of every table the project writes (``results.csv``,
``leaderboard.csv``, ``trials.csv``, the studies' tables).

A cell is empty for None (a failed trial's metric, a value that does not apply),
``true``/``false`` for a flag (as in the project's JSON and TOML), a float in its
shortest round trip, a list as JSON, anything else as ``str`` writes it.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np


def csv_cell(value: Any) -> Any:
    """A value as its CSV cell (see the module docstring)."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, float):
        return float.__repr__(float(value))
    if isinstance(value, (list, tuple)):
        return json.dumps(value)
    return value
