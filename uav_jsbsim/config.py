"""Typed loading of nested frozen dataclasses from TOML tables.

Every mission section is a frozen dataclass; :func:`build` turns a plain dict
(parsed TOML) into it, refusing unknown keys, wrong types and, through each
dataclass's ``__post_init__``, impossible values, always with a message that
names the dotted field (``mpc.horizon``) and says what would be accepted.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from uav_jsbsim.errors import UserError


class ConfigError(UserError):
    """A mission file or override that does not fit the schema."""


def _describe(tp: Any) -> str:
    """A type in the words of a TOML author (``a list of 3 numbers``)."""
    origin, args = get_origin(tp), get_args(tp)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}"
        return f"a list of {len(args)} {_plural(args[0])}"
    if origin is Literal:
        return " or ".join(repr(a) for a in args)
    if origin is list:
        return "a list"
    if origin is dict or dataclasses.is_dataclass(tp):
        return "a table"
    return _SCALAR_WORDS.get(tp, getattr(tp, "__name__", str(tp)))


#: what a TOML author writes for each scalar type
_SCALAR_WORDS = {float: "a number", int: "a whole number", bool: "true or false", str: "a string"}


_PLURALS = {"a number": "numbers", "a whole number": "whole numbers", "a string": "strings"}


def _plural(tp: Any) -> str:
    one = _describe(tp)
    return _PLURALS.get(one, f"{one}s")


def _convert(value: Any, tp: Any, path: str) -> Any:
    origin = get_origin(tp)
    args = get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        options = [a for a in args if a is not type(None)]
        for a in options:
            try:
                return _convert(value, a, path)
            except ConfigError as exc:
                errors.append(str(exc))
        if len(errors) == 1:
            raise ConfigError(errors[0])
        kinds = " or ".join(_describe(a) for a in options)
        raise ConfigError(f"{path} must be {kinds}, got {value!r}")
    if origin is Literal:
        if value not in args:
            raise ConfigError(
                f"{path} = {value!r} is not allowed; use one of {', '.join(repr(a) for a in args)}"
            )
        return value
    if tp is Any:
        return value
    if tp in _SCALAR_WORDS:
        # a number may be written as an integer; true/false is no number
        kinds = int | float if tp is float else tp
        if not isinstance(value, kinds) or (isinstance(value, bool) and tp is not bool):
            raise ConfigError(f"{path} must be {_SCALAR_WORDS[tp]}, got {value!r}")
        if tp is float and not math.isfinite(float(value)):
            raise ConfigError(f"{path} must be finite, got {value!r}")
        return float(value) if tp is float else value
    if origin is tuple:
        if isinstance(value, dict) and value and all(str(k).isdigit() for k in value):
            # `--set comms.links.0.latency_s=...` on a mission without that entry builds {"0": ...}
            raise ConfigError(
                f"{path} has no entry {min(value, key=int)}: --set changes entries the mission file "
                f"defines; add the entry to the mission file first"
            )
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{path} must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{path} must have {len(args)} elements, got {len(value)}")
        return tuple(
            _convert(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=False))
        )
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{path} must be a table, got {value!r}")
        kt, vt = args
        return {_convert(k, kt, path): _convert(v, vt, f"{path}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return build(tp, value, path)
    raise TypeError(f"unsupported config type {tp} at {path}")  # pragma: no cover - schema bug


#: a section's field types, resolved once per class (resolving them is most of the time a mission takes
#: to build; a campaign builds hundreds)
_type_hints = functools.cache(get_type_hints)


def build(cls: type, data: Any, path: str = "") -> Any:
    """Build dataclass ``cls`` from a dict, validating keys, types and values."""
    where = path or "mission"
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a table, got {data!r}")
    hints = _type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        prefix = f"{path}." if path else ""
        raise ConfigError(
            f"unknown key {prefix}{unknown[0]}"
            + (f" in [{path}]" if path else "")
            + f"; known keys: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], sub)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"missing required key {sub}")
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:
        msg = str(exc)
        # Messages that already name their dotted field need no prefix; one that starts with a
        # field's own name gets its dotted path (members[0].airspeed_m_s must be ...).
        if not path or msg.startswith(f"{path}."):
            raise ConfigError(msg) from None
        head = msg.split(" ", 1)[0]
        table = head.rpartition(".")[0]
        if table and path.endswith(f".{table}"):
            # a section nested elsewhere names its field by the section's usual path
            # (sensors.gps.rate_hz): the full one is members[1].sensors.gps.rate_hz
            raise ConfigError(f"{path[: -len(table)]}{msg}") from None
        raise ConfigError(f"{path}.{msg}" if head in fields else f"{where}: {msg}") from None


def to_dict(obj: Any) -> Any:
    """Plain, TOML/JSON-friendly dict of a (nested) dataclass."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


#: Largest mission or spec file read (bytes): a mission is a few kB.
MAX_FILE_BYTES = 4_000_000


def read_toml(path: str | Path) -> dict:
    """Read a TOML file (UTF-8, an optional byte-order mark) into a dict.

    Raises
    ------
    ConfigError
        Naming the file: unreadable, too large, not UTF-8, nested too deeply, or not valid TOML.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(
                f"{path}: {size:,} bytes is too large for a mission file (max {MAX_FILE_BYTES:,})"
            )
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark is allowed and dropped
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {exc.start}: {raw[exc.start : exc.start + 1]!r}); save it as UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{path}: arrays or tables nested too deeply") from None


def dumps_toml(data: dict) -> str:
    """Write a plain dict (str keys; str, bool, int, finite float, lists, dicts) as TOML.

    ``tomllib.loads(dumps_toml(d)) == d`` for every such dict (tested).
    """
    lines: list[str] = []
    _dump_table(data, [], lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else _toml_value(k)


#: what a TOML basic string escapes: the quote and the backslash, and the control characters as \uXXXX
_ESCAPES = {ord('"'): '\\"', ord("\\"): "\\\\"} | {c: f"\\u{c:04x}" for c in (*range(0x20), 0x7F)}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML cannot hold {v!r} here")
        return repr(v)
    if isinstance(v, str):
        return f'"{v.translate(_ESCAPES)}"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list | tuple) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _dump_table(d: dict, prefix: list[str], lines: list[str]) -> None:
    for k, v in d.items():
        if not isinstance(v, dict) and not _is_table_list(v):
            lines.append(f"{_key(k)} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict) or _is_table_list(v):
            name = ".".join(_key(p) for p in [*prefix, k])
            header = f"[{name}]" if isinstance(v, dict) else f"[[{name}]]"
            for item in [v] if isinstance(v, dict) else v:
                lines.extend(("", header))
                _dump_table(item, [*prefix, k], lines)


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``a.b.c=value``; the value is read as TOML, or kept as a bare string."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: write it as key=value, e.g. --set mpc.horizon=200")
    key, raw = text.split("=", 1)
    key = key.strip()
    _check_utf8(key, raw)
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {text!r}: the key must be dotted names, e.g. controller.kind")
    if len(text) > 100_000:
        raise ConfigError(f"--set {key}: the value is {len(raw):,} characters long; that is not a setting")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    except RecursionError:
        raise ConfigError(f"--set {key}: the value is nested too deeply") from None
    return key.split("."), value


def _check_utf8(key: str, raw: str) -> None:
    """Refuse bytes that are not UTF-8 (the shell hands them over as lone surrogates): TOML is UTF-8."""
    for part, what in ((key, "key"), (raw, "value")):
        try:
            part.encode("utf-8")
        except UnicodeEncodeError as exc:
            bad = part[exc.start].encode("utf-8", "surrogateescape")
            shown = key.encode("utf-8", "surrogateescape").decode("ascii", "backslashreplace")
            raise ConfigError(
                f"--set {shown}: the {what} holds the byte 0x{bad.hex()} at character {exc.start}, "
                "which is not UTF-8; a mission field must be UTF-8 text"
            ) from None


def apply_override(data: dict, keys: list[str], value: Any) -> None:
    """Set ``data[k1][k2]... = value``; list items by index (``members.1.airspeed_m_s``)."""
    node: Any = data
    for i, k in enumerate(keys[:-1]):
        if isinstance(node, list):
            node = node[_list_index(node, k, keys, ".".join(keys[: i + 1]))]
        else:
            node = node.setdefault(k, {})
        if not isinstance(node, dict | list):
            raise ConfigError(f"--set {'.'.join(keys)}: {'.'.join(keys[: i + 1])} is a value, not a table")
    last = keys[-1]
    node[_list_index(node, last, keys, last) if isinstance(node, list) else last] = value


def _list_index(node: list, k: str, keys: list[str], shown: str) -> int:
    """``k`` as an index of ``node``; else refused, naming ``shown`` (the key's path so far)."""
    if not k.isdigit() or int(k) >= len(node):
        raise ConfigError(f"--set {'.'.join(keys)}: {shown} is not an index of the list")
    return int(k)
