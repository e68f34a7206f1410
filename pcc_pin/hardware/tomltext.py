"""A TOML writer for the small files pcc-pin writes (identified parameters, mocap offsets).

Only what those files hold: tables of strings, booleans, integers, floats, (nested) lists of
them and inline tables, with comments. Floats are written with ``repr`` (the shortest text
that reads back to the same double), so :func:`tomllib.loads` returns exactly what was
written (a test checks the round trip). Python's ``tomllib`` reads TOML but does not write
it; a dependency for these few lines is not warranted.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence

__all__ = ["dumps", "value"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else _string(k)


def _string(s: str) -> str:
    # JSON's escapes (\" \\ \n \t \uXXXX for control characters) are TOML's; DEL must be
    # escaped in TOML and is not by JSON
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def value(v: object) -> str:
    """One TOML value (a string, bool, int, float, a list of them, or an inline table)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, Mapping):  # an inline table
        return "{ " + ", ".join(f"{_key(str(k))} = {value(x)}" for k, x in v.items()) + " }"
    if hasattr(v, "tolist") and not isinstance(v, (str, bytes)):  # numpy arrays and scalars
        return value(v.tolist())  # type: ignore[attr-defined]
    if isinstance(v, Sequence):
        return "[" + ", ".join(value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as a TOML value")


def dumps(tables: Mapping[str, Mapping[str, object]], header: Sequence[str] = (),
          comments: Mapping[str, str] | None = None) -> str:
    """TOML text: ``header`` lines as comments, then one ``[table]`` per entry of ``tables``.

    ``comments``: ``"table.key" -> text`` written after that key's value.
    """
    comments = comments or {}
    lines = [f"# {h}" if h else "#" for h in header]
    for name, table in tables.items():
        if lines:
            lines.append("")
        lines.append(f"[{_key(name)}]")
        for k, v in table.items():
            note = comments.get(f"{name}.{k}")
            lines.append(f"{_key(k)} = {value(v)}" + (f"  # {note}" if note else ""))
    return "\n".join(lines) + "\n"
