# SPDX-License-Identifier: GPL-3.0-or-later
"""Streaming writers of scatter rows (:data:`core.distribution.engine.DTYPE` chunks): csv, npy, json.

Each writer goes through :class:`core.atomic.AtomicFile` (a temporary file renamed over the target
on :meth:`commit`, removed on :meth:`abort`), takes one chunk at a time and keeps nothing but a
count, so memory does not grow with the output.
"""

from __future__ import annotations

import json

import numpy as np

FORMATS = ("csv", "npy", "json")
JSON_FORMAT = "corner-tiles-scatter"
JSON_VERSION = 1


class _Writer:
    """Streams :data:`core.distribution.DTYPE` chunks to one output (temporary until :meth:`commit`;
    :class:`core.atomic.AtomicFile`)."""

    BINARY = False  # text formats may go to a terminal (--out -); npy may not

    def __init__(self, target, layer_names: list[str], meta: dict) -> None:
        from ..atomic import AtomicFile
        self.file = AtomicFile(target, binary=self.BINARY)
        self.path = self.file.path
        self.names = layer_names
        self.meta = meta
        self.count = 0
        self.fh = self.file.fh
        try:
            self.start()
        except BaseException:
            self.file.abort()
            raise

    def start(self) -> None:
        pass

    def write(self, chunk: np.ndarray) -> None:
        raise NotImplementedError

    def finish(self) -> None:
        pass

    def commit(self) -> None:
        self.finish()
        self.file.commit()

    def abort(self) -> None:
        self.file.abort()


class CsvWriter(_Writer):
    def start(self) -> None:
        self.fh.write((",".join(_fields()) + "\n").encode())

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        names = np.asarray(self.names, dtype=object)[chunk["layer"]]
        rows = zip(chunk["x"].tolist(), chunk["y"].tolist(), chunk["rotation"].tolist(),
                   chunk["scale"].tolist(), names.tolist(), chunk["id"].tolist())
        self.fh.write("".join("%r,%r,%r,%r,%s,%d\n" % r for r in rows).encode())
        self.count += len(chunk)


class JsonWriter(_Writer):
    def start(self) -> None:
        head = dict(self.meta, format=JSON_FORMAT, version=JSON_VERSION, fields=list(_fields()))
        text = json.dumps(head, indent=1)
        self.fh.write((text[:-2] + ',\n "instances": [').encode())

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        names = np.asarray([json.dumps(n) for n in self.names], dtype=object)[chunk["layer"]]
        rows = zip(chunk["x"].tolist(), chunk["y"].tolist(), chunk["rotation"].tolist(),
                   chunk["scale"].tolist(), names.tolist(), chunk["id"].tolist())
        sep = "\n  " if self.count == 0 else ",\n  "
        self.fh.write((sep + ",\n  ".join("[%r, %r, %r, %r, %s, %d]" % r for r in rows)).encode())
        self.count += len(chunk)

    def finish(self) -> None:
        self.fh.write(f'\n ],\n "count": {self.count}\n}}\n'.encode())


class NpyWriter(_Writer):
    """A ``.npy`` file (format 1.0) whose header is rewritten with the final count at the end."""

    BINARY = True

    def _header(self, n: int) -> bytes:
        from .engine import DTYPE
        d = "{'descr': %r, 'fortran_order': False, 'shape': (%d,), }" % (np.lib.format.dtype_to_descr(DTYPE), n)
        return d.encode("latin1")

    def start(self) -> None:
        # room for any count: pad to the length of the largest header, aligned to 64 bytes
        longest = len(self._header(10 ** 18)) + 1
        self.header_len = ((10 + longest + 63) // 64) * 64 - 10
        self._write_header(0)

    def _write_header(self, n: int) -> None:
        h = self._header(n)
        h = h + b" " * (self.header_len - len(h) - 1) + b"\n"
        self.fh.write(b"\x93NUMPY\x01\x00" + np.uint16(self.header_len).tobytes() + h)

    def write(self, chunk: np.ndarray) -> None:
        if len(chunk):
            self.fh.write(np.ascontiguousarray(chunk).tobytes())
            self.count += len(chunk)

    def finish(self) -> None:
        self.fh.seek(0)
        self._write_header(self.count)


WRITERS = {"csv": CsvWriter, "npy": NpyWriter, "json": JsonWriter}


def _fields():
    from .engine import FIELDS
    return FIELDS
