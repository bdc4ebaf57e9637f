# SPDX-License-Identifier: GPL-3.0-or-later
"""The .blend schema of Corner Tiles: every name the add-on writes into a file, in one place.

A saved .blend renders without the add-on, and the add-on finds its own data in it again (to
reuse a tiling group, switch a node's seed, remove a scatter's shared data) by these custom
properties and names. They are a file format: renaming a key, or changing what a value means,
breaks files saved by earlier releases. Such a change bumps :data:`SCHEMA_VERSION` (and
``tests/data/make_schema_blend.py`` makes a new reference file; the old one keeps being tested).

Writers and readers import the names from here (``shader_nodes`` and ``addon``; ``core`` writes no
Blender data). This module imports no bpy, only ``core.tiling.formula`` (for the mode names), so any layer
above core may use it.

Version history:

* 1 -- this layout (tiling groups, index maps, semi-stochastic weights, scatter groups and point
  tiles). Files saved before the version was stamped have the same layout and no
  :data:`SCHEMA_KEY`; :func:`schema_version` reads them as version 1. :data:`BUILDER_KEY` held a
  hand-bumped int and now holds a code digest (str); both mean only "built by this code or not",
  and any other value than the running code's makes the group be rebuilt, so the layout is the same.
"""

from __future__ import annotations

from ..core.tiling import formula

SCHEMA_VERSION = 1
#: on tiling groups and scatter groups: the :data:`SCHEMA_VERSION` they were written with (int)
SCHEMA_KEY = "corner_tiles_schema"

# ----------------------------------------------------------------------------- tiling groups
# (ShaderNodeTree made by shader_nodes.build_tiling_group, wired by addon.materials)

#: the tile set folder (resolved path, str); its presence marks a Corner Tiles tiling group
GROUP_KEY = "corner_tiles_tileset"
#: the color mode built into the group: "deterministic", "stochastic" or "semi-stochastic"
MODE_KEY = "corner_tiles_mode"
#: where the tile index comes from: "nodes" (Math nodes, live Seed input) or "map" (index map image);
#: a group without it is "nodes"
INDEX_SOURCE_KEY = "corner_tiles_index_source"
#: the seed the group was built for, as a decimal string (the index map's seed; with "nodes" the
#: default of the Seed input); a string because seeds may exceed a 32-bit signed int
SEED_KEY = "corner_tiles_seed"
#: notes of the node-math build (ranges, precision), "; "-separated text
NOTES_KEY = "corner_tiles_notes"
#: semi-stochastic groups: 16 hex digits, digest of the probability map the group holds
PROBABILITY_KEY = "corner_tiles_probability"
#: True on groups the add-on named itself (not by the caller's ``name``)
AUTO_KEY = "corner_tiles_auto_name"
#: the tile set's tileset.json text, so the file describes its tile set where the folder is gone
META_KEY = "corner_tiles_tileset_json"

INDEX_SOURCES = ("nodes", "map")
MODES = formula.MODES  # the one vocabulary (core.tiling.formula)

# ----------------------------------------------------------------------------- images of tiling groups

#: on every image a tiling group uses (atlases, packing lookup, index map, weights): the group's name
OWNER_KEY = "corner_tiles_group"
#: on index-map images: the largest stored value (255 for 8-bit maps, else 65535) = the tile-index scale
SCALE_KEY = "corner_tiles_scale"
#: transient, on images while a group is being built (under a " (building)" name): the name the
#: image takes when the build succeeds; removed then, and the image itself on failure -- never saved
FINAL_NAME_KEY = "corner_tiles_final_name"

# ----------------------------------------------------------------------------- nodes in materials

#: on nodes addon.materials put into a material: their role, one of :data:`NODE_ROLES`
NODE_KEY = "corner_tiles_node"
NODE_ROLES = ("group", "uv", "normal_map")

# ----------------------------------------------------------------------------- shared sub-formula groups
# (shader_nodes.ops: "CT Lattice Field (shader)", "CT Deterministic Color C<C> (geometry)", ...)

#: their signature (what they compute); groups are shared by signature
SUBGROUP_KEY = "corner_tiles_subgroup"
#: JSON: output ranges, notes and the largest magnitude of the build
SUBGROUP_INFO = "corner_tiles_subgroup_info"

# ----------------------------------------------------------------------------- scatter
# (addon.scatter_nodes: one GeometryNodeTree per point tile set and tiling, a hidden point-tile object)

#: on scatter groups and tile-index groups: the builder key, a digest of the code that built the
#: group (12 hex digits, ``shader_nodes.ops.code_digest``; files saved before it hold an int
#: builder version, 1..5). Only compared: a group whose key is not the running code's is rebuilt
BUILDER_KEY = "corner_tiles_builder"
#: on scatter groups and point-tile objects: "C<C> <method> <digest>", names the point tile set
POINTTILES_KEY = "corner_tiles_pointtiles"
#: on scatter groups: the lattice mode, "deterministic" or "stochastic"
TILING_KEY = "corner_tiles_tiling"
#: on point-tile objects: tile side / spacing = sqrt(sqrt(3) * mean points per tile / 2) (float)
TILE_SIDE_KEY = "corner_tiles_tile_side_factor"

#: point attributes of the point-tile mesh
ATTR_RANK = "ct_rank"            # float: rank of the point in its tile (progressive density)
ATTR_TILE = "ct_tile"            # int: the tile the point belongs to
ATTR_OFFSET = "ct_tile_offset"   # int, vertex t < C^4: first vertex of tile t
ATTR_COUNT = "ct_tile_count"     # int, vertex t < C^4: number of points of tile t
ATTR_ID = "id"                   # int on the instances: Blender's id (motion blur): a 24-bit hash of (a, b, k)
#: int on the points and instances: the fields of the instance id (``core.instances``):
#: ``id = (a << 39) | (b << 16) | k``, a = i + 2^22, b = j + 2^22 (cell i, j), k the point in its tile
ATTR_ID_A = "ct_id_a"
ATTR_ID_B = "ct_id_b"
ATTR_ID_K = "ct_id_k"
#: float on the instances: the model's rotation about the up axis (radians, ``core.instances``)
ATTR_ROTATION = "ct_rotation"
#: float on the instances: the alignment factor to the normal (ct_normal) the scatter applied (its Align to Normal)
ATTR_ALIGNMENT = "ct_alignment"
#: on the loose vertices a scatter passes down the modifier stack (issue #17, layers that avoid each
#: other): its kept points (after masks and its own avoidance, before culling), world XY at z = 0
ATTR_AVOID_SPACING = "ct_avoid_spacing"  # float: the layer's spacing (> 0 marks an avoidance vertex)
ATTR_AVOID_RADIUS = "ct_avoid_radius"    # float: the layer's radius
ATTR_AVOID_LAYER = "ct_avoid_layer"      # int: 1 for the top scatter of the stack, +1 per scatter below
ATTR_NORMAL = "ct_normal"        # float vector, stored while the group evaluates: the surface normal
ATTR_DENSITY = "ct_density"      # float, stored while the group evaluates: the density at the point
ATTR_MASK = "ct_mask"            # float on the instances: density x combined masks (what the rank is kept below)
ATTR_MASK_ATTRIBUTE = "ct_mask_attribute"  # float, stored while the group evaluates: the Mask Attribute there
#: shader_nodes.compat's instance probe: a temporary group and attribute, removed after each read
PROBE_GROUP = "CT Instance Probe (temporary)"
ATTR_PROBE_TRANSFORM = "ct_probe_transform"

#: the scatter group's inputs are saved as the modifiers' values, keyed by socket identifier (in
#: creation order): inputs are only ever appended. Masks, culling and display (issue #17) came after
#: "Weight 8", in ``addon.scatter_nodes.MASK_INPUTS`` / ``CULL_INPUTS`` / ``DISPLAY_INPUTS`` order,
#: every default off ("Display" 0 = full, "Use Scene Camera" True), then the six "Driven Camera ..."
#: inputs (``scatter_nodes.DRIVEN_CAMERA_INPUTS``): on Blender 4.2 only, drivers on the modifier write
#: them while culling is on (``compat.DRIVEN_CAMERA``); no custom-property keys. Then the layer
#: inputs of issue #17 (``scatter_nodes.AVOID_INPUTS``: "Avoid Larger Layers", "Auto Radius", "Radius",
#: "Sites Seed", "Sites Members", "Sites Member"), set by ``addon.scatter.sync_layers`` / ``set_radius``
SCATTER_MASK_INPUTS_SINCE = "Mask Combine"

#: data-block names (prefixes) the add-on recognises
TILING_GROUP_PREFIX = "Corner Tiles"
SCATTER_GROUP_PREFIX = "CT Scatter"
POINT_TILES_PREFIX = "CT Point Tiles"
TILE_INDEX_GROUP = "CT Tile Index C{colors} {tiling}"
REALIZE_GROUP = "CT Realize Instances"
#: nested in every scatter group, shared (issue #17): the masks, the camera culling after placement
#: and its conservative early test before the raycast; they carry BUILDER_KEY and SCHEMA_KEY
MASK_GROUP = "CT Masks"
CULL_GROUP = "CT Camera Cull"
EARLY_CULL_GROUP = "CT Camera Cull Early"
#: nested in every scatter group, shared (issue #16): core.instances' hash of the id fields as exact
#: Math nodes (rotation, scale, pick and weighted-pick streams)
INSTANCE_HASH_GROUP = "CT Instance Hash"

# ----------------------------------------------------------------------------- RNA properties (addon.properties)
# property groups saved with the file; read by name when the add-on is enabled again

SCENE_SETTINGS = "corner_tiles"            # Scene -> tile set builder and Add to Material settings
OBJECT_SCATTER = "corner_tiles_scatter"    # Object -> scatter layers (each layer's masks, culling, display:
#                                            use_*_mask, slope/altitude/facing/proximity_*, mask_attribute,
#                                            mask_combine, mask_to_scale, use_*_culling, cull_camera, frustum_*,
#                                            cull_distance, display, proxy_object, show_* -- addon.properties)
WINDOW_JOB = "corner_tiles_job"            # WindowManager -> progress of a running build (not saved)

#: every custom-property key: key -> (where it is written, value type)
KEYS = {
    SCHEMA_KEY: ("tiling groups, scatter groups, mask / camera-cull groups", "int"),
    GROUP_KEY: ("tiling groups", "str"),
    MODE_KEY: ("tiling groups", "str"),
    INDEX_SOURCE_KEY: ("tiling groups", "str"),
    SEED_KEY: ("tiling groups", "str"),
    NOTES_KEY: ("tiling groups", "str"),
    PROBABILITY_KEY: ("semi-stochastic tiling groups", "str"),
    AUTO_KEY: ("tiling groups named by the add-on", "bool"),
    META_KEY: ("tiling groups made from the UI", "str"),
    OWNER_KEY: ("images of tiling groups", "str"),
    SCALE_KEY: ("index-map images", "int"),
    FINAL_NAME_KEY: ("images of a group being built (transient, never saved)", "str"),
    NODE_KEY: ("nodes in materials", "str"),
    SUBGROUP_KEY: ("shared sub-formula groups", "str"),
    SUBGROUP_INFO: ("shared sub-formula groups", "str"),
    BUILDER_KEY: ("scatter groups, tile-index groups, mask / camera-cull groups", "str (int in older files)"),
    POINTTILES_KEY: ("scatter groups, point-tile objects", "str"),
    TILING_KEY: ("scatter groups", "str"),
    TILE_SIDE_KEY: ("point-tile objects", "float"),
}


def stamp(idblock) -> None:
    """Write the current :data:`SCHEMA_VERSION` on a data-block the add-on made."""
    idblock[SCHEMA_KEY] = SCHEMA_VERSION


def schema_version(idblock) -> int | None:
    """The schema version a data-block was written with: its :data:`SCHEMA_KEY`, 1 for a
    Corner Tiles data-block from before the version was stamped, None if it is not ours."""
    if SCHEMA_KEY in idblock:
        return int(idblock[SCHEMA_KEY])
    if GROUP_KEY in idblock or BUILDER_KEY in idblock or POINTTILES_KEY in idblock:
        return 1
    return None


def is_tiling_group(tree) -> bool:
    """Is ``tree`` a tiling group made by Corner Tiles (a shader tree carrying :data:`GROUP_KEY`)?"""
    return tree is not None and getattr(tree, "bl_idname", "") == "ShaderNodeTree" and GROUP_KEY in tree


def index_source_of(tree) -> str:
    """The index source of a tiling group ("nodes" when the key is missing)."""
    return str(tree.get(INDEX_SOURCE_KEY, "nodes"))


def seed_of(tree) -> int:
    """The seed a tiling group was built for (0 when the key is missing)."""
    return int(str(tree.get(SEED_KEY, "0")))


def mode_of(tree, default: str = "") -> str:
    """The color mode of a tiling group."""
    return str(tree.get(MODE_KEY, default))
