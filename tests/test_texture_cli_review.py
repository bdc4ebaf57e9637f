"""Review fixes of ``python -m core texture``: output names, folders, modes, progress output."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data

from core.cli import main
from core.texture import build_tileset, load_example


@pytest.fixture(scope="module")
def tset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ts") / "set"
    build_tileset([load_example(skimage.data.gravel()[:96, :96], name="gravel")], 2, 16, seed=2, out=out)
    return out


def _err(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("error: ") and "\n" not in err
    return err


@pytest.mark.parametrize("name", ["x.jpg", "x.xyz", "x"])
def test_preview_refuses_non_png_names(tset, tmp_path, capsys, name):
    out = tmp_path / name
    err = _err(capsys, ["texture", "preview", str(tset), "--cells", "2", "2", "--scale", "8", "--out", str(out)])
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
