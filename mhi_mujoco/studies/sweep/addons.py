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

    # Optional: ``design(plan) -> SweepDesign | None``, an adaptive design of the sweep's
    # trials (:class:`SweepDesign`).


class SweepDesign(Protocol):
    """An adaptive design an add-on may give its sweep (``addon.design(plan)``, None for
    the grid): the sweep runs its stages in turn, each a plan of the points the results
    so far call for (``studies.sweep.grid.plan_points``), and the add-on reads the
    union of their trials (a ``stage`` column numbers them from 0).

    Attributes:
      name: the design's name in ``sweep.json``.
    """

    name: str

    def first(self, plan):
        """The first stage's plan."""
        ...

    def next(self, plan, table: dict[str, list]):
        """The next stage's plan from the results so far, or None: the sweep is done."""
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
