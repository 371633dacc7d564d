"""A sweep's add-ons: studies that read a finished sweep's table and add their own
summary and files (the Z-width study, the quantization study).

An add-on is found in :data:`SWEEP_ADDONS` (built-ins declared as entry points are;
installed packages join through the group ``mhi_mujoco.sweep_addons``), so that the
sweep never imports the studies built on it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from mhi_mujoco.core.registry import Registry


class SweepAddon(Protocol):
    """A study run on a sweep's table; the sweep's summary gains its key (its name).

    Attributes:
      files: the names of the files it writes beside the sweep's.
    """

    files: tuple[str, ...]

    def enabled(self, plan) -> bool:
        """Whether the sweep file asks for it."""
        ...

    def analyse(self, plan, table: dict[str, list]) -> Any:
        """Its rows, from the sweep's table (a column per key and metric)."""
        ...

    def summary(self, plan, rows: Any) -> dict[str, Any]:
        """Its part of ``sweep.json``."""
        ...

    def write(self, plan, rows: Any, writers: dict[Path, Any]) -> None:
        """Add its file writers (path -> function writing that path)."""
        ...

    def format(self, summary: dict[str, Any]) -> str | None:
        """Its table for the terminal, from its part of ``sweep.json`` (None: none)."""
        ...


SWEEP_ADDONS: Registry[SweepAddon] = Registry(
    "sweep add-on",
    "mhi_mujoco.sweep_addons",
    builtins={
        "zwidth": "mhi_mujoco.studies.zwidth.sweep:ADDON",
        "quantization": "mhi_mujoco.studies.quantization.sweep:ADDON",
    },
)


def enabled_addons(plan) -> list[tuple[str, SweepAddon]]:
    """The add-ons a sweep asks for, by name, in registration order."""
    return [
        (name, a) for name in SWEEP_ADDONS.names() if (a := SWEEP_ADDONS.get(name)).enabled(plan)
    ]
