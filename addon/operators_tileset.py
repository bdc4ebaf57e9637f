# SPDX-License-Identifier: GPL-3.0-or-later
"""Operators of the Shader Editor tab "Corner Tiles": build a tile set, cancel it, add it to a material.

* ``corner_tiles.build_tileset`` -- builds a texture tile set from the scene's builder settings
  (``Scene.corner_tiles``) with :func:`addon.api.build_tileset`, then makes its tiling node group
  in the file (images packed, so the .blend is self-contained). Interactively (``invoke`` with a
  window) the build runs in a worker thread and a modal timer shows its progress; Esc or
  ``corner_tiles.cancel_build`` stops it. ``execute`` (scripts, background mode, F9 redo) builds in
  the calling thread.
* ``corner_tiles.cancel_build`` -- asks the running build to stop.
* ``corner_tiles.example_add`` / ``example_remove`` -- further example textures of the tile set.
* ``corner_tiles.add_to_material`` -- inserts the tiling group into the active object's active
  material with :func:`addon.api.add_tiling_material` (wired to the Principled BSDF). In the
  semi-stochastic mode the probability maps and extent come from the scene's Material panel
  settings (:func:`scene_probability`).
* ``corner_tiles.set_tiling_mode`` -- switches the active tiling node to the group of another
  color mode (links, scale and seed stay; to semi-stochastic with the panel's probability maps).
* ``corner_tiles.set_tiling_seed`` -- another seed for the active tiling node: with an index map
  (the default) the node is switched to the group built for that seed, with the live-seed node
  math only its Seed input changes.
* ``corner_tiles.set_live_seed`` -- switches the active tiling node between the index map (fast
  render, seed baked in) and the node math with a live Seed input (slower render).

These three go through :func:`addon.api.update_tiling_node`: groups nothing uses any more
are removed with their images, so browsing seeds leaves no clutter in the file.

Errors from the API are :class:`CornerTilesError` with a sentence for the artist: they are shown
with ``self.report({'ERROR'}, ...)`` and the operator returns ``{'CANCELLED'}`` with nothing added
to the file (anything half-made is removed again).
"""

from __future__ import annotations

import os
from pathlib import Path

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from ..core.errors import CornerTilesError
from ..core.tiling.formula import SEED_MAX_NODES, mode_name
from ..shader_nodes.schema import GROUP_KEY, META_KEY, index_source_of, is_tiling_group, mode_of
from . import jobs, limits
from .properties import LIVE_SEED_DESCRIPTION, LIVE_SEED_TEXT, TILING_MODE_ITEMS  # noqa: F401  (re-exported)
from .messages import for_artist, os_cause, report_error

JOB_KIND = "tileset"
TIMER_STEP = 0.1  # seconds between progress updates of a running build

CHANNEL_PROPS = (("normal", "normal_image"), ("roughness", "roughness_image"), ("height", "height_image"))


def _api():
    from . import api  # the scripting API (imported late: it pulls in core and shader_nodes)

    return api


# ----------------------------------------------------------------------------- inputs

def example_name(settings) -> str:
    """A short name for the chosen example (image name or file name), '' if none is chosen."""
    if settings.source == "IMAGE":
        return settings.image.name if settings.image is not None else ""
    return Path(bpy.path.abspath(settings.filepath)).stem if settings.filepath else ""


_FILE_SIZES: dict = {}  # (path, mtime_ns, bytes) -> (width, height) of image files, for draw()


def file_image_size(path) -> tuple[int, int] | None:
    """(width, height) of an image file from its header (Pillow reads only the header), cached by
    path, modification time and length, so panels may ask while drawing; None if unreadable."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _FILE_SIZES:
        size = None
        try:
            from PIL import Image

            with Image.open(path) as im:
                size = tuple(int(v) for v in im.size)
        except Exception:  # not an image Pillow knows (the build will say what is wrong)
            size = None
        if len(_FILE_SIZES) > 64:
            _FILE_SIZES.clear()
        _FILE_SIZES[key] = size
    return _FILE_SIZES[key]


def _source_size(src) -> tuple[int, int] | None:
    """(width, height) of a build input: a Blender image, a file path or a (H, W, ...) array."""
    if isinstance(src, bpy.types.Image):
        w, h = (int(v) for v in src.size)
        return (w, h) if w > 0 and h > 0 else None
    if isinstance(src, (str, Path)):
        return file_image_size(src)
    shape = getattr(src, "shape", None)
    return (int(shape[1]), int(shape[0])) if shape is not None and len(shape) >= 2 else None


# core.texture.build's automatic tile size, restated here so that a panel can show it without
# importing the builder (numpy + scipy, seconds on first use); tests/test_ui_tileset.py checks that
# both agree for every example side up to 4096 px.
AUTO_TILE_MAX, AUTO_TILE_MIN, AUTO_TILE_STEP = 128, 16, 16


def auto_tile_size_for_side(side: int) -> int:
    """``core.texture.build.default_tile_size`` for examples whose smallest side is ``side`` px: the
    largest multiple of 16 up to 128 whose corner patch (tile + overlap, overlap ~ T/4) fits three
    times into ``side``; 16 if none does (the build then says the example is too small)."""
    for t in range(AUTO_TILE_MAX, AUTO_TILE_MIN - 1, -AUTO_TILE_STEP):
        if 3 * (t + max(4, 2 * round(t / 8))) <= side:
            return t
    return AUTO_TILE_MIN


def auto_tile_size(sources) -> int | None:
    """The tile size the build picks when none is given, for these examples (Blender images, paths
    or arrays), from their sizes only: no pixels are read. None when a size is not known (no
    example, a missing or unreadable file, an image without data)."""
    sizes = [_source_size(src) for src in sources]
    if not sizes or any(sz is None for sz in sizes):
        return None
    return auto_tile_size_for_side(min(min(sz) for sz in sizes))


def settings_examples(settings) -> list:
    """The chosen examples of the scene settings as Blender images or file paths (nothing read)."""
    if settings.source == "IMAGE":
        first = [settings.image] if settings.image is not None else []
    else:
        first = [Path(bpy.path.abspath(settings.filepath))] if settings.filepath else []
    return first + [item.image for item in settings.extra_examples if item.image is not None] if first else []


def output_dir(context, settings, digest: str, tile_size: int | None = None) -> Path:
    """``<cache>/tilesets/<example>_c<C>_t<T>_g<G>_s<seed>_<digest>`` (T: ``tile_size``, else the
    settings' tile size, else the automatic one of the chosen examples; "auto" if not known)."""
    t = tile_size or settings.resolved_tile_size(context) or auto_tile_size(settings_examples(settings)) or "auto"
    return _api().default_tileset_dir(example_name(settings), settings.colors, t, settings.gutter, settings.seed,
                                      digest, context=context)


def _core_reads(path: Path) -> bool:
    from ..core.texture.imageio import SUFFIXES

    return path.suffix.lower() in SUFFIXES


def _pixels_of_file(path: Path):
    """The pixels of an image file core does not read (EXR, HDR, WebP...), read through Blender;
    the image is removed again, so nothing is added to the file."""
    try:
        img = bpy.data.images.load(str(path), check_existing=False)
    except RuntimeError:
        raise CornerTilesError(f"{path}: Blender cannot read this image file") from None
    try:
        return _api().image_to_array(img)
    finally:
        bpy.data.images.remove(img)


def _worker_input(img):
    """An example for the worker thread, which must not touch bpy: a file path when the image is
    unchanged on disk in a format core reads (PNG, JPEG, TIFF), else its pixels (EXR, HDR,
    packed, painted...), read now (in the main thread) by the API."""
    api = _api()
    return api.image_file_for_core(img) or api.image_to_array(img)


def gather(context) -> dict:
    """The build request from ``Scene.corner_tiles`` as keyword arguments of ``api.build_tileset``.

    Runs in the main thread. Images become file paths or pixel arrays, so the build itself may run
    in a worker thread; the output folder is chosen here too (it reads the preferences).
    """
    s = context.scene.corner_tiles
    if s.source == "IMAGE":
        if s.image is None:
            raise CornerTilesError("Choose an example image first (or switch the source to a file on disk)")
        example = _worker_input(s.image)
    else:
        if not s.filepath:
            raise CornerTilesError("Choose an example image file first")
        path = Path(bpy.path.abspath(s.filepath))
        if not path.is_file():
            raise CornerTilesError(f"{path}: the example image file does not exist")
        example = path if _core_reads(path) else _pixels_of_file(path)
    examples = [example]
    extras = [item for item in s.extra_examples if item.image is not None]
    for item in extras:
        examples.append(_worker_input(item.image))
    channels = {}
    for name, prop in CHANNEL_PROPS:
        imgs = [getattr(s, prop)] + [getattr(item, prop) for item in extras]
        given = [img is not None for img in imgs]
        if not any(given):
            continue
        if not all(given):
            first = example_name(s)
            missing = [first] * (not given[0]) + [item.image.name for item, g in zip(extras, given[1:]) if not g]
            raise CornerTilesError(
                f"the {name} map of {', '.join(missing)} is missing: with several examples, each needs the "
                f"same channel maps (or none)")
        srcs = [_worker_input(img) for img in imgs]
        channels[name] = srcs if extras else srcs[0]
    parts = [("example", e) for e in examples]
    for name in sorted(channels):
        srcs = channels[name] if isinstance(channels[name], list) else [channels[name]]
        parts += [(name, src) for src in srcs]
    digest = _api().inputs_digest(parts)
    tile_size = s.resolved_tile_size(context)  # None = Auto: the API picks it from the example size
    return {
        "examples": examples,
        "out_dir": output_dir(context, s, digest, tile_size or auto_tile_size(examples)),
        "colors": int(s.colors),
        "tile_size": tile_size,
        "gutter": int(s.gutter),
        "seed": int(s.seed),
        "channels": channels or None,
    }


def _build_work(request: dict):
    """The job's work function: the core build only (no bpy)."""

    def work(progress, cancel):
        return _api().build_tileset(**request, progress=progress, cancel=cancel)

    return work


def start_build(context) -> jobs.Job:
    """Gather the request in the main thread and start the build in a worker thread (the
    interactive path of ``corner_tiles.build_tileset``; :func:`finish_build` completes it)."""
    request = gather(context)
    job = jobs.Job(_build_work(request), name="tile set build")
    jobs.set_current(JOB_KIND, job)
    return job.start()




def store_metadata(group, tileset_dir) -> None:
    """Keep the tile set's ``tileset.json`` on its node group, so the .blend describes its tile
    set (colors, packing, channels, sources, seed) even where the folder does not exist."""
    meta = Path(tileset_dir) / "tileset.json"
    if group is not None and meta.is_file():
        group[META_KEY] = meta.read_text(encoding="utf-8")


def finish_build(context, tileset_dir) -> "bpy.types.NodeTree":
    """Main-thread part after a build: make (or update) the tiling group with packed images and
    remember the tile set in the scene settings."""
    s = context.scene.corner_tiles
    s.tileset_colors = _api().tileset_colors(Path(tileset_dir))
    if mode_name(s.material_mode) == "semi-stochastic":
        # its group needs the probability maps: Add to Material makes it
        prev, s.node_group = s.node_group, None
        if prev is not None:
            _api().remove_group_if_unused(prev)  # an earlier build's group that no node shows
        s.tileset_dir = str(tileset_dir)
        return None
    group = _api().tiling_group(tileset_dir, mode_name(s.material_mode), live_seed=s.material_live_seed,
                                seed=int(s.material_seed))
    store_metadata(group, tileset_dir)
    s.tileset_dir = str(tileset_dir)
    s.node_group = group
    return group


def complete_build(context, job: jobs.Job):
    """Main-thread end of an interactive build whose job is done.

    Returns ``(operator result, report level, report message, panel status)``; on success the
    tiling group is made (:func:`finish_build`), otherwise the file is left as it was.
    """
    if job.state == "cancelled":
        return {"CANCELLED"}, "WARNING", "Tile set build cancelled", "Cancelled"
    if job.state == "failed":
        err = job.error
        if isinstance(err, CornerTilesError):
            return {"CANCELLED"}, "ERROR", for_artist(err), "Failed"
        if isinstance(err, OSError):
            return {"CANCELLED"}, "ERROR", f"The tile set build could not use a file: {os_cause(err)}", "Failed"
        print(job.traceback)
        return {"CANCELLED"}, "ERROR", f"The tile set build failed unexpectedly: {err}", "Failed"
    try:
        group = finish_build(context, job.result)
    except CornerTilesError as err:
        return {"CANCELLED"}, "ERROR", for_artist(err), "Failed"
    name = Path(job.result).name
    if group is None:
        return ({"FINISHED"}, "INFO", f"Built tile set {name}; Add to Material makes its semi-stochastic group",
                f"Built {name}")
    return {"FINISHED"}, "INFO", f"Built tile set {name} (node group {group.name!r})", f"Built {name}"


def _set_job_state(context, job: jobs.Job | None, message: str = "") -> None:
    state = context.window_manager.corner_tiles_job
    if job is None:
        state.running = False
        state.cancel_requested = False
        state.progress = 0.0
        state.message = message
        return
    snap = job.snapshot()
    state.running = not job.done
    state.progress = snap["fraction"]
    state.message = message or (f"{snap['label']}..." if not snap["cancel_requested"] else "Cancelling...")


def _redraw(context) -> None:
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if area.type in ("NODE_EDITOR", "VIEW_3D"):
            area.tag_redraw()


# ----------------------------------------------------------------------------- operators

class CORNER_TILES_OT_build_tileset(bpy.types.Operator):
    """Build a non-repeating tile set from the example image and make its tiling node group"""

    bl_idname = "corner_tiles.build_tileset"
    bl_label = "Build Tile Set"
    bl_options = {"REGISTER", "UNDO"}

    _timer = None
    _job: jobs.Job | None = None
    _announced = False

    @classmethod
    def poll(cls, context):
        if getattr(context.scene, "corner_tiles", None) is None:
            cls.poll_message_set("Corner Tiles is not registered in this scene")
            return False
        if jobs.current(JOB_KIND) is not None:
            cls.poll_message_set("A tile set is being built already; wait for it or cancel it")
            return False
        s = context.scene.corner_tiles
        if s.source == "IMAGE" and s.image is None:
            cls.poll_message_set("Choose an example image first")
            return False
        if s.source == "FILE" and not s.filepath:
            cls.poll_message_set("Choose an example image file first")
            return False
        return True

    # Synchronous: scripts, background mode, redo.
    def execute(self, context):
        try:
            request = gather(context)
            path = jobs.Job(_build_work(request), name="tile set build").run()
            group = finish_build(context, path)
        except (CornerTilesError, OSError) as err:
            return report_error(self, err)
        if group is None:
            self.report({"INFO"}, f"Built tile set {Path(path).name}; Add to Material makes its "
                                  "semi-stochastic group")
        else:
            self.report({"INFO"}, f"Built tile set {Path(path).name} (node group {group.name!r})")
        return {"FINISHED"}

    # Interactive: the build runs in a worker thread, a timer polls it.
    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            job = start_build(context)
        except (CornerTilesError, OSError) as err:
            return report_error(self, err)
        self._job = job
        wm = context.window_manager
        self._timer = wm.event_timer_add(TIMER_STEP, window=context.window)
        wm.modal_handler_add(self)
        _set_job_state(context, job)
        _redraw(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        job = self._job
        state = context.window_manager.corner_tiles_job
        if event.type == "ESC" and event.value == "PRESS":
            job.request_cancel()
        if state.cancel_requested:
            job.request_cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not job.done:
            _set_job_state(context, job)
            _redraw(context)
            return {"PASS_THROUGH"}
        if job.state == "finished" and not self._announced:
            # Making the node group blocks the main thread (seconds in deterministic mode):
            # show that first, finish on the next tick.
            self._announced = True
            _set_job_state(context, job, jobs.STAGE_LABELS["group"] + "...")
            _redraw(context)
            return {"PASS_THROUGH"}
        return self._end(context)

    def cancel(self, context):  # Blender ends the modal (file loaded, window closed)
        if self._job is not None:
            self._job.request_cancel()
        self._cleanup(context, "Cancelled")

    def _cleanup(self, context, message: str) -> None:
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        jobs.set_current(JOB_KIND, None)
        _set_job_state(context, None, message)
        _redraw(context)

    def _end(self, context):
        result, level, message, status = complete_build(context, self._job)
        self._cleanup(context, status)
        self.report({level}, message)
        return result


class CORNER_TILES_OT_cancel_build(bpy.types.Operator):
    """Stop the tile set build that is running"""

    bl_idname = "corner_tiles.cancel_build"
    bl_label = "Cancel Build"
    bl_options = {"REGISTER"}  # changes nothing in the file: no undo step

    @classmethod
    def poll(cls, context):
        if jobs.current(JOB_KIND) is None:
            cls.poll_message_set("No tile set is being built")
            return False
        return True

    def execute(self, context):
        job = jobs.current(JOB_KIND)
        if job is not None:
            job.request_cancel()
            context.window_manager.corner_tiles_job.cancel_requested = True
        return {"FINISHED"}


class CORNER_TILES_OT_example_add(bpy.types.Operator):
    """Add a further example texture to the tile set (the colors are spread over the examples)"""

    bl_idname = "corner_tiles.example_add"
    bl_label = "Add Example"
    bl_options = {"REGISTER", "UNDO"}

    image: bpy.props.StringProperty(name="Image", description="Name of an image in the file (optional)")

    @classmethod
    def poll(cls, context):
        if getattr(context.scene, "corner_tiles", None) is None:
            cls.poll_message_set("Corner Tiles is not registered in this scene")
            return False
        return True

    def execute(self, context):
        s = context.scene.corner_tiles
        img = None
        if self.image:
            img = bpy.data.images.get(self.image)
            if img is None:
                self.report({"ERROR"}, f"There is no image named {self.image!r} in this file")
                return {"CANCELLED"}
        item = s.extra_examples.add()
        item.image = img
        s.active_extra_index = len(s.extra_examples) - 1
        return {"FINISHED"}


class CORNER_TILES_OT_example_remove(bpy.types.Operator):
    """Remove the selected further example texture"""

    bl_idname = "corner_tiles.example_remove"
    bl_label = "Remove Example"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        s = getattr(context.scene, "corner_tiles", None)
        if s is None or not len(s.extra_examples):
            cls.poll_message_set("There is no further example to remove")
            return False
        return True

    def execute(self, context):
        s = context.scene.corner_tiles
        k = min(s.active_extra_index, len(s.extra_examples) - 1)
        s.extra_examples.remove(k)
        s.active_extra_index = max(0, min(k, len(s.extra_examples) - 1))
        return {"FINISHED"}


PROBABILITY_IMAGE_PROPS = tuple(f"probability_image_{k}" for k in range(4))


def probability_extent(settings, scale: float) -> tuple:
    """The lattice rectangle the scene's probability maps cover: the UV square (cells 0..scale)
    with *Fit to UV Square*, else Extent Min / Max."""
    if settings.probability_fit_uv:
        return (0.0, 0.0, float(scale), float(scale))
    return (*(float(v) for v in settings.probability_min), *(float(v) for v in settings.probability_max))


def scene_probability(settings, colors: int, scale: float):
    """``(probability, extent)`` for the API from the scene's Material panel settings, or a
    :class:`CornerTilesError` saying which image is missing."""
    if settings.probability_source == "CHANNELS":
        if settings.probability_image is None:
            raise CornerTilesError("Semi-stochastic: choose the Weights image (one channel per color) first")
        probability = settings.probability_image
    else:
        if colors > len(PROBABILITY_IMAGE_PROPS):
            raise CornerTilesError(f"Semi-stochastic: the shader carries at most 4 color weights, the tile set "
                                   f"has {colors} colors")
        probability = [getattr(settings, p) for p in PROBABILITY_IMAGE_PROPS[:colors]]
        missing = [k for k, img in enumerate(probability) if img is None]
        if missing:
            raise CornerTilesError(f"Semi-stochastic: choose a weight image for color {missing[0]} "
                                   f"({colors} colors, one image each)")
    return probability, probability_extent(settings, scale)


def _active_material(context):
    ob = context.object
    return ob.active_material if ob is not None else None


class CORNER_TILES_OT_add_to_material(bpy.types.Operator):
    """Insert the tiling node group of the built tile set into the active material, wired to its
    Principled BSDF (Base Color, Normal, Roughness as present)"""

    bl_idname = "corner_tiles.add_to_material"
    bl_label = "Add to Material"
    bl_options = {"REGISTER", "UNDO"}

    mode: EnumProperty(name="Mode", items=TILING_MODE_ITEMS, default="DETERMINISTIC")
    scale: FloatProperty(name="Scale", default=4.0, min=limits.SCALE_MIN, max=limits.SCALE_MAX, soft_max=100.0,
                         description="Tiles per UV unit")
    seed: IntProperty(name="Seed", default=0, min=0, max=SEED_MAX_NODES, description="Which tiling of the tile set")
    live_seed: BoolProperty(name=LIVE_SEED_TEXT, default=False, description=LIVE_SEED_DESCRIPTION)

    @classmethod
    def poll(cls, context):
        s = getattr(context.scene, "corner_tiles", None)
        if s is None or not s.tileset_dir:
            cls.poll_message_set("Build a tile set first")
            return False
        if context.object is None:
            cls.poll_message_set("Select an object with a material first")
            return False
        if _active_material(context) is None:
            cls.poll_message_set(f"{context.object.name} has no active material; add a material first")
            return False
        return True

    def execute(self, context):
        s = context.scene.corner_tiles
        mat = _active_material(context)
        try:
            folder = Path(bpy.path.abspath(s.tileset_dir))
            if not folder.is_dir():
                raise CornerTilesError(f"{folder}: the tile set folder is gone; build the tile set again")
            semi = {}
            if mode_name(self.mode) == "semi-stochastic":
                probability, extent = scene_probability(s, _api().tileset_colors(folder), float(self.scale))
                semi = {"probability": probability, "extent": extent}
            node = _api().add_tiling_material(context.object, folder, mode=mode_name(self.mode),
                                              scale=float(self.scale), seed=int(self.seed),
                                              live_seed=bool(self.live_seed), **semi)
        except (CornerTilesError, OSError) as err:
            return report_error(self, err)
        prev, s.node_group = s.node_group, node.node_tree
        if prev is not None and prev != node.node_tree:
            # e.g. the group the build made for another seed: dropped when no node shows it
            _api().remove_group_if_unused(prev, replacement=node.node_tree)
        store_metadata(node.node_tree, folder)
        self.report({"INFO"}, f"Added {node.node_tree.name!r} to material {mat.name!r}")
        return {"FINISHED"}


def active_tiling_node(context):
    """The active node if it is a group node showing a Corner Tiles tiling group, else None.

    The Shader Editor gives ``context.active_node``; elsewhere (scripts) the active node of the
    active object's active material counts.
    """
    node = getattr(context, "active_node", None)
    if node is None:
        mat = _active_material(context) if getattr(context, "object", None) is not None else None
        node = mat.node_tree.nodes.active if mat is not None and mat.node_tree is not None else None
    tree = getattr(node, "node_tree", None) if node is not None else None
    if tree is None or not is_tiling_group(tree):
        return None
    return node


class _TilingNodeOperator:
    """An operator on the active tiling node (:func:`active_tiling_node`)."""

    @classmethod
    def poll(cls, context):
        if active_tiling_node(context) is None:
            cls.poll_message_set("Make a Corner Tiles tiling node active in the Shader Editor first")
            return False
        return True


class CORNER_TILES_OT_set_tiling_mode(_TilingNodeOperator, bpy.types.Operator):
    """Switch the active tiling node to another color mode (its links, scale and seed stay)"""

    bl_idname = "corner_tiles.set_tiling_mode"
    bl_label = "Set Tiling Mode"
    bl_options = {"REGISTER", "UNDO"}

    mode: EnumProperty(name="Mode", items=TILING_MODE_ITEMS, default="DETERMINISTIC")

    def execute(self, context):
        node = active_tiling_node(context)
        mode = mode_name(self.mode)
        if mode_of(node.node_tree) == mode:
            return {"FINISHED"}
        semi = {}
        if mode == "semi-stochastic":  # the probability maps of the Material panel
            try:
                scale = node.inputs["Scale"].default_value
                probability, extent = scene_probability(context.scene.corner_tiles,
                                                        _api().tileset_colors(Path(node.node_tree[GROUP_KEY]),
                                                                              node.node_tree), scale)
            except (CornerTilesError, OSError) as err:
                return report_error(self, err)
            semi = {"probability": probability, "extent": extent}
        return _update_node(self, context, node, f"{mode.capitalize()} tiling: node group {{group}}",
                            mode=mode, **semi)


def _update_node(op, context, node, message: str, **changes):
    """Apply ``changes`` to a tiling node (``api.update_tiling_node``) and report."""
    wm = getattr(context, "window_manager", None)
    try:
        if wm is not None and hasattr(wm, "progress_begin"):
            wm.progress_begin(0, 1)  # a busy cursor while an index map or node math is built
        try:
            group = _api().update_tiling_node(node, **changes)
        finally:
            if wm is not None and hasattr(wm, "progress_end"):
                wm.progress_end()
    except (CornerTilesError, OSError) as err:
        return report_error(op, err)
    store_metadata_from_tree(group)
    op.report({"INFO"}, message.format(group=repr(group.name)))
    return {"FINISHED"}


def store_metadata_from_tree(group) -> None:
    """Keep the tile set description on ``group`` when its folder is still there."""
    folder = group.get(GROUP_KEY)
    if folder and META_KEY not in group:
        store_metadata(group, folder)


def node_seed(node) -> int:
    """The seed the tiling node shows (its Seed input, else the seed of its index map)."""
    return _api().tiling_node_settings(node)["seed"]


def node_is_live(node) -> bool:
    return index_source_of(node.node_tree) == "nodes"


class CORNER_TILES_OT_set_tiling_seed(_TilingNodeOperator, bpy.types.Operator):
    """Show another tiling of the tile set on the active tiling node. With the index map (no live
    seed) the map is rebuilt for the new seed (about 0.4-1 s, docs/benchmarks.md)"""

    bl_idname = "corner_tiles.set_tiling_seed"
    bl_label = "Set Tiling Seed"
    bl_options = {"REGISTER", "UNDO"}

    # SKIP_SAVE: a button that sets no seed opens the dialog (a remembered last value would count as set)
    seed: IntProperty(name="Seed", default=0, min=0, max=SEED_MAX_NODES, options={"SKIP_SAVE"},
                      description="Which tiling of the tile set")

    def invoke(self, context, event):
        if not self.properties.is_property_set("seed"):  # the panel's "Seed..." button: ask for it
            self.seed = node_seed(active_tiling_node(context))
            return context.window_manager.invoke_props_dialog(self)
        return self.execute(context)

    def execute(self, context):
        node = active_tiling_node(context)
        if not self.properties.is_property_set("seed"):  # scripts and background mode run no dialog
            self.report({"ERROR"},
                        f"Give the seed to show (0..{SEED_MAX_NODES}); the node shows seed {node_seed(node)}")
            return {"CANCELLED"}
        sock = node.inputs.get("Seed") if node_is_live(node) else None
        if sock is not None and sock.is_linked:
            self.report({"ERROR"}, f"The Seed input of {node.name} is connected to another node; "
                                   "change the seed there")
            return {"CANCELLED"}
        if node_seed(node) == self.seed:
            return {"FINISHED"}
        return _update_node(self, context, node, f"Tiling seed {self.seed}: node group {{group}}",
                            seed=self.seed)


class CORNER_TILES_OT_set_live_seed(_TilingNodeOperator, bpy.types.Operator):
    """Switch the active tiling node between the index map (fast render, the seed is baked in) and
    node math with a live Seed input (slower render). The tiling shown stays the same"""

    bl_idname = "corner_tiles.set_live_seed"
    bl_label = LIVE_SEED_TEXT
    bl_options = {"REGISTER", "UNDO"}

    live: BoolProperty(name=LIVE_SEED_TEXT, default=True, description=LIVE_SEED_DESCRIPTION)

    @classmethod
    def poll(cls, context):
        if not super().poll(context):
            return False
        if mode_of(active_tiling_node(context).node_tree) == "semi-stochastic":
            cls.poll_message_set("Semi-stochastic tilings always use the live node math (they do not repeat)")
            return False
        return True

    def execute(self, context):
        node = active_tiling_node(context)
        if node_is_live(node) == self.live:
            return {"FINISHED"}
        what = ("Live seed on: the Seed input is computed by nodes (slower render)" if self.live
                else "Live seed off: the tile index comes from an index map (faster render)")
        return _update_node(self, context, node, f"{what}; node group {{group}}", live_seed=self.live)


CLASSES = (
    CORNER_TILES_OT_build_tileset,
    CORNER_TILES_OT_cancel_build,
    CORNER_TILES_OT_example_add,
    CORNER_TILES_OT_example_remove,
    CORNER_TILES_OT_add_to_material,
    CORNER_TILES_OT_set_tiling_mode,
    CORNER_TILES_OT_set_tiling_seed,
    CORNER_TILES_OT_set_live_seed,
)
