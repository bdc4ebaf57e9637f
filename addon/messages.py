# SPDX-License-Identifier: GPL-3.0-or-later
"""Error messages: file-system errors as sentences, and script wording turned into UI wording.

The API and ``core`` speak to scripts and the command line: their messages may name an argument
(``force=True``) or an option (``--tile-size``). The operators show messages to artists, who set
fields in a panel, so :func:`for_artist` rewrites those hints at the operator boundary
(:func:`report_error`); the API keeps its wording.

:func:`os_error` makes an ``OSError`` (read-only folder, disk full, a path through a file...) a
:class:`CornerTilesError` naming the path and the cause, never a traceback.
"""

from __future__ import annotations

import errno
import os
import re
from pathlib import Path

from ..core.errors import CornerTilesError

_CAUSES = {
    errno.EACCES: "permission denied (the folder is read-only or belongs to someone else)",
    errno.EPERM: "the operation is not permitted there",
    errno.EROFS: "the disk is read-only",
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EFBIG: "the file would be larger than allowed",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "it is a folder, not a file",
    errno.ENOENT: "the folder does not exist",
    errno.ENAMETOOLONG: "the name is too long",
    errno.EEXIST: "something of that name is in the way",
    errno.ENOTEMPTY: "something of that name is in the way",
    errno.EIO: "the disk reported an input/output error",
}


def _file_in_path(path) -> str | None:
    """The first part of ``path`` that exists and is not a folder (so nothing can go under it)."""
    try:
        parts = Path(os.path.abspath(os.fspath(path))).parents
    except TypeError:
        return None
    for part in reversed(parts):
        if part.exists() and not part.is_dir():
            return str(part)
    return None


def os_cause(exc: OSError, path=None) -> str:
    """A short sentence part saying why an ``OSError`` happened (``path``: what was written)."""
    code = getattr(exc, "errno", None)
    if code in (errno.EEXIST, errno.ENOTDIR, errno.ENOENT) and path is not None:
        blocker = _file_in_path(path)
        if blocker is not None:
            return f"a part of the path is a file, not a folder ({blocker})"
    cause = _CAUSES.get(code)
    if cause is None and code is None and "written" in str(exc):  # a short write (numpy): no errno
        cause = "only part of the file could be written (is the disk full, or the file too large?)"
    if cause is None:
        cause = (exc.strerror or str(exc) or type(exc).__name__).rstrip(".")
    return cause


def os_error(exc: OSError, doing: str, path) -> CornerTilesError:
    """``CornerTilesError("cannot <doing> <path>: <cause>")`` for an ``OSError``."""
    return CornerTilesError(f"cannot {doing} {path}: {os_cause(exc, path)}")


# Script and command-line hints -> what an artist does in the panels (regex, replacement)
_UI_WORDING = (
    (r"\s*\(or pass force=True\)", " (or raise the Instance Limit in the Scatter panel)"),
    (r"use a smaller --tile-size", "choose a smaller Tile Size"),
    (r"use a larger --tile-size", "choose a larger Tile Size"),
    (r"--tile-size(?: \d+)?", "Tile Size"),
    (r"--colors", "Colors"),
    (r"--gutter", "Gutter"),
    (r"--seed", "Seed"),
    (r"give the probability map's extent \(x0, y0, x1, y1\) in lattice cells",
     "set the probability maps' Extent Min and Max"),
    (r"\bpass ([a-z_]+)=(\w+)", r"set \1 to \2"),
    (r"(file size limit), e\.g\. ulimit -f", r"\1"),  # core.atomic's shell hint
)


def for_artist(message) -> str:
    """``message`` (an error or text) with script and command-line hints in UI wording."""
    text = str(message)
    for pattern, repl in _UI_WORDING:
        text = re.sub(pattern, repl, text)
    return text


def report_error(op, err) -> set:
    """Show ``err`` to the artist on operator ``op`` (``{'ERROR'}``, UI wording); returns
    ``{'CANCELLED'}`` for the operator to return."""
    if isinstance(err, OSError) and not isinstance(err, CornerTilesError):
        name = getattr(err, "filename", None)
        err = CornerTilesError(f"{name or 'a file'}: {os_cause(err, name)}")
    op.report({"ERROR"}, for_artist(err))
    return {"CANCELLED"}
