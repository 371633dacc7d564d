import os
import shutil
import tempfile
from pathlib import Path

import pytest

# The suite runs in a home of its own, set before anything reads it, so that nothing a
# test or a library writes there (Ray's auth token, matplotlib's font cache) lands in
# the user's home; subprocesses inherit it. It goes at the end of the session.
USER_HOME = Path.home()
SUITE_HOME = Path(tempfile.mkdtemp(prefix="mhi-mujoco-tests-home-"))
os.environ["HOME"] = str(SUITE_HOME)
# The runs that choose no tick take the Python one, the reference, here and in every
# subprocess: the compiled tick compiles once per batch's configuration (seconds each, on
# a fresh clone every time), which the tests of the compiled tick itself, the bench's and
# the example plug-in's ask for by name (tests/test_compiled_tick.py checks it against
# the Python tick bit for bit).
os.environ["MHI_MUJOCO_TICK"] = "python"

from mhi_mujoco.loop.engine import simulate  # noqa: E402 - after HOME is set
from mhi_mujoco.loop.metrics import summarize  # noqa: E402 - after HOME is set
from mhi_mujoco.loop.scenario import load_scenario  # noqa: E402 - after HOME is set

ROOT = Path(__file__).parent.parent


@pytest.fixture(scope="session", autouse=True)
def a_home_of_the_suites_own():
    yield SUITE_HOME
    shutil.rmtree(SUITE_HOME, ignore_errors=True)


@pytest.fixture(scope="session", autouse=True)
def no_mujoco_log_in_the_working_tree():
    """MuJoCo writes MUJOCO_LOG.TXT into the current folder when it warns with no handler
    set; the engine keeps its warnings for the failure report, so no test leaves one."""
    log = ROOT / "MUJOCO_LOG.TXT"

    def size() -> int | None:
        return log.stat().st_size if log.exists() else None

    before = size()
    yield
    assert size() == before, f"a test wrote MuJoCo's log into {log}"


@pytest.fixture(scope="session")
def wall_slide_pair():
    """Full-length wall_slide, smoother and raw as two trials of one batch."""
    base = load_scenario("wall_slide")
    trace = simulate([base.with_estimator("smoother"), base.with_estimator("raw")])
    smoother, raw = summarize(trace)
    return trace, smoother, raw


@pytest.fixture(scope="session")
def room_tour_run(tmp_path_factory) -> Path:
    """``mhi-mujoco run room_tour --estimator raw,smoother,fusion --seed 0`` (the
    Environments page's seed-0 command), once for every test that reads its files."""
    from mhi_mujoco.cli import main

    out = tmp_path_factory.mktemp("tour") / "room_tour"
    args = ["run", "room_tour", "--estimator", "raw,smoother,fusion", "--seed", "0"]
    assert main([*args, "--out", str(out)]) == 0
    return out
