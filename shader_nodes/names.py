# SPDX-License-Identifier: GPL-3.0-or-later
"""Data-block names the artist reads, fitted to the name limit of every supported Blender.

Blender 4.x cuts names at 63 bytes (UTF-8), 5.0 at 255. A cut at the end loses what tells two
names apart (the seed of a group, the channel of an image), so :func:`fit_name` shortens the
middle instead and marks the cut with ``..``: ``Corner Tiles my_long_tile_..m seed 7 color``.
"""

from __future__ import annotations

from .compat import NAME_LIMIT_BYTES

CUT = ".."


def _utf8_prefix(text: str, nbytes: int) -> str:
    """The longest prefix of ``text`` whose UTF-8 form has at most ``nbytes`` bytes."""
    return text.encode("utf-8")[:max(nbytes, 0)].decode("utf-8", "ignore")


def _utf8_suffix(text: str, nbytes: int) -> str:
    """The longest suffix of ``text`` whose UTF-8 form has at most ``nbytes`` bytes."""
    data = text.encode("utf-8")
    return data[len(data) - max(nbytes, 0):].decode("utf-8", "ignore") if nbytes > 0 else ""


def fit_name(text: str, reserve: int = 0, limit: int = NAME_LIMIT_BYTES) -> str:
    """``text`` if it fits ``limit - reserve`` bytes, else its start and end joined by ``..``.

    The end keeps up to half of the room (seed, mode, channel live there); ``reserve`` leaves room
    for a suffix added later (`` 2`` for a second group, a temporary marker).
    """
    room = limit - reserve
    if room < len(CUT) + 2:
        raise ValueError(f"no room for a name in {limit} bytes with {reserve} reserved")
    if len(text.encode("utf-8")) <= room:
        return text
    tail = _utf8_suffix(text, (room - len(CUT)) // 2)
    head = _utf8_prefix(text, room - len(CUT) - len(tail.encode("utf-8")))
    return f"{head}{CUT}{tail}"
