"""What the wheel carries that the tests of the modules cannot see: the ``py.typed``
marker (PEP 561), without which a type checker ignores the package's annotations.

The wheel is not built here (it takes long); its file list follows from the hatch
configuration in ``pyproject.toml``, read as hatch reads it.
"""

import fnmatch
import tomllib
from pathlib import Path

import mhi_mujoco

ROOT = Path(__file__).parent.parent
MARKER = "mhi_mujoco/py.typed"


def _wheel_cfg() -> tuple[dict, dict]:
    """The ``[tool.hatch.build]`` table and its wheel target's table."""
    build = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["hatch"]["build"]
    return build, build.get("targets", {}).get("wheel", {})


def _matches(patterns: list[str], path: str) -> bool:
    """Whether a gitignore-style pattern matches ``path`` or one of its folders."""
    parts = path.split("/")
    candidates = ["/".join(parts[:i]) for i in range(1, len(parts) + 1)] + parts
    return any(fnmatch.fnmatch(c, p.strip("/")) for p in patterns for c in candidates)


def test_the_package_holds_the_py_typed_marker():
    # The imported package: the source folder, or an installed wheel's.
    assert (Path(mhi_mujoco.__file__).parent / "py.typed").is_file()
    assert (ROOT / MARKER).is_file()


def test_the_wheel_configuration_ships_the_py_typed_marker():
    build, wheel = _wheel_cfg()
    # The wheel carries the package folder whole...
    assert "mhi_mujoco" in wheel.get("packages", []), wheel
    # ...less what an exclusion, an inclusion list or .gitignore (which hatch honours) drops.
    for table in (build, wheel):
        assert not _matches(table.get("exclude", []), MARKER), table["exclude"]
        for key in ("include", "only-include"):
            if key in table:
                assert _matches(table[key], MARKER), (key, table[key])
    ignored = [
        line.strip()
        for line in (ROOT / ".gitignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    assert not _matches(ignored, MARKER), ignored


def test_the_marker_check_sees_an_exclusion():
    # The check above can fail: a pattern that would drop the marker is seen.
    assert _matches(["*.typed"], MARKER)
    assert _matches(["mhi_mujoco/py.typed"], MARKER)
    assert not _matches(["*.pyc", "build/"], MARKER)
