"""The public API: what ``import mhi_mujoco`` offers, and the README's example."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import mhi_mujoco

README = Path(__file__).parent.parent / "README.md"

CONTRACT = (
    "load_scenario",
    "simulate",
    "summarize",
    "run_experiment",
    "Estimator",
    "EstimatorInput",
    "register_estimator",
    "registered_estimators",
)


def test_the_package_exports_the_contract():
    for name in CONTRACT:
        assert name in mhi_mujoco.__all__, name
        assert getattr(mhi_mujoco, name) is not None
    assert set(mhi_mujoco.__all__) <= set(dir(mhi_mujoco))


def test_exports_are_the_implementations_themselves():
    from mhi_mujoco.estimators import register_estimator
    from mhi_mujoco.loop.engine import simulate

    assert mhi_mujoco.simulate is simulate
    assert mhi_mujoco.register_estimator is register_estimator


@pytest.mark.slow
def test_the_readme_python_api_example_runs_as_written():
    section = README.read_text().split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.rstrip("\n").splitlines()
    assert [line.split(":")[0].strip() for line in lines] == ["raw", "smoother", "midpoint"]
    # ... and prints what the README says it prints (deterministic, to its digits).
    printed = re.search(r"It prints, for the 2 s run:\n\n```\n(.*?)```", section, re.S).group(1)
    assert lines == printed.rstrip("\n").splitlines()


@pytest.mark.slow
def test_the_readme_proxy_example_prints_what_its_comment_says():
    section = README.read_text().split("## Python API", 1)[1]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[1]
    assert "ProxyRenderer" in code
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    said = re.search(r"print\(proxy.*# (.*)$", code, re.M).group(1)
    assert done.stdout.strip() == said.strip()
    assert {"load_environment", "ProxyRenderer", "tour_metrics"} <= set(mhi_mujoco.__all__)
