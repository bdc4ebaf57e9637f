# SPDX-License-Identifier: GPL-3.0-or-later
"""An unchanged EXR file loaded in Blender is read from its pixels (core reads PNG, JPEG and TIFF
files itself; every other type Blender loads goes through ``image_to_array``): API, Build Tile Set
with an image in the file, and with an EXR file on disk."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.blender


def _save_exr(bpy, path: Path, w=80, h=72) -> Path:
    """A real EXR written by Blender (float RGBA, a gravel crop in R, G, B)."""
    import skimage.data

    g = skimage.data.gravel()[:h, :w].astype(np.float32) / 255.0
    img = bpy.data.images.new("exr source", w, h, float_buffer=True)
    px = np.ones((h, w, 4), np.float32)
    px[..., 0], px[..., 1], px[..., 2] = g[::-1], g[::-1] ** 2, 1.0 - g[::-1]
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw = str(path)
    img.file_format = "OPEN_EXR"
    img.save()
    bpy.data.images.remove(img)
    assert path.is_file() and path.read_bytes()[:4] == b"v/1\x01"  # the OpenEXR magic number
    return path


def test_unchanged_exr_image_is_read_from_its_pixels(bpy_clean, tmp_path):
    bpy = bpy_clean
    from corner_tiles.addon import api

    img = bpy.data.images.load(str(_save_exr(bpy, tmp_path / "rock.exr")))
    assert img.packed_file is None and not img.is_dirty and img.source == "FILE" and img.is_float
    assert api.image_file_for_core(img) is None  # core does not read EXR: the pixels go in
    folder = api.build_tileset([img], tmp_path / "set", colors=2, tile_size=16, gutter=2)
    meta = json.loads((folder / "tileset.json").read_text())
    pixels = api.image_to_array(img)
    assert pixels.dtype == np.uint16 and pixels.shape == (72, 80, 3)  # float kept as 16 bit, RGB
    assert meta["sources"][0]["size"] == [80, 72]
    # the same tile set as one built from the array of Blender's pixels
    same = api.build_tileset(pixels, tmp_path / "from_array", colors=2, tile_size=16, gutter=2)
    for ch in meta["channels"]:
        assert (folder / ch["file"]).read_bytes() == (same / ch["file"]).read_bytes()
    # a PNG saved the same way is still read from its file
    img.file_format = "PNG"
    img.filepath_raw = str(tmp_path / "rock.png")
    img.save()
    png = bpy.data.images.load(str(tmp_path / "rock.png"))
    assert api.image_file_for_core(png) == tmp_path / "rock.png"


def test_build_tile_set_from_an_exr_image_and_an_exr_file(ui, tmp_path):
    bpy, _addon = ui
    exr = _save_exr(bpy, tmp_path / "rock.exr")
    s = bpy.context.scene.corner_tiles
    s.colors, s.tile_size, s.gutter, s.material_mode = 2, 16, 2, "STOCHASTIC"
    s.source, s.image = "IMAGE", bpy.data.images.load(str(exr))
    assert bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True) == {"FINISHED"}
    first = Path(s.tileset_dir)
    assert (first / "tileset.json").is_file()

    images = sorted(i.name for i in bpy.data.images)
    s.source, s.filepath = "FILE", str(exr)
    assert bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True) == {"FINISHED"}
    assert (Path(s.tileset_dir) / "tileset.json").is_file()
    # the file was read through Blender, and that image removed again (the new group's own images stay)
    assert not [i.name for i in bpy.data.images if i.filepath and Path(bpy.path.abspath(i.filepath)) == exr
                and i.name not in images]
