"""Typed configuration: dataclass sections validated from TOML / dicts / ``--set`` overrides.

Every section is a frozen dataclass whose field types are the schema. :func:`from_mapping`
rejects unknown keys and wrong types with an error that names the dotted key
(``world.n_classes: expected int, got str``). Stages own their sections (``world.WorldConfig``,
``sim.SimConfig`` …); this module only knows how to validate them.
"""

from __future__ import annotations

import dataclasses
import datetime
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar, cast, runtime_checkable

import numpy as np

from fiasco_sim.errors import ConfigError, MissingResourceError

T = TypeVar("T")

#: a TOML value, what an override's value is (``--set`` reads any; :meth:`Override.of` makes
#: plain data)
TomlValue = (
    bool
    | int
    | float
    | str
    | datetime.date
    | datetime.time
    | Sequence["TomlValue"]
    | Mapping[str, "TomlValue"]
)
#: plain TOML data (bool, int, float, str or a list of them): what :func:`toml_value` writes
PlainValue = bool | int | float | str | list["PlainValue"]


@runtime_checkable
class _Validates(Protocol):
    """A config section that checks its value ranges after construction."""

    def validate(self, prefix: str) -> None: ...


def load_toml(path: str | Path) -> dict[str, object]:
    """Read a TOML file; a missing or malformed file is a one-line error naming it."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise MissingResourceError(f"task file not found: {path}") from exc
    except IsADirectoryError as exc:
        raise MissingResourceError(f"task file is a directory: {path}") from exc
    except PermissionError as exc:
        raise MissingResourceError(f"task file not readable: {path}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from exc


def _type_name(tp: object) -> str:
    # a type hint of any kind (a class, a typing form, a GenericAlias): only some have a __name__
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(value: object, tp: object, key: str) -> object:
    """Check ``value`` against type ``tp``; ints are accepted for floats, tuples from lists."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:  # a field that takes any value
        return value
    if origin is typing.Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ConfigError(f"{key}: must be one of {choices}, got {value!r}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, key)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(
            f"{key}: expected {' or '.join(_type_name(a) for a in args)}, got {value!r}"
        )
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: expected a table, got {type(value).__name__}")
        return from_mapping(tp, value, prefix=key)
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {type(value).__name__} {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
            items = [
                _coerce(v, a, f"{key}[{i}]")
                for i, (v, a) in enumerate(zip(value, args, strict=True))
            ]
        else:
            inner = args[0] if args else Any
            items = [_coerce(v, inner, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: expected a table, got {type(value).__name__}")
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    if isinstance(tp, type) and not isinstance(value, tp):
        raise ConfigError(f"{key}: expected {_type_name(tp)}, got {value!r}")
    return value


def from_mapping(cls: type[T], data: Mapping[str, object], prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data``: unknown keys and bad types name the dotted key.

    After construction, a ``validate()`` method on ``cls`` (if any) checks value ranges; it
    should raise :class:`ConfigError` naming the key.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix or cls.__name__}: expected a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{prefix}." if prefix else ""
        known = ", ".join(sorted(fields))
        raise ConfigError(f"unknown key {where}{unknown[0]} (known keys: {known})")
    kwargs = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else name
        kwargs[name] = _coerce(value, hints[name], key)
    missing = [
        n
        for n, f in fields.items()
        if n not in kwargs
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ConfigError(f"missing key {prefix + '.' if prefix else ''}{missing[0]}")
    obj = cls(**kwargs)
    if isinstance(obj, _Validates):
        obj.validate(prefix)
    return obj


def to_dict(obj: object) -> dict[str, object]:
    """A dataclass config as a plain, JSON-friendly dict (tuples become lists)."""

    def plain(v: object) -> object:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            # a field marked omit_if_empty is left out while empty, one marked omit_if_default
            # while at its default (a setting added later keeps earlier records' configs unchanged)
            out: dict[str, object] = {}
            for f in dataclasses.fields(v):
                value = getattr(v, f.name)  # the dataclass's fields, read by their names
                if f.metadata.get("omit_if_empty") and not value:
                    continue
                if f.metadata.get("omit_if_default") and value == f.default:
                    continue
                out[f.name] = plain(value)
            return out
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, Path):
            return str(v)
        return v

    return cast("dict[str, object]", plain(obj))  # a dataclass becomes a dict


@dataclass(frozen=True)
class Override:
    """One task override: the dotted ``path`` of a key (``("protocol", "n_intervals")``), its
    ``value`` (plain TOML data: bool, int, float, str or a list of them) and ``text``, the
    ``section.key=value`` form a record keeps (as typed after ``--set``, or rendered by
    :func:`toml_value`). Overrides travel as these, not as text: the CLI's ``--set`` strings are
    parsed once, at the edge (:meth:`parse`); code and mappings build them from values
    (:meth:`of`)."""

    path: tuple[str, ...]
    value: TomlValue
    text: str

    @property
    def key(self) -> str:
        """The dotted key (``protocol.n_intervals``)."""
        return ".".join(self.path)

    @classmethod
    def parse(cls, text: str) -> Override:
        """Parse one ``--set section.key=value``; the value is read as a TOML value, and bare
        words that are not valid TOML values are taken as strings (``--set nav.mode=astar``)."""
        if "=" not in text:
            raise ConfigError(f"--set {text!r}: expected KEY=VALUE")
        key, raw = text.split("=", 1)
        key = key.strip()
        if not key or any(not part for part in key.split(".")):
            raise ConfigError(f"--set {text!r}: empty key")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        return cls(tuple(key.split(".")), value, text)

    @classmethod
    def of(cls, key: str, value: object) -> Override:
        """The override ``key = value`` from a Python value (numpy scalars and tuples become
        plain TOML data, as they would through their text); ``None`` is an error."""
        if not key or any(not part for part in key.split(".")):
            raise ConfigError(f"task override {key!r}: empty key")
        plain = _plain(value)
        return cls(tuple(key.split(".")), plain, f"{key}={toml_value(plain)}")


def _plain(value: object) -> PlainValue:
    """``value`` as the TOML data its :func:`toml_value` text reads back as."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if value is None:
        raise ConfigError("a task override cannot be None (leave the key out to keep its default)")
    return value if isinstance(value, str) else str(value)


def toml_value(value: object) -> str:
    """A plain value (bool, int, float, str, list) as TOML text (the one writer of override
    text)."""
    value = _plain(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'


def as_overrides(items: Iterable[str | Override]) -> tuple[Override, ...]:
    """Overrides from what a public entry point accepts: :class:`Override` objects, or
    ``section.key=value`` strings (parsed here, at the edge)."""
    out = []
    for item in items:
        if isinstance(item, Override):
            out.append(item)
        elif isinstance(item, str):
            out.append(Override.parse(item))
        else:
            raise ConfigError(f"task override {item!r}: expected a 'section.key=value' string")
    return tuple(out)


def apply_overrides(data: dict[str, object], overrides: Iterable[Override]) -> dict[str, object]:
    """Return a copy of nested ``data`` with each override's key set to its value."""
    import copy

    out = copy.deepcopy(data)
    for override in overrides:
        node = out
        for part in override.path[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"--set {override.text!r}: {part} is not a table")
            node = child
        node[override.path[-1]] = override.value
    return out
