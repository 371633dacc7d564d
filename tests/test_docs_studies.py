"""The study pages against their data files: every number a page shows is read from a file
a command wrote (``docs/data/*.json``, by ``docs/regenerate.py``), through the tokens of
its template (``docs/templates/studies/``) that ``docs/render_pages.py`` resolves.

- every token of every template resolves (its file, its key, its format);
- every committed page is its template rendered from the current data files, byte for
  byte, and holds no token;
- no template types a decimal number outside a token, but for the paper's published
  numbers (``docs/data/paper.json``) and the inputs that the bundled scenario and sweep
  files set;
- every data file names the commands that wrote it, and the version;
- the quick commands (the gain, one seed of the room tour) are rerun and give the
  numbers of their data file (the project is deterministic: same seed, same numbers).
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STUDIES = ROOT / "docs" / "studies"
TEMPLATES = ROOT / "docs" / "templates" / "studies"
DATA = ROOT / "docs" / "data"
PAGES = sorted(STUDIES.glob("*.md"))
TEMPLATE_FILES = sorted(TEMPLATES.glob("*.md"))
DATA_FILES = sorted(DATA.glob("*.json"))


def _renderer():
    spec = importlib.util.spec_from_file_location("render_pages", ROOT / "docs/render_pages.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


renderer = _renderer()


# Decimals a page may type besides its tokens: the paper's published numbers
# (docs/data/paper.json, with their source) and the inputs that the bundled scenario and
# sweep files set (a grid's stiffnesses, a friction, a speed: not measurements), in their
# units or scaled by 1000 either way (m and mm, s and ms, N/m and N/mm).
def _numbers(node) -> list[float]:
    if isinstance(node, bool):
        return []
    if isinstance(node, int | float):
        return [float(node)]
    if isinstance(node, dict):
        return [x for v in node.values() for x in _numbers(v)]
    if isinstance(node, list):
        return [x for v in node for x in _numbers(v)]
    return []


def _allowed() -> list[float]:
    inputs = []
    for path in sorted((ROOT / "scenarios").rglob("*.toml")):
        inputs += _numbers(tomllib.loads(path.read_text(encoding="utf-8")))
    paper = _numbers(
        {
            k: v
            for k, v in json.loads((DATA / "paper.json").read_text()).items()
            if k != "_provenance"
        }
    )
    return sorted({x * f for x in inputs for f in (1.0, 1e3, 1e-3)} | set(paper))


ALLOWED = _allowed()


def _is_allowed(text: str) -> bool:
    value = float(text)
    return any(math.isclose(value, a, rel_tol=1e-9, abs_tol=1e-12) for a in ALLOWED)


# A decimal: digits, a point, digits; or a power of ten written 10⁻ⁿ.
DECIMAL = re.compile(r"(?<![\w.])\d+\.\d+(?![\w.]*\d)|\d·10[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"\]\([^)]*\)")


def _prose(text: str) -> str:
    """A template without its tokens, code blocks, inline code and link targets."""
    text = renderer.TOKEN.sub(" ", text)
    return LINK.sub("]", CODE.sub(" ", FENCE.sub(" ", text)))


def test_there_are_study_pages_and_data_files():
    assert {p.stem for p in PAGES} >= {
        "index",
        "table2",
        "stability",
        "environments",
        "performance",
        "reliability",
    }
    assert DATA_FILES, "docs/data holds no data file"


def test_every_page_has_its_template_and_every_template_its_page():
    pages, templates = {p.name for p in PAGES}, {t.name for t in TEMPLATE_FILES}
    assert pages == templates, (
        f"pages without a template in docs/templates/studies: {sorted(pages - templates)}; "
        f"templates without a page (run `{renderer.COMMAND}`): {sorted(templates - pages)}"
    )


@pytest.mark.parametrize("template", TEMPLATE_FILES, ids=lambda p: p.name)
def test_every_token_resolves_to_its_data_file(template):
    text = template.read_text(encoding="utf-8")
    tokens = list(renderer.TOKEN.finditer(text))
    cache: dict = {}
    for match in tokens:
        renderer.render(match, DATA, cache)  # raises StudyNumberError when it cannot resolve
    # a "{{" that is no well-formed token is a typo, which would print as it is
    malformed = len(re.findall(r"(?<!\\)\{\{", text)) != len(tokens)
    assert not malformed, f"{template.name}: a malformed token"


def _first_difference(a: str, b: str) -> int:
    """The first line (from 1) on which two texts differ."""
    lines_a, lines_b = a.splitlines(keepends=True), b.splitlines(keepends=True)
    pairs = enumerate(zip(lines_a, lines_b, strict=False), 1)
    return next((n for n, (x, y) in pairs if x != y), min(len(lines_a), len(lines_b)) + 1)


@pytest.mark.parametrize("template", TEMPLATE_FILES, ids=lambda p: p.name)
def test_each_committed_page_is_its_template_rendered(template):
    page = STUDIES / template.name
    rendered = renderer.render_page(template, DATA)
    committed = page.read_bytes() if page.is_file() else b""
    same = committed == rendered.encode("utf-8")
    line = _first_difference(rendered, committed.decode("utf-8", "replace"))
    assert same, (
        f"docs/studies/{template.name} is not docs/templates/studies/{template.name} "
        f"rendered from the current docs/data files (stale or edited by hand; first "
        f"difference on line {line}); regenerate it with `{renderer.COMMAND}`"
    )


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_no_study_page_holds_a_token(page):
    text = page.read_text(encoding="utf-8")
    lines = [n for n, line in enumerate(text.splitlines(), 1) if "{{" in line]
    assert not lines, f"{page.name} holds '{{{{' on lines {lines}; its template must not"
    assert text.startswith("<!-- Generated from "), f"{page.name}: no generated-page comment"


def test_a_page_is_rendered_with_its_comment_and_checked_for_staleness(tmp_path):
    data, templates, pages = tmp_path / "data", tmp_path / "templates", tmp_path / "pages"
    for folder in (data, templates, pages):
        folder.mkdir()
    (data / "x.json").write_text(json.dumps({"a": 1.25}))
    (templates / "p.md").write_text("# P\n\nK is {{ x:a:.1f }}; <code>&#123;&#123;</code>\n")
    (pages / "orphan.md").write_text("# O\n")
    rendered = renderer.render_all(templates, pages, data)
    assert [p.path for p in rendered] == [pages / "p.md"] and rendered[0].stale
    text = rendered[0].text
    assert text.startswith("<!-- Generated from docs/templates/studies/p.md and ")
    assert "by `python docs/render_pages.py`: do not edit" in text.split("-->")[0]
    assert text.endswith("# P\n\nK is 1.2; <code>&#123;&#123;</code>\n")
    assert renderer.write(rendered) == [pages / "p.md"] and not rendered[0].stale
    assert renderer.write(rendered) == []  # nothing stale, nothing written
    (pages / "p.md").write_text(text.replace("1.2", "1.3"))  # edited by hand
    assert rendered[0].stale
    assert renderer.orphans(pages, templates) == [pages / "orphan.md"]
    (templates / "q.md").write_text("{{ x:b:.1f }}")
    with pytest.raises(renderer.StudyNumberError, match=r"q\.md: .*no key 'b'"):
        renderer.render_all(templates, pages, data)


def test_a_token_that_does_not_resolve_fails(tmp_path):
    (tmp_path / "x.json").write_text(json.dumps({"a": {"b": 1.25, "s": "txt", "l": [1, 2]}}))
    good = renderer.TOKEN.search("{{ x:a.b*2:.1f }} ")
    assert renderer.render(good, tmp_path) == "2.5"
    assert renderer.render(renderer.TOKEN.search("{{ x:a.l.1 }}"), tmp_path) == "2"
    for bad, message in (
        ("{{ y:a.b:.2f }}", "no data file"),
        ("{{ x:a.c:.2f }}", "no key 'c'"),
        ("{{ x:a.b:.2q }}", "format"),
        ("{{ x:a.b }}", "give a format"),  # a float needs its format
        ("{{ x:a.l.5 }}", "no index"),
        ("{{ x:a.s*2 }}", "factor needs a number"),
    ):
        with pytest.raises(renderer.StudyNumberError, match=message):
            renderer.render(renderer.TOKEN.search(bad), tmp_path)


@pytest.mark.parametrize("template", TEMPLATE_FILES, ids=lambda p: p.name)
def test_no_measured_decimal_outside_a_token(template):
    prose = _prose(template.read_text(encoding="utf-8"))
    typed = sorted({m[0] for m in DECIMAL.finditer(prose) if "·" in m[0] or not _is_allowed(m[0])})
    assert not typed, f"{template.name} types numbers that no data file holds: {typed}"


def test_the_decimal_check_catches_a_typed_number():
    assert DECIMAL.search(_prose("the ratio is 1.74 here")), "a typed number must be caught"
    assert not _is_allowed("1.74") and not _is_allowed("2.26"), "measured values are no inputs"
    assert _is_allowed("0.525") and _is_allowed("0.04"), "the paper's and an input's are"
    assert not DECIMAL.search(_prose("it is {{ table2:ratio:.2f }} and `--set a=0.8`"))
    assert DECIMAL.search(_prose("agree to 4·10⁻¹⁰"))
    assert not DECIMAL.search(_prose("the figure ![a](../fig_1.25.png)")), "a link is no number"
    # version-like and dotted names are not numbers
    assert not DECIMAL.search(_prose("mkdocs 1.6.1 and mhi_mujoco.core"))


@pytest.mark.parametrize("path", DATA_FILES, ids=lambda p: p.name)
def test_each_data_file_names_the_command_that_wrote_it(path):
    data = json.loads(path.read_text(encoding="utf-8"))
    provenance = data["_provenance"]
    if path.stem == "paper":  # the paper's numbers: its source instead of a command
        assert "Table 2" in provenance["source"]
        return
    commands = provenance["commands"]
    assert commands and all(isinstance(c, str) and c.strip() for c in commands)
    assert all(c.startswith("mhi-mujoco ") for c in commands), commands
    assert provenance["version"]["mhi_mujoco"]
    assert re.fullmatch(r"[0-9a-f]{40}", provenance["commit"])


def _mhi(*args: str) -> str:
    done = subprocess.run(
        [sys.executable, "-m", "mhi_mujoco", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def _data(name: str) -> dict:
    path = DATA / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"no docs/data/{name}.json")
    return json.loads(path.read_text(encoding="utf-8"))


def test_the_gain_rerun_matches_its_data_file():
    data = _data("table2")
    assert _mhi("gain").strip() == data["stdout"]["gain"]
    assert float(_mhi("gain")) == data["gain"]["K"]


@pytest.mark.slow
def test_a_room_tour_seed_rerun_matches_its_data_file(room_tour_run):
    data = _data("environments")
    command = next(
        c for c in data["_provenance"]["commands"] if "room_tour" in c and "--seed 0" in c
    )
    # The session's run (tests/conftest.py) is that command, into another folder.
    assert command.split("--out")[0].split() == [
        "mhi-mujoco", "run", "room_tour", "--estimator", "raw,smoother,fusion", "--seed", "0",
    ]  # fmt: skip
    summary = json.loads((room_tour_run / "summary.json").read_text())
    room = data["room_tour"]
    checked = 0
    for trial in summary["trials"]:
        tour = trial.get("tour", {})
        for key in ("estimate_error_mean_m", "force_error_rms_n", "distance_walked_m"):
            if key in tour and trial["estimator"] in room:
                # deterministic: the same seed gives the same numbers (to the float's last bit
                # but for the JSON round trip)
                assert tour[key] == pytest.approx(
                    room[trial["estimator"]][key]["seeds"][0], rel=1e-12
                )
                checked += 1
    assert checked >= 6


# The page each data file's numbers appear on.
PAGE_OF = {
    "table2": "table2",
    "stability": "stability",
    "environments": "environments",
    "performance": "performance",
}


@pytest.mark.parametrize("name", sorted(PAGE_OF))
def test_each_page_shows_the_commands_behind_its_numbers(name):
    data = _data(name)
    page = (STUDIES / f"{PAGE_OF[name]}.md").read_text(encoding="utf-8")
    for command in data["_provenance"]["commands"]:
        # the command as a reader types it: without the scratch folder and the seed
        shown = re.sub(r"\s--(out|json|seed)\s+\S+", "", command)
        assert shown in page, f"{PAGE_OF[name]}.md does not show {shown!r}"
