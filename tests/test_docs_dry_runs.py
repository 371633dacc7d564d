"""The pages' dry runs work when a reader runs a page's commands in order: a dry run
refuses an ``--out`` that already holds results, as the run would, so none may name the
folder an earlier command of its page writes (unless it passes ``--force``)."""

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES = ROOT / "docs" / "templates"
PAGES = sorted(
    [ROOT / "README.md", *(p for p in (ROOT / "docs").rglob("*.md") if TEMPLATES not in p.parents)]
)
FENCE = re.compile(r"^```(?:sh|bash|console|shell)\s*\n(.*?)^```", re.MULTILINE | re.DOTALL)


def commands(page: Path) -> list[list[str]]:
    """The page's ``mhi-mujoco`` commands, in order, as their words."""
    found = []
    for block in FENCE.findall(page.read_text(encoding="utf-8")):
        for line in block.splitlines():
            words = shlex.split(line.removeprefix("$ "), comments=True)
            if words[:1] == ["mhi-mujoco"]:
                found.append(words)
    return found


def option(words: list[str], name: str) -> str | None:
    return words[words.index(name) + 1] if name in words[:-1] else None


def refused_dry_runs(page: Path) -> list[str]:
    """The page's dry runs (without ``--force``) into a folder an earlier command of the
    page writes, each with that command."""
    written: dict[str, str] = {}
    refused = []
    for words in commands(page):
        out = option(words, "--out")
        if out is None:
            continue
        if "--dry-run" not in words:
            written.setdefault(out, shlex.join(words))
        elif "--force" not in words and out in written:
            refused.append(f"{shlex.join(words)}: {out} holds what {written[out]!r} wrote")
    return refused


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_dry_run_names_a_folder_an_earlier_command_of_its_page_filled(page):
    assert refused_dry_runs(page) == []


def test_a_dry_run_into_a_folder_an_earlier_command_filled_is_found(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "```sh\nmhi-mujoco run wall_slide --out out/a   # run it\n```\n\n"
        "```sh\nmhi-mujoco run wall_slide --out out/a --dry-run\n"
        "mhi-mujoco run wall_slide --out out/a --dry-run --force\n"
        "mhi-mujoco run wall_slide --out out/b --dry-run\n```\n"
    )
    (refused,) = refused_dry_runs(page)
    assert refused.startswith("mhi-mujoco run wall_slide --out out/a --dry-run: out/a holds")
