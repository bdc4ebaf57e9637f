# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core points``: clear one-line errors, CSV/npy round trips."""

from __future__ import annotations

import numpy as np
import pytest

from core.cli import main
from core.points.cli import EXIT_CAPPED


def test_measure_empty_and_non_numeric_files(tmp_path, cli_error):
    empty = tmp_path / "empty.txt"
    empty.write_bytes(b"")
    assert "got 0" in cli_error(["points", "measure", str(empty)])
    assert "got 0" in cli_error(["points", "measure", "--open", str(empty)])
    bad = tmp_path / "bad.txt"
    bad.write_text("x y\nabc def\nghi jkl\n")
    assert "bad.txt" in cli_error(["points", "measure", str(bad)])
    strs = tmp_path / "s.npy"
    np.save(strs, np.array([["a", "b"], ["c", "d"]]))
    assert "s.npy" in cli_error(["points", "measure", str(strs)])


def test_measure_reads_region_csv_and_wide_npy(tmp_path, capsys):
    csv = tmp_path / "r.csv"
    assert main(["points", "region", "--spacing", "0.05", "--region", "0", "0", "1", "1",
                 "--out", str(csv)]) == 0
    assert csv.read_text().splitlines()[0].startswith("x,")
    capsys.readouterr()
    assert main(["points", "measure", "--open", str(csv)]) == 0
    out = capsys.readouterr().out
    pts = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert f"points: {len(pts)} " in out
    wide = tmp_path / "w.npy"
    np.save(wide, np.column_stack([pts[:, :2], np.arange(len(pts))]))
    assert main(["points", "measure", "--open", str(wide)]) == 0
    assert f"points: {len(pts)} " in capsys.readouterr().out


def test_optimize_writes_real_npy_and_text(tmp_path, capsys):
    npy = tmp_path / "a.npy"
    txt = tmp_path / "a.txt"
    assert main(["points", "optimize", "--method", "fpo", "--n", "16", "--iterations", "3",
                 "--out", str(npy)]) == EXIT_CAPPED  # 3 iterations stop 16 points short of the target
    assert main(["points", "optimize", "--method", "fpo", "--n", "16", "--iterations", "3",
                 "--out", str(txt)]) == EXIT_CAPPED
    arr = np.load(npy, allow_pickle=False)
    assert arr.shape == (16, 2) and arr.dtype == np.float64
    np.testing.assert_array_equal(arr, np.loadtxt(txt))
    assert ((arr >= 0) & (arr < 1)).all()


@pytest.mark.parametrize("content", [b"", b"this is not an image"])
def test_bad_density_image_is_one_line(tmp_path, cli_error, content):
    bad = tmp_path / "bad.png"
    bad.write_bytes(content)
    out = tmp_path / "r.npy"
    err = cli_error(["points", "region", "--spacing", "0.2", "--region", "0", "0", "1", "1",
                        "--density", str(bad), "--out", str(out)])
    # the one image reader's words (core.texture.imageio.read_image), one line, naming the file
    assert err.startswith(f"error: density image {bad}: ") and "\n" not in err
    assert "not a readable image" in err
    assert not out.exists()
    first = err
    out = tmp_path / "s.npy"
    err = cli_error(["scatter", "--region", "0", "0", "1", "1", "--spacing", "0.2",
                        "--density", str(bad), "--out", str(out)])
    assert err == first
    assert list(tmp_path.iterdir()) == [bad]


def test_region_interrupted_while_writing_leaves_no_file(tmp_path, capsys, monkeypatch):
    from core.points import region

    def broken_save(fh, arr):
        fh.write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(region.np, "save", broken_save)
    rc = main(["points", "region", "--spacing", "0.2", "--region", "0", "0", "1", "1",
               "--out", str(tmp_path / "r.npy")])
    assert rc == 130 and capsys.readouterr().err.strip() == "error: interrupted"
    assert list(tmp_path.iterdir()) == []
