# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core``: the command-line front end.

Each feature module contributes a sub-command through ``add_parser(subparsers)``; the parser it adds
sets ``func(args) -> int``. User errors (:class:`core.errors.CornerTilesError`, bad files) print one
line ``error: ...`` and exit 2; argparse usage errors exit 2 as well, and so does any other fault
(an OSError, running out of memory, a bug: one line, no traceback; ``CORNER_TILES_DEBUG=1`` shows
the traceback). SIGTERM and SIGHUP are turned into an exception so that the commands' cleanup runs
(no partial output stays), then the command exits with 128 + the signal number and one line.

Numbers after options may be negative in any notation (``--region -5e4 -5e4 5e4 5e4``,
``--origin -10 -10``, ``-inf`` reaches the validators and is refused there): no option of the CLI
looks like a negative number.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import re
import signal
import sys

from .errors import CornerTilesError

# which module (relative to this package: ``core`` in a checkout, ``corner_tiles.core`` installed or
# inside Blender) adds which command: a command line naming one imports only its module (start-up);
# tests/test_fuzz_cli.py checks that this matches what the modules add
COMMAND_MODULES = {
    "tiling": ".tiling.cli",
    "packing": ".tiling.cli",
    "points": ".points.cli",
    "texture": ".texture.cli",
    "scatter": ".distribution.cli",
}
# every sub-command module once, in that order (the parser of every command)
SUBCOMMAND_MODULES = tuple(dict.fromkeys(COMMAND_MODULES.values()))


# "-5e4", "-.5", "-1_000", "-inf", "-nan": negative numbers, not options (argparse's own pattern
# only knows "-5" and "-0.5")
_NEGATIVE_NUMBER = re.compile(r"^-(\d[\d_]*\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.I)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):  # one clear line, no usage dump
        self.exit(2, f"error: {message}\n")


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser of every sub-command; or, when ``argv`` starts with a known command, of the
    sub-command module that adds it only (the others are not imported)."""
    parser = _Parser(prog="python -m core", description="Corner Tiles command line.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    first = argv[0] if argv else None
    for name in (COMMAND_MODULES[first],) if first in COMMAND_MODULES else SUBCOMMAND_MODULES:
        importlib.import_module(name, __package__).add_parser(sub)
    return parser


class _Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised as a KeyboardInterrupt so the commands' cleanup (partial files) runs."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum, frame):
    raise _Terminated(signum)


#: Signals that end a command like Ctrl-C does (cleanup first), by name.
HANDLED_SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGTERM", "SIGHUP")) if s is not None)


def main(argv=None) -> int:
    parser = build_parser(sys.argv[1:] if argv is None else list(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: usage errors (exit 2, one line) and --help (exit 0)
        return exc.code if isinstance(exc.code, int) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    previous = {}
    try:
        for s in HANDLED_SIGNALS:
            previous[s] = signal.signal(s, _on_signal)
    except ValueError:  # not the main thread: leave signals alone
        pass
    try:
        return _run(args)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _run(args) -> int:
    try:
        return int(args.func(args) or 0)
    except CornerTilesError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except _Terminated as exc:
        print(f"error: terminated ({signal.Signals(exc.signum).name})", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout went away (| head): stop quietly
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        print("error: the output pipe was closed", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        what = errno.errorcode.get(exc.errno, "") if exc.errno else ""
        print(f"error: {_one_line(exc.strerror or exc)}{where}" + (f" ({what})" if what else ""),
              file=sys.stderr)
        return 2
    except MemoryError:
        print("error: out of memory; use a smaller region, window or image", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: still one line, and no partial output (writers clean up)
        if os.environ.get("CORNER_TILES_DEBUG"):
            raise
        print(f"error: internal error ({type(exc).__name__}: {_one_line(exc)}); please report it "
              "(CORNER_TILES_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 2
