"""Wiring a tiling node group into a material (the "Add to Material" step, for the UI and scripts).

:func:`add_tiling_material` inserts one Group node showing a tile set's tiling group into a
material and links it to the material's Principled BSDF:

* ``Color`` -> Base Color; ``Alpha`` -> Alpha when the tile set's color has an alpha channel;
* ``Normal`` (a normal-map color) -> a Normal Map node (tangent space, on the same UV map) -> Normal;
* ``Roughness`` -> Roughness; other channels (height...) are left as outputs for the user.

The UV comes from the object's active UV map (a UV Map node naming it; with a bare material the
group's own default, the active UV map at render time). Nodes that the wiring does not need are
left alone; running it again reuses the Group node and Normal Map node it made before.
"""

from __future__ import annotations

from pathlib import Path

import bpy

from ..core.errors import CornerTilesError
from ..core.texture.tileset_io import read_tileset

NODE_KEY = "corner_tiles_node"  # custom property on nodes this module made: their role
GROUP_KEY = "corner_tiles_tileset"  # set by shader_nodes.build_tiling_group on its groups


def _mode_key(mode: str) -> str:
    """The canonical mode name (``shader_nodes.lattice_nodes.normalize_mode``)."""
    from ..shader_nodes.lattice_nodes import normalize_mode
    return normalize_mode(mode)


def find_tiling_group(tileset_dir: str | Path, mode: str = "deterministic") -> "bpy.types.ShaderNodeTree | None":
    """An existing tiling group built by Corner Tiles for this tile set folder and mode, or None."""
    folder = str(Path(tileset_dir).resolve())
    mode = _mode_key(mode)
    for ng in bpy.data.node_groups:
        if (ng.bl_idname == "ShaderNodeTree" and ng.get(GROUP_KEY) == folder
                and ng.get("corner_tiles_mode") == mode and ng.get("corner_tiles_index_source", "nodes") == "nodes"):
            return ng
    return None


def tiling_group(tileset_dir: str | Path, mode: str = "deterministic",
                 name: str | None = None) -> "bpy.types.ShaderNodeTree":
    """The tiling group of ``tileset_dir`` for ``mode``: reused if already built, else built.

    With ``name``, the group of that name is reused when it shows this tile set in this mode and
    built (or rebuilt in place) otherwise. Without, a group already built for the set and mode is
    reused; a new one is called ``Corner Tiles <folder>`` (``... <mode>`` when that name is taken).
    """
    from ..shader_nodes import build_tiling_group

    folder = Path(tileset_dir)
    if not (folder / "tileset.json").is_file():
        raise CornerTilesError(f"{folder}: not a tile set folder (no tileset.json); build a tile set first")
    mode = _mode_key(mode)
    if name is not None:
        ng = bpy.data.node_groups.get(name)
        if (ng is not None and ng.get(GROUP_KEY) == str(folder.resolve())
                and ng.get("corner_tiles_mode") == mode and ng.get("corner_tiles_index_source", "nodes") == "nodes"):
            return ng
        return build_tiling_group(folder, name=name, mode=mode)
    ng = find_tiling_group(folder, mode)
    if ng is not None:
        return ng
    base = f"Corner Tiles {folder.resolve().name}"
    taken = bpy.data.node_groups.get(base)
    return build_tiling_group(folder, name=base if taken is None else f"{base} {mode}", mode=mode)


def object_material(obj: "bpy.types.Object", create: bool = True) -> "bpy.types.Material | None":
    """The active material of ``obj`` (a mesh with a UV map); a new one is added if it has none."""
    if obj.type != "MESH":
        raise CornerTilesError(f"{obj.name} is a {obj.type.lower()}, not a mesh; tiling materials need a mesh with UVs")
    if not obj.data.uv_layers:
        raise CornerTilesError(f"{obj.name} has no UV map; unwrap it (or add a UV map) first")
    mat = obj.active_material
    if mat is None and create:
        mat = bpy.data.materials.new(f"{obj.name} Corner Tiles")
        if obj.material_slots and obj.material_slots[obj.active_material_index].material is None:
            obj.material_slots[obj.active_material_index].material = mat
        else:
            obj.data.materials.append(mat)
            obj.active_material_index = len(obj.material_slots) - 1
    return mat


def _ensure_tree(mat: "bpy.types.Material") -> "bpy.types.ShaderNodeTree":
    if mat.node_tree is None:
        mat.use_nodes = True  # Blender 4.x; 5.0 materials always have a tree
    if mat.node_tree is None:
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
                        name: str | None = None) -> "bpy.types.ShaderNodeGroup":
    """Add the tiling of ``tileset_dir`` to a material; returns the ``ShaderNodeGroup`` node.

    ``target``: a ``bpy.types.Material`` or a mesh ``Object`` (its active material, created if it
    has none; the object must have a UV map). ``mode``: the color distribution (built into the
    group); ``scale``: tiles per UV unit; ``seed``: 0..2**24-1 (the group's Seed input);
    ``name``: the node group's name (default: ``Corner Tiles <folder>``).
    """
    from ..shader_nodes.lattice_nodes import SEED_MAX

    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise CornerTilesError(f"the scale must be a number, not {scale!r}") from None
    if not scale > 0:
        raise CornerTilesError(f"the scale (tiles per UV unit) must be positive, not {scale}")
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= int(seed) <= SEED_MAX:
        raise CornerTilesError(f"the seed must be a whole number 0..{SEED_MAX}, not {seed!r}")
    obj = None
    if isinstance(target, bpy.types.Object):
        obj = target
        object_material(obj, create=False)  # checks mesh + UVs before anything is created
    elif not isinstance(target, bpy.types.Material):
        raise CornerTilesError(f"add_tiling_material needs a material or a mesh object, not {type(target).__name__}")
    folder = Path(tileset_dir)
    meta = read_tileset(folder, load_images=False).meta  # validates the folder before any change
    group = tiling_group(folder, mode, name)
    mat = object_material(obj) if obj is not None else target
    nt = _ensure_tree(mat)
    bsdf = principled_bsdf(nt)

    gnode = _owned(nt, "group", group)
    if gnode is None:
        gnode = nt.nodes.new("ShaderNodeGroup")
        gnode.node_tree = group
        gnode[NODE_KEY] = "group"
        gnode.location = (bsdf.location.x - 500, bsdf.location.y)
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
