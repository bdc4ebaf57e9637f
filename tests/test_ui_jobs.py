# SPDX-License-Identifier: GPL-3.0-or-later
"""addon.jobs without Blender: a worker thread reports progress, can be cancelled, hands back its
result or error; the same work runs in the calling thread for background mode.

``addon/jobs.py`` imports no bpy, so it is loaded here straight from its file.
"""

from __future__ import annotations

import importlib.util
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load_jobs():
    spec = importlib.util.spec_from_file_location("corner_tiles_jobs_plain", ROOT / "addon" / "jobs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


jobs = _load_jobs()


def test_overall_fraction_is_monotone_over_the_core_stages():
    seq = [(name, f) for name, _share in jobs.STAGES for f in (0.0, 0.5, 1.0)]
    values = [jobs.overall_fraction(n, f) for n, f in seq]
    assert values == sorted(values)
    assert values[0] == 0.0 and values[-1] == pytest.approx(1.0)
    assert jobs.overall_fraction("something else", 0.3) == pytest.approx(0.3)
    assert jobs.overall_fraction("read", 7.0) == pytest.approx(jobs.STAGES[0][1])  # clamped


def test_thread_reports_progress_and_result():
    step = threading.Event()
    go_on = threading.Event()
    seen_threads = []

    def work(progress, cancel):
        seen_threads.append(threading.current_thread())
        progress("corners", 1.0)
        step.set()
        assert go_on.wait(10)
        progress("write", 1.0)
        return "the/result"

    job = jobs.Job(work, name="test").start()
    assert step.wait(10)
    snap = job.snapshot()
    assert snap["state"] == "running" and snap["stage"] == "corners" and not job.done
    assert snap["fraction"] == pytest.approx(jobs.overall_fraction("corners", 1.0))
    assert snap["label"] == jobs.STAGE_LABELS["corners"]
    go_on.set()
    assert job.wait(10)
    assert job.state == "finished" and job.result == "the/result" and job.error is None
    assert job.fraction == 1.0
    assert seen_threads[0] is not threading.main_thread()


def test_cancel_stops_work_at_next_progress_report():
    started = threading.Event()
    reached = []

    def work(progress, cancel):
        started.set()
        for k in range(10_000):
            progress("tiles", k / 10_000)
            reached.append(k)
            threading.Event().wait(0.001)
        return "never"

    job = jobs.Job(work, name="test").start()
    assert started.wait(10)
    job.request_cancel()
    assert job.cancel_requested() and job.wait(10)
    assert job.state == "cancelled" and isinstance(job.error, jobs.JobCancelled)
    assert job.result is None and len(reached) < 10_000


def test_cancel_via_cancel_callback_and_late_cancel():
    def polite(progress, cancel):
        while not cancel():
            threading.Event().wait(0.001)
        raise RuntimeError("stopped on request")  # whatever the work raises once cancelled

    job = jobs.Job(polite).start()
    job.request_cancel()
    assert job.wait(10) and job.state == "cancelled"

    # finished its work although cancel came in meanwhile: still counts as cancelled
    gate = threading.Event()
    job2 = jobs.Job(lambda progress, cancel: gate.wait(10) and "done").start()
    job2.request_cancel()
    gate.set()
    assert job2.wait(10) and job2.state == "cancelled" and job2.result == "done"


def test_errors_reach_the_main_thread():
    class Boom(ValueError):
        pass

    def work(progress, cancel):
        progress("read", 0.5)
        raise Boom("example.png: too small")

    job = jobs.Job(work).start()
    assert job.wait(10)
    assert job.state == "failed" and isinstance(job.error, Boom) and "too small" in str(job.error)
    assert "Boom" in job.traceback

    sync = jobs.Job(work)
    with pytest.raises(Boom, match="too small"):
        sync.run()
    assert sync.state == "failed" and sync.done


def test_run_is_synchronous_in_the_calling_thread():
    calls = []

    def work(progress, cancel):
        calls.append(threading.current_thread())
        progress("atlas", 0.5)
        return 42

    job = jobs.Job(work)
    assert job.run() == 42 and job.done and job.state == "finished"
    assert calls == [threading.current_thread()]
    with pytest.raises(RuntimeError):
        job.start()  # a job runs once
    with pytest.raises(RuntimeError):
        job.run()


def test_registry_of_running_jobs():
    gate = threading.Event()
    job = jobs.Job(lambda progress, cancel: gate.wait(10)).start()
    jobs.set_current("k", job)
    assert jobs.current("k") is job
    gate.set()
    job.wait(10)
    assert jobs.current("k") is None  # ended jobs are not "current"

    stuck = jobs.Job(lambda progress, cancel: [progress("tiles", 0) or threading.Event().wait(0.001)
                                               for _ in iter(int, 1)])
    stuck.start()
    jobs.set_current("k", stuck)
    jobs.cancel_all()
    assert stuck.done and stuck.state == "cancelled" and jobs.current("k") is None
