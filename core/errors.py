"""Errors that carry a message meant for a person (CLI user or artist).

Everything in ``core`` raises :class:`CornerTilesError` (or a subclass) for bad input. The CLI prints
its message on one line and exits with status 2; the add-on shows it with ``self.report``.
"""


class CornerTilesError(ValueError):
    """Bad input or an impossible request; ``str(err)`` is a complete sentence for the user."""


class FormatError(CornerTilesError):
    """A file on disk is not in the format we expect (wrong version, missing field, broken image)."""
