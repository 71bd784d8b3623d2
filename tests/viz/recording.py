"""Read the recording a replay page embeds (viser's standalone format), independently of lvibra:
base64 in ``window.__VISER_EMBED_DATA__``; 8 bytes of size, then a zstd stream of 8 bytes of
msgpack length, the msgpack document and its binary buffers."""

from __future__ import annotations

import base64
import re
from typing import Any

import msgspec
import zstandard


def recording(html: str) -> dict[str, Any]:
    """The page's recording: ``durationSeconds`` and ``messages`` [(t [s], message dict)]."""
    found = re.search(r'window\.__VISER_EMBED_DATA__="([^"]+)"', html)
    assert found, "the page embeds no recording"
    raw = base64.b64decode(found.group(1))
    size = int.from_bytes(raw[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=size)
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + n])


def timed(doc: dict[str, Any], kind: str, name: str) -> list[tuple[float, dict[str, Any]]]:
    """Every message of ``kind`` (e.g. ``SetPositionMessage``) to the node ``name``, with its time."""
    return [(t, m) for t, m in doc["messages"] if m["type"] == kind and m.get("name") == name]


def state_at(doc: dict[str, Any], kind: str, name: str, key: str, t: float) -> Any:
    """The last ``key`` that ``kind`` messages gave node ``name`` up to time ``t`` [s]."""
    value = None
    for when, m in timed(doc, kind, name):
        if when <= t + 1e-9:
            value = m[key]
    return value
