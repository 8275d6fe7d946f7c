"""TOML files read at the edge, with errors that name the file, the key and the reason.

A file's shape is declared once as msgspec Structs (`Strict`: unknown keys are
errors; `Loose`: keys for other processes pass); `load` parses and validates it
in one call, and msgspec's error is put into the house's one-line form,
`file: key: reason`. Checks across keys (a point inside the arena) stay with the
loader of each file and raise `fail(...)`.

`Table` is the older hand validator, still used by the files not yet declared
as Structs (hil/config.py, swarm/sweep.py, swarm/site.py, tracker/calibrate.py).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any, TypeVar

import msgspec
from msgspec import Meta
from msgspec import inspect as mi

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration file that cannot be used; the text says where and why."""


class Loose(msgspec.Struct, frozen=True):
    """A table of which a process reads some keys; the others belong to other processes."""


class Strict(Loose, forbid_unknown_fields=True, frozen=True):
    """A table whose every key is known: any other is a typo and an error."""


def doc(text: str = "", unit: str = "", *, ge: float | None = None, le: float | None = None, kind: str = "",
        choices: tuple[str, ...] = (), shown: str = "") -> Meta:
    """A key's bounds (checked) and what its reference says of it (swarm/scenario_ref.py
    reads them back): its meaning, unit, a type name for arrays (`kind`), choices that
    are not a Literal, a default described rather than a value (`shown`)."""
    extra = {k: v for k, v in (("unit", unit), ("kind", kind), ("choices", choices), ("shown", shown)) if v}
    return Meta(ge=ge, le=le, description=text or None, extra=extra or None)


def fail(source: str, key: str, reason: str) -> ConfigError:
    return ConfigError(f"{source}: {key}: {reason}")


def load(path: str | Path, shape: type[T]) -> T:
    """The TOML file at `path` as `shape`; a ConfigError naming the file and the key if it does not fit."""
    data = read_toml(path).data
    try:
        return msgspec.convert(data, shape)
    except msgspec.ValidationError as exc:
        raise fail(str(path), *_explain(str(exc), data, shape)) from None


# --- msgspec's errors in the house's words ----------------------------------------

_AT = re.compile(r"^(?P<what>.*?)(?: - at `\$(?P<path>[^`]*)`)?$")
_PART = re.compile(r"\.([^.\[]+)|\[(\d+)\]")
_NAMES = {"int": "an integer", "float": "a number", "str": "a string", "bool": "true or false",
          "object": "a table", "array": "an array"}
_GOT = {"object": "table", "null": "nothing"}


def _explain(text: str, data: dict[str, Any], shape: type) -> tuple[str, str]:
    m = _AT.match(text)
    what, path = (m["what"], m["path"] or "") if m else (text, "")
    parts: list[str | int] = [int(i) if i else name for name, i in _PART.findall(path)]
    key = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in parts).lstrip(".")
    if f := re.match(r"Object (missing required|contains unknown) field `(.+)`", what):
        field = f"{key}.{f[2]}" if key else f[2]
        if f[1] == "missing required":
            return field, "is required"
        known = sorted(fl.name for fl in _fields(_type_at(mi.type_info(shape), parts)))
        return field, f"unknown key (known: {', '.join(known)})"
    value = _value_at(data, parts)
    if f := re.match(r"Expected `(\w+)(?: \| null)?`, got `(\w+)`", what):  # X | null: an X that may be left out
        items = getattr(_type_at(mi.type_info(shape), parts), "item_type", None)
        wanted = "an array of tables ([[...]])" if isinstance(items, mi.StructType) else _NAMES.get(f[1], f[1])
        return key, f"must be {wanted}, not {_GOT.get(f[2], f[2])}"
    if f := re.match(r"Expected `\w+` ([<>]=?) (\S+)", what):
        return key, f"must be {f[1]} {f[2]}, got {value!r}"
    if f := re.match(r"Expected `array` of length (\d+), got (\d+)", what):
        return key, f"must have {f[1]} numbers, got {f[2]}"
    if what.startswith("Invalid enum value"):
        t = _type_at(mi.type_info(shape), parts)
        choices = ", ".join(map(str, t.values)) if isinstance(t, mi.LiteralType) else "?"
        return key, f"must be one of {choices}, got {value!r}"
    return key, what[:1].lower() + what[1:]


def _type_at(t: mi.Type, parts: list[str | int]) -> mi.Type:
    """The type declared at `parts` below `t`, without its doc() or `| None`."""
    for p in [*parts, None]:
        while isinstance(t, (mi.Metadata, mi.UnionType)):
            t = t.type if isinstance(t, mi.Metadata) else next(u for u in t.types if not isinstance(u, mi.NoneType))
        if isinstance(p, str):
            t = next((f.type for f in _fields(t) if f.name == p), mi.AnyType())
        elif p is not None:
            t = t.item_types[p] if isinstance(t, mi.TupleType) else getattr(t, "item_type", mi.AnyType())
    return t


def _fields(t: mi.Type) -> tuple[mi.Field, ...]:
    return t.fields if isinstance(t, mi.StructType) else ()


def _value_at(data: Any, parts: list[str | int]) -> Any:
    for p in parts:
        try:
            data = data[p]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def read_toml(path: str | Path) -> Table:
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return Table(tomllib.load(fh), str(p))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a directory, not a TOML file") from None
    except OSError as exc:  # permission, a device, ...
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not UTF-8 text (byte {exc.start}); TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


class Table:
    """A TOML table that knows where it came from, for error messages (the hand validator)."""

    def __init__(self, data: dict[str, Any], source: str, prefix: str = "") -> None:
        self.data, self.source, self.prefix = data, source, prefix

    def fail(self, key: str, reason: str) -> ConfigError:
        return fail(self.source, self.prefix + key, reason)

    def has(self, key: str) -> bool:
        return key in self.data

    def table(self, key: str) -> Table:
        v = self.data.get(key, {})
        if not isinstance(v, dict):
            raise self.fail(key, "must be a table")
        return Table(v, self.source, f"{self.prefix}{key}.")

    def tables(self, key: str) -> list[Table]:
        v = self.data.get(key, [])
        if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
            raise self.fail(key, "must be an array of tables ([[...]])")
        return [Table(t, self.source, f"{self.prefix}{key}[{i}].") for i, t in enumerate(v)]

    def num(self, key: str, default: float | None = None, lo: float | None = None,
            hi: float | None = None) -> float:
        v = self.data.get(key, default)
        if v is None:
            raise self.fail(key, "is required")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(key, f"must be a number, not {type(v).__name__}")
        if lo is not None and v < lo:
            raise self.fail(key, f"must be >= {lo}, got {v}")
        if hi is not None and v > hi:
            raise self.fail(key, f"must be <= {hi}, got {v}")
        return float(v)

    def whole(self, key: str, default: int | None = None, lo: int | None = None) -> int:
        v = self.data.get(key, default)
        if v is None:
            raise self.fail(key, "is required")
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"must be an integer, not {type(v).__name__}")
        if lo is not None and v < lo:
            raise self.fail(key, f"must be >= {lo}, got {v}")
        return v

    def text(self, key: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        v = self.data.get(key, default)
        if not isinstance(v, str):
            raise self.fail(key, "is required" if v is None else "must be a string")
        if choices and v not in choices:
            raise self.fail(key, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def flag(self, key: str, default: bool) -> bool:
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise self.fail(key, "must be true or false")
        return v

    def nums(self, key: str, length: int | None = None, default: list[float] | None = None) -> list[float]:
        v = self.data.get(key, default)
        if v is None:
            raise self.fail(key, "is required")
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                          for x in v):
            raise self.fail(key, "must be an array of numbers")
        if length is not None and len(v) != length:
            raise self.fail(key, f"must have {length} numbers, got {len(v)}")
        return [float(x) for x in v]

    def reject_unknown(self, allowed: set[str]) -> None:
        for key in self.data:
            if key not in allowed:
                raise self.fail(key, f"unknown key (known: {', '.join(sorted(allowed))})")
