"""Third-party estimators installed as packages: the ``mhi_mujoco.estimators`` entry points.

Each test lays out a throwaway distribution (a module and its ``*.dist-info`` with an
``entry_points.txt``) on ``sys.path`` of a fresh process, as ``pip install`` would, and
runs the real command line there: no edit to mhi-mujoco makes the plug-in known.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

PLUGIN = '''
import dataclasses

import numpy as np


class Throwaway:
    """Hands the held odometry on: raw under another name."""

    def __init__(self, context):
        self.n = context.nsim

    def reset(self, inputs):
        pass

    def update(self, inputs):
        return inputs.odometry


@dataclasses.dataclass(frozen=True, kw_only=True)
class ScaledParams:
    scale: float = 1.0

    def __post_init__(self):
        if not 0.0 < self.scale <= 2.0:
            from mhi_mujoco.core.errors import ScenarioError

            raise ScenarioError(
                f"estimator.scaled.scale = {self.scale!r}: must be in (0, 2]"
            )


class Scaled(Throwaway):
    Params = ScaledParams


@dataclasses.dataclass(frozen=True, kw_only=True)
class PickyParams:
    window: int = 3

    def __post_init__(self):
        if self.window < 1:
            raise ValueError("window must be positive")  # not the project's own error


class Picky(Throwaway):
    Params = PickyParams


class NoUpdate:
    def __init__(self, context):
        pass

    def reset(self, inputs):
        pass
'''


def install_plugin(folder: Path, entry_points: dict[str, str]) -> dict[str, str]:
    """Lay out the throwaway distribution in ``folder``; return the environment that
    puts it on a fresh interpreter's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "throwaway_estimator.py").write_text(textwrap.dedent(PLUGIN))
    info = folder / "throwaway_estimator-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: throwaway-estimator\nVersion: 0.1\n"
    )
    lines = "\n".join(f"{name} = {target}" for name, target in entry_points.items())
    (info / "entry_points.txt").write_text(f"[mhi_mujoco.estimators]\n{lines}\n")
    return {**os.environ, "PYTHONPATH": str(folder)}


def cli(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mhi_mujoco", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def install_other_lab(folder: Path) -> None:
    """Another lab's estimator, installed beside: whatever else a user has installed,
    the tests' own plug-ins must behave the same."""
    info = folder / "other_lab-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: other-lab\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[mhi_mujoco.estimators]\naardvark = throwaway_estimator:Throwaway\n"
    )


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    site = tmp_path_factory.mktemp("site")
    install_other_lab(site)
    return install_plugin(
        site,
        {
            "throwaway": "throwaway_estimator:Throwaway",
            "scaled": "throwaway_estimator:Scaled",
            "broken": "throwaway_estimator_missing:Nothing",
            "no_update": "throwaway_estimator:NoUpdate",
            "picky": "throwaway_estimator:Picky",
            "raw": "throwaway_estimator:Throwaway",
        },
    )


@pytest.mark.slow
def test_an_installed_plugin_runs_from_the_cli_and_equals_raw(plugin_env, tmp_path):
    out = tmp_path / "run"
    done = cli(
        plugin_env,
        "run", "wall_slide", "--estimator", "raw,throwaway", "--set", "duration_s=1.5",
        "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    raw, plugin = (t["metrics"] for t in summary["trials"])
    assert plugin == raw  # the same odometry, the same batch: identical to the bit
    board = json.loads((out / "leaderboard.json").read_text())
    assert [row["estimator"] for row in board["estimators"]] == ["raw", "throwaway"]
    assert (out / "pareto.png").stat().st_size > 0


@pytest.mark.slow
def test_an_unknown_name_lists_the_installed_plugins_too(plugin_env, tmp_path):
    out = tmp_path / "unused"
    done = cli(plugin_env, "run", "wall_slide", "--estimator", "kalmn", "--out", str(out))
    assert done.returncode == 1
    assert "throwaway" in done.stderr and "scaled" in done.stderr  # listed by name
    assert not out.exists()


@pytest.mark.slow
def test_a_plugins_parameters_are_validated_by_its_own_dataclass(plugin_env, tmp_path):
    done = cli(
        plugin_env,
        "run", "wall_slide", "--set", "estimator.name=scaled", "--set",
        "estimator.scaled.scale=5", "--out", str(tmp_path / "x"),
    )  # fmt: skip
    assert done.returncode == 1
    assert done.stderr.strip() == (
        "mhi-mujoco: error: estimator.scaled.scale = 5.0: must be in (0, 2]"
    )
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("broken", "estimator 'broken': its entry point 'throwaway_estimator_missing:Nothing'"),
        ("no_update", r"has no update(inputs) method"),
    ],
)
def test_a_broken_plugin_is_one_line_naming_it_and_writes_nothing(
    plugin_env, tmp_path, name, message
):
    out = tmp_path / "out"
    done = cli(plugin_env, "run", "wall_slide", "--estimator", name, "--out", str(out))
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and message in done.stderr, done.stderr
    assert not out.exists()


def _listed(stdout: str, kind: str, heading: str) -> str:
    """The ``heading`` line (``plug-ins:``, ``ignored:``) under ``kind``'s line of ``list``."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"{kind}:"))
    below = []
    for line in lines[start + 1 :]:
        if not line.startswith("  "):
            break
        below.append(line.strip())
    (line,) = [line for line in below if line.startswith(heading)]
    return line.removeprefix(heading).strip()


def test_list_shows_the_plugins_and_the_entry_points_it_ignores(plugin_env):
    done = cli(plugin_env, "list")
    assert done.returncode == 0
    # Other plug-ins the user has installed may be listed too: these are among them.
    plugins = _listed(done.stdout, "estimators", "plug-ins:").split(", ")
    assert {"broken", "no_update", "picky", "scaled", "throwaway"} <= set(plugins)
    assert plugins == sorted(plugins)
    # A plug-in cannot take a built-in's name: raw stays the built-in, and list says so.
    assert "raw (throwaway_estimator:Throwaway: the name is already taken)" in _listed(
        done.stdout, "estimators", "ignored:"
    )


@pytest.mark.slow
def test_a_plugins_params_raising_any_error_is_one_line_naming_it(plugin_env, tmp_path):
    out = tmp_path / "x"
    done = cli(
        plugin_env,
        "run", "wall_slide", "--set", "estimator.name=picky", "--set",
        "estimator.picky.window=0", "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 1
    assert done.stderr.strip() == (
        "mhi-mujoco: error: estimator.picky = {'window': 0}: refused by the Params of "
        "estimator 'picky' (throwaway_estimator.PickyParams): ValueError: window must be "
        "positive"
    )
    assert not out.exists()


@pytest.mark.slow
def test_estimator_all_skips_a_broken_plugin_with_a_warning(plugin_env, tmp_path):
    out = tmp_path / "all"
    done = cli(
        plugin_env,
        "run", "wall_press", "--estimator", "all", "--set", "duration_s=0.2", "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 2, done.stderr
    assert "--estimator all skips 'broken': estimator 'broken': its entry point" in warnings[0]
    assert "--estimator all skips 'no_update'" in warnings[1]
    run = [t["estimator"] for t in json.loads((out / "summary.json").read_text())["trials"]]
    assert {"raw", "smoother", "fusion", "picky", "scaled", "throwaway"} <= set(run)
    assert "broken" not in run and "no_update" not in run


def test_a_plugin_installed_while_python_runs_joins_after_refresh(tmp_path, monkeypatch):
    from mhi_mujoco.estimators import refresh_plugins, registered_estimators

    install_plugin(tmp_path, {"late_comer": "throwaway_estimator:Throwaway"})
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        refresh_plugins()  # entry points are scanned once; a new install needs a rescan
        assert "late_comer" in registered_estimators()
    finally:
        monkeypatch.undo()
        refresh_plugins()
    assert "late_comer" not in registered_estimators()
