"""Self-contained replay pages: meshcat's static HTML, written to disk and checked offline-safe.

``meshcat.Visualizer.static_html()`` asks the server for its scene tree and inlines the whole
viewer bundle (three.js + meshcat, ~850 kB) and every drawing command as a base64 ``data:``
URL, so the page opens from ``file://`` with no server and no network.
"""

from __future__ import annotations

import re
from pathlib import Path

import meshcat

from ..errors import InputError
from ..validation import output_file

# Not network references: XML namespace URIs are identifiers (the bundle holds the XHTML one),
# and the bundle's websocket template ``ws://${location.host}`` is the live viewer's
# same-origin connection, opened only by ``viewer.connect()``, which the static page never calls.
_ALLOWED = ("http://www.w3.org/", "ws://${location.host}")
_URL = re.compile(r"""(?:https?|wss?|ftp)://[^\s"'<>)]*""", re.I)
_TAG_REF = re.compile(
    r"""<(?:script|link|img|iframe|source|embed)\b[^>]*\b(?:src|href)\s*=\s*["']?([^"'\s>]+)""",
    re.I,
)


def external_references(html: str) -> list[str]:
    """Every reference in ``html`` that a browser could try to fetch from the network.

    Looks at ``src``/``href`` attributes of tags (any non-``data:`` value counts) and at any
    absolute ``http(s)://``, ``ws(s)://`` or ``ftp://`` URL anywhere in the text, inlined
    scripts included, except XML namespace URIs.
    """
    found = [ref for ref in _TAG_REF.findall(html) if not ref.startswith("data:")]
    found += [u for u in _URL.findall(html) if not u.startswith(_ALLOWED)]
    return list(dict.fromkeys(found))


def save_static_html(vis: meshcat.Visualizer, path: str | Path) -> Path:
    """Write ``vis``'s scene as one offline page to ``path``; return the path.

    Raises:
        InputError: the page would reference the network (it never should), or ``path`` is
            not a writable file path (:func:`pcc_pin.validation.output_file`).
    """
    path = output_file(path, "out_html")
    html = vis.static_html()
    refs = external_references(html)
    if refs:
        raise InputError(f"static page would load from the network: {refs[:3]}")
    path.write_text(html, encoding="utf-8")
    return path
