# SPDX-License-Identifier: GPL-3.0-or-later
"""One way to write every output of the project: complete or not at all.

Every file or folder ``core`` writes (CLI outputs, texture tile sets, point tile sets, packings,
images) goes through this module:

* :func:`check_output` -- what the path names, checked before any work is done: ``-`` (stdout, only
  where the caller allows it), a path ending in ``/`` (a folder name: refused for files), a
  symlink (written *through*: the link stays, its target gets the new content), an existing
  FIFO, device, socket or folder (refused: only regular files are replaced), ``no_clobber``
  (refuse any existing output), a missing output folder, a file name longer than the file system
  allows, and a folder we cannot create files in (probed).
* :class:`AtomicFile` (also a context manager, :func:`atomic_write`) -- the content goes to a short
  hidden temporary name in the same folder, ``.<first 24 chars of the name>~ct<pid>.<tag>.part``
  (never longer than 64 bytes, so a target name of up to the file system's limit works), is
  flushed and fsynced, then renamed over the target (``os.replace``: atomic on POSIX and
  Windows). On any failure, signal or Ctrl-C the temporary file is removed and an earlier output
  stays as it was.
* :class:`AtomicDir` -- the same for a folder (a texture tile set): filled under a temporary name,
  then swapped in (two renames with signals held off in between).
* :func:`clean_stale_parts` -- every new write first removes the parts in its folder that a dead
  process of ours left behind (killed with SIGKILL, power loss): names that match the pattern
  above, written on this host (the 4-hex ``tag`` starts with a hash of the host name), whose
  process id no longer exists (on Windows, where no such probe exists, parts are left). Parts of
  the pre-0.1.0 writers (``.<name>.part-<pid>``) are cleaned the same way.

Errors: every ``OSError`` while writing (read-only folder, disk full ``ENOSPC``, ``EFBIG`` from
``ulimit -f``, name too long, ...) becomes :class:`core.errors.OutputError` (a
``CornerTilesError`` *and* an ``OSError``) whose message names the user's path and the problem
in words.

Signals: the CLI (``core.cli``) turns SIGTERM and SIGHUP into an exception, so the cleanup above
runs; the library itself never installs signal handlers (Blender has its own).
"""

from __future__ import annotations

import errno as _errno
import io
import os
import re
import shutil
import signal
import socket
import stat
import sys
import zlib
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .errors import CornerTilesError, OutputError

STDOUT = "-"
PART_SUFFIX = ".part"
_STEM_CHARS = 24
_POSIX = os.name == "posix"
_HOST = f"{zlib.crc32(socket.gethostname().encode('utf-8', 'replace')) & 0xFFFF:04x}"
# .<stem>~ct<pid>.<host 4 hex><random 4 hex>.part (files) / .ctdir (folders). A replaced folder is
# moved aside as .ctold for an instant and is never cleaned automatically: after a crash in that
# instant it is the only copy of the earlier output.
_PART_RE = re.compile(r"^\..*~ct(\d+)\.([0-9a-f]{4})[0-9a-f]{4}\.(part|ctdir)$", re.S)
_LEGACY_RE = re.compile(r"^\..+\.part-(\d+)$", re.S)  # scatter / points region before 0.1.0
# fsync before the rename (durable output after a crash); tests may turn it off for speed
FSYNC = True

_REASONS = {
    _errno.ENOSPC: "the disk is full",
    _errno.EFBIG: "the file is larger than this process may write (file size limit, e.g. ulimit -f)",
    _errno.EROFS: "the file system is read-only",
    _errno.EACCES: "permission denied",
    _errno.EPERM: "operation not permitted",
    _errno.ENAMETOOLONG: "the file name is too long for this file system",
    _errno.ENOTDIR: "a part of the path is a file, not a folder",
    _errno.ENOENT: "the folder does not exist or cannot hold new files",
    _errno.EISDIR: "it is a folder",
    _errno.ELOOP: "too many levels of symbolic links",
    _errno.EXDEV: "the temporary file and the target are on different file systems",
    _errno.EBUSY: "it is in use (a mount point or locked)",
    _errno.EIO: "input/output error (failing disk or network file system)",
}
if hasattr(_errno, "EDQUOT"):
    _REASONS[_errno.EDQUOT] = "the disk quota is exceeded"


def reason(exc: OSError) -> str:
    """The problem of an ``OSError`` in words (no file name)."""
    return _REASONS.get(exc.errno, exc.strerror or str(exc) or type(exc).__name__)


def output_error(given, exc: OSError, option: str | None = None) -> OutputError:
    """``OutputError`` for a failed write of the user's path ``given``."""
    where = f"{option} {given}" if option else f"{given}"
    return OutputError(f"cannot write {where}: {reason(exc)}", exc.errno, str(given))


# ----------------------------------------------------------------------------- the target

@dataclass(frozen=True)
class Target:
    """A checked output: ``given`` as the user wrote it, ``path`` the file or folder to replace
    (symlinks followed), ``stdout`` for ``-``, ``exists`` whether ``path`` is already there."""

    given: str
    path: Path | None
    stdout: bool = False
    exists: bool = False
    option: str | None = None
    kind: str = "file"

    def label(self) -> str:
        return f"{self.option} {self.given}" if self.option else self.given


def _kind_of(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (AttributeError, ValueError, OSError):
        return 255


def check_output(path, *, option: str | None = "--out", kind: str = "file", no_clobber: bool = False,
                 allow_stdout: bool = False, probe: bool = True) -> Target:
    """Check an output path before any work is done (module docstring); returns a :class:`Target`.

    ``kind``: "file" or "dir". ``allow_stdout``: ``-`` means stdout (files only). ``probe``: create
    and remove a temporary name in the output folder (finds read-only folders and ``/proc``).
    Raises :class:`OutputError` naming ``path`` (and ``option``) and the problem.
    """
    given = os.fspath(path) if path is not None else ""
    if isinstance(given, bytes):
        given = os.fsdecode(given)
    where = f"{option} {given}" if option else given
    if given == "":
        raise OutputError(f"{option or 'output'}: give a file name" if kind == "file" else
                          f"{option or 'output'}: give a folder name")
    if given == STDOUT:
        if kind == "file" and allow_stdout:
            return Target(given, None, stdout=True, option=option, kind=kind)
        what = "a tile set is a folder and" if kind == "dir" else "this output"
        raise OutputError(f"{where}: {what} cannot go to stdout; give a {'folder' if kind == 'dir' else 'file'} name")
    if "\0" in given:
        raise OutputError(f"{where!r}: the name contains a NUL character")
    seps = (os.sep,) + ((os.altsep,) if os.altsep else ())
    if given.endswith(seps):
        if kind == "file":
            raise OutputError(f"{where}: ends in '{given[-1]}', so it names a folder; give a file name")
        given_path = Path(given.rstrip("".join(seps)) or given)
    else:
        given_path = Path(given)
    try:
        parent_is_dir = given_path.parent.is_dir()
    except OSError:
        parent_is_dir = False
    if parent_is_dir:
        _check_name_length(where, given_path)
    # symlinks are written through: replace what the link points at, keep the link
    try:
        is_link = given_path.is_symlink()
        real = Path(os.path.realpath(given_path)) if is_link else given_path
    except OSError as exc:
        raise output_error(given, exc, option) from None
    if is_link and no_clobber:
        raise OutputError(f"{where}: already exists (a symbolic link; --no-clobber)")
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise OutputError(f"{where}: a part of the path is a file, not a folder") from None
    except OSError as exc:
        if exc.errno == _errno.ENAMETOOLONG and real.parent.is_dir():
            _check_name_length(where, real)
        raise output_error(given, exc, option) from None
    if st is not None:
        bad = _kind_of(st.st_mode)
        if kind == "file" and bad:
            raise OutputError(f"{where}: is {bad}, not a regular file; only regular files are replaced"
                              + (" (use - for stdout)" if allow_stdout and bad != "a folder" else ""))
        if kind == "dir" and not stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{where}: exists and is not a folder")
        if no_clobber:
            raise OutputError(f"{where}: already exists (--no-clobber)")
    shown_parent = given_path.parent if not is_link else real.parent
    parent = real.parent
    try:
        pst = os.stat(parent)
    except (FileNotFoundError, NotADirectoryError):
        pst = None
    except OSError as exc:
        raise output_error(given, exc, option) from None
    if pst is None or not stat.S_ISDIR(pst.st_mode):
        if pst is None and _has_file_ancestor(parent):
            raise OutputError(f"{where}: a part of the path is a file, not a folder")
        raise OutputError(f"output folder {shown_parent} does not exist" if pst is None else
                          f"{where}: {shown_parent} is a file, not a folder")
    _check_name_length(where, real)
    target = Target(given, real, exists=st is not None, option=option, kind=kind)
    if probe:
        _probe(target)
    return target


def _check_name_length(where: str, real: Path) -> None:
    limit = _name_max(real.parent)
    n = len(os.fsencode(real.name))
    if n > limit:
        raise OutputError(f"{where}: the file name is {n} bytes long; this file system allows at most {limit}",
                          _errno.ENAMETOOLONG, where)


def _has_file_ancestor(p: Path) -> bool:
    """Whether the nearest existing ancestor of ``p`` is something other than a folder."""
    for q in (p, *p.parents):
        try:
            st = os.stat(q)
        except FileNotFoundError:
            continue
        except OSError:
            return True
        return not stat.S_ISDIR(st.st_mode)
    return False


def _claim_part(t, suffix: str, create):
    """Make a fresh temporary part next to target ``t`` with ``create(path)`` (exclusive: a file or a
    folder), after removing stale parts of dead runs there; returns (path, what ``create`` gave)."""
    folder = t.path.parent
    clean_stale_parts(folder)
    limit = _name_max(folder)
    for _ in range(8):
        tmp = folder / _part_name(t.path.name, suffix, limit)
        try:
            return tmp, create(tmp)
        except FileExistsError:
            continue
        except OSError as exc:
            raise output_error(t.given, exc, t.option) from None
    raise OutputError(f"{t.label()}: cannot find a free temporary name in {folder}")


def _part_name(name: str, suffix: str = PART_SUFFIX, limit: int = 255) -> str:
    stem = name[:_STEM_CHARS]
    while len(os.fsencode(stem)) > _STEM_CHARS:  # multi-byte characters
        stem = stem[:-1]
    tail = f"~ct{os.getpid()}.{_HOST}{os.urandom(2).hex()}{suffix}"
    stem = stem[: max(0, limit - 1 - len(tail))]
    return f".{stem}{tail}"


def _probe(target: Target) -> None:
    folder = target.path.parent
    clean_stale_parts(folder)
    tmp = folder / _part_name(target.path.name, limit=_name_max(folder))
    try:
        if target.kind == "dir":
            os.mkdir(tmp, 0o700)
            os.rmdir(tmp)
        else:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
            os.close(fd)
            os.unlink(tmp)
    except OSError as exc:
        raise output_error(target.given, exc, target.option) from None


# ----------------------------------------------------------------------------- stale parts

def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if not _POSIX:  # os.kill(pid, 0) is not a probe on Windows
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError, OverflowError):
        return True
    return True


def clean_stale_parts(folder) -> list[str]:
    """Remove the temporary files and folders a dead process of ours left in ``folder``
    (module docstring); returns their names. Never raises."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _PART_RE.match(entry.name)
        if m:
            if m.group(2) != _HOST or _alive(int(m.group(1))):
                continue
        else:
            m = _LEGACY_RE.match(entry.name)
            if not m or _alive(int(m.group(1))):
                continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            removed.append(entry.name)
        except OSError:
            pass
    return removed


# ----------------------------------------------------------------------------- files

def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _new_mode(target: Target) -> int:
    if target.exists:
        try:
            return stat.S_IMODE(os.stat(target.path).st_mode)
        except OSError:
            pass
    return (0o777 if target.kind == "dir" else 0o666) & ~_umask()


@contextmanager
def _signals_held():
    """Hold off SIGTERM / SIGHUP / SIGINT (POSIX) while a few renames run."""
    sigs = {s for s in (getattr(signal, n, None) for n in ("SIGTERM", "SIGHUP", "SIGINT")) if s}
    if not (_POSIX and hasattr(signal, "pthread_sigmask")):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _fsync_dir(folder: Path) -> None:
    if not (FSYNC and _POSIX):
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class _Guarded:
    """A binary file whose OSErrors become :class:`OutputError` naming the user's path."""

    def __init__(self, fh, target: Target) -> None:
        self._fh = fh
        self._target = target

    def _fail(self, exc):
        return output_error(self._target.given, exc, self._target.option)

    def write(self, data):
        try:
            return self._fh.write(data)
        except OSError as exc:
            raise self._fail(exc) from None

    def flush(self):
        try:
            self._fh.flush()
        except OSError as exc:
            raise self._fail(exc) from None

    def seek(self, *a):
        try:
            return self._fh.seek(*a)
        except OSError as exc:
            raise self._fail(exc) from None

    def tell(self):
        return self._fh.tell()

    def read(self, *a):  # write-only; present so numpy's savez takes this for a file object
        raise io.UnsupportedOperation("read")

    def seekable(self):
        try:
            return self._fh.seekable()
        except (OSError, ValueError):
            return False

    def writable(self):
        return True

    @property
    def closed(self):
        return self._fh.closed

    @property
    def name(self):
        return self._target.given


class AtomicFile:
    """Write one output file completely or not at all (module docstring).

    ``f = AtomicFile(path, ...)``; ``f.write(bytes)`` (or pass ``f.fh``, a binary file object, to
    ``np.save`` and friends); then ``f.commit()`` or, on any failure, ``f.abort()``. As a context
    manager it commits on success and aborts on any exception. ``path`` may be a :class:`Target`
    from :func:`check_output`; otherwise it is checked here (same keywords). ``-`` writes to
    ``sys.stdout.buffer`` when ``allow_stdout``; ``binary`` output is not written to a terminal.
    """

    def __init__(self, path, *, option: str | None = "--out", no_clobber: bool = False,
                 allow_stdout: bool = False, binary: bool = True) -> None:
        if isinstance(path, Target):
            self.target = path
        else:
            self.target = check_output(path, option=option, no_clobber=no_clobber,
                                       allow_stdout=allow_stdout, probe=False)
        self.no_clobber = no_clobber
        self.tmp: Path | None = None
        self._raw = None
        self.done = False
        t = self.target
        if t.stdout:
            out = getattr(sys.stdout, "buffer", None)
            if out is None:
                raise OutputError(f"{t.label()}: stdout cannot take bytes here")
            if binary and _isatty(sys.stdout):
                raise OutputError(f"{t.label()}: will not write binary data to a terminal; redirect stdout "
                                  "(> FILE or | program) or give a file name")
            self.fh = _Guarded(out, t)
            return
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
        tmp, fd = _claim_part(t, PART_SUFFIX, lambda p: os.open(p, flags, 0o600))
        self.tmp = tmp
        self._raw = os.fdopen(fd, "wb")
        self.fh = _Guarded(self._raw, t)

    # -- writing
    def write(self, data) -> int:
        return self.fh.write(data)

    @property
    def path(self) -> Path | None:
        return self.target.path

    def commit(self) -> None:
        """Flush, fsync, and rename the temporary file over the target."""
        if self.done:
            return
        t = self.target
        if t.stdout:
            self.fh.flush()
            self.done = True
            return
        try:
            self._raw.flush()
            if FSYNC:
                os.fsync(self._raw.fileno())
            if _POSIX:
                os.fchmod(self._raw.fileno(), _new_mode(t))
            self._raw.close()
            with _signals_held():
                if self.no_clobber:
                    self._link_in()
                else:
                    os.replace(self.tmp, t.path)
                self.done = True
                self.tmp = None
        except OSError as exc:
            self.abort()
            if isinstance(exc, OutputError):
                raise
            raise output_error(t.given, exc, t.option) from None
        except BaseException:
            self.abort()
            raise
        _fsync_dir(t.path.parent)

    def _link_in(self) -> None:
        """Put the part in place only if the target still does not exist (race-free where the file
        system has hard links)."""
        t = self.target
        try:
            os.link(self.tmp, t.path)
        except FileExistsError:
            raise OutputError(f"{t.label()}: already exists (--no-clobber)") from None
        except OSError:  # no hard links here (FAT, some network file systems): check, then rename
            if os.path.lexists(t.path):
                raise OutputError(f"{t.label()}: already exists (--no-clobber)") from None
            os.replace(self.tmp, t.path)
            return
        os.unlink(self.tmp)

    def abort(self) -> None:
        """Close and remove the temporary file (the target is untouched). Never raises."""
        if self._raw is not None:
            try:
                self._raw.close()
            except OSError:
                pass
        if self.tmp is not None:
            try:
                os.unlink(self.tmp)
            except OSError:
                pass
            self.tmp = None
        self.done = True

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
        else:
            self.abort()
        return False


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


@contextmanager
def atomic_write(path, **kw):
    """``with atomic_write(path) as fh: fh.write(...)``: :class:`AtomicFile` as a context manager
    yielding its binary file object."""
    f = AtomicFile(path, **kw)
    try:
        yield f.fh
    except BaseException:
        f.abort()
        raise
    f.commit()


def write_bytes(path, data: bytes, **kw) -> Path | None:
    """Write ``data`` to ``path`` atomically; returns the path written (None for stdout)."""
    with AtomicFile(path, **kw) as f:
        f.write(data)
    return f.path


def write_text(path, text: str, **kw) -> Path | None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    kw.setdefault("binary", False)
    return write_bytes(path, text.encode("utf-8"), **kw)


# ----------------------------------------------------------------------------- folders

class AtomicDir:
    """Fill a folder completely or not at all: ``with AtomicDir(out) as tmp: write files into tmp``.

    On success the temporary folder replaces ``out`` (an existing folder there is moved aside,
    the new one renamed in, the old one removed; signals are held off between the two renames and
    the old folder is put back if the second fails). On failure the temporary folder is removed
    and ``out`` is untouched. ``path`` may be a :class:`Target` from ``check_output(kind="dir")``.
    """

    def __init__(self, path, *, option: str | None = None, no_clobber: bool = False) -> None:
        self.target = path if isinstance(path, Target) else check_output(
            path, option=option, kind="dir", no_clobber=no_clobber, probe=False)
        self.no_clobber = no_clobber
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        t = self.target
        tmp, _ = _claim_part(t, ".ctdir", lambda p: os.mkdir(p, 0o700))
        self.tmp = tmp
        return tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.abort()
            if isinstance(exc, OSError) and exc.errno is not None:  # name the user's folder, not ours
                raise output_error(self.target.given, exc, self.target.option) from None
            return False
        try:
            self.commit()
        except BaseException:
            self.abort()
            raise
        return False

    def commit(self) -> None:
        t = self.target
        try:
            if _POSIX:
                os.chmod(self.tmp, _new_mode(t))
            for p in self.tmp.iterdir() if FSYNC and _POSIX else ():
                try:
                    fd = os.open(p, os.O_RDONLY)
                    try:
                        os.fsync(fd)
                    finally:
                        os.close(fd)
                except OSError:
                    pass
            with _signals_held():
                if os.path.lexists(t.path):
                    if self.no_clobber:
                        raise OutputError(f"{t.label()}: already exists (--no-clobber)")
                    old = t.path.parent / _part_name(t.path.name, ".ctold", _name_max(t.path.parent))
                    os.rename(t.path, old)
                    try:
                        os.rename(self.tmp, t.path)
                    except BaseException:
                        os.rename(old, t.path)
                        raise
                    self.tmp = None
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    os.rename(self.tmp, t.path)
                    self.tmp = None
        except OutputError:
            raise
        except OSError as exc:
            raise output_error(t.given, exc, t.option) from None
        _fsync_dir(t.path.parent)

    def abort(self) -> None:
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None


def info_stream(target: Target):
    """Where a command's "wrote ..." line goes: stderr when the output itself is stdout."""
    return sys.stderr if target.stdout else sys.stdout


__all__ = ["STDOUT", "Target", "check_output", "AtomicFile", "AtomicDir", "atomic_write", "write_bytes",
           "write_text", "clean_stale_parts", "output_error", "reason", "info_stream", "CornerTilesError"]
