"""The study pages' numbers, read at build time from the files a command wrote.

A study page (``docs/studies/*.md``) types no measured number: it carries a token that
names a data file of ``docs/data/`` and a key in it, and this hook (mkdocs'
``on_page_markdown``) replaces the token with the value. The syntax::

    {{ table2:population.ratio:.2f }}     file docs/data/table2.json, key, format
    {{ room_tour:median.raw.error_mean_m*1000:.1f }}   a factor before the format
    {{ table2:stdout.paper_table2 }}      a string is put in as it is

- the file is ``docs/data/<name>.json``;
- the key is dotted; a segment that is an integer indexes a list (``ratios.0``);
- ``*<factor>`` multiplies a number (units: m to mm is ``*1000``);
- the format is a Python format specification (``.2f``, ``.3g``, ``.1%``, ``d``);
  without one a number is written with ``str`` and a string as it is;
- ``\\{{`` is a literal ``{{`` (to show the syntax on a page).

A token that does not resolve (no file, no key, a bad format, a number without a
format where one is needed) is an error that stops the build: a page never shows a
number its file does not hold. ``tests/test_docs_studies.py`` checks the same without
building the site.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

DATA_DIR = Path(__file__).resolve().parent.parent / "data"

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


def on_page_markdown(markdown: str, page: Any = None, config: Any = None, files: Any = None) -> str:
    """mkdocs hook: resolve the tokens of every page that has any."""
    if "{{" not in markdown:
        return markdown
    try:
        return substitute(markdown)
    except StudyNumberError as exc:
        where = getattr(getattr(page, "file", None), "src_uri", "a page")
        try:  # mkdocs prints a plugin's error in one line and stops the build
            from mkdocs.exceptions import PluginError
        except ImportError:  # pragma: no cover - called outside mkdocs
            raise StudyNumberError(f"{where}: {exc}") from None
        raise PluginError(f"{where}: {exc}") from None
