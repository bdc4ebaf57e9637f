# SPDX-License-Identifier: GPL-3.0-or-later
"""Scripting API (addon.api): tile sets from Blender images, material wiring, pixels, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from corner_tiles.shader_nodes.compat import new_material  # noqa: E402  (4.x: materials get a node tree)

pytestmark = pytest.mark.blender

TILE = 32


def _gravel(size=192):
    import skimage.data
    return np.ascontiguousarray(skimage.data.gravel()[:size, :size])


def _packed_image(bpy, name, arr_u8):
    """A generated Blender image holding ``arr_u8`` (row 0 = top), packed into the file."""
    a = arr_u8 if arr_u8.ndim == 3 else arr_u8[:, :, None]
    h, w = a.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=False)
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., :3] = a[..., :3] / 255.0 if a.shape[2] >= 3 else a[..., :1] / 255.0
    img.pixels.foreach_set(rgba[::-1].ravel())
    img.pack()
    assert img.packed_file is not None
    return img


def _plane(bpy, name="plane", uv=True):
    me = bpy.data.meshes.new(name)
    me.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    if uv:
        layer = me.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", np.array([0, 0, 1, 0, 1, 1, 0, 1], np.float32))
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def _bake_base_color(bpy, ob, mat, res):
    """DIFFUSE/COLOR bake = the Principled BSDF's base color, float, row 0 = bottom."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    img = bpy.data.images.new("bake", res, res, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = "Closest"
    mat.node_tree.nodes.active = tex
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"COLOR"}, margin=0)
    mat.node_tree.nodes.remove(tex)
    px = np.empty(res * res * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(res, res, 4)


def _srgb_to_linear(c):
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _links_to(nt, node, socket):
    s = node.inputs[socket]
    return [(lk.from_node, lk.from_socket.name) for lk in s.links]


@pytest.fixture
def api(bpy_clean):
    from corner_tiles.addon import api
    return api


def test_build_from_packed_image_add_to_material_and_bake_shows_the_texture(api, bpy_clean, tmp_path):
    bpy = bpy_clean
    img = _packed_image(bpy, "gravel", _gravel())
    stages = []
    folder = api.build_tileset([img], tmp_path / "set", colors=2, tile_size=TILE, gutter=2, seed=1,
                               progress=lambda s, f: stages.append(s))
    meta = json.loads((folder / "tileset.json").read_text())
    assert meta["colors"] == 2 and meta["tile_size"] == TILE and meta["sources"][0]["file"] == "gravel"
    assert stages[0] == "read" and stages[-1] == "write" and "tiles" in stages
    # the example's pixels went in unchanged (gray image -> one component, stored values)
    assert np.array_equal(api.image_to_array(img)[..., 0], _gravel())

    ob = _plane(bpy)
    n_before = len(bpy.data.materials)
    node = api.add_tiling_material(ob, folder, mode="deterministic", scale=4.0, seed=3)
    assert len(bpy.data.materials) == n_before + 1  # the object had no material: one was made
    mat = ob.active_material
    nt = mat.node_tree
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    assert node.bl_idname == "ShaderNodeGroup" and node.node_tree.get("corner_tiles_mode") == "deterministic"
    assert _links_to(nt, bsdf, "Base Color") == [(node, "Color")]
    assert not bsdf.inputs["Normal"].is_linked and not bsdf.inputs["Alpha"].is_linked  # no such channels
    uv = _links_to(nt, node, "Vector")[0][0]
    assert uv.bl_idname == "ShaderNodeUVMap" and uv.uv_map == "UVMap"
    assert node.inputs["Scale"].default_value == 4.0
    # default: the tile index comes from the group's index map, built for seed 3 (no Seed input)
    assert "Seed" not in node.inputs
    assert node.node_tree["corner_tiles_index_source"] == "map" and node.node_tree["corner_tiles_seed"] == "3"

    # the base color the renderer sees is the tiling of the CPU reference
    from corner_tiles.core.texture import render
    cells, k = 4, 32
    bsdf.inputs["Specular IOR Level"].default_value = 0.0  # the diffuse color pass is then the base color
    got = _bake_base_color(bpy, ob, mat, cells * k)[::-1, :, :3]
    ref = render(folder, cells=(cells, cells), origin=(0, 0), px_per_cell=k, mode="deterministic",
                 seed=3, filter="bilinear")
    ref = _srgb_to_linear(np.broadcast_to(ref[..., :1], got.shape))
    diff = np.abs(got - ref)
    assert diff.mean() < 2e-3 and np.percentile(diff, 99) < 1e-2, (diff.mean(), diff.max())
    assert got.std() > 0.05  # a texture, not a flat color


def test_channels_are_wired_normal_map_roughness_and_alpha(api, bpy_clean, tmp_path):
    bpy = bpy_clean
    g = _gravel(160)
    rgba = np.dstack([g, g, g, np.where(g > 100, 255, 128).astype(np.uint8)])
    color = bpy.data.images.new("c", 160, 160, alpha=True)
    color.pixels.foreach_set((rgba[::-1] / 255.0).astype(np.float32).ravel())
    normal = _packed_image(bpy, "n", np.dstack([g // 2 + 64, 255 - g // 2, np.full_like(g, 255)]))
    normal.colorspace_settings.name = "Non-Color"
    rough = tmp_path / "rough.png"
    from corner_tiles.core.texture.imageio import write_png
    write_png(rough, (255 - g)[:, :, None])
    folder = api.build_tileset(color, tmp_path / "set", colors=2, tile_size=TILE, gutter=2,
                               channels={"normal": normal, "roughness": rough})
    names = [c["name"] for c in json.loads((folder / "tileset.json").read_text())["channels"]]
    assert names[0] == "color" and set(names[1:]) == {"normal", "roughness"}

    mat = new_material("m")
    nt = mat.node_tree
    for n in list(nt.nodes):  # no Principled BSDF, no output: both are made
        nt.nodes.remove(n)
    keep = nt.nodes.new("ShaderNodeTexNoise")  # unrelated node: left alone
    node = api.add_tiling_material(mat, folder, scale=2.5)
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    assert _links_to(nt, out, "Surface") == [(bsdf, "BSDF")]
    assert _links_to(nt, bsdf, "Base Color") == [(node, "Color")]
    assert _links_to(nt, bsdf, "Alpha") == [(node, "Alpha")]
    assert _links_to(nt, bsdf, "Roughness") == [(node, "Roughness")]
    nmap = _links_to(nt, bsdf, "Normal")[0][0]
    assert nmap.bl_idname == "ShaderNodeNormalMap" and _links_to(nt, nmap, "Color") == [(node, "Normal")]
    assert keep.name in nt.nodes and not keep.outputs[0].is_linked
    assert not node.inputs["Vector"].is_linked  # bare material: the group's active-UV default

    # again: the same group and nodes are reused, nothing duplicated
    groups = len(bpy.data.node_groups)
    nodes = len(nt.nodes)
    node2 = api.add_tiling_material(mat, folder, scale=6.0)
    assert node2 == node and len(bpy.data.node_groups) == groups and len(nt.nodes) == nodes
    assert node.inputs["Scale"].default_value == 6.0
    # another seed: the same node shows the group for that seed; the old group, unused, is gone
    node2 = api.add_tiling_material(mat, folder, scale=6.0, seed=2)
    assert node2 == node and len(bpy.data.node_groups) == groups and len(nt.nodes) == nodes
    assert node.node_tree["corner_tiles_seed"] == "2" and _links_to(nt, bsdf, "Roughness") == [(node, "Roughness")]
    # another mode is another group; the first stays as it was
    node3 = api.add_tiling_material(new_material("m2"), folder, mode="stochastic")
    assert node3.node_tree != node.node_tree and node3.node_tree.get("corner_tiles_mode") == "stochastic"
    assert node.node_tree.get("corner_tiles_mode") == "deterministic"


def test_16_bit_image_keeps_its_precision(api, bpy_clean, tmp_path):
    from corner_tiles.core.texture.imageio import read_image, write_png
    rng = np.random.default_rng(0)
    a = rng.integers(0, 65536, (40, 48, 3), dtype=np.uint16)
    write_png(tmp_path / "a16.png", a)
    img = bpy_clean.data.images.load(str(tmp_path / "a16.png"))
    img.pack()
    got = api.image_to_array(img)
    assert got.dtype == np.uint16 and got.shape == a.shape
    assert np.abs(got.astype(int) - a).max() <= 8  # float32 linear round trip: ~1e-4
    assert np.array_equal(read_image(tmp_path / "a16.png"), a)


def test_cancel_and_failing_progress_leave_nothing(api, bpy_clean, tmp_path):
    from corner_tiles.core.errors import CornerTilesError
    img = _packed_image(bpy_clean, "gravel", _gravel())
    with pytest.raises(CornerTilesError, match="cancelled"):
        api.build_tileset([img], tmp_path / "a", tile_size=TILE, gutter=2, cancel=lambda: True)
    calls = []

    def cancel_later():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(CornerTilesError, match="cancelled"):
        api.build_tileset([img], tmp_path / "b", tile_size=TILE, gutter=2, cancel=cancel_later)

    class Stop(Exception):
        pass

    def boom(stage, f):
        if stage == "tiles":
            raise Stop

    with pytest.raises(Stop):
        api.build_tileset([img], tmp_path / "c", colors=2, tile_size=TILE, gutter=2, progress=boom)
    assert list(tmp_path.iterdir()) == []


def test_defaults_four_colors_automatic_tile_size_and_folder_under_the_cache(api, bpy_clean, tmp_path):
    """colors=None -> core's DEFAULT_COLORS (4); tile_size=None -> core's automatic size from the
    example (128 px example: 32 px; 512 px: 128 px); the default folder is named after what was built."""
    import inspect

    from corner_tiles.addon import preferences
    from corner_tiles.core.texture import build

    sig = inspect.signature(api.build_tileset).parameters
    assert sig["colors"].default is None and sig["tile_size"].default is None
    assert build.default_tile_size([np.zeros((512, 512), np.uint8)]) == 128
    img = _packed_image(bpy_clean, "gravel", _gravel(128))
    folder = api.build_tileset(img, gutter=2, seed=4)
    cache = Path(preferences.cache_dir(create=False)).resolve()
    assert cache in folder.parents and (folder / "tileset.json").is_file()
    meta = json.loads((folder / "tileset.json").read_text())
    assert (meta["colors"], meta["tile_size"], meta["gutter"], meta["seed"]) == (build.DEFAULT_COLORS, 32, 2, 4)
    assert meta["atlas_size"] == [16 * (32 + 4)] * 2  # C^2 cells of T + 2G per side
    assert "c4_t32_g2_s4" in folder.name
    # explicit values are kept (one of them given, the other automatic)
    folder = api.build_tileset(img, tmp_path / "c3", colors=3, gutter=0, seed=4)
    meta = json.loads((folder / "tileset.json").read_text())
    assert (meta["colors"], meta["tile_size"]) == (3, 32)
    folder = api.build_tileset(img, tmp_path / "t16", colors=2, tile_size=16, gutter=0)
    assert json.loads((folder / "tileset.json").read_text())["tile_size"] == 16


def test_bad_inputs_give_clear_errors_and_change_nothing(api, bpy_clean, tmp_path):
    from corner_tiles.core.errors import CornerTilesError
    bpy = bpy_clean
    folder = api.build_tileset(_gravel(), tmp_path / "set", colors=2, tile_size=TILE, gutter=2)
    ob = _plane(bpy, "nouv", uv=False)
    before = (len(bpy.data.materials), len(bpy.data.node_groups), len(bpy.data.images))
    with pytest.raises(CornerTilesError, match="no UV map"):
        api.add_tiling_material(ob, folder)
    empty = bpy.data.objects.new("empty", None)
    with pytest.raises(CornerTilesError, match="not a mesh"):
        api.add_tiling_material(empty, folder)
    mat = new_material("m")
    n_nodes = len(mat.node_tree.nodes)
    with pytest.raises(CornerTilesError, match="not a tile set"):
        api.add_tiling_material(mat, tmp_path)
    with pytest.raises(CornerTilesError, match="scale"):
        api.add_tiling_material(mat, folder, scale=0)
    with pytest.raises(CornerTilesError, match="seed"):
        api.add_tiling_material(mat, folder, seed=-1)
    assert len(mat.node_tree.nodes) == n_nodes
    assert (len(bpy.data.materials) - 1, len(bpy.data.node_groups), len(bpy.data.images)) == before
    with pytest.raises(CornerTilesError, match="too small"):
        api.build_tileset(_gravel(30), tmp_path / "small", tile_size=TILE)
    with pytest.raises(CornerTilesError, match="no such file"):
        api.build_tileset(tmp_path / "missing.png", tmp_path / "x", tile_size=TILE)
    with pytest.raises(CornerTilesError, match="one image per example"):
        api.build_tileset([_gravel(), _gravel()], tmp_path / "y", tile_size=TILE,
                          channels={"normal": _gravel()})
    assert not (tmp_path / "small").exists() and not (tmp_path / "x").exists()
