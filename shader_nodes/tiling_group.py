# SPDX-License-Identifier: GPL-3.0-or-later
"""The node group users see: a texture tile set mapped onto the UV grid (Cycles and EEVEE).

``build_tiling_group(tileset_dir)`` composes the builders, one per idea:

    UV (or the active UV map) -> lattice cell (builders) -> corner colors + tile index (lattice_nodes,
    i.e. core.tiling.formula through NodeOps) -> packing position (atlas_nodes, lookup image) -> atlas UV
    with gutter -> one Image Texture per channel -> group outputs.

Building again with the same name updates the group in place: the interface sockets are kept (so
links in materials survive), the nodes are rebuilt, the group's images are replaced under the same
names (no ``.001`` copies).
"""

from __future__ import annotations

from pathlib import Path

from ..core.errors import CornerTilesError
from ..core.texture.tileset_io import read_tileset
from .atlas_nodes import build_atlas_lookups, build_atlas_uv, build_packing_lookup, make_lut_image
from .builders import UNLINKED_Z, NodeBuilder, build_lattice_cell, uv_or_default
from .lattice_nodes import (COORD_LIMIT_NODES, SEED_MAX_NODES, build_tile_index_map_nodes, build_tile_index_nodes,
                            check_probability_map, color_function, make_index_map_image, make_weights_image,
                            normalize_mode, weights_from_image)
from .names import fit_name
from .ops import NodeOps, nested_groups, remove_unused_groups
from .schema import FINAL_NAME_KEY, GROUP_KEY, INDEX_SOURCE_KEY, MODE_KEY, NOTES_KEY, OWNER_KEY, SEED_KEY, stamp

PENDING = " (building)"  # name suffix of images while a build is in progress; FINAL_NAME_KEY: the name after


def pending_name(final: str) -> str:
    """The temporary name of an image whose name will be ``fit_name(final)`` (both fit 63 bytes)."""
    return fit_name(final, reserve=len(PENDING)) + PENDING


def mark_pending(img, final: str):
    """Give ``img`` its pending name and remember ``fit_name(final)`` for when the build succeeds."""
    img.name = pending_name(final)
    img[FINAL_NAME_KEY] = fit_name(final)
    return img


def _channel_socket_name(name: str) -> str:
    return "Color" if name == "color" else name.replace("_", " ").title()


def _interface_spec(meta: dict, live_seed: bool = True, seed: int = 0):
    """[(name, in_out, socket_type, settings)] in display order."""
    spec = [
        ("Vector", "INPUT", "NodeSocketVector", {"hide_value": True, "default_value": (0.0, 0.0, UNLINKED_Z),
                                                 "description": "UV coordinates (the active UV map when unconnected)"}),
        ("Scale", "INPUT", "NodeSocketFloat", {"default_value": 4.0, "min_value": 0.0, "max_value": 1.0e5,
                                               "description": "Tiles per UV unit"}),
        ("Seed", "INPUT", "NodeSocketFloat", {"default_value": float(seed), "min_value": 0.0,
                                              "max_value": float(SEED_MAX_NODES),
                                              "description": f"Whole number 0..{SEED_MAX_NODES}: which tiling"}),
        ("Color", "OUTPUT", "NodeSocketColor", {}),
        ("Alpha", "OUTPUT", "NodeSocketFloat", {}),
    ]
    if not live_seed:
        spec = [s for s in spec if s[0] != "Seed"]
    for ch in meta["channels"][1:]:
        kind = "NodeSocketFloat" if int(ch.get("components", 3)) == 1 else "NodeSocketColor"
        spec.append((_channel_socket_name(ch["name"]), "OUTPUT", kind, {}))
    spec += [
        ("Tile Index", "OUTPUT", "NodeSocketFloat", {"description": "Index of the corner tile under the point"}),
        ("Tile UV", "OUTPUT", "NodeSocketVector", {"description": "Position inside the tile, [0, 1)^2"}),
        ("Atlas UV", "OUTPUT", "NodeSocketVector", {"description": "Where the atlas images are sampled"}),
    ]
    return spec


def _sync_interface(ng, spec):
    """Make the interface match ``spec`` keeping existing matching sockets (their links survive)."""
    want = {(n, io): (t, s) for n, io, t, s in spec}
    for item in list(ng.interface.items_tree):
        if item.item_type != "SOCKET":
            ng.interface.remove(item)
            continue
        key = (item.name, item.in_out)
        if key not in want or want[key][0] != item.socket_type:
            ng.interface.remove(item)
    have = {(it.name, it.in_out): it for it in ng.interface.items_tree if it.item_type == "SOCKET"}
    for name, io, stype, settings in spec:
        item = have.get((name, io)) or ng.interface.new_socket(name=name, in_out=io, socket_type=stype)
        for key, value in settings.items():
            setattr(item, key, value)
    # order: outputs, then inputs, each as listed
    order = [s for s in spec if s[1] == "OUTPUT"] + [s for s in spec if s[1] == "INPUT"]
    for pos, (name, io, _, _) in enumerate(order):
        item = next(it for it in ng.interface.items_tree
                    if it.item_type == "SOCKET" and it.name == name and it.in_out == io)
        if item.position != pos:
            ng.interface.move(item, pos)


def _load_images(bpy, folder: Path, meta: dict, group_name: str, fresh: list):
    """Load and pack every channel's atlas (appending each new image to ``fresh`` at once)."""
    images = {}
    for ch in meta["channels"]:
        path = folder / ch["file"]
        try:
            img = bpy.data.images.load(str(path), check_existing=False)
        except RuntimeError as exc:
            raise CornerTilesError(f"{path}: Blender cannot load this image ({exc})") from None
        fresh.append(img)
        if tuple(img.size) != tuple(meta["atlas_size"]):
            got = "unreadable" if img.size[0] == 0 else f"{img.size[0]}x{img.size[1]} px"
            raise CornerTilesError(f"{path}: atlas of channel {ch['name']!r} is {got}, tileset.json says "
                                   f"{meta['atlas_size'][0]}x{meta['atlas_size'][1]} px")
        mark_pending(img, f"{group_name} {ch['name']}")
        space = ch.get("colorspace", "sRGB" if ch["name"] == "color" else "Non-Color")
        img.colorspace_settings.name = "sRGB" if space == "sRGB" else "Non-Color"
        if ch["name"] != "color" or int(ch.get("components", 3)) != 4:
            img.alpha_mode = "CHANNEL_PACKED"
        images[ch["name"]] = img
        img.pack()
    return images


def _remove_owned_images(bpy, group_name: str):
    for img in list(bpy.data.images):
        if img.get(OWNER_KEY) == group_name:
            bpy.data.images.remove(img)


def build_tiling_group(tileset_dir, name: str | None = None, mode: str = "deterministic",
                       interpolation: str = "Linear", index_source: str = "nodes", seed: int = 0,
                       probability=None):
    """Build (or update in place) the shader node group tiling ``tileset_dir`` on the UV grid.

    Inputs: ``Vector`` (UV; active UV map when unconnected), ``Scale`` (tiles per UV unit), ``Seed``
    (whole number 0..2**24-1). Outputs: ``Color``, ``Alpha``, one per further channel (``Normal``
    as a color ready for a Normal Map node, ``Roughness``...), ``Tile Index``, ``Tile UV``,
    ``Atlas UV``. ``mode`` picks the color distribution of ``core.tiling.formula`` at build time.

    ``index_source``: ``"nodes"`` computes the tile index with Math nodes built from core.tiling.formula
    (live ``Seed`` input, default value ``seed``); ``"map"`` reads it from a packed 2039 x 2039
    index image holding one full period of the tiling for ``seed`` (computed by core.tiling.lattice; much
    faster to render, seed fixed at build time, no ``Seed`` input; any uint32 seed).

    ``mode="semi-stochastic"`` needs ``probability``, a ``core.tiling.lattice.ProbabilityMap`` whose extent
    spans whole lattice cells per pixel; its quantised weights are packed as an RGBA lookup image
    read at the four corners (C <= 4, index from nodes).
    """
    import bpy

    folder = Path(tileset_dir)
    ts = read_tileset(folder, load_images=False)
    meta = ts.meta
    for ch in meta["channels"]:
        if not (folder / ch["file"]).is_file():
            raise CornerTilesError(f"{folder / ch['file']}: atlas image of channel {ch['name']!r} is missing")
    colors = ts.colors
    mode = normalize_mode(mode)
    weights = None
    if mode == "semi-stochastic":
        if index_source != "nodes":
            raise CornerTilesError("semi-stochastic tilings need index_source='nodes' (they are not periodic)")
        weights = check_probability_map(probability, colors)
    color_function(mode, colors, weights_fn=(lambda ops, i, j: [1] * colors))  # fails early if core lacks it
    if index_source not in ("nodes", "map"):
        raise CornerTilesError(f"index_source must be 'nodes' or 'map', not {index_source!r}")
    if index_source == "nodes" and not 0 <= int(seed) <= SEED_MAX_NODES:
        raise CornerTilesError(f"seed {seed} is out of range: live node math takes seeds 0..{SEED_MAX_NODES} "
                               "(index_source='map' takes any 32-bit seed)")
    if interpolation not in ("Linear", "Closest", "Cubic", "Smart"):
        raise CornerTilesError(f"interpolation must be Linear, Closest, Cubic or Smart, not {interpolation!r}")
    name = fit_name(name or f"Corner Tiles {folder.resolve().name}")

    ng = bpy.data.node_groups.get(name)
    created = ng is None
    if ng is not None:
        if ng.bl_idname != "ShaderNodeTree" or GROUP_KEY not in ng:
            raise CornerTilesError(f"a node group named {name!r} exists and was not made by Corner Tiles; "
                                   "pick another name")
    else:
        ng = bpy.data.node_groups.new(name, "ShaderNodeTree")
    # New images first, under temporary names: if anything fails, the existing group and its images
    # stay as they were. Then the old images go and the new ones take their names (no .001 copies).
    fresh = []
    try:
        images = _load_images(bpy, folder, meta, name, fresh)
        lut_img = mark_pending(make_lut_image(bpy, pending_name(f"{name} packing"), ts.lut), f"{name} packing")
        fresh.append(lut_img)
        map_img = None
        if index_source == "map":
            map_img = mark_pending(make_index_map_image(bpy, pending_name(f"{name} index map"), colors, mode, seed),
                                   f"{name} index map")
            fresh.append(map_img)
        weights_img = None
        if weights is not None:
            weights_img = mark_pending(make_weights_image(bpy, pending_name(f"{name} color weights"), weights[0]),
                                       f"{name} color weights")
            fresh.append(weights_img)
    except BaseException:
        for img in fresh:
            bpy.data.images.remove(img)
        if created:
            bpy.data.node_groups.remove(ng)
        raise
    _remove_owned_images(bpy, name)
    for img in fresh:
        img.name = img[FINAL_NAME_KEY]
        del img[FINAL_NAME_KEY]
        img[OWNER_KEY] = name
    _sync_interface(ng, _interface_spec(meta, live_seed=map_img is None, seed=int(seed)))
    shared = nested_groups(ng)
    ng.nodes.clear()
    _build_nodes(ng, meta, colors, mode, images, lut_img, interpolation, map_img,
                 (weights_img, weights[1]) if weights is not None else None)
    remove_unused_groups(shared)  # the shared sub-formula groups the old nodes used, if unused now
    ng[GROUP_KEY] = str(folder.resolve())
    ng[MODE_KEY] = mode
    ng[INDEX_SOURCE_KEY] = index_source
    ng[SEED_KEY] = str(int(seed))
    stamp(ng)
    return ng


def _build_nodes(ng, meta, colors, mode, images, lut_img, interpolation, map_img, weights=None):
    b = NodeBuilder(ng)
    gin = b.node("NodeGroupInput", location=(-900, 0))
    gout = b.node("NodeGroupOutput", location=(0, 0))  # placed at the end

    uv = uv_or_default(b, gin.outputs["Vector"], (-700, 0))
    i, j, fx, fy, tile_uv = build_lattice_cell(b, uv, gin.outputs["Scale"], (-300, 0))
    # lattice coordinates clamped to the exact range of the node math
    lim = COORD_LIMIT_NODES
    i = b.math("MINIMUM", b.math("MAXIMUM", i, -lim, 0, (100, 0), "maximum"), lim, 0, (260, 0), "i")
    j = b.math("MINIMUM", b.math("MAXIMUM", j, -lim, 0, (100, -40), "maximum"), lim, 0, (260, -40), "j")
    if map_img is not None:
        t = build_tile_index_map_nodes(b, i, j, map_img, (450, 0))
        x = 450 + 1300
        notes = []
    else:
        # the seed: a whole number in 0..2**24-1 whatever is plugged in
        seed = b.math("FLOOR", gin.outputs["Seed"], 0.0, 0.0, (-700, -300), "seed")
        seed = b.math("MAXIMUM", seed, 0.0, 0.0, (-540, -300), "seed >= 0")
        seed = b.math("MINIMUM", seed, float(SEED_MAX_NODES), 0.0, (-380, -300), "seed <= max")
        frame = b.node("NodeFrame", location=(400, 100), label="tile index (core.tiling.formula)")
        b.finish()  # the frame's location first: NodeOps puts its nodes into the frame
        ops = NodeOps(ng, location=(450, 0), parent=frame)
        wfn = weights_from_image(b, weights[0], weights[1], colors, (450, 400)) if weights else None
        t, ops = build_tile_index_nodes(ng, i, j, colors, mode, seed, ops=ops, weights_fn=wfn)
        x = 450 + ops.width + 100
        notes = ops.notes

    tiles = colors ** 4
    row, col = build_packing_lookup(b, t, lut_img, tiles, (x, 0))
    x += 1100
    atlas_uv = build_atlas_uv(b, row, col, fx, fy, meta, (x, 0))
    x += 500
    texs = build_atlas_lookups(b, atlas_uv, images, (x, 0), interpolation=interpolation)
    x += 350

    b.place(gout, (x, 0))
    b.link(texs["color"].outputs["Color"], gout.inputs["Color"])
    b.link(texs["color"].outputs["Alpha"], gout.inputs["Alpha"])
    for ch in meta["channels"][1:]:
        tex = texs[ch["name"]]
        sock_name = _channel_socket_name(ch["name"])
        if int(ch.get("components", 3)) == 1:
            sep = b.node("ShaderNodeSeparateColor", tex.outputs["Color"], location=(x - 170, -280), hide=True)
            b.link(sep.outputs[0], gout.inputs[sock_name])
        else:
            b.link(tex.outputs["Color"], gout.inputs[sock_name])
    b.link(t, gout.inputs["Tile Index"])
    b.link(tile_uv, gout.inputs["Tile UV"])
    b.link(atlas_uv, gout.inputs["Atlas UV"])
    b.finish()
    ng[NOTES_KEY] = "; ".join(notes)
