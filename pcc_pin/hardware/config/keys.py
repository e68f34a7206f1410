"""The key checkers of the run configuration: what a key accepts, its default, one-line errors.

A :class:`Key` describes one key (``what`` it accepts, a converter raising ``ValueError``, a
default or :data:`REQUIRED`); :func:`take` checks a whole table against its keys (unknown keys
with a close-match hint, types, ranges, missing required keys) and :func:`kinded` a table whose
keys depend on its ``kind``. Every problem is one :class:`~pcc_pin.errors.ConfigError` line
naming the key, e.g. ``loop.rate_hz: expected a number in [100, 1000], got 5000``.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ...errors import ConfigError

__all__ = ["REQUIRED", "Key", "boolean", "choice", "integer", "is_number", "kinded", "names",
           "number", "numbers", "register_pairs", "registers", "scalar_table", "section_table",
           "show", "string", "take", "unknown_key"]

REQUIRED = object()  # the default of a key that must be given


def show(value: object) -> str:
    text = repr(value)
    if isinstance(value, bool):
        text = "true" if value else "false"
    return text if len(text) <= 60 else text[:57] + "..."


def is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Key:
    """One key: a description of what it accepts, a test/converter, and a default."""

    what: str
    convert: Callable[[Any], Any]  # returns the value, or raises ValueError
    default: Any = REQUIRED

    def parse(self, name: str, value: object) -> Any:
        try:
            return self.convert(value)
        except (ValueError, TypeError):
            raise ConfigError(f"{name}: expected {self.what}, got {show(value)}") from None


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    def f(x: float) -> str:
        return str(int(x)) if float(x).is_integer() and abs(x) < 1e9 else f"{x:g}"

    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{f(lo)}, {f(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {f(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {f(hi)}"
    return ""


def _in_range(x: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool
              ) -> bool:
    if lo is not None and (x < lo or (lo_open and x == lo)):
        return False
    return not (hi is not None and (x > hi or (hi_open and x == hi)))


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False, default: Any = REQUIRED) -> Key:
    rng = _range_text(lo, hi, lo_open, hi_open)

    def conv(v: Any) -> float:
        if not is_number(v) or not _in_range(float(v), lo, hi, lo_open, hi_open):
            raise ValueError
        return float(v)

    return Key(f"a number {rng}".strip(), conv, default)


def integer(lo: int | None = None, hi: int | None = None, *, default: Any = REQUIRED) -> Key:
    rng = _range_text(lo, hi, False, False)

    def conv(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not _in_range(v, lo, hi, False, False):
            raise ValueError
        return int(v)

    return Key(f"an integer {rng}".strip(), conv, default)


def choice(*options: str, default: Any = REQUIRED) -> Key:
    def conv(v: Any) -> str:
        if v not in options:
            raise ValueError
        return str(v)

    return Key("one of " + ", ".join(repr(o) for o in options), conv, default)


def string(default: Any = REQUIRED) -> Key:
    def conv(v: Any) -> str:
        if not isinstance(v, str) or not v:
            raise ValueError
        return v

    return Key("a non-empty string", conv, default)


def boolean(default: Any = REQUIRED) -> Key:
    def conv(v: Any) -> bool:
        if not isinstance(v, bool):
            raise ValueError
        return v

    return Key("true or false", conv, default)


def numbers(lo: float | None = None, *, lo_open: bool = False, size: int | None = None,
            scalar: bool = False, nested: bool = False, default: Any = REQUIRED) -> Key:
    """A list of numbers (``scalar``: or one number; ``nested``: or a list of such lists)."""
    rng = _range_text(lo, None, lo_open, False)
    each = f"numbers {rng}".strip() if rng else "numbers"
    what = f"a list of {size} {each}" if size else f"a list of {each}"
    if scalar:
        what = f"a number {rng} or {what}".replace("  ", " ")
    if nested:
        what += " (or one such list per segment)"

    def ok(x: Any) -> bool:
        return is_number(x) and _in_range(float(x), lo, None, lo_open, False)

    def conv(v: Any) -> Any:
        if scalar and ok(v):
            return float(v)
        if not isinstance(v, list) or not v:
            raise ValueError
        if nested and all(isinstance(r, list) for r in v):
            if not all(r and all(ok(x) for x in r) for r in v):
                raise ValueError
            return [[float(x) for x in r] for r in v]
        if not all(ok(x) for x in v) or (size is not None and len(v) != size):
            raise ValueError
        return [float(x) for x in v]

    return Key(what, conv, default)


def names(default: Any = REQUIRED) -> Key:
    """A list of distinct non-empty strings."""
    def conv(v: Any) -> list[str]:
        if not (isinstance(v, list) and v and all(isinstance(x, str) and x for x in v)
                and len(set(v)) == len(v)):
            raise ValueError
        return list(v)

    return Key("a list of distinct non-empty strings", conv, default)


def scalar_table(default: Any = REQUIRED) -> Key:
    """A table of strings, numbers and booleans (an inline table: ``{ key = value, ... }``)."""
    def conv(v: Any) -> dict[str, Any]:
        if not (isinstance(v, dict) and all(isinstance(x, (str, int, float, bool))
                                            for x in v.values())):
            raise ValueError
        return dict(v)

    return Key("a table of strings, numbers or booleans, e.g. { key = \"value\" }", conv,
               default)


def unknown_key(name: str, key: str, known: list[str], other: Mapping[str, str] | None = None
             ) -> ConfigError:
    full = f"{name}.{key}" if name else key
    if other and key in other:
        return ConfigError(f"{full}: not a key of {other[key]}")
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else f" (known keys: {', '.join(known)})"
    kind = "key" if name else "section"
    return ConfigError(f"unknown {kind} {full}{hint}")


def take(table: Mapping[str, Any], name: str, specs: Mapping[str, Key], *,
          other: Mapping[str, str] | None = None, missing_hint: str = "") -> dict[str, Any]:
    """Check ``table`` (section ``name``) against ``specs``: unknown keys, types, ranges,
    missing required keys; return the converted values with defaults filled in."""
    for key in table:
        if key not in specs:
            raise unknown_key(name, key, list(specs), other)
    out: dict[str, Any] = {}
    for key, spec in specs.items():
        full = f"{name}.{key}"
        if key in table:
            out[key] = spec.parse(full, table[key])
        elif spec.default is REQUIRED:
            raise ConfigError(f"{full}: missing (expected {spec.what}{missing_hint})")
        else:
            out[key] = spec.default
    return out


def section_table(raw: Mapping[str, Any], name: str, *, required: bool = False
                  ) -> Mapping[str, Any]:
    """The table ``raw[name]`` (empty if absent and not ``required``)."""
    if name not in raw:
        if required:
            raise ConfigError(f"{name}: missing section [{name}]")
        return {}
    table = raw[name]
    if not isinstance(table, dict):
        raise ConfigError(f"{name}: expected a table [{name}], got {show(table)}")
    return table


def kinded(raw: Mapping[str, Any], name: str, common: dict[str, Key],
           kinds: dict[str, dict[str, Key]], *, required: bool = False) -> dict[str, Any]:
    """A section whose keys depend on its ``kind``."""
    table = section_table(raw, name, required=required)
    kind_key = choice(*kinds)
    if "kind" not in table:
        raise ConfigError(f"{name}.kind: missing (expected {kind_key.what})")
    kind = kind_key.parse(f"{name}.kind", table["kind"])
    other = {k: f"{name}.kind = {kind!r} (it belongs to {name}.kind = {o!r})"
             for o, spec in kinds.items() if o != kind for k in spec
             if k not in kinds[kind] and k not in common}
    values = take(table, name, {"kind": kind_key, **common, **kinds[kind]}, other=other)
    return values


def register_pairs(v: Any) -> list[tuple[int, int]]:
    """``[[address, value], ...]`` with both in [0, 65535] (an empty list too)."""
    if not isinstance(v, list):
        raise ValueError
    out = [registers(pair) for pair in v]
    if any(len(pair) != 2 for pair in out):
        raise ValueError
    return [(a, b) for a, b in out]


def registers(v: Any) -> list[int]:
    if not (isinstance(v, list) and v and all(
            isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= 0xFFFF for x in v)):
        raise ValueError
    return [int(x) for x in v]
