"""The package's structure: layers as folders, imports pointing down, short chains, short
functions, and commands that start without the simulation.

The layers contract itself is import-linter's (``lint-imports`` in ``.ci/run``, the
contracts in ``pyproject.toml``); these tests hold what it does not check.
"""

import ast
import functools
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mhi_mujoco"
MAX_CHAIN = 12  # modules in the longest chain of imports
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 800


@functools.cache
def imports() -> dict[str, set[str]]:
    """Every module's imports of the package's modules, lazy ones (inside functions)
    included; those only for type checking left out (they never run)."""
    graph = grimp.build_graph("mhi_mujoco", exclude_type_checking_imports=True)
    return {
        m: {d for d in graph.find_modules_directly_imported_by(m) if d.startswith("mhi_mujoco")}
        for m in graph.modules
    }


def test_no_module_imports_itself_through_others():
    deps, state, circles = imports(), {}, []

    def visit(module: str, stack: list[str]) -> None:
        state[module] = "open"
        stack.append(module)
        for other in sorted(deps[module]):
            if state.get(other) == "open":
                circles.append(" -> ".join([*stack[stack.index(other) :], other]))
            elif other not in state:
                visit(other, stack)
        stack.pop()
        state[module] = "done"

    for module in sorted(deps):
        if module not in state:
            visit(module, [])
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_the_longest_chain_of_imports_is_short():
    deps = imports()

    @functools.cache
    def chain(module: str) -> tuple[str, ...]:
        return (module, *max((chain(d) for d in deps[module]), key=len, default=()))

    longest = max((chain(m) for m in deps), key=len)
    assert len(longest) <= MAX_CHAIN, " -> ".join(longest)


def sources() -> list[Path]:
    """The package's own modules (not what it generates into its caches: the fused
    ticks numba compiles are written beside the kernels' cache)."""
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_no_function_is_longer_than_a_screen_and_a_half():
    long = []
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}")
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(long)


def test_no_module_is_longer_than_800_lines():
    long = [
        f"{path.relative_to(PACKAGE.parent)}: {n} lines"
        for path in sources()
        if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES
    ]
    assert not long, f"modules over {MAX_MODULE_LINES} lines:\n" + "\n".join(long)


def test_the_kernels_are_a_layer_of_their_own():
    """The compiled laws live in ``kernels/`` (none in ``core``) and import nothing of the
    package: they are its bottom floor."""
    assert not list((PACKAGE / "core").glob("*kernel*"))
    for module, deps in imports().items():
        if module.startswith("mhi_mujoco.kernels"):
            assert all(d.startswith("mhi_mujoco.kernels") for d in deps), (module, deps)


def test_the_layers_are_folders():
    top = sorted(p.name for p in PACKAGE.iterdir() if p.suffix == ".py")
    assert top == ["__init__.py", "__main__.py"]


@pytest.mark.slow
@pytest.mark.parametrize("args", [["--help"], ["list"], ["gain"], ["run", "--help"]])
def test_the_quick_commands_import_neither_numba_scipy_nor_rerun(args):
    probe = (
        "import sys, contextlib, io\n"
        "from mhi_mujoco.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        main({args!r})\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted(m for m in ('numba', 'scipy', 'rerun') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
