# SPDX-License-Identifier: GPL-3.0-or-later
"""Long-running work (tile-set builds) off Blender's main thread, with progress and cancel.

A :class:`Job` runs ``work(progress, cancel)`` -- a plain Python function that must not touch
``bpy`` -- either in a worker thread (:meth:`Job.start`, the interactive UI) or in the calling
thread (:meth:`Job.run`, background mode, scripts and tests). The worker only writes the job's own
fields under a lock; the main thread reads them with :meth:`Job.snapshot` (the modal operator in
``operators_tileset`` does so on a timer and copies them into ``WindowManager.corner_tiles_job``
for the panel). Everything that touches Blender data happens in the main thread, before the job
starts (gathering pixels) and after it ends (making node groups, packing images).

Cancelling: :meth:`Job.request_cancel` sets an event; ``cancel()`` returns True from then on, and
the ``progress`` callback raises :class:`JobCancelled` at the next report, so work that only
reports progress stops too.

This module imports no ``bpy``: the tests drive it without Blender.
"""

from __future__ import annotations

import threading
import traceback

# Stages reported by core.texture.build_tileset, in order, with their share of the build time:
# measured on skimage's gravel (512 px, C = 2) with 128 and 256 px tiles (tiles 0.75-0.76,
# corners 0.10-0.17, atlas 0.04-0.14, read and edges <= 0.015); "write" (the PNG files, written
# by api.build_tileset) is a guess. Unknown stages fall back to their own fraction.
STAGES = (("read", 0.02), ("corners", 0.12), ("edges", 0.02), ("tiles", 0.72), ("atlas", 0.09),
          ("write", 0.03))

STAGE_LABELS = {"read": "Reading examples", "corners": "Corner patches", "edges": "Edge seams",
                "tiles": "Tile centres", "atlas": "Packing the atlas", "write": "Writing files",
                "group": "Making the node group", "queued": "Starting"}


class JobCancelled(Exception):
    """Raised inside the work function (from ``progress``) once a cancel was requested."""


def overall_fraction(stage: str, fraction: float) -> float:
    """Progress of the whole build in [0, 1] from a stage name and the fraction of that stage."""
    f = min(max(float(fraction), 0.0), 1.0)
    start = 0.0
    for name, share in STAGES:
        if name == stage:
            return min(start + share * f, 1.0)
        start += share
    return f


class Job:
    """One piece of work with thread-safe progress, cancel, result and error.

    States: ``"queued"`` -> ``"running"`` -> ``"finished"`` | ``"cancelled"`` | ``"failed"``.
    """

    def __init__(self, work, name: str = "job"):
        self._work = work
        self.name = name
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self.state = "queued"
        self.stage = "queued"
        self.fraction = 0.0   # overall, in [0, 1]
        self.result = None
        self.error: BaseException | None = None
        self.traceback = ""

    # -- called from the work function (any thread) --------------------------------------------
    def progress(self, stage: str, fraction: float) -> None:
        if self._cancel.is_set():
            raise JobCancelled(f"{self.name} was cancelled")
        with self._lock:
            self.stage = str(stage)
            self.fraction = max(self.fraction, overall_fraction(stage, fraction))

    def cancel_requested(self) -> bool:
        return self._cancel.is_set()

    # -- called from the main thread ----------------------------------------------------------
    def request_cancel(self) -> None:
        self._cancel.set()

    def run(self):
        """Run the work in this thread; returns the result or raises its error."""
        if self._thread is not None or self.state != "queued":
            raise RuntimeError("a job can only run once")
        self._execute()
        if self.error is not None:
            raise self.error
        return self.result

    def start(self) -> "Job":
        """Run the work in a daemon worker thread and return at once."""
        if self._thread is not None or self.state != "queued":
            raise RuntimeError("a job can only run once")
        self._thread = threading.Thread(target=self._execute, name=f"corner_tiles {self.name}", daemon=True)
        self._thread.start()
        return self

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the job has ended (or ``timeout`` seconds passed); True if it ended."""
        return self._done.wait(timeout)

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def snapshot(self) -> dict:
        with self._lock:
            return {"state": self.state, "stage": self.stage, "fraction": self.fraction,
                    "label": STAGE_LABELS.get(self.stage, self.stage.capitalize()),
                    "cancel_requested": self._cancel.is_set()}

    # -- internals --------------------------------------------------------------------------
    def _execute(self) -> None:
        with self._lock:
            self.state = "running"
        try:
            result = self._work(self.progress, self.cancel_requested)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread, never lost
            with self._lock:
                cancelled = isinstance(exc, JobCancelled) or self._cancel.is_set()
                self.state = "cancelled" if cancelled else "failed"
                self.error = exc
                self.traceback = traceback.format_exc()
        else:
            with self._lock:
                if self._cancel.is_set():  # finished anyway, but the user no longer wants it
                    self.state = "cancelled"
                    self.error = JobCancelled(f"{self.name} was cancelled")
                else:
                    self.state = "finished"
                    self.fraction = 1.0
                self.result = result
        finally:
            self._done.set()


# ----------------------------------------------------------------------------- the running jobs

_running: dict[str, Job] = {}


def current(kind: str) -> Job | None:
    """The job of this kind that has not ended yet, if any."""
    job = _running.get(kind)
    return job if job is not None and not job.done else None


def set_current(kind: str, job: Job | None) -> None:
    if job is None:
        _running.pop(kind, None)
    else:
        _running[kind] = job


def cancel_all(timeout: float = 10.0) -> None:
    """Ask every running job to stop and wait for it (used by ``unregister``)."""
    for job in list(_running.values()):
        job.request_cancel()
    for job in list(_running.values()):
        job.wait(timeout)
    _running.clear()
