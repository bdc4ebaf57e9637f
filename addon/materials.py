# SPDX-License-Identifier: GPL-3.0-or-later
"""Wiring a tiling node group into a material (the "Add to Material" step, for the UI and scripts).

:func:`add_tiling_material` inserts one Group node showing a tile set's tiling group into a
material and links it to the material's Principled BSDF:

* ``Color`` -> Base Color; ``Alpha`` -> Alpha when the tile set's color has an alpha channel;
* ``Normal`` (a normal-map color) -> a Normal Map node (tangent space, on the same UV map) -> Normal;
* ``Roughness`` -> Roughness; other channels (height...) are left as outputs for the user.

The UV comes from the object's active UV map (a UV Map node naming it; with a bare material the
group's own default, the active UV map at render time). Nodes that the wiring does not need are
left alone; running it again reuses the Group node and Normal Map node it made before.

**Index map or live seed.** By default (``live_seed=False``) the group reads the tile index from
a packed 2039 x 2039 index map holding one full period of the tiling for the chosen seed: about
1.08-1.13x the render time of a plain Image Texture in Cycles, but the seed is baked into the group, so
changing it rebuilds the group (:func:`update_tiling_node`). With ``live_seed=True`` the index is
computed per sample by Math nodes and the group has a ``Seed`` input that can be edited or driven
freely (1.69x stochastic, 10.83x deterministic; docs/benchmarks.md "shader"). Semi-stochastic
tilings are not periodic and always use the node math.

**Semi-stochastic.** ``mode="semi-stochastic"`` draws each lattice point's color from weights
read from a probability map (``probability``: a ``core.tiling.lattice.ProbabilityMap``, or weight images
and an ``extent``; :func:`addon.api.probability_map`). The map is resampled to one weight per
lattice point when its pixels do not cover whole cells (``ProbabilityMap.on_lattice``: the same
weights at every lattice point) and packed in the group as an RGBA image; the group remembers a
digest of it (``corner_tiles_probability``), so another map gives another group.

A group is reused when one exists for the same tile set folder, mode, index source and (for an
index map) seed. Groups without a name of their own are called
``Corner Tiles <folder> <mode> seed <n>`` (index map) or ``Corner Tiles <folder> <mode> live seed``.
A group that no node uses any more after a change is removed with its images, so changing seeds
leaves no unused data behind.
"""

from __future__ import annotations

from pathlib import Path

import bpy

from ..core.errors import CornerTilesError
from ..core.validate import tiling_mode
from ..core.texture.tileset_io import read_tileset
from ..shader_nodes.compat import ensure_node_tree
from ..shader_nodes.names import fit_name
from ..shader_nodes.ops import nested_groups, remove_unused_groups

from ..shader_nodes.schema import (AUTO_KEY, GROUP_KEY, META_KEY, MODE_KEY, NODE_KEY,  # noqa: F401  (the .blend
                                   OWNER_KEY, PROBABILITY_KEY, index_source_of, is_tiling_group,  # schema)
                                   SCENE_SETTINGS, mode_of, seed_of)


def index_source(mode: str, live_seed: bool = False) -> str:
    """``"nodes"`` (Math nodes, live Seed input) or ``"map"`` (index map image, seed fixed):
    the map unless ``live_seed`` is asked for or the mode is semi-stochastic (not periodic)."""
    return "nodes" if live_seed or tiling_mode(mode) == "semi-stochastic" else "map"


def check_seed(seed) -> int:
    """The seed as an int, or a :class:`CornerTilesError` naming the allowed range (``addon.limits``)."""
    from .limits import check_seed as _check

    return _check(seed)


def _is_ours(ng) -> bool:
    return is_tiling_group(ng)


def probability_digest(probability) -> str:
    """Short hash of a ``core.tiling.lattice.ProbabilityMap`` as the shader uses it (its weights and extent
    at one weight per lattice point, so maps giving every lattice point the same weights match)."""
    import hashlib

    import numpy as np

    probability = probability.on_lattice()
    h = hashlib.sha256(repr((probability.weights.shape, tuple(float(v) for v in probability.extent))).encode())
    h.update(np.ascontiguousarray(probability.weights, dtype=np.uint8).tobytes())
    return h.hexdigest()[:16]


def _matches(ng, folder: str, mode: str, source: str, seed: int, digest: str | None = None) -> bool:
    """Does group ``ng`` show this tile set folder (resolved path) in this mode and index source
    (and, for an index map, this seed; for a semi-stochastic group, this probability map digest)?"""
    if not _is_ours(ng) or ng.get(GROUP_KEY) != folder or mode_of(ng) != mode:
        return False
    if index_source_of(ng) != source:
        return False
    if mode == "semi-stochastic" and ng.get(PROBABILITY_KEY) != digest:
        return False
    return source == "nodes" or seed_of(ng) == int(seed)


def find_tiling_group(tileset_dir: str | Path, mode: str = "deterministic", *, live_seed: bool = False,
                      seed: int = 0, probability=None) -> "bpy.types.ShaderNodeTree | None":
    """An existing tiling group built by Corner Tiles for this tile set folder, mode and index
    source (and seed, for an index map; probability map, semi-stochastic), or None."""
    folder = str(Path(tileset_dir).resolve())
    mode = tiling_mode(mode)
    source = index_source(mode, live_seed)
    digest = probability_digest(probability) if probability is not None else None
    for ng in bpy.data.node_groups:
        if _matches(ng, folder, mode, source, seed, digest):
            return ng
    return None


def group_name(tileset_dir: str | Path, mode: str, *, live_seed: bool = False, seed: int = 0,
               probability=None) -> str:
    """The name :func:`tiling_group` gives a new group (before making it unique)."""
    mode = tiling_mode(mode)
    tail = "live seed" if index_source(mode, live_seed) == "nodes" else f"seed {int(seed)}"
    if mode == "semi-stochastic" and probability is not None:
        tail = f"map {probability_digest(probability)[:6]}"
    return fit_name(f"Corner Tiles {Path(tileset_dir).resolve().name} {mode} {tail}", reserve=4)


def _semi_probability(mode: str, probability):
    """Check that ``probability`` (a ProbabilityMap or None) fits ``mode``; the map the nodes use."""
    if mode != "semi-stochastic":
        if probability is not None:
            raise CornerTilesError(f"probability maps only steer the semi-stochastic mode, not {mode}")
        return None
    if probability is None:
        raise CornerTilesError("the semi-stochastic mode needs probability maps (weight images and an extent)")
    return probability.on_lattice()


def tiling_group(tileset_dir: str | Path, mode: str = "deterministic", name: str | None = None, *,
                 live_seed: bool = False, seed: int = 0, probability=None) -> "bpy.types.ShaderNodeTree":
    """The tiling group of ``tileset_dir`` for ``mode``: reused if already built, else built.

    ``live_seed=False`` (default): the tile index comes from an index map built for ``seed``
    (fast to render; the group has no Seed input). ``live_seed=True``: Math nodes with a live
    ``Seed`` input (slower to render; ``seed`` is the input's default). Semi-stochastic: always
    nodes, and ``probability`` (a ``core.tiling.lattice.ProbabilityMap``) is required.

    With ``name``, the group of that name is reused when it matches (folder, mode, index source,
    seed of a map) and built, or rebuilt in place, otherwise. Without, a matching group is reused
    wherever it is; a new one is called :func:`group_name` (`` 2``, `` 3``... when a group not
    made for this tile set has that name).
    """
    from ..shader_nodes import build_tiling_group

    folder = Path(tileset_dir)
    if not (folder / "tileset.json").is_file():
        raise CornerTilesError(f"{folder}: not a tile set folder (no tileset.json); build a tile set first")
    mode = tiling_mode(mode)
    seed = check_seed(seed)
    source = index_source(mode, live_seed)
    pm = _semi_probability(mode, probability)
    digest = probability_digest(pm) if pm is not None else None
    resolved = str(folder.resolve())

    def build(group_name_):
        ng = build_tiling_group(folder, name=group_name_, mode=mode, index_source=source, seed=seed,
                                probability=pm)
        if digest is not None:
            ng[PROBABILITY_KEY] = digest
        elif PROBABILITY_KEY in ng:
            del ng[PROBABILITY_KEY]
        return ng

    if name is not None:
        name = fit_name(name)
        ng = bpy.data.node_groups.get(name)
        if _matches(ng, resolved, mode, source, seed, digest):
            return ng
        ng = build(name)
        if AUTO_KEY in ng:
            del ng[AUTO_KEY]
        return ng
    ng = find_tiling_group(folder, mode, live_seed=live_seed, seed=seed, probability=pm)
    if ng is not None:
        return ng
    base = group_name(folder, mode, live_seed=live_seed, seed=seed, probability=pm)
    new, k = base, 1
    while bpy.data.node_groups.get(new) is not None:
        k += 1
        new = f"{base} {k}"
    ng = build(new)
    ng[AUTO_KEY] = True
    return ng


# ----------------------------------------------------------------------------- group nodes

def group_nodes_using(group) -> list:
    """Every Group node (in materials, node groups, worlds, lights) that shows ``group``."""
    trees = [m.node_tree for m in bpy.data.materials if m.node_tree is not None]
    trees += [w.node_tree for w in bpy.data.worlds if w.node_tree is not None]
    trees += [lt.node_tree for lt in bpy.data.lights if getattr(lt, "node_tree", None) is not None]
    trees += list(bpy.data.node_groups)
    return [n for t in trees for n in t.nodes
            if n.bl_idname == "ShaderNodeGroup" and n.node_tree == group]


def remove_group_if_unused(group, replacement=None) -> bool:
    """Remove a Corner Tiles tiling group that no Group node shows any more, with its images.

    Scenes whose Corner Tiles settings point at it are pointed at ``replacement``. Groups not made
    by Corner Tiles, or still shown by a node, are left alone. Returns True if removed.
    """
    if not _is_ours(group) or group_nodes_using(group):
        return False
    for scene in bpy.data.scenes:
        settings = getattr(scene, SCENE_SETTINGS, None)
        if settings is not None and settings.node_group == group:
            settings.node_group = replacement
    name = group.name
    for img in list(bpy.data.images):
        if img.get(OWNER_KEY) == name:
            bpy.data.images.remove(img)
    shared = nested_groups(group)
    bpy.data.node_groups.remove(group)
    remove_unused_groups(shared)  # its shared sub-formula groups (live-seed node math), if unused now
    return True


def _swap_group(node, group) -> None:
    """Show ``group`` in ``node``; links are kept by socket *name* (Blender matches a new group's
    sockets by identifier, which differ between groups with and without a Seed input), as are
    the unlinked Scale and Seed values."""
    if node.node_tree == group:
        return
    nt = node.id_data
    ins = [(lk.from_socket, lk.to_socket.name) for s in node.inputs for lk in s.links]
    outs = [(s.name, lk.to_socket) for s in node.outputs for lk in s.links]
    values = {s.name: s.default_value for s in node.inputs
              if s.name in ("Scale", "Seed") and hasattr(s, "default_value")}
    for s in list(node.inputs) + list(node.outputs):
        for lk in list(s.links):
            nt.links.remove(lk)
    node.node_tree = group
    for from_socket, name in ins:
        if name in node.inputs:
            nt.links.new(from_socket, node.inputs[name])
    for name, to_socket in outs:
        if name in node.outputs:
            nt.links.new(node.outputs[name], to_socket)
    for name, value in values.items():
        if name in node.inputs:
            node.inputs[name].default_value = value
    node.label = group.name


def tiling_node_settings(node) -> dict:
    """What a tiling Group node shows: ``{"tileset_dir", "mode", "live_seed", "seed"}``.

    ``seed``: the node's Seed input with the node math (its value when unlinked), else the seed
    built into the group's index map.
    """
    tree = getattr(node, "node_tree", None)
    if not _is_ours(tree):
        raise CornerTilesError(f"node {getattr(node, 'name', node)!r} does not show a Corner Tiles tiling group")
    live = index_source_of(tree) == "nodes"
    seed = seed_of(tree)
    sock = node.inputs.get("Seed") if live else None
    if sock is not None:
        seed = int(round(sock.default_value))
    return {"tileset_dir": str(tree[GROUP_KEY]), "mode": mode_of(tree, "deterministic"),
            "live_seed": live, "seed": seed}


def update_tiling_node(node: "bpy.types.ShaderNodeGroup", *, mode: str | None = None, seed: int | None = None,
                       live_seed: bool | None = None, probability=None,
                       extent=None) -> "bpy.types.ShaderNodeTree":
    """Change the mode, seed or index source of a tiling Group node; returns the group it shows.

    Arguments left at None keep the node's current value. With the live-seed node math, a new seed
    only sets the node's Seed input. Otherwise the node is switched to the group for the new
    settings (reused, or built: an index map takes about 0.4-1 s, see docs/benchmarks.md); links,
    Scale and Seed values stay, and the group the node showed before is removed with its images
    when no other node uses it. On an error nothing is changed.

    ``probability`` (and ``extent``), as for :func:`add_tiling_material`: the probability map of a
    semi-stochastic node (``extent`` default: the UV square at the node's Scale). Needed to switch
    a node to ``mode="semi-stochastic"``; a node that is semi-stochastic already keeps its map
    when none is given.
    """
    cur = tiling_node_settings(node)
    mode = tiling_mode(cur["mode"] if mode is None else mode)
    seed = cur["seed"] if seed is None else check_seed(seed)
    live = cur["live_seed"] if live_seed is None else bool(live_seed)
    folder = Path(cur["tileset_dir"])
    old = node.node_tree
    pm = digest = None
    if mode == "semi-stochastic":
        if probability is None and extent is None and cur["mode"] == "semi-stochastic":
            digest = old.get(PROBABILITY_KEY)  # keeps its map: only the seed can change (a live input)
        else:
            from .images import probability_map

            if extent is None and not _is_probability_map(probability) and "Scale" in node.inputs:
                scale = float(node.inputs["Scale"].default_value)
                extent = (0.0, 0.0, scale, scale)  # the UV square, as add_tiling_material's default
            pm = probability_map(probability, tileset_colors(folder, old), extent)
            digest = probability_digest(pm)
    elif probability is not None or extent is not None:
        raise CornerTilesError(f"probability maps only steer the semi-stochastic mode, not {mode}")
    if not _matches(old, str(folder), mode, index_source(mode, live), seed, digest):
        if not (folder / "tileset.json").is_file():
            raise CornerTilesError(f"{folder}: the tile set folder of {old.name!r} is gone; build the tile set "
                                   "again to change its mode or seed")
        group = tiling_group(folder, mode, live_seed=live, seed=seed, probability=pm)
        _copy_metadata(old, group)
        _swap_group(node, group)
        remove_group_if_unused(old, replacement=group)
    if "Seed" in node.inputs and not node.inputs["Seed"].is_linked:
        node.inputs["Seed"].default_value = float(seed)
    return node.node_tree


def tileset_colors(folder: Path, group=None) -> int:
    """The number of corner colors of a tile set (its folder, else the description on its group)."""
    import json

    meta = folder / "tileset.json"
    if meta.is_file():
        return int(read_tileset(folder, load_images=False).colors)
    text = group.get(META_KEY) if group is not None else None
    if text:
        return int(json.loads(text)["colors"])
    raise CornerTilesError(f"{folder}: not a tile set folder (no tileset.json); build a tile set first")


def _copy_metadata(src, dst) -> None:
    if src is not None and META_KEY in src and META_KEY not in dst:  # the tile set description
        dst[META_KEY] = src[META_KEY]


# ----------------------------------------------------------------------------- materials

def object_material(obj: "bpy.types.Object", create: bool = True) -> "bpy.types.Material | None":
    """The active material of ``obj`` (a mesh with a UV map); a new one is added if it has none."""
    if obj.type != "MESH":
        raise CornerTilesError(f"{obj.name} is a {obj.type.lower()}, not a mesh; tiling materials need a mesh with UVs")
    if not obj.data.uv_layers:
        raise CornerTilesError(f"{obj.name} has no UV map; unwrap it (or add a UV map) first")
    mat = obj.active_material
    if mat is None and create:
        mat = bpy.data.materials.new(fit_name(f"{obj.name} Corner Tiles"))
        if obj.material_slots and obj.material_slots[obj.active_material_index].material is None:
            obj.material_slots[obj.active_material_index].material = mat
        else:
            obj.data.materials.append(mat)
            obj.active_material_index = len(obj.material_slots) - 1
    return mat


def _ensure_tree(mat: "bpy.types.Material") -> "bpy.types.ShaderNodeTree":
    if ensure_node_tree(mat) is None:
        raise CornerTilesError(f"material {mat.name} has no node tree")
    return mat.node_tree


def _output_node(nt: "bpy.types.ShaderNodeTree") -> "bpy.types.Node | None":
    outs = [n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    for n in outs:
        if n.is_active_output:
            return n
    return outs[0] if outs else None


def principled_bsdf(nt: "bpy.types.ShaderNodeTree", create: bool = True) -> "bpy.types.Node | None":
    """The material's Principled BSDF: the one feeding the active output, else any, else a new one
    connected to the output (a Material Output node is added if there is none)."""
    out = _output_node(nt)
    if out is not None and out.inputs["Surface"].is_linked:
        n = out.inputs["Surface"].links[0].from_node
        if n.bl_idname == "ShaderNodeBsdfPrincipled":
            return n
    found = [n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"]
    if found:
        return found[0]
    if not create:
        return None
    if out is None:
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        out.location = (300, 0)
    bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.location = (out.location.x - 300, out.location.y)
    if not out.inputs["Surface"].is_linked:
        nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return bsdf


def _is_probability_map(x) -> bool:
    from ..core.tiling.lattice import ProbabilityMap
    return isinstance(x, ProbabilityMap)


def _owned(nt: "bpy.types.ShaderNodeTree", role: str, group=None) -> "bpy.types.Node | None":
    """The node this module made for ``role`` (and showing ``group``), if any."""
    for n in nt.nodes:
        if n.get(NODE_KEY) == role and (group is None or getattr(n, "node_tree", None) == group):
            return n
    return None


def _link(nt: "bpy.types.ShaderNodeTree", out_socket, in_socket) -> None:
    """Link, replacing whatever fed ``in_socket`` before."""
    for lk in list(in_socket.links):
        nt.links.remove(lk)
    nt.links.new(out_socket, in_socket)


def add_tiling_material(target: "bpy.types.Material | bpy.types.Object", tileset_dir: str | Path, *,
                        mode: str = "deterministic", scale: float = 4.0, seed: int = 0,
                        live_seed: bool = False, name: str | None = None, probability=None,
                        extent=None) -> "bpy.types.ShaderNodeGroup":
    """Add the tiling of ``tileset_dir`` to a material; returns the ``ShaderNodeGroup`` node.

    ``target``: a ``bpy.types.Material`` or a mesh ``Object`` (its active material, created if it
    has none; the object must have a UV map). ``mode``: the color distribution (built into the
    group); ``scale``: tiles per UV unit; ``seed``: 0..2**24-1, which tiling;
    ``live_seed``: False (default) reads the tile index from an index map built for ``seed``
    (fast render, seed fixed in the group: change it with this function or
    :func:`update_tiling_node`); True computes it with Math nodes and gives the group a live
    ``Seed`` input (slower render). ``name``: the node group's name (default: :func:`group_name`).

    ``mode="semi-stochastic"`` (always node math, live Seed input) needs ``probability``: a
    ``core.tiling.lattice.ProbabilityMap``, or one grayscale weight image per color, or one RGB(A) image
    with a channel per color (C <= 4); images are Blender images, file paths or arrays
    (:func:`addon.api.probability_map`). ``extent``: ``(x0, y0, x1, y1)``, the lattice cells the
    images cover (default ``(0, 0, scale, scale)``: the UV square [0, 1]^2). The weights are
    packed into the group, so the file does not need the images.

    Running it again on the same material reuses the Group node it made for this tile set (links
    kept) and removes the group it showed before if nothing else uses it.
    """
    from .limits import check_scale

    scale = check_scale(scale)  # the Scale field's range: finite, 0.001..1e5 tiles per UV unit
    seed = check_seed(seed)
    if not isinstance(live_seed, (bool, int)):
        raise CornerTilesError(f"live_seed must be True or False, not {live_seed!r}")
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise CornerTilesError(f"the node group name must be a non-empty text, not {name!r}")
    if not isinstance(tileset_dir, (str, Path)) and not hasattr(tileset_dir, "__fspath__"):
        raise CornerTilesError(f"tileset_dir must be a folder path, not {type(tileset_dir).__name__}")
    obj = None
    if isinstance(target, bpy.types.Object):
        obj = target
        object_material(obj, create=False)  # checks mesh + UVs before anything is created
    elif not isinstance(target, bpy.types.Material):
        raise CornerTilesError(f"add_tiling_material needs a material or a mesh object, not {type(target).__name__}")
    folder = Path(tileset_dir)
    ts = read_tileset(folder, load_images=False)  # validates the folder before any change
    meta = ts.meta
    pm = None
    if tiling_mode(mode) == "semi-stochastic":
        from .images import probability_map

        if extent is None and not _is_probability_map(probability):
            extent = (0.0, 0.0, scale, scale)
        pm = probability_map(probability, ts.colors, extent)
    elif probability is not None or extent is not None:
        raise CornerTilesError(f"probability maps only steer the semi-stochastic mode, not {tiling_mode(mode)}")
    group = tiling_group(folder, mode, name, live_seed=live_seed, seed=seed, probability=pm)
    mat = object_material(obj) if obj is not None else target
    nt = _ensure_tree(mat)
    bsdf = principled_bsdf(nt)

    resolved = str(folder.resolve())
    gnode = _owned(nt, "group", group)
    if gnode is None:  # our node showing another group of this tile set (other mode or seed)
        gnode = next((n for n in nt.nodes if n.get(NODE_KEY) == "group" and n.bl_idname == "ShaderNodeGroup"
                      and _is_ours(n.node_tree) and n.node_tree.get(GROUP_KEY) == resolved), None)
    if gnode is None:
        gnode = nt.nodes.new("ShaderNodeGroup")
        gnode.node_tree = group
        gnode[NODE_KEY] = "group"
        gnode.location = (bsdf.location.x - 500, bsdf.location.y)
    old = gnode.node_tree
    if old != group:
        _copy_metadata(old, group)
        _swap_group(gnode, group)
        remove_group_if_unused(old, replacement=group)
    gnode.label = group.name
    gnode.inputs["Scale"].default_value = scale
    if "Seed" in gnode.inputs:
        gnode.inputs["Seed"].default_value = float(seed)

    uv_name = None
    if obj is not None:
        uv_name = obj.data.uv_layers.active.name if obj.data.uv_layers.active else obj.data.uv_layers[0].name
        uvn = _owned(nt, "uv")
        if uvn is None:
            uvn = nt.nodes.new("ShaderNodeUVMap")
            uvn[NODE_KEY] = "uv"
            uvn.location = (gnode.location.x - 250, gnode.location.y - 150)
        uvn.uv_map = uv_name
        _link(nt, uvn.outputs["UV"], gnode.inputs["Vector"])

    _link(nt, gnode.outputs["Color"], bsdf.inputs["Base Color"])
    channels = {ch["name"]: ch for ch in meta["channels"]}
    if int(channels["color"].get("components", 3)) == 4:
        _link(nt, gnode.outputs["Alpha"], bsdf.inputs["Alpha"])
    if "normal" in channels and "Normal" in gnode.outputs:
        nmap = _owned(nt, "normal_map")
        if nmap is None:
            nmap = nt.nodes.new("ShaderNodeNormalMap")
            nmap[NODE_KEY] = "normal_map"
            nmap.location = (bsdf.location.x - 220, bsdf.location.y - 420)
        nmap.space = "TANGENT"
        if uv_name:
            nmap.uv_map = uv_name
        _link(nt, gnode.outputs["Normal"], nmap.inputs["Color"])
        _link(nt, nmap.outputs["Normal"], bsdf.inputs["Normal"])
    if "roughness" in channels and "Roughness" in gnode.outputs:
        _link(nt, gnode.outputs["Roughness"], bsdf.inputs["Roughness"])
    return gnode
