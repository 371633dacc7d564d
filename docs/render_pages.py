"""The study pages, rendered from their templates with the numbers of the data files.

    python docs/render_pages.py            # rewrite docs/studies/*.md
    python docs/render_pages.py --check    # rewrite nothing; exit 1 naming each stale page

A study page (``docs/studies/<page>.md``) types no measured number and is edited by no
one: it is generated from its template (``docs/templates/studies/<page>.md``), whose
tokens name a data file of ``docs/data/`` and a key in it. This script replaces each
token with the value and writes the page, headed by a comment that says where it comes
from; the committed page is what the site builds and what a repository host shows. The
syntax::

    {{ table2:population.ratio:.2f }}     file docs/data/table2.json, key, format
    {{ room_tour:median.raw.error_mean_m*1000:.1f }}   a factor before the format
    {{ table2:stdout.paper_table2 }}      a string is put in as it is

- the file is ``docs/data/<name>.json``;
- the key is dotted; a segment that is an integer indexes a list (``ratios.0``);
- ``*<factor>`` multiplies a number (units: m to mm is ``*1000``);
- the format is a Python format specification (``.2f``, ``.3g``, ``.1%``, ``d``);
  without one a number is written with ``str`` and a string as it is;
- ``\\{{`` is a literal ``{{`` (a page that shows the syntax had better write it with
  HTML entities, ``&#123;&#123;``, so that no rendered page holds a ``{{``).

A token that does not resolve (no file, no key, a bad format, a number without a
format where one is needed) is an error that writes no page: a page never shows a
number its file does not hold. ``docs/regenerate.py`` reruns this after it rewrites a
data file; ``tests/test_docs_studies.py`` checks that every token resolves and that
every committed page is its template rendered from the current data files.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = ROOT / "docs" / "data"
TEMPLATE_DIR = ROOT / "docs" / "templates" / "studies"
PAGE_DIR = ROOT / "docs" / "studies"
COMMAND = "python docs/render_pages.py"

# {{ name:key[*factor][:format] }}; the format may hold ':' only in no case we use.
TOKEN = re.compile(
    r"(?<!\\)\{\{\s*(?P<file>[a-z0-9_]+):(?P<key>[A-Za-z0-9_.\-]+)"
    r"(?:\*(?P<factor>[0-9.eE+\-]+))?"
    r"(?::(?P<format>[^}\s]*))?\s*\}\}"
)


class StudyNumberError(ValueError):
    """A token of a study page that its data file cannot answer."""


def load(name: str, data_dir: Path = DATA_DIR, _cache: dict | None = None) -> Any:
    """The data file ``<data_dir>/<name>.json``, parsed."""
    path = data_dir / f"{name}.json"
    if _cache is not None and path in _cache:
        return _cache[path]
    if not path.is_file():
        available = sorted(p.stem for p in data_dir.glob("*.json"))
        raise StudyNumberError(
            f"no data file {name!r} (docs/data/{name}.json); available: {available}"
        )
    data = json.loads(path.read_text(encoding="utf-8"))
    if _cache is not None:
        _cache[path] = data
    return data


def lookup(data: Any, key: str, name: str = "?") -> Any:
    """The value at a dotted key; an integer segment indexes a list."""
    node = data
    for i, part in enumerate(key.split(".")):
        where = ".".join(key.split(".")[:i]) or "<top>"
        if isinstance(node, dict):
            if part not in node:
                raise StudyNumberError(
                    f"{name}: no key {part!r} under {where}; available: {sorted(node)[:40]}"
                )
            node = node[part]
        elif isinstance(node, list):
            if not re.fullmatch(r"-?\d+", part) or not -len(node) <= int(part) < len(node):
                raise StudyNumberError(
                    f"{name}: {where} is a list of {len(node)}; {part!r} is no index"
                )
            node = node[int(part)]
        else:
            raise StudyNumberError(f"{name}: {where} is a {type(node).__name__}, not a table")
    return node


def render(match: re.Match, data_dir: Path = DATA_DIR, cache: dict | None = None) -> str:
    """The text a token stands for."""
    name, key = match["file"], match["key"]
    value = lookup(load(name, data_dir, cache), key, name)
    token = match[0]
    if match["factor"] is not None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise StudyNumberError(f"{token}: a factor needs a number, {key} is {value!r}")
        value = value * float(match["factor"])
    fmt = match["format"]
    if isinstance(value, str):
        return value if not fmt else format(value, fmt)
    if value is None or isinstance(value, dict | list):
        raise StudyNumberError(f"{token}: {key} is {value!r}, not a number or a string")
    if isinstance(value, float) and not fmt:
        raise StudyNumberError(f"{token}: {key} is a float; give a format (e.g. :.2f)")
    try:
        return format(value, fmt or "")
    except (ValueError, TypeError) as exc:
        raise StudyNumberError(
            f"{token}: format {fmt!r} does not apply to {value!r} ({exc})"
        ) from None


def substitute(markdown: str, data_dir: Path = DATA_DIR) -> str:
    """``markdown`` with every token replaced by its value."""
    cache: dict = {}
    return TOKEN.sub(lambda m: render(m, data_dir, cache), markdown).replace("\\{{", "{{")


# --- the pages ------------------------------------------------------------------------


def header(name: str) -> str:
    """The comment that opens the page generated from template ``name``."""
    return (
        f"<!-- Generated from docs/templates/studies/{name} and the numbers of docs/data/*.json\n"
        f"by `{COMMAND}`: do not edit this page by hand; edit its template and rerun\n"
        "the command. -->\n\n"
    )


def render_page(template: Path, data_dir: Path = DATA_DIR) -> str:
    """The page that ``template`` renders to from the data files of ``data_dir``."""
    try:
        body = substitute(template.read_text(encoding="utf-8"), data_dir)
    except StudyNumberError as exc:
        raise StudyNumberError(f"{template.name}: {exc}") from None
    return header(template.name) + body


@dataclass(frozen=True)
class Page:
    """A study page as its template renders it, and where it is committed."""

    template: Path
    path: Path
    text: str

    @property
    def stale(self) -> bool:
        """Whether the committed page differs from its rendering, byte for byte."""
        return not self.path.is_file() or self.path.read_bytes() != self.text.encode("utf-8")


def render_all(
    template_dir: Path = TEMPLATE_DIR, page_dir: Path = PAGE_DIR, data_dir: Path = DATA_DIR
) -> list[Page]:
    """Every template rendered (all of them before any is written: one bad token, none)."""
    templates = sorted(template_dir.glob("*.md"))
    if not templates:
        raise StudyNumberError(f"no templates in {template_dir}")
    return [Page(t, page_dir / t.name, render_page(t, data_dir)) for t in templates]


def orphans(page_dir: Path = PAGE_DIR, template_dir: Path = TEMPLATE_DIR) -> list[Path]:
    """The pages of ``page_dir`` that no template generates."""
    return sorted(p for p in page_dir.glob("*.md") if not (template_dir / p.name).is_file())


def write(pages: list[Page]) -> list[Path]:
    """Write the pages that are stale; the paths written."""
    written = []
    for page in pages:
        if page.stale:
            page.path.parent.mkdir(parents=True, exist_ok=True)
            page.path.write_bytes(page.text.encode("utf-8"))
            written.append(page.path)
    return written


def _shown(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if a page is stale"
    )
    args = parser.parse_args(argv)
    try:
        pages = render_all()
    except StudyNumberError as exc:
        print(f"render_pages: {exc}", file=sys.stderr)
        return 1
    for path in orphans():
        print(f"render_pages: {_shown(path)} has no template in {_shown(TEMPLATE_DIR)}")
    if args.check:
        for page in pages:
            if page.stale:
                print(f"render_pages: {_shown(page.path)} is stale; run `{COMMAND}`")
        return int(any(p.stale for p in pages) or bool(orphans()))
    for path in write(pages):
        print(f"wrote {_shown(path)}")
    return int(bool(orphans()))


if __name__ == "__main__":
    sys.exit(main())
