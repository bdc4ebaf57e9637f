# SPDX-License-Identifier: GPL-3.0-or-later
"""Semi-stochastic materials from the scripting API: probability maps from Blender images, files or
a ProbabilityMap; the baked tiling follows the map exactly (core.tiling.lattice is the oracle); bad
inputs raise and change nothing; the saved .blend renders the same without the add-on."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

pytestmark = pytest.mark.blender

try:
    from test_shader_group import _camera_scene, bake, make_tileset, render_here_and_reloaded
except ImportError:  # pragma: no cover - other import modes
    from tests.test_shader_group import _camera_scene, bake, make_tileset, render_here_and_reloaded

K = 4  # bake pixels per cell


@pytest.fixture(scope="module")
def tilesets(tmp_path_factory):
    root = tmp_path_factory.mktemp("semi_sets")
    return {c: make_tileset(root / f"c{c}", c) for c in (2, 3)}


@pytest.fixture
def api(bpy_clean):
    from corner_tiles.addon import api
    return api


def _plane(bpy, name="plane"):
    """A 2x2 plane with one UV map over [0, 1]^2, active and selected (baking needs that)."""
    me = bpy.data.meshes.new(name)
    me.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    me.uv_layers.new(name="UVMap").data.foreach_set("uv", np.array([0, 0, 1, 0, 1, 1, 0, 1], np.float32))
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def _gray_image(bpy, name, values):
    """A generated 8-bit Blender image holding ``values`` (H, W) in [0, 1], row 0 = top."""
    h, w = values.shape
    img = bpy.data.images.new(name, w, h, alpha=False)
    px = np.ones((h, w, 4), np.float32)
    px[..., :3] = values[::-1, :, None]
    img.pixels.foreach_set(px.ravel())
    return img


def _bake_tile_index(bpy, ob, gnode, cells):
    """Bake the tiling node's Tile Index (through an Emission shader) over the plane's UV square."""
    nt = gnode.id_data
    em = nt.nodes.new("ShaderNodeEmission")
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    nt.links.new(gnode.outputs["Tile Index"], em.inputs["Color"])
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    t = bake(bpy, ob, ob.active_material, cells * K)[..., 0]
    return np.round(t).astype(np.int64)


def _corner_mismatches(t, colors, pm, seed):
    """Decode the four corners of each baked cell and compare them with core.tiling.lattice.corner_colors.

    Returns (mismatching corner readings, lattice points read, the corner colors per point)."""
    from corner_tiles.core.tiling import lattice

    cells = t.shape[0] // K
    tc = t[K // 2 :: K, K // 2 :: K]  # one pixel per cell: row = j, column = i
    c = colors
    nw, sw, se, ne = tc % c, (tc // c) % c, (tc // c ** 2) % c, (tc // c ** 3) % c
    j, i = np.mgrid[0:cells, 0:cells]
    bad = 0
    for got, (di, dj) in ((sw, (0, 0)), (se, (1, 0)), (nw, (0, 1)), (ne, (1, 1))):
        bad += int(np.sum(got != lattice.corner_colors(i + di, j + dj, c, "semi", seed, probability=pm)))
    jj, ii = np.mgrid[0:cells + 1, 0:cells + 1]
    return bad, ii.size, lattice.corner_colors(ii, jj, c, "semi", seed, probability=pm), ii


def _state(bpy):
    d = bpy.data
    return {"node_groups": sorted(g.name for g in d.node_groups), "images": sorted(i.name for i in d.images),
            "materials": {m.name: sorted(n.name for n in m.node_tree.nodes) for m in d.materials if m.node_tree},
            "links": {m.name: len(m.node_tree.links) for m in d.materials if m.node_tree}}


def test_left_half_color_0_right_half_color_1(api, bpy_clean, tilesets):
    """Two grayscale Blender images (color 0 white on the left, color 1 on the right) over the UV
    square at scale 16: every baked corner equals core's, the left half is color 0 only."""
    from corner_tiles.core.tiling import lattice

    bpy = bpy_clean
    cells, seed = 16, 5
    left = np.zeros((8, 16))
    left[:, :8] = 1.0
    imgs = [_gray_image(bpy, "moss 0", left), _gray_image(bpy, "moss 1", 1.0 - left)]
    ob = _plane(bpy)
    node = api.add_tiling_material(ob, tilesets[2], mode="semi-stochastic", scale=cells, seed=seed,
                                   probability=imgs)  # extent default: (0, 0, 16, 16), the UV square
    group = node.node_tree
    assert group["corner_tiles_mode"] == "semi-stochastic" and "Seed" in node.inputs
    assert node.inputs["Seed"].default_value == seed
    weights = [n.image for n in group.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image is not None
               and n.image.name.endswith("color weights")]
    assert weights and all(w.packed_file is not None for w in weights)  # the file carries the map

    t = _bake_tile_index(bpy, ob, node, cells)
    pm = lattice.ProbabilityMap(np.stack([left, 1.0 - left]), (0, 0, cells, cells))
    bad, points, col, ii = _corner_mismatches(t, 2, pm, seed)
    assert bad == 0 and points == 17 * 17
    assert np.all(col[ii < 8] == 0) and np.all(col[ii >= 8] == 1)  # the map decides, not the hash

    # the same images again: the group is reused; another map: another group, the old one is removed
    n_groups = len(bpy.data.node_groups)
    assert api.add_tiling_material(ob, tilesets[2], mode="semi-stochastic", scale=cells, probability=imgs) == node
    assert node.node_tree == group and len(bpy.data.node_groups) == n_groups
    old_name = group.name
    api.add_tiling_material(ob, tilesets[2], mode="semi-stochastic", scale=cells, probability=imgs[::-1])
    assert node.node_tree.name != old_name and old_name not in bpy.data.node_groups
    assert not [i for i in bpy.data.images if i.name.startswith(old_name)]


def test_rgb_file_with_any_size_and_extent_matches_core(api, bpy_clean, tilesets, tmp_path):
    """One RGB PNG (13 x 7 px, random weights, one channel per color, C = 3) over a fractional
    extent partly off the plane: resampled to one weight per lattice point, every corner of every
    baked cell equals core's colors from the ProbabilityMap of the same pixels and extent."""
    from corner_tiles.core.tiling import lattice
    from corner_tiles.core.texture.imageio import write_png

    bpy = bpy_clean
    cells, seed = 24, 9
    rng = np.random.default_rng(3)
    px = rng.integers(0, 256, (7, 13, 3)).astype(np.uint8)
    px[:3, :, 0] = 0  # no color 0 in the north rows
    path = tmp_path / "weights.png"
    write_png(path, px)
    extent = (-3.5, 1.25, 20.7, 30.0)
    ob = _plane(bpy)
    node = api.add_tiling_material(ob, tilesets[3], mode="semi-stochastic", scale=cells, seed=seed,
                                   probability=str(path), extent=extent)
    t = _bake_tile_index(bpy, ob, node, cells)
    pm = lattice.ProbabilityMap(np.moveaxis(px.astype(np.float64), 2, 0), extent)
    bad, points, col, _ = _corner_mismatches(t, 3, pm, seed)
    assert bad == 0
    assert len(np.unique(t)) > 20  # a varied tiling, not one tile
    north = pm(np.arange(-4, 30)[None], np.full((1, 34), 29))  # lattice row j = 29: map's top rows
    assert np.all(north[0] == 0)

    # a ProbabilityMap object gives the same group (same weights at every lattice point)
    again = api.add_tiling_material(ob, tilesets[3], mode="semi-stochastic", scale=cells, seed=seed,
                                    probability=pm)
    assert again.node_tree == node.node_tree


def test_bad_probability_inputs_raise_and_change_nothing(api, bpy_clean, tilesets, tmp_path):
    from corner_tiles.core.errors import CornerTilesError

    bpy = bpy_clean
    ob = _plane(bpy)
    ones = np.ones((4, 4))
    g0, g1 = _gray_image(bpy, "w0", ones), _gray_image(bpy, "w1", ones)
    g_small = _gray_image(bpy, "w small", np.ones((2, 2)))
    zero0, zero1 = _gray_image(bpy, "z0", 0 * ones), _gray_image(bpy, "z1", 0 * ones)
    api.add_tiling_material(ob, tilesets[2], mode="stochastic", live_seed=True)  # an existing material
    before = _state(bpy)
    cases = [
        (dict(probability=None), "needs probability maps"),
        (dict(probability=[g0]), "grayscale"),
        (dict(probability=[g0, g1, g0]), "3 probability images given for a tile set of 2 colors"),
        (dict(probability=[g0, g_small]), "same size"),
        (dict(probability=[zero0, zero1]), "zero everywhere"),
        (dict(probability=[g0, g1], extent=(0, 0, 0, 4)), "is empty"),
        (dict(probability=[g0, g1], extent=(4, 0, 1, 4)), "is empty"),
        (dict(probability=[g0, g1], extent=(0, 0, 4)), "four numbers"),
        (dict(probability=[g0, g1], extent=(0, 0, float("nan"), 4)), "finite"),
        (dict(probability=[g0, g1], extent="wide"), "four numbers"),
        (dict(probability=[g0, str(tmp_path / "missing.png")]), "missing.png: no such file"),
        (dict(probability=[g0, 3.5]), "expected an image file path"),
        (dict(probability=[g0, g1], extent=(0.5, 0, 1e6, 1e6)), "lattice points"),
    ]
    for kwargs, message in cases:
        with pytest.raises(CornerTilesError, match=message):
            api.add_tiling_material(ob, tilesets[2], mode="semi-stochastic", scale=4, **kwargs)
        assert _state(bpy) == before, kwargs
    # a ProbabilityMap made by hand gets the same extent check as images with an extent
    from corner_tiles.core.tiling import lattice
    for ext in ((0, 0, 4e6, 4e6), (-1e30, 0, 1e30, 4)):
        with pytest.raises(CornerTilesError, match="within"):
            api.add_tiling_material(ob, tilesets[2], mode="semi-stochastic", scale=4,
                                    probability=lattice.ProbabilityMap(np.ones((2, 4, 4)), ext))
        assert _state(bpy) == before, ext
    with pytest.raises(CornerTilesError, match="only steer the semi-stochastic mode"):
        api.add_tiling_material(ob, tilesets[2], mode="deterministic", probability=[g0, g1])
    node = next(n for n in ob.active_material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    with pytest.raises(CornerTilesError, match="needs probability maps"):
        api.update_tiling_node(node, mode="semi-stochastic")
    assert _state(bpy) == before

    # switching the node to semi-stochastic (and back) through update_tiling_node
    api.update_tiling_node(node, mode="semi-stochastic", probability=[g0, g1])  # extent: the node's Scale (4)
    assert node.node_tree["corner_tiles_mode"] == "semi-stochastic"
    from corner_tiles.addon import materials
    want = materials.probability_digest(api.probability_map([g0, g1], 2, (0, 0, 4, 4)))
    assert node.node_tree["corner_tiles_probability"] == want
    api.update_tiling_node(node, seed=77)  # keeps its map: only the live Seed input changes
    assert node.node_tree["corner_tiles_mode"] == "semi-stochastic" and node.inputs["Seed"].default_value == 77
    api.update_tiling_node(node, mode="stochastic")
    assert _state(bpy)["node_groups"] == before["node_groups"]  # the semi group is gone again


def test_saved_blend_renders_the_same_without_the_addon(api, bpy_clean, tilesets, tmp_path):
    bpy = bpy_clean
    folder = tmp_path / "set"
    shutil.copytree(tilesets[2], folder)
    from corner_tiles.core.texture.imageio import write_png

    w = np.zeros((4, 4, 3), np.uint8)
    w[:, :2, 0] = 255
    w[:, 2:, 1] = 255
    path = tmp_path / "weights.png"
    write_png(path, w)
    ob = _plane(bpy)
    api.add_tiling_material(ob, folder, mode="semi-stochastic", scale=8, seed=3, probability=path)
    shutil.rmtree(folder)
    path.unlink()  # neither the tile set nor the weight image is needed by the file
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    bpy.context.scene.collection.objects.link(sun)
    _camera_scene(bpy, ob)
    here, there, out = render_here_and_reloaded(bpy, tmp_path)
    assert "False" not in out.split("RENDERED")[1]  # every file image is packed
    assert here.std() > 0
    assert np.array_equal(here, there)


def test_16_bit_rgba_weight_image_in_blender_reads_straight_alpha(api, bpy_clean, tmp_path):
    """Blender hands out a float image's pixels with the color premultiplied by alpha (alpha mode
    Straight, color-managed): the weights of colors 0-2 must not shrink where color 3 (alpha) is
    small. A 16-bit RGBA PNG as a Blender image gives the map of the file itself; packed (no file
    to read) the same wherever alpha > 0."""
    from corner_tiles.core.texture.imageio import write_png

    bpy = bpy_clean
    rng = np.random.default_rng(4)
    px = rng.integers(0, 65536, (6, 10, 4)).astype(np.uint16)
    px[0, :, 3] = 0  # no color 3 in the top row, colors 0-2 still painted there
    px[1, :, 3] = 3000
    path = tmp_path / "weights16.png"
    write_png(path, px)
    ext = (0, 0, 10, 6)
    want = api.probability_map(str(path), 4, ext).weights
    img = bpy.data.images.load(str(path))
    assert img.is_float and img.alpha_mode == "STRAIGHT"
    assert np.array_equal(api.probability_map(img, 4, ext).weights, want)
    img.pack()
    got = api.probability_map(img, 4, ext).weights
    assert np.abs(got[:, 1:] - want[:, 1:]).max() <= 1  # float32 round trip through scene-linear
    arr = api.image_to_array(img)
    assert np.abs(arr[1:].astype(np.int64) - px[1:]).max() <= 40  # straight values, 16-bit scale
