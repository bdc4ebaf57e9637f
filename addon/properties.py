# SPDX-License-Identifier: GPL-3.0-or-later
"""Property groups the UI edits: tile-set builder (per scene), scatter layers (per object), job state.

Attached in :func:`attach` (called by ``register``) and removed in :func:`detach`:

* ``bpy.types.Scene.corner_tiles`` -> :class:`CornerTilesTileSetSettings` (saved with the file)
* ``bpy.types.Object.corner_tiles_scatter`` -> :class:`CornerTilesScatterSettings` (saved)
* ``bpy.types.WindowManager.corner_tiles_job`` -> :class:`CornerTilesJobState` (not saved: the
  progress of a running build)

Values are read and written as attributes (Blender 5.0 has no dict-style access to ``bpy.props``).
Seeds are 32-bit unsigned in ``core``; the UI offers what live node math carries exactly,
0 .. ``core.tiling.formula.SEED_MAX_NODES`` (2^24 - 1), for every seed field.
"""

from __future__ import annotations

import math

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core.tiling.formula import SEED_MAX_NODES
from ..shader_nodes import schema
from . import limits, preferences
from .layers import push_layer

LIVE_SEED_TEXT = "Live seed (slower render)"
LIVE_SEED_DESCRIPTION = ("Compute the tile index with nodes, so the node gets a Seed input you can edit or "
                         "animate; off, the index comes from an index map built for the seed: faster to render, "
                         "and changing the seed rebuilds the map")

# Color modes of a tiling node (the scene's Add to Material setting and the operators' ``mode``)
TILING_MODE_ITEMS = (
    ("DETERMINISTIC", "Deterministic", "Sector field without clusters of equal tiles"),
    ("STOCHASTIC", "Stochastic", "Independent random color per lattice point"),
    ("SEMI_STOCHASTIC", "Semi-stochastic", "Random colors drawn from probability maps you paint: you choose "
                                           "where which corner colors (and so which tiles) appear"),
)

DEFAULT_COLORS = 4  # core.texture.build.DEFAULT_COLORS (not imported here: core loads lazily); tested equal
COLORS_MIN, COLORS_MAX = limits.COLORS_MIN, limits.COLORS_MAX  # what the texture build takes (2-4)


def _snap_tile_size(self, context):
    """A typed tile size becomes one the build takes: 0 (Auto), or even and at least 16 px."""
    snapped = limits.snap_tile_size(self.tile_size)
    if snapped != self.tile_size:
        self.tile_size = snapped  # runs this update once more, with a valid value


# ----------------------------------------------------------------------------- tile sets

class CornerTilesExampleItem(bpy.types.PropertyGroup):
    """A further example texture of a tile set (colors are spread over all examples)."""

    image: PointerProperty(name="Example Image", type=bpy.types.Image,
                           description="A further example texture the tiles are cut from")
    normal_image: PointerProperty(name="Normal Map", type=bpy.types.Image,
                                  description="Its normal map (needed when the first example has one)")
    roughness_image: PointerProperty(name="Roughness Map", type=bpy.types.Image,
                                     description="Its roughness map (needed when the first example has one)")
    height_image: PointerProperty(name="Height Map", type=bpy.types.Image,
                                  description="Its height map (needed when the first example has one)")


class CornerTilesTileSetSettings(bpy.types.PropertyGroup):
    """Inputs of **Build Tile Set** (Shader Editor sidebar, tab "Corner Tiles")."""

    source: EnumProperty(
        name="Source",
        description="Where the example image comes from",
        items=(
            ("IMAGE", "Image in File", "An image already loaded or packed in this .blend file"),
            ("FILE", "File on Disk", "An image file on disk"),
        ),
        default="IMAGE",
    )
    image: PointerProperty(name="Example Image", type=bpy.types.Image,
                           description="Example texture the tiles are cut from")
    filepath: StringProperty(name="Example File", subtype="FILE_PATH",
                             description="Example texture file the tiles are cut from")
    normal_image: PointerProperty(name="Normal Map", type=bpy.types.Image,
                                  description="Optional normal map cut with the same seams (non-color data)")
    roughness_image: PointerProperty(name="Roughness Map", type=bpy.types.Image,
                                     description="Optional roughness map cut with the same seams (non-color data)")
    height_image: PointerProperty(name="Height Map", type=bpy.types.Image,
                                  description="Optional height map cut with the same seams (non-color data)")
    extra_examples: CollectionProperty(type=CornerTilesExampleItem, name="More Examples",
                                       description="Further example textures, besides the first one")
    active_extra_index: IntProperty(name="Active Example", default=0, min=0)
    colors: IntProperty(name="Colors", default=DEFAULT_COLORS, min=COLORS_MIN, max=COLORS_MAX,
                        description="Number of corner colors C; the set has C^4 tiles (the texture builder "
                                    "takes 2-4; 4, the default, shows the least lattice at a distance)")
    tile_size: IntProperty(
        name="Tile Size", default=0, min=0, max=preferences.TILE_SIZE_MAX, step=2, subtype="PIXEL",
        update=_snap_tile_size,
        description=("Tile size in pixels, even, at least 16; 0 = the add-on preferences' default tile size, "
                     "which is Auto (from the example size: 128 px for a 512 px example) unless set there"),
    )
    gutter: IntProperty(name="Gutter", default=4, min=limits.GUTTER_MIN, max=limits.GUTTER_MAX, subtype="PIXEL",
                        description="Padding around each tile in the atlas, against mip-map seams")
    seed: IntProperty(name="Seed", default=0, min=0, max=SEED_MAX_NODES,
                      description="Random seed of the tile construction")

    # Result of the last build (set by corner_tiles.build_tileset) and Add to Material inputs.
    tileset_dir: StringProperty(name="Tile Set", subtype="DIR_PATH",
                                description="Folder of the tile set that Add to Material uses")
    node_group: PointerProperty(name="Tiling Group", type=bpy.types.NodeTree,
                                description="Node group of the last built tile set (images packed in the file)")
    material_mode: EnumProperty(name="Mode", description="How corner colors are chosen on the lattice",
                                items=TILING_MODE_ITEMS, default="DETERMINISTIC")
    material_scale: FloatProperty(name="Scale", default=4.0, min=limits.SCALE_MIN, max=limits.SCALE_MAX,
                                  soft_max=100.0,
                                  description="Tiles per UV unit")
    material_seed: IntProperty(name="Tiling Seed", default=0, min=0, max=SEED_MAX_NODES,
                               description="Which tiling of the tile set (editable later on the node)")
    material_live_seed: BoolProperty(name=LIVE_SEED_TEXT, default=False, description=LIVE_SEED_DESCRIPTION)

    # Semi-stochastic mode: where which corner color appears (operators_tileset.scene_probability)
    probability_source: EnumProperty(
        name="Probability Maps",
        description="How the weight of each corner color is painted",
        items=(
            ("CHANNELS", "RGB(A) Image", "One image, one channel per color: R = color 0, G = 1, B = 2, A = 3 "
                                         "(up to 4 colors)"),
            ("IMAGES", "Image per Color", "One grayscale image per corner color"),
        ),
        default="CHANNELS",
    )
    probability_image: PointerProperty(name="Weights", type=bpy.types.Image,
                                       description="Weight of color 0 in red, 1 in green, 2 in blue, 3 in alpha; "
                                                   "brighter = more likely")
    probability_image_0: PointerProperty(name="Color 0", type=bpy.types.Image,
                                         description="Grayscale weight of corner color 0 (brighter = more likely)")
    probability_image_1: PointerProperty(name="Color 1", type=bpy.types.Image,
                                         description="Grayscale weight of corner color 1 (brighter = more likely)")
    probability_image_2: PointerProperty(name="Color 2", type=bpy.types.Image,
                                         description="Grayscale weight of corner color 2 (brighter = more likely)")
    probability_image_3: PointerProperty(name="Color 3", type=bpy.types.Image,
                                         description="Grayscale weight of corner color 3 (brighter = more likely)")
    probability_fit_uv: BoolProperty(name="Fit to UV Square", default=True,
                                     description="The maps cover the UV square 0..1, i.e. lattice cells 0..Scale")
    probability_min: FloatVectorProperty(name="Extent Min", size=2, default=(0.0, 0.0), subtype="XYZ",
                                         description="Lattice cell (x0, y0) at the maps' bottom-left corner")
    probability_max: FloatVectorProperty(name="Extent Max", size=2, default=(4.0, 4.0), subtype="XYZ",
                                         description="Lattice cell (x1, y1) at the maps' top-right corner")
    tileset_colors: IntProperty(name="Tile Set Colors", default=0, min=0,
                                description="Corner colors of the tile set in Tile Set (0: not known)")

    def resolved_tile_size(self, context=None) -> int | None:
        """The tile size in effect: this scene's value, else the preferences' default; None = Auto
        (both 0: the build picks it from the example size, ``operators_tileset.auto_tile_size``)."""
        size = int(self.tile_size) if self.tile_size > 0 else preferences.default_tile_size(context)
        return size if size > 0 else None


# ----------------------------------------------------------------------------- scatter

def _layer_update(self, context):
    """A layer's setting changed in the UI: update its modifier (no-op while the layer is made)."""
    push_layer(self.id_data, self)


def _layer_update_of(prop: str):
    """The update callback of a layer property that changes the number of instances: the edit is
    checked against the Instance Limit first (``addon.layers.push_layer``)."""
    def update(self, context):
        push_layer(self.id_data, self, changed=prop)

    return update


class CornerTilesScatterLayer(bpy.types.PropertyGroup):
    """One scatter on an object (``name`` is the layer's label; ``modifier`` the node modifier)."""

    enabled: BoolProperty(update=_layer_update, name="Enabled", default=True)
    modifier: StringProperty(name="Modifier", description="Name of the geometry-nodes modifier of this layer")
    instance_type: EnumProperty(
        update=_layer_update,
        name="Instance",
        items=(
            ("OBJECT", "Object", "Scatter copies of one object"),
            ("COLLECTION", "Collection", "Scatter the children of a collection, picked by weight"),
        ),
        default="OBJECT",
    )
    instance_object: PointerProperty(update=_layer_update, name="Object", type=bpy.types.Object)
    instance_collection: PointerProperty(update=_layer_update, name="Collection", type=bpy.types.Collection)
    mode: EnumProperty(
        update=_layer_update_of("mode"),
        name="Mode",
        items=(
            ("WORLD", "World", "Points over the object's XY footprint projected onto it (terrains)"),
            ("UV", "UV", "Points in UV space, matching the tiled textures"),
        ),
        default="WORLD",
    )
    spacing: FloatProperty(update=_layer_update_of("spacing"), name="Spacing", default=0.5, min=limits.SPACING_MIN,
                           max=limits.SPACING_MAX, soft_max=100.0, subtype="DISTANCE",
                           description="Distance between neighbouring instances (a spacing that would make "
                                       "more instances than the Instance Limit is refused)")
    seed: IntProperty(update=_layer_update, name="Seed", default=0, min=0, max=SEED_MAX_NODES)
    density_source: EnumProperty(
        update=_layer_update,
        name="Density",
        items=(
            ("CONSTANT", "Constant", "The same density everywhere"),
            ("VERTEX_GROUP", "Vertex Group", "Density painted in a vertex group"),
            ("IMAGE", "Image", "Density from an image over the UVs"),
            ("ATTRIBUTE", "Attribute", "Density from a named attribute"),
        ),
        default="CONSTANT",
    )
    density: FloatProperty(update=_layer_update_of("density"), name="Density", default=1.0, min=0.0, max=1.0,
                           subtype="FACTOR")
    density_vertex_group: StringProperty(update=_layer_update, name="Vertex Group")
    density_image: PointerProperty(update=_layer_update, name="Density Image", type=bpy.types.Image)
    density_attribute: StringProperty(update=_layer_update, name="Attribute")
    scale_min: FloatProperty(update=_layer_update, name="Scale Min", default=1.0, min=0.0)
    scale_max: FloatProperty(update=_layer_update, name="Scale Max", default=1.0, min=0.0)
    rotation: EnumProperty(
        update=_layer_update,
        name="Rotation",
        items=(
            ("NONE", "None", "No random rotation"),
            ("NORMAL", "About Normal", "Random rotation about the surface normal"),
            ("Z", "About Z", "Random rotation about world Z"),
        ),
        default="NORMAL",
    )
    align_to_normal: FloatProperty(update=_layer_update, name="Align to Normal", default=1.0, min=0.0, max=1.0,
                                   subtype="FACTOR")
    instance_count: IntProperty(name="Instances", default=-1, min=-1,
                                description="Instances counted after the last change (-1: not counted)")
    status: StringProperty(name="Status", default="",
                           description="Why the last edit was not applied to the scatter (empty: it was)")
    viewport_percentage: FloatProperty(update=_layer_update, name="Viewport Display", default=100.0, min=0.0, max=100.0,
                                       subtype="PERCENTAGE")
    # layers that avoid each other (issue #17): the avoidance radius (core.distribution's Layer.r)
    auto_radius: BoolProperty(update=_layer_update, name="Auto Radius", default=True,
                              description="Avoidance radius spacing / 4, as the CLI's default")
    radius: FloatProperty(update=_layer_update, name="Radius", default=0.125, min=0.0, soft_max=100.0,
                          subtype="DISTANCE",
                          description="A point of a smaller layer is dropped closer than the sum of the two "
                                      "radii to a kept point of a larger layer (the scatters above this one)")

    # masks (issue #17): each thins by the progressive rank like density does; all off by default
    mask_combine: EnumProperty(
        update=_layer_update, name="Combine",
        items=(("MULTIPLY", "Multiply", "The masks multiplied (every mask must allow a point)"),
               ("MIN", "Minimum", "The smallest mask value"),
               ("MAX", "Maximum", "The largest mask value (any mask allows a point)")),
        default="MULTIPLY", description="How the layer's masks combine (the density multiplies the result)")
    use_slope_mask: BoolProperty(update=_layer_update, name="Slope", default=False,
                                 description="Keep instances where the surface slope lies in a range")
    slope_min: FloatProperty(update=_layer_update, name="Min", default=0.0, min=0.0, max=math.pi, subtype="ANGLE")
    slope_max: FloatProperty(update=_layer_update, name="Max", default=math.pi / 2, min=0.0, max=math.pi,
                             subtype="ANGLE")
    slope_falloff: FloatProperty(update=_layer_update, name="Falloff", default=0.0, min=0.0, max=math.pi,
                                 subtype="ANGLE", description="Width of the gradient outside the range (0: hard)")
    use_altitude_mask: BoolProperty(update=_layer_update, name="Altitude", default=False,
                                    description="Keep instances where the world height lies in a range")
    altitude_min: FloatProperty(update=_layer_update, name="Min", default=-1e4, subtype="DISTANCE")
    altitude_max: FloatProperty(update=_layer_update, name="Max", default=1e4, subtype="DISTANCE")
    altitude_falloff: FloatProperty(update=_layer_update, name="Falloff", default=0.0, min=0.0, subtype="DISTANCE")
    use_facing_mask: BoolProperty(update=_layer_update, name="Facing", default=False,
                                  description="Keep instances where the surface faces a direction")
    facing_direction: FloatVectorProperty(update=_layer_update, name="Direction", size=3, default=(0.0, 0.0, 1.0),
                                          subtype="DIRECTION")
    facing_angle: FloatProperty(update=_layer_update, name="Angle", default=math.pi / 4, min=0.0, max=math.pi,
                                subtype="ANGLE")
    facing_falloff: FloatProperty(update=_layer_update, name="Falloff", default=0.0, min=0.0, max=math.pi,
                                  subtype="ANGLE")
    use_proximity_mask: BoolProperty(update=_layer_update, name="Distance to Objects", default=False,
                                     description="Keep instances within a distance range of a collection's meshes "
                                                 "and curves (paths, rivers)")
    proximity_collection: PointerProperty(update=_layer_update, name="Objects", type=bpy.types.Collection)
    proximity_min: FloatProperty(update=_layer_update, name="Min", default=0.0, min=0.0, subtype="DISTANCE")
    proximity_max: FloatProperty(update=_layer_update, name="Max", default=10.0, min=0.0, subtype="DISTANCE")
    proximity_falloff: FloatProperty(update=_layer_update, name="Falloff", default=0.0, min=0.0, subtype="DISTANCE")
    use_attribute_mask: BoolProperty(update=_layer_update, name="Attribute", default=False,
                                     description="A vertex group or float attribute of the surface as a mask")
    mask_attribute: StringProperty(update=_layer_update, name="Attribute")
    mask_to_scale: FloatProperty(update=_layer_update, name="Mask to Scale", default=0.0, min=0.0, max=1.0,
                                 subtype="FACTOR", description="How much the mask value scales the instances")
    # culling (viewport and render)
    use_frustum_culling: BoolProperty(update=_layer_update, name="Camera Frustum", default=False,
                                      description="Remove instances outside the camera's view (plus a margin)")
    use_distance_culling: BoolProperty(update=_layer_update, name="Camera Distance", default=False,
                                       description="Remove instances farther from the camera than a distance")
    cull_camera: PointerProperty(update=_layer_update, name="Camera", type=bpy.types.Object,
                                 poll=lambda self, ob: ob.type == "CAMERA",
                                 description="The camera to cull by (empty: the scene camera, followed per frame)")
    frustum_margin: FloatProperty(update=_layer_update, name="Margin", default=0.0, min=0.0, subtype="DISTANCE",
                                  description="Keep instances this far outside the view (world units)")
    frustum_margin_fraction: FloatProperty(update=_layer_update, name="Margin Fraction", default=0.0, min=0.0,
                                           max=10.0, subtype="FACTOR",
                                           description="Widen the view by this fraction of its size")
    cull_distance: FloatProperty(update=_layer_update, name="Max Distance", default=1000.0, min=0.0,
                                 subtype="DISTANCE")
    # viewport display (renders always full)
    display: EnumProperty(
        update=_layer_update, name="Display",
        items=(("FULL", "Full", "The instances themselves"),
               ("BOUNDS", "Bounds", "Wire bounding boxes of the instances"),
               ("POINTS", "Points", "Only the points"),
               ("PROXY", "Proxy", "Another (lighter) object in their place")),
        default="FULL", description="How the layer shows in the viewport (renders always show the instances)")
    proxy_object: PointerProperty(update=_layer_update, name="Proxy", type=bpy.types.Object)
    # which of the panel's sections are open (UI state only)
    show_masks: BoolProperty(name="Masks", default=False, description="Show the layer's masks")
    show_culling: BoolProperty(name="Camera Culling", default=False, description="Show the layer's camera culling")
    show_display: BoolProperty(name="Viewport Display", default=False, description="Show the layer's viewport display")


class CornerTilesScatterSettings(bpy.types.PropertyGroup):
    """Scatter layers of an object (3D Viewport sidebar, tab "Scatter")."""

    layers: CollectionProperty(type=CornerTilesScatterLayer)
    active_layer_index: IntProperty(name="Active Layer", default=0, min=0)
    instance_limit: IntProperty(name="Instance Limit", default=2_000_000, min=1,
                                description="Warn before creating more instances than this")


# ----------------------------------------------------------------------------- running jobs

class CornerTilesJobState(bpy.types.PropertyGroup):
    """Progress of a running tile-set build (window manager: never saved in the file)."""

    running: BoolProperty(name="Running", default=False)
    cancel_requested: BoolProperty(name="Cancel Requested", default=False)
    progress: FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0, subtype="FACTOR")
    message: StringProperty(name="Status")


# Registration order: a group before the groups that point to it.
CLASSES = (
    CornerTilesExampleItem,
    CornerTilesTileSetSettings,
    CornerTilesScatterLayer,
    CornerTilesScatterSettings,
    CornerTilesJobState,
)

# (owner type, attribute name, property group)
ATTACHMENTS = (
    (bpy.types.Scene, schema.SCENE_SETTINGS, CornerTilesTileSetSettings),
    (bpy.types.Object, schema.OBJECT_SCATTER, CornerTilesScatterSettings),
    (bpy.types.WindowManager, schema.WINDOW_JOB, CornerTilesJobState),
)


def attach() -> None:
    """Add the pointer properties (after :data:`CLASSES` are registered)."""
    for owner, attr, group in ATTACHMENTS:
        setattr(owner, attr, PointerProperty(type=group))


def detach() -> None:
    """Remove the pointer properties (before :data:`CLASSES` are unregistered); safe to repeat."""
    for owner, attr, _group in reversed(ATTACHMENTS):
        if hasattr(owner, attr):
            delattr(owner, attr)
