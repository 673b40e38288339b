"""The mission-file reference (``docs/missions.md``), generated from the typed sections.

Every table of a mission file is a frozen dataclass (:class:`uav_jsbsim.mission.Mission`
and the sections it holds). This module walks them and writes one Markdown page:
each section with its docstring, each key with its type, default, unit (read from
the name's suffix, ``_m_s`` = m/s), description (its ``#:`` comment or the class's
``Attributes`` entry) and the rules its validator enforces. The rules are not
copied by hand: each numeric key is set, on a valid section taken from a shipped
mission, to a few out-of-range probes, and the validator's own message is
quoted. So the page changes when the code does, and ``tests/test_docs.py`` fails
until it is regenerated::

    python -m uav_jsbsim.mission_reference > docs/missions.md
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import re
import sys
import textwrap
import types
import typing
from collections.abc import Iterator
from typing import Any, Literal, get_args, get_origin, get_type_hints

__all__ = ["Section", "main", "reference_text", "sections"]

#: unit of a key, read from the end of its name (longest match wins)
UNITS = {
    "_m": "m",
    "_s": "s",
    "_m_s": "m/s",
    "_rad": "rad",
    "_rad_s": "rad/s",
    "_rad_s2": "rad/s²",
    "_deg": "deg",
    "_deg_s": "deg/s",
    "_K": "K",
    "_kg": "kg",
    "_1_s": "1/s",
    "_1_m": "1/m",
    "_1_s2": "1/s²",
    "_rad_m": "rad/m",
    "_rad_m_s": "rad/(m s)",
    "_rad_s_m": "rad/(s m)",
    "_s_m": "s/m",
    "_m_s2": "m/s²",
    "_pct": "%",
}
#: out-of-range values a numeric key is set to, to quote the validator's refusal
FLOAT_PROBES = (-1e300, 0.0, 1e300)
INT_PROBES = (-(10**12), 0, 10**12)
_STR_PROBE = "?not-a-choice?"


@dataclasses.dataclass(frozen=True)
class Section:
    """One table of the mission file: its TOML path, its dataclass, and whether it is an array."""

    path: str
    cls: type
    array: bool = False
    #: other paths documented by the same table (several [reference.*] signals share one)
    aliases: tuple[str, ...] = ()

    @property
    def header(self) -> str:
        return self.table_name(self.path) if self.path else "Top level"

    def table_name(self, path: str) -> str:
        return f"`[[{path}]]`" if self.array else f"`[{path}]`"


# --- the walk over the typed sections ---------------------------------------------------------------


def _strip_optional(tp: Any) -> Any:
    if get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return tp


def _table_type(tp: Any) -> tuple[type | None, bool]:
    """The dataclass a field holds (one table, or an array of tables), else (None, False)."""
    tp = _strip_optional(tp)
    if dataclasses.is_dataclass(tp):
        return tp, False
    if get_origin(tp) is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis and dataclasses.is_dataclass(args[0]):
            return args[0], True
    return None, False


def sections(root: type | None = None) -> list[Section]:
    """Every table reachable from ``root`` (default :class:`~uav_jsbsim.mission.Mission`), in field order.

    A dataclass met a second time (the six ``[reference.*]`` signals) is listed once, with aliases.
    """
    if root is None:
        from uav_jsbsim.mission import Mission

        root = Mission
    found: list[Section] = []
    index: dict[type, int] = {}

    def visit(cls: type, path: str, array: bool) -> None:
        if cls in index:
            i = index[cls]
            old = found[i].path
            if path.count(".") < old.count(".") and not array:
                # a table met first nested (members.sensors) is named, and placed, by its own path
                moved = [s for s in found if s.path == old or s.path.startswith(f"{old}.")]
                found[:] = [s for s in found if s not in moved]
                for s in moved:
                    new = path + s.path[len(old) :]
                    found.append(dataclasses.replace(s, path=new, aliases=(*s.aliases, s.path)))
                index.clear()
                index.update({s.cls: j for j, s in enumerate(found)})
                return
            found[i] = dataclasses.replace(found[i], aliases=(*found[i].aliases, path))
            return
        index[cls] = len(found)
        found.append(Section(path, cls, array))
        hints = get_type_hints(cls)
        for f in dataclasses.fields(cls):
            sub, sub_array = _table_type(hints[f.name])
            if sub is not None:
                visit(sub, f"{path}.{f.name}" if path else f.name, sub_array)

    visit(root, "", False)
    return found


# --- what a field says about itself -----------------------------------------------------------------


def _rst_to_md(text: str) -> str:
    """Sphinx roles and double backticks as Markdown code."""
    text = re.sub(r":(?:class|data|func|meth|mod|attr):`~?([^`]+)`", lambda m: f"`{m.group(1)}`", text)
    text = re.sub(r"`~[\w.]+\.(\w+)`", r"`\1`", text)
    return text.replace("``", "`")


def _comment_docs(cls: type) -> dict[str, str]:
    """``#:`` comments above the fields of ``cls`` (Sphinx's attribute-comment convention)."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):  # pragma: no cover - a class without source (built in C)
        return {}
    lines = source.splitlines()
    node = ast.parse(source).body[0]
    docs: dict[str, str] = {}
    for stmt in getattr(node, "body", []):
        if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
            above: list[str] = []
            k = stmt.lineno - 2
            while k >= 0 and lines[k].strip().startswith("#:"):
                above.insert(0, lines[k].strip()[2:].strip())
                k -= 1
            if above:
                docs[stmt.target.id] = " ".join(above)
    return docs


_ATTR_HEADER = re.compile(r"^(?:Attributes|Parameters)\b.*$")
_ATTR_ENTRY = re.compile(r"^(\w+(?:\s*,\s*\w+)*)\s+:\s*(.*)$")


def _split_docstring(cls: type) -> tuple[str, dict[str, str]]:
    """The class docstring without its ``Attributes``/``Parameters`` blocks, and their entries by name."""
    doc = inspect.cleandoc(cls.__dict__.get("__doc__") or "")
    lines = doc.splitlines()
    entries: dict[str, str] = {}
    kept: list[str] = []
    i = 0
    while i < len(lines):
        if _ATTR_HEADER.match(lines[i]) and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}:
            i += 2
            names: list[str] = []
            while i < len(lines) and lines[i].strip():
                m = _ATTR_ENTRY.match(lines[i])
                if m and not lines[i].startswith(" "):
                    names = [n.strip() for n in m.group(1).split(",")]
                    entries.update(dict.fromkeys(names, m.group(2).strip()))
                else:  # a continuation line of the names' entry
                    entries.update({n: f"{entries[n]} {lines[i].strip()}".strip() for n in names})
                i += 1
            continue
        kept.append(lines[i])
        i += 1
    return "\n".join(kept).strip(), entries


def field_docs(cls: type) -> dict[str, str]:
    """Description of every field of ``cls``: its ``#:`` comment, else its ``Attributes`` entry (any base)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if dataclasses.is_dataclass(klass):
            docs.update(_split_docstring(klass)[1])
            docs.update(_comment_docs(klass))
    return {k: _rst_to_md(v) for k, v in docs.items()}


def unit_of(name: str) -> str:
    """The unit a key's name ends in (``airspeed_m_s`` -> m/s), or ``""``."""
    found = [s for s in UNITS if name.endswith(s) and len(name) > len(s)]
    return UNITS[max(found, key=len)] if found else ""


_SCALARS = {float: "number", int: "integer", bool: "boolean", str: "string"}


def type_text(tp: Any, tables: dict[type, str]) -> str:
    """A field's type in the words of a TOML author."""
    origin, args = get_origin(tp), get_args(tp)
    if origin in (typing.Union, types.UnionType):
        parts = [type_text(a, tables) for a in args if a is not type(None)]
        text = " or ".join(parts)
        return f"{text} (optional)" if type(None) in args else text
    if origin is Literal:
        return "one of " + ", ".join(f'`"{a}"`' if isinstance(a, str) else f"`{a!r}`" for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {type_text(args[0], tables)}"
        return "[" + ", ".join(type_text(a, tables) for a in args) + "]"
    if origin is dict:
        return f"table: name = {type_text(args[1], tables)}"
    if dataclasses.is_dataclass(tp):
        return f"table (see {tables[tp]})" if tp in tables else "table"
    return _SCALARS.get(tp, getattr(tp, "__name__", str(tp)))


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return format(value, ".10g") if math.isfinite(value) else f'"{value}"'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '""' if value == "" else f'"{value}"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return str(value)


def default_text(f: dataclasses.Field) -> str:
    """A field's default as TOML (``required`` when it has none, ``unset`` for None)."""
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    if value is None:
        return "unset"
    if dataclasses.is_dataclass(value):
        return "its defaults"
    return f"`{_toml(value)}`"


# --- the rules, quoted from the validators -----------------------------------------------------------


def _probes(tp: Any) -> tuple[Any, ...]:
    tp = _strip_optional(tp)
    if get_origin(tp) in (typing.Union, types.UnionType) and float in get_args(tp):
        return FLOAT_PROBES
    return {float: FLOAT_PROBES, int: INT_PROBES, str: (_STR_PROBE,)}.get(tp, ())


#: parts of a message that depend on the machine, not on the code: (pattern, replacement)
_LOCAL = ((r"installed here: \[[^\]]*\]", "installed here"),)


def _normalise(message: str, probe: Any) -> str:
    """A refusal as a rule: the probe's value and this machine's paths taken out."""
    from uav_jsbsim.paths import jsbsim_root

    message = " ".join(message.split()).replace(str(jsbsim_root()), "<JSBSim root>")
    for pattern, replacement in _LOCAL:
        message = re.sub(pattern, replacement, message)
    message = re.sub(r",? got [^;]*", "", message)  # "got <the probe>" says nothing about the rule
    message = re.sub(r"-?\d{30,}(?:\.\d*)?", "…", message)  # the probe printed with a fixed format
    if isinstance(probe, float) and probe == 0.0:
        message = re.sub(r"(?<![\d.])0\.0(?!\d)", "…", message)
    elif not (isinstance(probe, int) and probe == 0):
        spellings = {repr(probe), str(probe), probe if isinstance(probe, str) else format(probe, "g")}
        # longest first ("'x'" before "x"), so the text is the same whatever the set's order
        for text in sorted(spellings, key=lambda t: (-len(t), t)):
            message = message.replace(text, "…")
    return message.strip()


def field_rules(cls: type, name: str, base: Any) -> list[str]:
    """The validator's messages when field ``name`` of the valid instance ``base`` is set to each probe."""
    if base is None:
        return []
    rules: list[str] = []
    word = re.compile(rf"(?<![\w.]){re.escape(name)}\b|\.{re.escape(name)}\b")  # "name" or "sim.name"
    for probe in _probes(get_type_hints(cls)[name]):
        try:
            dataclasses.replace(base, **{name: probe})
        except Exception as exc:  # every refusal the validator makes, whatever its class
            text = _normalise(str(exc), probe)
            if word.search(text) and text not in rules:  # a rule about this field, said once
                rules.append(text)
    return rules


def _instances(obj: Any) -> Iterator[Any]:
    if dataclasses.is_dataclass(obj):
        yield obj
        for f in dataclasses.fields(obj):
            yield from _instances(getattr(obj, f.name))
    elif isinstance(obj, tuple):
        for v in obj:
            yield from _instances(v)


def _richness(obj: Any) -> int:
    """How many fields of ``obj`` are set (not None, not empty): the richer example probes more rules."""
    return sum(getattr(obj, f.name) not in (None, (), {}, "") for f in dataclasses.fields(obj))


def example_instances() -> dict[type, Any]:
    """A valid instance of every section found in the shipped missions: the richest (first in name order)."""
    from uav_jsbsim.mission import load_mission
    from uav_jsbsim.paths import missions_dir

    found: dict[type, Any] = {}
    for path in sorted(missions_dir().glob("*.toml")):
        for obj in _instances(load_mission(path)):
            if type(obj) not in found or _richness(obj) > _richness(found[type(obj)]):
                found[type(obj)] = obj
    return found


def _base(cls: type, examples: dict[type, Any]) -> Any:
    if cls in examples:
        return examples[cls]
    try:
        return cls()
    except Exception:  # a section without a valid default and absent from every shipped mission
        return None


# --- the page ----------------------------------------------------------------------------------------

_PREAMBLE = """\
# Mission-file reference

<!-- Generated by `python -m uav_jsbsim.mission_reference > docs/missions.md`; do not edit by hand
     (tests/test_docs.py fails when this page and the code disagree). -->

A mission is a TOML file; each table below is a frozen dataclass of the package, read by the
typed loader: an unknown key, a wrong type or a value its validator refuses stops the mission
before anything flies, with a message naming the dotted field. Any key can be overridden on the
command line with `--set section.key=value` (list elements by index: `members.1.airspeed_m_s`).
Units are SI and angles radians unless the key's name says otherwise (the unit column is read
from the name's suffix: `_m_s` is m/s, `_deg` degrees). Positions are in the mission's NED frame,
z down from `sim.h_ref_m`. *Checked* quotes what the section's validator answers to an
out-of-range value; rules that tie several sections together (an MPC step that is a whole
multiple of `sim.dt_s`, leaders without cycles, members starting apart) are checked when the
whole mission is read. The shipped `missions/*.toml` are commented examples.
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def section_text(section: Section, tables: dict[type, str], examples: dict[type, Any]) -> str:
    """One section: heading, docstring, and the table of its keys."""
    cls = section.cls
    intro, _ = _split_docstring(cls)
    docs = field_docs(cls)
    hints = get_type_hints(cls)
    base = _base(cls, examples)
    out = [f"## {section.header}", "", f"`{cls.__module__}.{cls.__qualname__}`", ""]
    if section.aliases:
        out += ["The same table: " + ", ".join(section.table_name(p) for p in section.aliases) + ".", ""]
    if intro:
        out += [_rst_to_md(intro), ""]
    rows = ["| key | type | default | unit | description |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        tp = hints[f.name]
        desc = docs.get(f.name, "")
        rules = field_rules(cls, f.name, base)
        if rules:
            desc = f"{desc} *Checked:* {'; '.join(rules)}".strip()
        row = (f"`{f.name}`", type_text(tp, tables), default_text(f), unit_of(f.name), desc)
        rows.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return "\n".join([*out, *rows, ""])


def controller_kinds_text() -> str:
    """The controller kinds of the registry, each with its ``[controller.gains]`` and their defaults."""
    from uav_jsbsim.control.registry import CONTROLLERS, gain_defaults, gain_docs_owner

    out = [
        "## Controller kinds and their gains",
        "",
        "`controller.kind` picks one row of `uav_jsbsim.control.registry.CONTROLLERS`; its gains go in",
        "`[controller.gains]` (one number, or three per-axis values where the default has three).",
        "",
        "| `controller.kind` | follows `reference.kind` | uses `[mpc]` | what it is |",
        "|---|---|---|---|",
    ]
    for entry in CONTROLLERS.values():
        refs = ", ".join(f'`"{r}"`' for r in entry.references)
        row = (f"`{entry.name}`", refs, "yes" if entry.uses_mpc else "no", entry.description)
        out.append("| " + " | ".join(_cell(c) for c in row) + " |")
    for entry in CONTROLLERS.values():
        out += ["", f"### `{entry.name}`", "", "| gain | default | unit | description |", "|---|---|---|---|"]
        for name in sorted(entry.gain_names):
            cls = next(c for c in entry.classes if name in gain_defaults(c))
            default = gain_defaults(cls)[name]
            shown = "required" if default is inspect.Parameter.empty else f"`{_toml(default)}`"
            desc = _rst_to_md(_split_docstring(gain_docs_owner(cls))[1].get(name, ""))
            out.append("| " + " | ".join(_cell(c) for c in (f"`{name}`", shown, unit_of(name), desc)) + " |")
    return "\n".join([*out, ""])


def _anchor(header: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", header.lower())
    return "#" + text.replace(" ", "-")


def reference_text(root: type | None = None, examples: dict[type, Any] | None = None) -> str:
    """The whole reference page for ``root`` (default: the mission) as Markdown."""
    found = sections(root)
    if examples is None:
        examples = example_instances() if root is None else {}
    tables = {s.cls: f"[{s.header}]({_anchor(s.header)})" for s in found}
    body = [section_text(s, tables, examples) for s in found]
    contents = "\n".join(f"- [{s.header}]({_anchor(s.header)})" for s in found)
    if root is None:  # the mission: its controller kinds too
        body.append(controller_kinds_text())
        contents += "\n- [Controller kinds and their gains](#controller-kinds-and-their-gains)"
    return "\n".join([_PREAMBLE, contents, "", *body]).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the reference (``python -m uav_jsbsim.mission_reference > docs/missions.md``)."""
    if argv is None:
        argv = sys.argv[1:]
    if argv:
        print("usage: python -m uav_jsbsim.mission_reference > docs/missions.md", file=sys.stderr)
        return 2
    sys.stdout.write(reference_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
