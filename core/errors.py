# SPDX-License-Identifier: GPL-3.0-or-later
"""Errors that carry a message meant for a person (CLI user or artist).

Everything in ``core`` raises :class:`CornerTilesError` (or a subclass) for bad input. The CLI prints
its message on one line and exits with status 2; the add-on shows it with ``self.report``.
"""


class CornerTilesError(ValueError):
    """Bad input or an impossible request; ``str(err)`` is a complete sentence for the user."""


class FormatError(CornerTilesError):
    """A file on disk is not in the format we expect (wrong version, missing field, broken image)."""


class OutputError(CornerTilesError, OSError):
    """An output could not be written (read-only folder, disk full, name too long, not a regular
    file, ...). ``str(err)`` names the user's path and the problem; it is also an :class:`OSError`
    (``errno`` set when the system gave one), so code that catches ``OSError`` keeps working."""

    def __init__(self, message: str, errno: int | None = None, filename=None) -> None:
        super().__init__(message)
        self.errno = errno
        self.filename = filename

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""
