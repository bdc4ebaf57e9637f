# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m core texture``: output names, folders, modes, progress output."""

from __future__ import annotations

import pytest
import skimage.data

from core.cli import main
from core.texture import build_tileset, load_example


@pytest.fixture(scope="module")
def tset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ts") / "set"
    build_tileset([load_example(skimage.data.gravel()[:96, :96], name="gravel")], 2, 16, seed=2, out=out)
    return out


@pytest.mark.parametrize("name", ["x.jpg", "x.xyz", "x"])
def test_preview_refuses_non_png_names(tset, tmp_path, cli_error, name):
    out = tmp_path / name
    err = cli_error(["texture", "preview", str(tset), "--cells", "2", "2", "--scale", "8", "--out", str(out)])
    assert name in err and ".png" in err
    assert list(tmp_path.iterdir()) == []


def test_preview_png_is_png(tset, tmp_path, capsys):
    out = tmp_path / "X.PNG"
    assert main(["texture", "preview", str(tset), "--cells", "2", "2", "--scale", "8", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_built_set_folder_has_the_usual_mode(tset, tmp_path):
    import os
    mask = os.umask(0o022)
    os.umask(mask)
    assert (tset.stat().st_mode & 0o777) == 0o755 & ~mask
    old = os.umask(0o027)
    try:
        out = tmp_path / "set2"
        build_tileset([load_example(skimage.data.gravel()[:96, :96], name="gravel")], 2, 16, seed=2, out=out)
    finally:
        os.umask(old)
    assert (out.stat().st_mode & 0o777) == 0o750


def test_build_prints_fractions_on_stderr_and_one_line_on_stdout(tmp_path, capsys):
    import re
    from core.texture.imageio import write_png
    src = tmp_path / "g.png"
    write_png(src, skimage.data.gravel()[:96, :96])
    out = tmp_path / "set"
    assert main(["texture", "build", "--example", str(src), "--colors", "2", "--tile-size", "16",
                 "--out", str(out)]) == 0
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"wrote {out.resolve()}")
    err = cap.err.splitlines()
    assert err and all(re.fullmatch(r"building: [a-z]+ (25|50|75|100)%", ln) for ln in err), err
    assert "building: corners 100%" in err and "building: write 100%" in err


def test_build_progress_on_a_terminal_is_one_updating_line():
    import io
    from core.texture.cli import BuildProgress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    s = Tty()
    p = BuildProgress(s)
    for stage in ("read", "corners", "tiles"):
        for k in range(5):
            p(stage, k / 4)
    assert "\n" not in s.getvalue()
    assert s.getvalue().split("\r")[-1].strip() == "building: tiles 100%"
    p.close()
    assert s.getvalue().split("\r")[-2].strip() == "" and s.getvalue().endswith("\r")
