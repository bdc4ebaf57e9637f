# SPDX-License-Identifier: GPL-3.0-or-later
"""The shader tiling group in real Cycles: exact tile indices, pixels vs the CPU preview, seams,
in-place rebuilds, and a saved .blend rendering without the add-on."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import corner_tiles.shader_nodes as sn
from corner_tiles.core.tiling import formula
from corner_tiles.core.tiling.packing import get_packing, packing_to_torus
from corner_tiles.core.texture.imageio import write_png
from corner_tiles.shader_nodes.compat import eevee_engine_id, new_material  # noqa: E402  (4.x differences)

pytestmark = pytest.mark.blender


# ----------------------------------------------------------------------------- a synthetic tile set

def _content(X, Yd, vertex, tile_size, palette):
    """Seamless content over the packing plane (X east, Yd south, in tiles) of a vertex torus.

    Each corner color c owns a smooth pattern of the offset from its lattice point; a point's value
    blends the patterns of its cell's four corners with bilinear weights, so along an edge only the
    edge's two corners matter and every pair of tiles sharing an edge agrees there.
    """
    m = vertex.shape[0]
    c0 = np.floor(X).astype(np.int64)
    r0 = np.floor(Yd).astype(np.int64)
    fx = X - c0
    fd = Yd - r0
    base, wave, norm = 0.0, 0.0, 0.0
    for dc, dr, w in ((0, 0, (1 - fx) * (1 - fd)), (1, 0, fx * (1 - fd)), (0, 1, (1 - fx) * fd), (1, 1, fx * fd)):
        col = vertex[(r0 + dr) % m, (c0 + dc) % m]
        ox, oy = X - (c0 + dc), Yd - (r0 + dr)
        a, b, ph, tint = (palette[k][col] for k in range(4))
        base = base + w[..., None] * tint
        wave = wave + w[..., None] * np.sin(2 * np.pi * (a * ox + b * oy)[..., None] + ph[..., None] + np.arange(3))
        norm = norm + w * w
    # dividing by the weights' norm keeps the pattern's amplitude the same everywhere in a tile, so
    # tile borders are statistically like the interior
    return np.clip(base + 0.18 * wave / np.sqrt(norm)[..., None], 0, 1)


def make_tileset(folder: Path, colors: int, tile_size: int = 16, gutter: int = 2, seed: int = 1) -> Path:
    """A tile set in the texture engineer's format (tileset.json + color/roughness/normal PNGs)."""
    rows = get_packing(colors)
    vertex = packing_to_torus(rows, colors)
    m, cell = colors * colors, tile_size + 2 * gutter
    rng = np.random.default_rng(seed)
    palette = [rng.uniform(0.3, 1.2, colors), rng.uniform(0.3, 1.2, colors),
               rng.uniform(0, 2 * np.pi, colors), rng.uniform(0.4, 0.6, (colors, 3))]
    pix = np.arange(m * cell)
    # atlas pixel centre -> packing-plane coordinates (gutter pixels reach into the neighbour tile)
    X = (pix // cell) + ((pix % cell) - gutter + 0.5) / tile_size
    Yd = (pix // cell) + ((pix % cell) - gutter + 0.5) / tile_size
    XX, YY = np.meshgrid(X, Yd)
    rgb = _content(XX, YY, vertex, tile_size, palette)
    folder.mkdir(parents=True, exist_ok=True)
    write_png(folder / "color.png", np.round(rgb * 255).astype(np.uint8))
    write_png(folder / "roughness.png", np.round(rgb[..., 1:2] * 65535).astype(np.uint16))
    write_png(folder / "normal.png", np.round(rgb[..., ::-1] * 255).astype(np.uint8))
    meta = {"format": "corner-tiles-texture-set", "version": 1, "colors": colors, "tile_size": tile_size,
            "gutter": gutter, "cell_size": cell, "packing": rows.tolist(), "atlas_size": [m * cell, m * cell],
            "channels": [{"name": "color", "file": "color.png", "colorspace": "sRGB", "bit_depth": 8, "components": 3},
                         {"name": "roughness", "file": "roughness.png", "colorspace": "Non-Color", "bit_depth": 16,
                          "components": 1},
                         {"name": "normal", "file": "normal.png", "colorspace": "Non-Color", "bit_depth": 8,
                          "components": 3}],
            "sources": [], "seed": seed, "method": {"name": "synthetic test pattern"}}
    (folder / "tileset.json").write_text(json.dumps(meta))
    return folder


@pytest.fixture(scope="module")
def tilesets(tmp_path_factory):
    root = tmp_path_factory.mktemp("tilesets")
    return {c: make_tileset(root / f"c{c}", c) for c in (2, 3, 4)}


# ----------------------------------------------------------------------------- baking

def _plane(bpy, uv0=(0.0, 0.0), uv1=(1.0, 1.0)):
    """A 2x2 plane with UV map "UVMap" over [0, 1]^2 (baking needs it) and "Tiling" over uv0..uv1."""
    me = bpy.data.meshes.new("plane")
    me.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    for name, (u0, v0), (u1, v1) in (("UVMap", (0, 0), (1, 1)), ("Tiling", uv0, uv1)):
        uv = me.uv_layers.new(name=name)
        uv.data.foreach_set("uv", np.array([u0, v0, u1, v0, u1, v1, u0, v1], np.float32))
    me.uv_layers.active_index = 0
    me.uv_layers["UVMap"].active_render = True
    ob = bpy.data.objects.new("plane", me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    return ob


def _emit_material(bpy, ob, group, output: str, scale: float, seed: float, uv_map: str | None = "Tiling"):
    """Emission material showing one group output; the group's Vector comes from ``uv_map``
    (``None``: left unconnected, i.e. the active UV map)."""
    mat = new_material("m")
    ob.data.materials.append(mat)
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    g = nt.nodes.new("ShaderNodeGroup")
    g.node_tree = group
    g.inputs["Scale"].default_value = scale
    if seed is not None:
        g.inputs["Seed"].default_value = seed
    if uv_map:
        uvn = nt.nodes.new("ShaderNodeUVMap")
        uvn.uv_map = uv_map
        nt.links.new(uvn.outputs["UV"], g.inputs["Vector"])
    em = nt.nodes.new("ShaderNodeEmission")
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(g.outputs[output], em.inputs["Color"])
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    return mat, g


def bake(bpy, ob, mat, res: int) -> np.ndarray:
    """EMIT-bake the material of ``ob`` into a float image; (res, res, 4), row 0 = bottom."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    img = bpy.data.images.get("bake") or bpy.data.images.new("bake", res, res, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    nt = mat.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = "Closest"
    nt.nodes.active = tex
    bpy.ops.object.bake(type="EMIT", margin=0)
    nt.nodes.remove(tex)
    px = np.empty(res * res * 4, np.float32)
    img.pixels.foreach_get(px)
    return px.reshape(res, res, 4)


def expected_tiles(colors, mode, seed, uv0, scale, cells, k):
    """Tile index per bake pixel (row 0 = south) from core.tiling.formula on numpy."""
    i0, j0 = int(round(uv0[0] * scale)), int(round(uv0[1] * scale))
    i = i0 + np.arange(cells * k) // k
    j = j0 + np.arange(cells * k) // k
    ii, jj = np.meshgrid(i, j)
    return sn.cell_tile_index(formula.NP, ii, jj, colors, mode, seed)


SEEDS = (0, 7, 2 ** 24 - 1)


@pytest.mark.parametrize("colors", [2, 3, 4])
def test_tile_index_bake_is_exact(bpy_clean, tilesets, colors):
    bpy = bpy_clean
    cells, k = 64, 4
    scale = float(cells)
    # lattice coordinates i in [-48, 16), j in [-1312, -1248): negative and far from the origin
    uv0 = (-0.75, -20.5)
    ob = _plane(bpy, uv0, (uv0[0] + 1, uv0[1] + 1))
    modes = [m for m in sn.MODES if m != "semi-stochastic"]
    assert "stochastic" in modes
    checked = 0
    for mode in modes:
        group = sn.build_tiling_group(tilesets[colors], name="CT test", mode=mode)
        mat, gnode = _emit_material(bpy, ob, group, "Tile Index", scale, 0)
        for seed in SEEDS:
            gnode.inputs["Seed"].default_value = seed
            got = bake(bpy, ob, mat, cells * k)[..., 0]
            want = expected_tiles(colors, mode, seed, uv0, scale, cells, k)
            assert np.array_equal(got, want.astype(np.float32)), (
                f"C={colors} {mode} seed {seed}: {int(np.sum(got != want))} mismatches")
            checked += 1
        ob.data.materials.clear()
    assert checked == len(modes) * len(SEEDS)


def _srgb_to_linear(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _border_mask(n, k):
    x = np.arange(n) % k
    edge = (x == 0) | (x == k - 1)
    return edge[None, :] | edge[:, None]


@pytest.mark.parametrize("colors", [3])
def test_pixels_match_the_cpu_preview(bpy_clean, tilesets, colors):
    from corner_tiles.core.texture.preview import render_tiles

    bpy = bpy_clean
    cells, k, seed = 16, 8, 5
    mode = sn.MODES[0]
    group = sn.build_tiling_group(tilesets[colors], mode=mode)
    ob = _plane(bpy)
    tiles = expected_tiles(colors, mode, seed, (0, 0), cells, cells, 1)  # rows south -> north
    report = {}
    for output, channel, tol in (("Roughness", "roughness", 2e-3), ("Normal", "normal", 2e-3),
                                 ("Color", "color", 2e-3)):
        ob.data.materials.clear()
        # Vector left unconnected: the active UV map ([0, 1]^2) is used
        mat, _ = _emit_material(bpy, ob, group, output, cells, seed, uv_map=None)
        got = bake(bpy, ob, mat, cells * k)[::-1, :, :3]  # row 0 = north, as the preview
        ref = render_tiles(tilesets[colors], tiles, k, "bilinear", channel)
        ref = np.broadcast_to(ref[..., :3] if ref.shape[2] >= 3 else ref[..., :1], got.shape)
        if channel == "color":
            ref = _srgb_to_linear(ref)
        diff = np.abs(got - ref).max(axis=2)
        border = _border_mask(cells * k, k)
        report[output] = (diff.max(), diff[border].mean(), diff[~border].mean())
        assert diff.max() < tol, report
        # no seam structure: the error along tile borders is no larger than inside the tiles
        assert diff[border].mean() <= 2 * diff[~border].mean() + 1e-4, report


def test_rebuild_updates_in_place(bpy_clean, tilesets, tmp_path):
    from corner_tiles.core.errors import CornerTilesError

    bpy = bpy_clean
    mode = "stochastic"
    cells, k = 16, 2
    ob = _plane(bpy)
    g1 = sn.build_tiling_group(tilesets[2], name="CT rebuild", mode=mode)
    ptr = g1.as_pointer()
    mat, gnode = _emit_material(bpy, ob, g1, "Tile Index", cells, 3, uv_map=None)
    got = bake(bpy, ob, mat, cells * k)[..., 0]
    assert np.array_equal(got, expected_tiles(2, mode, 3, (0, 0), cells, cells, k))
    n_images = len(bpy.data.images)

    g2 = sn.build_tiling_group(tilesets[3], name="CT rebuild", mode=mode)  # another set, same name
    assert g2.as_pointer() == ptr
    assert not [d.name for d in list(bpy.data.node_groups) + list(bpy.data.images) if ".00" in d.name]
    assert len(bpy.data.images) == n_images
    assert gnode.node_tree == g2 and gnode.outputs["Tile Index"].is_linked
    got = bake(bpy, ob, mat, cells * k)[..., 0]
    assert np.array_equal(got, expected_tiles(3, mode, 3, (0, 0), cells, cells, k))

    # a foreign group of that name is never overwritten; a broken folder leaves nothing behind
    bpy.data.node_groups.new("mine", "ShaderNodeTree")
    with pytest.raises(CornerTilesError, match="not made by Corner Tiles"):
        sn.build_tiling_group(tilesets[2], name="mine")
    before = (len(bpy.data.node_groups), len(bpy.data.images))
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "tileset.json").write_text("{not json")
    with pytest.raises(CornerTilesError, match="tileset.json"):
        sn.build_tiling_group(tmp_path / "broken")
    assert (len(bpy.data.node_groups), len(bpy.data.images)) == before


RENDER_SCRIPT = textwrap.dedent("""
    import sys, bpy
    bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
    scene = bpy.context.scene
    scene.render.filepath = sys.argv[2]
    bpy.ops.render.render(write_still=True)
    assert not any(m.startswith("corner_tiles") for m in sys.modules), "the add-on was imported"
    print("RENDERED", len(bpy.data.images), [i.packed_file is not None for i in bpy.data.images if i.source == 'FILE'])
""")


def render_here_and_reloaded(bpy, tmp_path):
    """Render the scene here, save it, and render the saved .blend in a fresh Blender process without
    the add-on (RENDER_SCRIPT). Returns (here, there, that process's stdout)."""
    from corner_tiles.core.texture.imageio import read_image

    bpy.context.scene.render.filepath = str(tmp_path / "here.png")
    bpy.ops.render.render(write_still=True)
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    script = tmp_path / "render.py"
    script.write_text(RENDER_SCRIPT)
    env = dict(__import__("os").environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    res = subprocess.run([sys.executable, str(script), str(blend), str(tmp_path / "there.png")],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert "RENDERED" in res.stdout, res.stdout[-2000:] + res.stderr[-2000:]
    return read_image(tmp_path / "here.png"), read_image(tmp_path / "there.png"), res.stdout


def _camera_scene(bpy, ob=None, res=64, ortho_scale=2.0, height=3.0, samples=4):
    """A top-down orthographic camera over the origin and a small CPU Cycles still (16-bit PNG)."""
    scene = bpy.context.scene
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = ortho_scale
    cam.location = (0, 0, height)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "16"
    scene.render.image_settings.color_mode = "RGB"
    scene.view_settings.view_transform = "Standard"


@pytest.mark.parametrize("index_source", ["nodes", "map"])
def test_saved_blend_renders_identically_without_the_addon(bpy_clean, tilesets, tmp_path, index_source):
    import shutil


    bpy = bpy_clean
    folder = tmp_path / "set"
    shutil.copytree(tilesets[2], folder)
    group = sn.build_tiling_group(folder, mode="stochastic", index_source=index_source, seed=11)
    shutil.rmtree(folder)  # the .blend must not need the files
    ob = _plane(bpy, (-3.3, 1.7), (-2.3, 2.7))
    mat, _ = _emit_material(bpy, ob, group, "Color", 6, 11 if index_source == "nodes" else None)
    _camera_scene(bpy, ob)
    here, there, out = render_here_and_reloaded(bpy, tmp_path)
    assert "False" not in out.split("RENDERED")[1]  # every file image is packed
    assert here.std() > 0  # a real texture, not a flat color
    assert np.array_equal(here, there)


@pytest.mark.parametrize("colors,mode,seed", [(2, "stochastic", 3), (3, "stochastic", 2 ** 32 - 1),
                                              (4, "stochastic", 12)])
def test_index_map_bake_is_exact(bpy_clean, tilesets, colors, mode, seed):
    bpy = bpy_clean
    cells, k = 64, 4
    uv0 = (-31.25, 5.5)  # i in [-2000, -1936): crosses a period boundary of the map (-2039)
    ob = _plane(bpy, uv0, (uv0[0] + 1, uv0[1] + 1))
    from corner_tiles.shader_nodes.lattice_nodes import is_periodic

    if not is_periodic(colors, mode, seed):
        pytest.skip(f"the {mode} tiling is not periodic with period P")
    group = sn.build_tiling_group(tilesets[colors], mode=mode, index_source="map", seed=seed)
    assert "Seed" not in group.interface.items_tree
    mat = new_material("m")
    ob.data.materials.append(mat)
    nt = mat.node_tree
    g = nt.nodes.new("ShaderNodeGroup")
    g.node_tree = group
    g.inputs["Scale"].default_value = cells
    uvn = nt.nodes.new("ShaderNodeUVMap")
    uvn.uv_map = "Tiling"
    nt.links.new(uvn.outputs["UV"], g.inputs["Vector"])
    em = nt.nodes.new("ShaderNodeEmission")
    nt.links.new(g.outputs["Tile Index"], em.inputs["Color"])
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    got = bake(bpy, ob, mat, cells * k)[..., 0]
    want = expected_tiles(colors, mode, seed, uv0, cells, cells, k)
    assert int(np.sum(got != want)) == 0


def _grazing_scene(bpy, group, res=(320, 160)):
    """A large plane seen at a grazing angle; the group's Color emitted, Tile Index on demand."""
    ob = _plane(bpy)
    ob.scale = (30, 30, 1)
    mat, gnode = _emit_material(bpy, ob, group, "Color", 24, 4 if "Seed" in group.interface.items_tree else None,
                                uv_map=None)
    scene = bpy.context.scene
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.location = (0, -20, 1.2)
    cam.rotation_euler = (np.radians(84), 0, 0)
    cam.data.lens = 35
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "16"
    scene.render.image_settings.color_mode = "RGB"
    scene.view_settings.view_transform = "Standard"
    return mat, gnode


def _render(bpy, path):
    from corner_tiles.core.texture.imageio import read_image, to_float

    bpy.context.scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return to_float(read_image(path)).astype(np.float64)


def _gradient(img):
    lum = img.mean(axis=2)
    gx = np.zeros_like(lum)
    gy = np.zeros_like(lum)
    gx[:, 1:-1] = np.abs(lum[:, 2:] - lum[:, :-2]) / 2
    gy[1:-1, :] = np.abs(lum[2:, :] - lum[:-2, :]) / 2
    return np.hypot(gx, gy)


def _row_ratio(grad, border, interior):
    """Mean gradient on border pixels over interior pixels, per image row (same distance), averaged."""
    ratios, weights = [], []
    for r in range(grad.shape[0]):
        b, i = border[r], interior[r]
        if b.sum() >= 4 and i.sum() >= 16:
            ratios.append(grad[r, b].mean() / grad[r, i].mean())
            weights.append(b.sum())
    return float(np.average(ratios, weights=weights))


def _border_vs_interior(bpy, mat, gnode, tmp_path, engines):
    """Border-vs-interior gradient ratio of a render, and of a seam-free reference of the same view.

    Tile-border pixels are where the tile index changes between neighbouring pixels (a Cycles render
    of Tile Index without anti-aliasing). The reference renders the same content with Closest
    lookups (never reading outside a tile, so it cannot have seams) and many samples; the content
    itself decides its own ratio, a seam raises ours above it.
    """
    scene = bpy.context.scene
    nt = mat.node_tree
    em = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission")
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01
    div = nt.nodes.new("ShaderNodeMath")
    div.operation = "DIVIDE"
    div.inputs[1].default_value = 97.0
    nt.links.new(gnode.outputs["Tile Index"], div.inputs[0])
    nt.links.new(div.outputs[0], em.inputs["Color"])
    idx = _render(bpy, tmp_path / "index.png")[..., 0]
    change = np.zeros(idx.shape, bool)
    change[:, 1:] |= idx[:, 1:] != idx[:, :-1]
    change[1:, :] |= idx[1:, :] != idx[:-1, :]
    h = idx.shape[0]
    keep = np.zeros(idx.shape, bool)
    keep[h // 2 : -1, 1:-1] = True  # the near half: far away a pixel covers several tiles
    border = change & keep
    interior = keep & ~change
    assert border.sum() > 200 and interior.sum() > 2000
    nt.links.new(gnode.outputs["Color"], em.inputs["Color"])
    scene.cycles.filter_width = 1.5

    group = gnode.node_tree
    texs = [n for n in group.nodes if n.bl_idname == "ShaderNodeTexImage" and n.label == "atlas color"]
    scene.cycles.samples = 32
    for t in texs:
        t.interpolation = "Closest"
    ref = _render(bpy, tmp_path / "reference.png")
    for t in texs:
        t.interpolation = "Linear"
    reference = _row_ratio(_gradient(ref), border, interior)
    out = {}
    for engine in engines:
        if engine == "CYCLES":
            scene.render.engine = "CYCLES"
            scene.cycles.samples = 16
        else:
            scene.render.engine = engine
            scene.eevee.taa_render_samples = 16
        img = _render(bpy, tmp_path / f"{engine}.png")
        out[engine] = _row_ratio(_gradient(img), border, interior)
    return out, reference


def test_no_seams_at_grazing_angles(bpy_clean, tilesets, tmp_path):
    """Cycles and EEVEE: tile borders carry no more gradient than a seam-free reference predicts."""
    bpy = bpy_clean
    group = sn.build_tiling_group(tilesets[2], mode="stochastic", index_source="map")
    mat, gnode = _grazing_scene(bpy, group)
    ratios, reference = _border_vs_interior(bpy, mat, gnode, tmp_path, ["CYCLES", eevee_engine_id()])
    print("border/interior gradient ratios", ratios, "seam-free reference", reference)
    assert 0.5 < reference < 2.0  # the measurement itself is sane
    for engine, ratio in ratios.items():
        assert ratio / reference < 1.15, (engine, ratio, reference)


def test_semi_stochastic_bake_is_exact(bpy_clean, tilesets):
    from corner_tiles.core.tiling import lattice

    bpy = bpy_clean
    colors, cells, k, seed = 3, 64, 4, 21
    rng = np.random.default_rng(4)
    maps = rng.uniform(0, 1, (colors, 8, 8))
    maps[0, :4] = 0.0  # color 0 never in the north half
    maps[:, 6, 6] = 0.0  # a pixel without any weight: uniform fallback
    pm = lattice.ProbabilityMap(maps, (-16, -8, 48, 56))
    uv0 = (-0.5, -0.25)  # i in [-32, 32), j in [-16, 48): partly outside the map (clamped)
    ob = _plane(bpy, uv0, (uv0[0] + 1, uv0[1] + 1))
    group = sn.build_tiling_group(tilesets[colors], mode="semi-stochastic", probability=pm, seed=seed)
    mat, _ = _emit_material(bpy, ob, group, "Tile Index", cells, seed)
    got = bake(bpy, ob, mat, cells * k)[..., 0]
    i = int(uv0[0] * cells) + np.arange(cells * k) // k
    j = int(uv0[1] * cells) + np.arange(cells * k) // k
    ii, jj = np.meshgrid(i, j)
    want = lattice.cell_tiles(ii, jj, colors, "semi", seed, probability=pm)
    assert int(np.sum(got != want)) == 0
    assert len(np.unique(want)) > 20


def test_tile_index_is_exact_in_eevee(bpy_clean, tilesets, tmp_path):
    """The same node math on the GPU path (EEVEE, GLSL): a Raw render of Tile Index equals core."""
    bpy = bpy_clean
    colors, cells, k, seed = 3, 64, 4, 123
    mode = sn.MODES[0]
    group = sn.build_tiling_group(tilesets[colors], mode=mode)
    uv0 = (-0.75, -20.5)
    ob = _plane(bpy, uv0, (uv0[0] + 1, uv0[1] + 1))
    mat, gnode = _emit_material(bpy, ob, group, "Tile Index", cells, seed)
    _camera_scene(bpy, ob, cells * k)
    nt = mat.node_tree
    em = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission")
    div = nt.nodes.new("ShaderNodeMath")
    div.operation = "DIVIDE"
    div.inputs[1].default_value = 97.0  # indices 0..80 as gray levels a 16-bit PNG tells apart
    nt.links.new(gnode.outputs["Tile Index"], div.inputs[0])
    nt.links.new(div.outputs[0], em.inputs["Color"])
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Raw"
    scene.render.filter_size = 0.0
    scene.render.engine = eevee_engine_id()
    scene.eevee.taa_render_samples = 1
    img = _render(bpy, tmp_path / "eevee_index.png")
    got = np.round(img[::-1, :, 0] * 97).astype(np.int64)  # rows south -> north
    want = expected_tiles(colors, mode, seed, uv0, cells, cells, k)
    assert int(np.sum(got != want)) == 0


def test_failed_rebuild_leaves_the_group_as_it_was(bpy_clean, tilesets, tmp_path):
    import shutil

    from corner_tiles.core.errors import CornerTilesError

    bpy = bpy_clean
    group = sn.build_tiling_group(tilesets[2], name="CT keep", mode="stochastic")
    names = sorted(i.name for i in bpy.data.images)
    n_nodes = len(group.nodes)
    bad = tmp_path / "bad"
    shutil.copytree(tilesets[3], bad)
    (bad / "normal.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    with pytest.raises(CornerTilesError, match="normal.png"):
        sn.build_tiling_group(bad, name="CT keep", mode="stochastic")
    assert sorted(i.name for i in bpy.data.images) == names
    assert len(group.nodes) == n_nodes and all(
        n.image is not None for n in group.nodes if n.bl_idname == "ShaderNodeTexImage")
