# SPDX-License-Identifier: GPL-3.0-or-later
"""`make demo`: a texture tile set, CPU previews, a Cycles render, a tiled point set and its spectrum.

Run from the repository root::

    .venv/bin/python -m examples.demo [--out out] [--quick] [--no-render] [--docs docs/demo]

Writes to ``--out`` (default ``out/``):

* ``tileset/``                                   corner-tile texture set built with the builder's
                                                 defaults (C = 4, tile size from the example size:
                                                 128 px) from scikit-image's bundled 512 px
                                                 ``gravel`` texture (tinted to a warm RGB)
* ``compare_periodic_stochastic_deterministic.png``  CPU previews side by side (thesis figs. 3.4/3.5)
* ``far_view.png``                               the far view where a lattice would show: a CPU
                                                 reference render of 16 x 16 cells at one texel per
                                                 pixel (2048 px), box-downsampled 4x, periodic |
                                                 stochastic | deterministic; below, the same
                                                 low-passed (Gaussian, sigma = T/8 texels, luminance,
                                                 contrast stretched alike); lattice share and peak of
                                                 each (``core.texture.measures``) are printed
* ``render_tiled.png``                           Cycles CPU render of a ground plane at a grazing angle
                                                 whose material uses the tiling node group
* ``demo.blend``                                 that scene, images packed (opens without the add-on)
* ``points.png``                                 a region query of the bundled point tiles | its
                                                 power spectrum (log scale)

* ``render_scatter.png``                         the same view with a geometry-nodes scatter of stones
                                                 (tiled blue-noise points, world mode, 0.7 m spacing)

``--docs DIR`` also copies the pictures the README shows into DIR (``docs/demo``). ``--quick`` (the
tests) builds from a 128 px crop of the example (C = 4, automatic 32 px tiles) and renders small.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from examples.script_common import alias_repo_package  # noqa: E402

# the checkout as the package corner_tiles, with core the same modules as corner_tiles.core: before
# any core import (the CPU steps use core, the Blender step corner_tiles.shader_nodes)
alias_repo_package()

TINT = np.array([1.0, 0.9, 0.76])  # warm sand: the bundled textures are gray
PANEL_GAP = 8  # px of white between side-by-side panels
# sizes of the full demo and of --quick (tests read these). colors / tile_size None: the builder's
# defaults (core.texture.build.DEFAULT_COLORS = 4 and default_tile_size: 128 px for the 512 px
# example, 32 px for the quick 128 px crop). far_cells x far_cells cells at one texel per pixel,
# box-downsampled far_down times.
SIZES = {
    "full": dict(example=512, colors=None, tile_size=None, cells=10, px_per_cell=48, far_cells=16, far_down=4,
                 render=(640, 360), samples=8, points=4096, points_px=512),
    "quick": dict(example=128, colors=None, tile_size=None, cells=6, px_per_cell=16, far_cells=16, far_down=4,
                  render=(192, 108), samples=4, points=1000, points_px=256),
}
FAR_MODES = ("periodic", "stochastic", "deterministic")
README_PICTURES = ("compare_periodic_stochastic_deterministic.png", "far_view.png", "render_tiled.png",
                   "render_scatter.png", "points.png")


def _to_u8(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img, np.float64)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    return np.round(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)


def _save_png(path: Path, img_u8: np.ndarray) -> None:
    import skimage.io
    skimage.io.imsave(str(path), img_u8, check_contrast=False)


def _side_by_side(panels, gap=PANEL_GAP) -> np.ndarray:
    h = max(p.shape[0] for p in panels)
    rgb = [np.repeat(p[..., None], 3, axis=2) if p.ndim == 2 else p[..., :3] for p in panels]
    cols = []
    for i, p in enumerate(rgb):
        pad = np.full((h, p.shape[1], 3), 255, np.uint8)
        pad[:p.shape[0]] = p
        cols.append(pad)
        if i + 1 < len(rgb):
            cols.append(np.full((h, gap, 3), 255, np.uint8))
    return np.concatenate(cols, axis=1)


# ---------------------------------------------------------------------------------------- 1. tile set
def example_image(size: int = 512) -> np.ndarray:
    """scikit-image's gravel (512 x 512, bundled: no download) cropped to ``size``, tinted, uint8 RGB."""
    import skimage.data

    gray = skimage.data.gravel()[:size, :size].astype(np.float64)
    return np.round(np.clip(gray[..., None] * TINT, 0, 255)).astype(np.uint8)


def build_texture(out: Path, seed: int, example: int = 512, colors: int | None = None,
                  tile_size: int | None = None):
    """The tile set from the (tinted) gravel example cropped to ``example`` px; ``colors`` and
    ``tile_size`` None: the builder's defaults."""
    from core.texture import build_tileset, load_example

    ex = load_example(example_image(example), name="skimage-gravel")
    return build_tileset([ex], colors=colors, tile_size=tile_size, gutter=4, seed=seed, out=out / "tileset")


# ---------------------------------------------------------------------------------------- 2. previews
def previews(out: Path, tileset, cells: int, px: int, seed: int) -> Path:
    from core.texture import render

    panels = [_to_u8(render(tileset, cells=(cells, cells), px_per_cell=px, mode=m, seed=seed, filter="bilinear"))
              for m in ("periodic", "stochastic", "deterministic")]
    path = out / "compare_periodic_stochastic_deterministic.png"
    _save_png(path, _side_by_side(panels))
    return path


def far_view(out: Path, tileset, example: np.ndarray, cells: int, down: int, seed: int):
    """``far_view.png``: ``cells`` x ``cells`` cells rendered at one texel per pixel (nearest: the
    atlas texels themselves), box-downsampled ``down`` times, one column per mode; second row the
    luminance low-passed with a Gaussian of sigma = T/8 px (the lattice's own frequencies pass, the
    gravel's grain goes), downsampled alike and contrast-stretched with one range for all three:
    mean +- 3 sd of the example's own low pass (a far view as irregular as the example's shows
    mid-gray clouds; a lattice shows as a grid of blobs or bands).
    Returns (path, {mode: (lattice share, lattice peak)}) measured on the full-size renders."""
    from core.texture import imageio, measures, render

    T = int(tileset.meta["tile_size"])
    sigma = T / 8.0
    tops, lows, scores = [], [], {}
    for mode in FAR_MODES:
        img = render(tileset, cells=(cells, cells), px_per_cell=T, mode=mode, seed=seed, filter="nearest")
        scores[mode] = (measures.lattice_share(img, T), measures.lattice_peak(img, T))
        tops.append(measures.far_view(img[..., :3], down))
        lows.append(measures.far_view(measures.lowpass(img, sigma), down))
        del img
    ref = measures.lowpass(imageio.to_float(example), sigma)
    lo, hi = ref.mean() - 3 * ref.std(), ref.mean() + 3 * ref.std()
    if not hi > lo:  # a flat example: any range
        lo, hi = lo - 0.5, hi + 0.5
    lows = [np.repeat(((lp - lo) / (hi - lo))[..., None], 3, axis=2) for lp in lows]
    size, gap = tops[0].shape[0], PANEL_GAP
    sheet = np.ones((2 * size + gap, 3 * size + 2 * gap, 3))
    for k, (top, low) in enumerate(zip(tops, lows)):
        x = k * (size + gap)
        sheet[:size, x:x + size] = top
        sheet[size + gap:, x:x + size] = low
    path = out / "far_view.png"
    imageio.write_png(path, imageio.from_float(sheet, 8))
    return path, scores


# ---------------------------------------------------------------------------------------- 3. Cycles
def blender_scene(out: Path, tileset_dir: Path, res: tuple[int, int], samples: int, seed: int):
    os.environ.setdefault("BLENDER_USER_RESOURCES", str(out / ".blender_user"))
    import bpy

    from corner_tiles.shader_nodes import build_tiling_group

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    # index map: one texture lookup per sample gives the tile index (the fast default of the add-on)
    group = build_tiling_group(tileset_dir, name="Corner Tiles gravel", mode="deterministic",
                               index_source="map", seed=seed)

    # ground: 60 m x 60 m, UV [0,1]^2, 0.5 m per tile
    size, tile_m = 60.0, 0.5
    me = bpy.data.meshes.new("ground")
    h = size / 2
    me.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    uv = me.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", np.array([0, 0, 1, 0, 1, 1, 0, 1], np.float32))
    ground = bpy.data.objects.new("ground", me)
    scene.collection.objects.link(ground)

    from corner_tiles.shader_nodes.compat import ensure_node_tree, new_material

    mat = new_material("Corner Tiles gravel")
    ground.data.materials.append(mat)
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    g = nt.nodes.new("ShaderNodeGroup")
    g.node_tree = group
    g.location = (-600, 0)
    g.inputs["Scale"].default_value = size / tile_m
    bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.location = (-100, 0)
    bsdf.inputs["Roughness"].default_value = 0.85
    # no Bump node: Cycles would evaluate the whole tiling group three times per shading point
    outn = nt.nodes.new("ShaderNodeOutputMaterial")
    outn.location = (200, 0)
    nt.links.new(g.outputs["Color"], bsdf.inputs["Base Color"])
    nt.links.new(bsdf.outputs["BSDF"], outn.inputs["Surface"])

    # camera 1.5 m above the ground, looking 18 degrees below the horizon (grazing)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.lens = 35.0
    cam.location = (0.0, -20.0, 1.5)
    cam.rotation_euler = (np.radians(72.0), 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam

    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.5
    sun.data.angle = np.radians(2.0)
    sun.rotation_euler = (np.radians(55.0), 0.0, np.radians(-35.0))  # low sun
    scene.collection.objects.link(sun)

    world = bpy.data.worlds.new("sky")
    scene.world = world
    ensure_node_tree(world)
    bg = world.node_tree.nodes.get("Background") or world.node_tree.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = (0.55, 0.65, 0.8, 1.0)
    bg.inputs["Strength"].default_value = 0.6

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.render.threads_mode = "AUTO"
    scene.render.resolution_x, scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "8"
    scene.view_settings.view_transform = "Standard"

    render_path = out / "render_tiled.png"
    scene.render.filepath = str(render_path)
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    render_s = time.perf_counter() - t

    scatter_path = out / "render_scatter.png"
    t = time.perf_counter()
    count = add_demo_scatter(bpy, ground, seed)
    scene.render.filepath = str(scatter_path)
    bpy.ops.render.render(write_still=True)
    scatter_s = time.perf_counter() - t
    for img in bpy.data.images:
        if img.source in ("FILE", "GENERATED") and img.packed_file is None and img.has_data:
            img.pack()
    blend_path = out / "demo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend_path), compress=True)
    return render_path, blend_path, render_s, scatter_path, count, scatter_s


def add_demo_scatter(bpy, ground, seed: int) -> int:
    """Scatter a collection of simple stones (two shapes, weighted) over the ground, world mode."""
    from corner_tiles.addon.scatter import add_scatter, scatter_instance_count

    stones = bpy.data.collections.new("demo stones")
    from corner_tiles.shader_nodes.compat import new_material

    mat = new_material("stone")
    mat.diffuse_color = (0.13, 0.12, 0.11, 1.0)
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = (0.13, 0.12, 0.11, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.9
    for name, subdiv, scale in (("pebble", 2, (0.09, 0.07, 0.05)), ("rock", 1, (0.17, 0.12, 0.08))):
        me = bpy.data.meshes.new(name)
        import bmesh

        bm = bmesh.new()
        bmesh.ops.create_icosphere(bm, subdivisions=subdiv, radius=1.0)  # faceted rock at subdiv 1
        bmesh.ops.scale(bm, vec=scale, verts=bm.verts)
        bmesh.ops.translate(bm, vec=(0.0, 0.0, scale[2] * 0.6), verts=bm.verts)
        bm.to_mesh(me)
        bm.free()
        me.materials.append(mat)
        ob = bpy.data.objects.new(name, me)
        stones.objects.link(ob)  # not linked to the scene: only the instances show
    mod = add_scatter(ground, stones, spacing=0.7, seed=seed, mode="WORLD", scale_range=(0.6, 1.5),
                      rotation="NORMAL", align=1.0, weights={"pebble": 3.0, "rock": 1.0})
    return scatter_instance_count(ground, mod)


# ---------------------------------------------------------------------------------------- 4. points
def draw_points(pts: np.ndarray, rect, px: int, radius: float) -> np.ndarray:
    """White image with each point as a black anti-aliased disc (y up: row 0 = top)."""
    x0, y0, x1, y1 = rect
    sx = px / (x1 - x0)
    cx = (pts[:, 0] - x0) * sx
    cy = (y1 - pts[:, 1]) * sx
    img = np.ones((px, px))
    r = int(np.ceil(radius + 1))
    offs = np.arange(-r, r + 1)
    for dy in offs:
        for dx in offs:
            ix = np.floor(cx).astype(np.int64) + dx
            iy = np.floor(cy).astype(np.int64) + dy
            ok = (ix >= 0) & (ix < px) & (iy >= 0) & (iy < px)
            d = np.hypot(ix[ok] + 0.5 - cx[ok], iy[ok] + 0.5 - cy[ok])
            cover = np.clip(radius + 0.5 - d, 0.0, 1.0)
            np.minimum.at(img, (iy[ok], ix[ok]), 1.0 - cover)
    return img


def points_figure(out: Path, n_target: int, px: int, seed: int):
    from core.points.measures import open_measures, power_spectrum
    from core.points.region import points_in_region

    # a unit square holding ~n_target points: spacing = d_max of that density
    from corner_tiles.core.points.hexagonal import hex_spacing

    spacing = hex_spacing(n_target)
    rect = (0.0, 0.0, 1.0, 1.0)
    pts = points_in_region(None, *rect, spacing, seed=seed, mode="deterministic", colors=2)[:, :2]
    m = open_measures(pts, rect=rect)
    spec = power_spectrum(pts)  # the query covers the unit square: integer frequencies, no window leak
    c = spec.shape[0] // 2
    spec[c, c] = np.nan
    logs = np.log10(np.maximum(spec, 1e-3))
    lo, hi = -1.0, np.nanpercentile(logs, 99.9)
    s = np.clip((np.nan_to_num(logs, nan=lo) - lo) / (hi - lo), 0, 1)
    idx = np.arange(px) * s.shape[0] // px  # nearest-neighbour resize to the plot's size
    s = s[idx][:, idx]
    dots = draw_points(pts, rect, px, radius=max(1.0, 0.28 * spacing * px))
    path = out / "points.png"
    _save_png(path, _side_by_side([_to_u8(dots), _to_u8(s)]))
    return path, pts.shape[0], m


# ---------------------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m examples.demo", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out", help="output folder (default: out)")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (for tests)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-render", action="store_true", help="skip the bpy scene")
    ap.add_argument("--samples", type=int, help="Cycles samples (default 8, quick 4)")
    ap.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"), help="render size")
    ap.add_argument("--docs", metavar="DIR", help="also copy the pictures the README shows into DIR (docs/demo)")
    args = ap.parse_args(argv)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    z = dict(SIZES["quick" if args.quick else "full"])
    if args.samples:
        z["samples"] = args.samples
    if args.resolution:
        z["render"] = tuple(args.resolution)
    times, files, notes = {}, [], []

    t = time.perf_counter()
    ts = build_texture(out, seed=args.seed, example=z["example"], colors=z["colors"], tile_size=z["tile_size"])
    times["tile set build"] = time.perf_counter() - t
    C, T = ts.meta["colors"], ts.meta["tile_size"]
    files.append((f"tile set (C={C}, {T} px tiles, {z['example']} px example)", out / "tileset"))

    t = time.perf_counter()
    files.append(("previews periodic | stochastic | deterministic",
                  previews(out, ts, cells=z["cells"], px=z["px_per_cell"], seed=args.seed)))
    times["CPU previews"] = time.perf_counter() - t

    t = time.perf_counter()
    fp, scores = far_view(out, ts, example_image(z["example"]), cells=z["far_cells"], down=z["far_down"],
                          seed=args.seed)
    n = z["far_cells"] * T
    files.append((f"far view {n} px / {z['far_down']}, low pass below", fp))
    for mode, (share, peak) in scores.items():
        shown = f"{peak:7.1f}" if peak < 1e5 else "  huge" if np.isfinite(peak) else "   inf"
        notes.append(f"{mode:13s} lattice share {share:6.3f}, first-order lattice peak {shown} "
                     f"({n} px render, 1 px per texel)")
    times["far view + measures"] = time.perf_counter() - t

    if not args.no_render:
        t = time.perf_counter()
        rp, bp, rs, sp, count, ss = blender_scene(out, out / "tileset", res=z["render"], samples=z["samples"],
                                                 seed=args.seed)
        times["bpy scene + save"] = time.perf_counter() - t
        times["  of which Cycles render"] = rs
        times["  of which scatter + its render"] = ss
        files += [("Cycles render (tiling node group)", rp),
                  (f"Cycles render with a scatter of {count} stones", sp), ("scene, images packed", bp)]

    t = time.perf_counter()
    pp, n, m = points_figure(out, n_target=z["points"], px=z["points_px"], seed=args.seed)
    times["point region + spectrum"] = time.perf_counter() - t
    files.append(("points | power spectrum", pp))

    if args.docs:
        import shutil

        docs = Path(args.docs)
        docs.mkdir(parents=True, exist_ok=True)
        for name in README_PICTURES:
            if (out / name).is_file():
                shutil.copyfile(out / name, docs / name)
        files.append(("README pictures copied to", docs.resolve()))

    print("Corner Tiles demo")
    for what, p in files:
        print(f"  {what:50s} {p}")
    print(f"  points: n = {n}, δX = {m['delta_min']:.3f}, δ̄X = {m['delta_avg']:.3f} "
          f"(open measures, {m['n_inner']} interior points)")
    for note in notes:
        print(f"  note: {note}")
    print("Times:")
    for k, v in times.items():
        print(f"  {k:30s} {v:6.1f} s")
    print(f"  {'total':30s} {sum(v for k, v in times.items() if not k.startswith(' ')):6.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
