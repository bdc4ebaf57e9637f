"""``python -m core``: the command-line front end.

Each feature module contributes a sub-command through ``add_parser(subparsers)``; the parser it adds
sets ``func(args) -> int``. User errors (:class:`core.errors.CornerTilesError`, bad files) print one
line ``error: ...`` and exit 2; argparse usage errors exit 2 as well.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from .errors import CornerTilesError

# module path -> imported lazily so one broken feature does not take the whole CLI down
SUBCOMMAND_MODULES = (
    "core.tiling_cli",
    "core.points.cli",
    "core.texture.cli",
    "core.scatter_cli",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one clear line, no usage dump
        self.exit(2, f"error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m core", description="Corner Tiles command line.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):  # feature not present in this checkout
                continue
            raise
        mod.add_parser(sub)
    return parser


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised as a KeyboardInterrupt so the commands' cleanup (partial files) runs."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        previous = None
    try:
        return _run(args)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(args) -> int:
    try:
        return int(args.func(args) or 0)
    except CornerTilesError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"error: {exc.strerror or exc}: {exc.filename}", file=sys.stderr)
        return 2
    except _Terminated:
        print("error: terminated (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
