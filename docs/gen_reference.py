"""Generate the site's reference pages from the code (run by mkdocs-gen-files at build time).

- ``reference/scenario.md``: every key of a scenario file and of an experiment file, walked
  from the loader's configuration dataclasses (``Scenario``, ``ExperimentCfg``), with its
  type, default, unit (from the field name's suffix, or the docstring's ``[unit]``), range
  (from the checks declared beside the field, ``Annotated[..., Range(...)]``) and meaning
  (from the class's ``Attributes:`` docstring); a component table (``[estimator]``,
  ``[renderer]``, ``[platform.controller]``, ``[operator]``, ``[annoyance]``) adds one
  table per registered built-in component, from its ``Params``.
- ``reference/cli.md``: every subcommand and option of ``mhi-mujoco``, from the argparse
  parser.

``tests/test_docs.py`` imports this file to check that every key is listed.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # document this checkout's package
    sys.path.insert(0, str(ROOT))

# Field-name suffixes and their units, longest first (STYLE.md: the unit in the name).
UNITS = (
    ("_db_per_octave", "dB/octave"),
    ("_db", "dB"),
    ("_n_s_per_mm", "N·s/mm"),
    ("_n_s_per_m", "N·s/m"),
    ("_n_per_mm", "N/mm"),
    ("_n_per_m", "N/m"),
    ("_n_per_s", "N/s"),
    ("_rad_per_s2", "rad/s²"),
    ("_m_per_s2", "m/s²"),
    ("_rad_per_s", "rad/s"),
    ("_m_per_s", "m/s"),
    ("_rad_per_m", "rad/m"),
    ("_per_s", "1/s"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_mm", "mm"),
    ("_m", "m"),
    ("_s", "s"),
    ("_n", "N"),
    ("_j", "J"),
)


@dataclasses.dataclass(frozen=True)
class Key:
    """One documented key: its dotted name, type, default, unit, range and meaning."""

    key: str
    type: str
    default: str
    unit: str
    range: str
    meaning: str


def unit_of(name: str, meaning: str) -> str:
    """The unit a field's name (or, failing that, its docstring's ``[unit]``) gives."""
    for suffix, unit in UNITS:
        if name.endswith(suffix):
            return unit
    known = {unit for _, unit in UNITS} | {"1/s", "1"}
    found = [u for u in re.findall(r"\[([^\]]{1,12})\]", meaning) if u in known]
    return ", ".join(dict.fromkeys(found))


def attribute_docs(cls: type) -> dict[str, str]:
    """The ``Attributes:`` section of a Google-style class docstring, by field name."""
    lines = (cls.__doc__ or "").expandtabs().splitlines()
    out: dict[str, str] = {}
    inside, indent, names = False, None, []
    for line in lines:
        stripped = line.strip()
        if stripped == "Attributes:":
            inside, indent = True, None
            continue
        if not inside:
            continue
        if not stripped:
            continue
        depth = len(line) - len(line.lstrip())
        indent = depth if indent is None else indent
        if depth < indent:
            break
        entry = re.match(r"([A-Za-z_][\w, ]*?)\s*(\([^)]*\))?:\s+(.*)", stripped)
        if depth == indent and entry:
            names = [n.strip() for n in entry.group(1).split(",") if n.strip()]
            for n in names:
                out[n] = entry.group(3)
        elif names:
            for n in names:
                out[n] += " " + stripped
    return {k: re.sub(r"\s+", " ", v).strip() for k, v in out.items()}


def _range_of(cls: type, name: str, hint: Any) -> str:
    from mhi_mujoco.core.validation import (
        Choice,
        Finite,
        Name,
        NonNegative,
        OneLine,
        Positive,
        Range,
        field_checks,
    )

    parts = []
    for field, checks in field_checks(cls):
        if field != name:
            continue
        for c in checks:
            if isinstance(c, Range):
                parts.append(f"[{c.low:g}, {c.high:g}]")
            elif isinstance(c, Positive):
                parts.append("> 0")
            elif isinstance(c, NonNegative):
                parts.append("≥ 0")
            elif isinstance(c, Finite):
                parts.append("finite")
            elif isinstance(c, Choice):
                parts.append("one of " + ", ".join(f"`{v}`" for v in c.choices))
            elif isinstance(c, Name):
                parts.append("a name (letters, digits, `_`, `-`, `.`)")
            elif isinstance(c, OneLine):
                parts.append("one line")
    if not any(p.startswith("one of") for p in parts) and typing.get_origin(hint) is typing.Literal:
        parts.append("one of " + ", ".join(f"`{v}`" for v in typing.get_args(hint)))
    if any(p.startswith("[") for p in parts):  # the range says it
        parts = [p for p in parts if p not in ("> 0", "≥ 0", "finite")]
    return "; ".join(dict.fromkeys(parts))


def _default_of(field: dataclasses.Field) -> str:
    if field.default is not dataclasses.MISSING:
        value = field.default
    elif field.default_factory is not dataclasses.MISSING:
        value = field.default_factory()
    else:
        return "required"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if value is None:
        return "unset"
    if isinstance(value, float) and len(repr(value)) > 10:
        return f"{value:.6g}"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(str(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{}"
    return repr(value)


def _type_of(hint: Any) -> str:
    from mhi_mujoco.core.config import type_name

    if typing.get_origin(hint) is typing.Annotated:
        hint = typing.get_args(hint)[0]
    if typing.get_origin(hint) is typing.Literal:
        return "string"
    args = typing.get_args(hint)
    if type(None) in args:  # Optional
        inner = [a for a in args if a is not type(None)]
        return _type_of(inner[0]) + " (optional)" if len(inner) == 1 else str(hint)
    if typing.get_origin(hint) is tuple:
        return "list"
    name = type_name(hint)
    return {"a number": "number", "an integer": "integer", "a string": "string"}.get(
        name, "boolean" if name == "true or false" else name
    )


def _component_table(cls: type) -> bool:
    from mhi_mujoco.core.components import ComponentTable

    return isinstance(cls, type) and issubclass(cls, ComponentTable)


def walk(cls: type, prefix: str = "", skip: tuple[str, ...] = ()) -> Iterator[Key]:
    """Every key of configuration dataclass ``cls``, depth first, in field order."""
    hints = typing.get_type_hints(cls, include_extras=True)
    docs = attribute_docs(cls)
    for field in dataclasses.fields(cls):
        if not field.init or field.name in skip or field.name in ("source_dir", "source"):
            continue
        if field.name == "params" and _component_table(cls):
            yield from component_keys(cls, prefix)
            continue
        hint = hints[field.name]
        bare = typing.get_args(hint)[0] if typing.get_origin(hint) is typing.Annotated else hint
        if dataclasses.is_dataclass(bare):
            yield from walk(bare, f"{prefix}{field.name}.")
            continue
        args = typing.get_args(bare)
        if typing.get_origin(bare) is tuple and args and dataclasses.is_dataclass(args[0]):
            # an array of tables: [[tour.leg]]
            yield from walk(args[0], f"{prefix}{field.name}[].")
            continue
        meaning = docs.get(field.name, "")
        yield Key(
            key=f"{prefix}{field.name}",
            type=_type_of(hint),
            default=_default_of(field),
            unit=unit_of(field.name, meaning),
            range=_range_of(cls, field.name, hint),
            meaning=meaning,
        )


def component_keys(cls: type, prefix: str) -> Iterator[Key]:
    """The keys of every registered built-in component's ``Params`` in table ``cls``."""
    from mhi_mujoco.core.components import params_type_of

    registry = cls.registry
    for name in registry.builtin():
        params = params_type_of(registry.get(name))
        if params is not None:
            yield from walk(params, f"{prefix}{name}.")


def scenario_keys() -> list[Key]:
    """Every key of a scenario file (component tables of the built-ins included)."""
    from mhi_mujoco.loop.scenario import Scenario

    return list(walk(Scenario))


def experiment_keys() -> list[Key]:
    """Every key of an experiment file but its ``[scenario]`` table (a scenario's keys)."""
    from mhi_mujoco.studies.experiment.protocol import ExperimentCfg

    return list(walk(ExperimentCfg, skip=("scenario",)))


def _cell(text: str) -> str:
    """Docstring text as a Markdown table cell (reST literals and roles as code)."""
    text = re.sub(r":(?:mod|func|class|meth|attr|data):`~?([^`]+)`", r"`\1`", text)
    return text.replace("``", "`").replace("|", "\\|").replace("\n", " ")


def _table(keys: list[Key]) -> list[str]:
    rows = ["| key | type | default | unit | range | meaning |", "|---|---|---|---|---|---|"]
    for k in keys:
        rows.append(
            "| " + " | ".join([f"`{k.key}`", k.type, f"`{_cell(k.default)}`", k.unit,
                               _cell(k.range), _cell(k.meaning)]) + " |"
        )  # fmt: skip
    return rows


def _sections(keys: list[Key]) -> dict[str, list[Key]]:
    """Keys grouped by their table (the dotted prefix before the last name)."""
    groups: dict[str, list[Key]] = {}
    for k in keys:
        table = k.key.rpartition(".")[0]
        groups.setdefault(table, []).append(k)
    return groups


def scenario_reference() -> str:
    """The Markdown of ``reference/scenario.md``."""
    out = [
        "# Scenario and experiment keys",
        "",
        "Generated from the configuration dataclasses when the site is built: every key a",
        "scenario file takes, with its type, default, unit and the range the loader checks.",
        "Every key is optional. `--set dotted.key=value` overrides any of them (values are",
        "TOML; bare words are strings); an unknown key, a wrong type or a value out of range",
        "is a one-line error naming the key. A component table (`[estimator.<name>]`,",
        "`[renderer.<name>]`, `[platform.controller.<name>]`, `[operator.<name>]`,",
        "`[annoyance.<name>]`) holds the parameters of one registered component; the",
        "built-ins' are listed here, a plug-in's come from its own `Params`.",
        "",
        "A top-level `kind` key may name the file's kind (`scenario`, `experiment`, `sweep`,",
        "`sensitivity`, `prior`, `coverage`); without it the kind is recognised from the",
        "file's tables, and a command refuses a file of another kind, naming the one that",
        "takes it. Keys with `[]` are those of an array of tables (`[[tour.leg]]`).",
        "",
        "## Scenario files",
        "",
    ]
    out += _section_tables(scenario_keys())
    out += [
        "## Experiment files",
        "",
        "An experiment file (`mhi-mujoco experiment`) has these tables and a `[scenario]`",
        "table that takes every scenario key above.",
        "",
    ]
    out += _section_tables(experiment_keys())
    return "\n".join(out)


def _section_tables(keys) -> list[str]:
    """A heading and a table per section (TOML table) of ``keys``."""
    out: list[str] = []
    for table, section in _sections(keys).items():
        out += [f"### `[{table}]`" if table else "### Top level", "", *_table(section), ""]
    return out


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _help_of(parser: argparse.ArgumentParser, name: str) -> str:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                if choice.dest == name:
                    return choice.help or ""
    return ""


def _option_rows(parser: argparse.ArgumentParser) -> list[str]:
    rows = ["| argument | default | meaning |", "|---|---|---|"]
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        name = ", ".join(f"`{s}`" for s in a.option_strings) or f"`{a.metavar or a.dest}`"
        if a.option_strings and a.nargs != 0:
            name += f" `{a.metavar or a.dest.upper()}`"
        if a.choices and a.option_strings:
            name += " (" + ", ".join(f"`{c}`" for c in a.choices) + ")"
        hidden = a.default is None or a.default is False or a.default == []
        default = "" if hidden or not a.option_strings else f"`{a.default}`"
        text = (a.help or "").replace("%(prog)s", "mhi-mujoco") % {"default": a.default}
        rows.append(f"| {name} | {default} | {_cell(text)} |")
    return rows


def cli_reference() -> str:
    """The Markdown of ``reference/cli.md``."""
    from mhi_mujoco.cli.parser import build_parser

    parser = build_parser()
    out = [
        "# Command line",
        "",
        "Generated from the argparse parser when the site is built. `mhi-mujoco --help` and",
        "`mhi-mujoco COMMAND --help` print the same. A user's mistake ends in one line on",
        "stderr and exit status 1, with nothing written; 3 means done and written, with some",
        "trials failed (listed); 130 interrupted.",
        "",
        "| option | meaning |",
        "|---|---|",
        "| `--version` | print the version and exit |",
        "",
    ]
    for name, sub in _subcommands(parser).items():
        usage = " ".join(sub.format_usage().split())
        usage = usage.removeprefix("usage: ")
        out += [f"## `{name}`", "", _help_of(parser, name), "", "```text", usage, "```", ""]
        out += [*_option_rows(sub), ""]
    return "\n".join(out)


def _name(text: str) -> str:
    """A name as inline code that wraps only where the text around it does: the theme lets
    inline code break anywhere, which in a narrow table column splits a name mid-word
    (``attr_list`` gives the code element its style)."""
    return f'`{text}`{{: style="white-space: nowrap" }}'


def _chosen_by(kind) -> str:
    """The scenario key naming a component of ``kind`` and its parameters' table, from the
    kind's declaration (``renderer.name`` and ``[renderer.<name>]``); "-" for a kind that
    is not a scenario's component."""
    declared = kind.declaration()
    if declared is None:
        return "-"
    table = _name(f"[{declared.prefix}<name>]")
    return f"{_name(declared.prefix + declared.selector)} ({table})"


def components_reference() -> str:
    """The Markdown of ``reference/components.md``: every component kind of
    ``mhi_mujoco.plugins.KINDS``, its entry-point group, contract and built-ins."""
    from mhi_mujoco import plugins
    from mhi_mujoco.core.components import params_type_of

    out = [
        "# Components",
        "",
        "Generated from `mhi_mujoco.plugins.KINDS` when the site is built: every kind of",
        "component, the entry-point group an installed package joins it through, the",
        "contract it implements (importable from `mhi_mujoco.plugins`), the scenario key",
        "that chooses one and the table of its parameters (from the kind's declaration),",
        "and its built-ins, registered as a plug-in is. `mhi-mujoco list` prints the same",
        "with the installed plug-ins; [Write a plug-in](../guides/plugins.md) shows one of",
        "each.",
        "",
        "| kind | entry-point group | contract | chosen by (its parameters) | built-ins |",
        "|---|---|---|---|---|",
    ]
    for kind in plugins.KINDS.values():
        registry = kind.load()
        groups = ", ".join(_name(g) for g in (registry.group, *registry.legacy_groups))
        names = ", ".join(_name(n) for n in registry.builtin()) or "(kinds of file)"
        contract = _name(f"plugins.{kind.contract}")
        out.append(f"| {kind.name} | {groups} | {contract} | {_chosen_by(kind)} | {names} |")
    out += ["", "## Built-ins with parameters", ""]
    for kind in plugins.KINDS.values():
        registry = kind.load()
        for name in registry.builtin():
            params = params_type_of(registry.get(name))
            if params is None:
                continue
            fields = ", ".join(_name(f.name) for f in dataclasses.fields(params))
            out.append(f"- {kind.name} {_name(name)}: {fields}")
    return "\n".join(out)


def main() -> None:
    import mkdocs_gen_files

    for path, text in (
        ("reference/scenario.md", scenario_reference()),
        ("reference/cli.md", cli_reference()),
        ("reference/components.md", components_reference()),
    ):
        with mkdocs_gen_files.open(path, "w") as f:
            f.write(text + "\n")
        mkdocs_gen_files.set_edit_path(path, "docs/gen_reference.py")


if __name__ in ("__main__", "<run_path>"):
    main()
