# SPDX-License-Identifier: GPL-3.0-or-later
"""Every CLI command that writes a file refuses a missing output folder (like ``tiling``)."""

from __future__ import annotations

import pytest

from core.cli import main


@pytest.mark.parametrize("argv", [
    ["texture", "build", "--example", "skimage:gravel", "--colors", "2", "--tile-size", "16", "--out", "{m}/x"],
    ["texture", "preview", "{t}", "--out", "{m}/x.png"],
    ["points", "region", "--spacing", "0.2", "--region", "0", "0", "1", "1", "--out", "{m}/r.npy"],
    ["points", "optimize", "--method", "fpo", "--n", "8", "--out", "{m}/a.npy"],
    ["scatter", "--region", "0", "0", "1", "1", "--spacing", "0.2", "--out", "{m}/s.npy"],
])
def test_missing_output_folder_is_refused(tmp_path, capsys, argv):
    missing = tmp_path / "nonexistent"
    argv = [a.format(m=missing, t=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: output folder {missing} does not exist") and "\n" not in err
    assert list(tmp_path.iterdir()) == []
