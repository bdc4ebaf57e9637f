# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core scatter`` killed with SIGTERM or SIGHUP mid-run leaves no partial output file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(os.name != "posix", reason="SIGTERM and SIGHUP are POSIX")
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_sigterm_removes_the_part_file(tmp_path, sig):
    sig = getattr(signal, sig)
    out = tmp_path / "big.npy"
    proc = subprocess.Popen(
        [sys.executable, "-m", "core", "scatter", "--region", "0", "0", "1000", "1000", "--spacing", "0.5",
         "--force", "--quiet", "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not any(p.name.startswith(".big.npy~ct") and p.name.endswith(".part") and p.stat().st_size > 0
                      for p in tmp_path.iterdir()):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the part file never appeared"
            time.sleep(0.02)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + sig
    assert err.strip().startswith("error: terminated (") and err.strip().count("\n") == 0
    assert list(tmp_path.iterdir()) == []


def test_main_restores_the_sigterm_handler(tmp_path):
    from core.cli import main
    before = signal.getsignal(signal.SIGTERM)
    assert main(["scatter", "--region", "0", "0", "2", "2", "--spacing", "0.5", "--quiet",
                 "--out", str(tmp_path / "s.npy")]) == 0
    assert signal.getsignal(signal.SIGTERM) is before
