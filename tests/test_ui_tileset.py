# SPDX-License-Identifier: GPL-3.0-or-later
"""Shader Editor operators headless (factory settings): Build Tile Set, Add to Material, undo/redo,
bad inputs, and the worker-thread path of the build.

Operators are called as ``bpy.ops.corner_tiles.x('EXEC_DEFAULT', True)``: the second argument asks
Blender to push an undo step as the UI does (bpy.ops calls from scripts push none by default).
Undo and redo work in background mode once the undo stack has a first step
(``bpy.ops.ed.undo_push``), so the tests undo for real.
"""

from __future__ import annotations

import json
from types import SimpleNamespace
from pathlib import Path

import numpy as np
import pytest
from corner_tiles.shader_nodes.compat import new_material  # noqa: E402  (4.x: materials get a node tree)

pytestmark = pytest.mark.blender

TILE = 32  # small tiles: a C=2 build of a 128 px example takes well under a second


def _data_state(bpy):
    """Everything a failed operator must leave as it was."""
    d = bpy.data
    mats = {m.name: sorted((n.bl_idname, n.name) for n in m.node_tree.nodes) if m.node_tree else []
            for m in d.materials}
    links = {m.name: len(m.node_tree.links) for m in d.materials if m.node_tree}
    s = bpy.context.scene.corner_tiles
    return {
        "images": sorted(i.name for i in d.images),
        "node_groups": sorted(g.name for g in d.node_groups),
        "materials": mats,
        "links": links,
        "objects": sorted(o.name for o in d.objects),
        "meshes": sorted(m.name for m in d.meshes),
        "tileset_dir": s.tileset_dir,
        "node_group": s.node_group.name if s.node_group else None,
    }


def _packed_example(bpy, size=128, name="gravel"):
    """A packed image holding a crop of scikit-image's gravel texture (no file on disk)."""
    import skimage.data

    g = skimage.data.gravel()[:size, :size].astype(np.float32) / 255.0
    img = bpy.data.images.new(name, size, size, alpha=False)
    px = np.ones((size, size, 4), np.float32)
    px[:, :, :3] = g[::-1, :, None]  # Blender rows go bottom-up
    img.pixels.foreach_set(px.ravel())
    img.pack()
    assert img.packed_file is not None
    return img


def _plane(bpy, name="plane", material=True):
    me = bpy.data.meshes.new(name)
    me.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
    me.uv_layers.new()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    mat = None
    if material:
        mat = new_material(f"{name} material")
        me.materials.append(mat)
    return ob, mat


def _configure(bpy, image, tile=TILE, colors=2):
    s = bpy.context.scene.corner_tiles
    s.source = "IMAGE"
    s.image = image
    s.colors = colors  # explicit C = 2: 16 tiles build in well under a second (the default 4: seconds)
    s.tile_size = tile
    s.gutter = 2
    s.seed = 7
    s.material_mode = "STOCHASTIC"  # its group builds faster than the deterministic one (docs/benchmarks.md)
    return s


def test_build_from_packed_image_add_to_material_undo_redo(ui):
    bpy, addon = ui
    img = _packed_example(bpy)
    ob, mat = _plane(bpy)
    s = _configure(bpy, img)
    bpy.ops.ed.undo_push(message="scene ready")
    before = _data_state(bpy)

    assert bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True) == {"FINISHED"}
    folder = Path(s.tileset_dir)
    meta = json.loads((folder / "tileset.json").read_text())
    assert (meta["colors"], meta["tile_size"], meta["gutter"], meta["seed"]) == (2, TILE, 2, 7)
    assert folder.parent == Path(addon.preferences.cache_dir()) / "tilesets"
    group = s.node_group
    assert group is not None and group.bl_idname == "ShaderNodeTree"
    # the group's images are packed: the .blend does not depend on the cache folder
    tex = [n.image for n in group.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image is not None]
    assert tex and all(i.packed_file is not None for i in tex)
    after_build = _data_state(bpy)
    assert after_build["node_groups"] == [group.name]
    assert json.loads(group["corner_tiles_tileset_json"]) == meta  # the file describes its tile set

    assert group["corner_tiles_index_source"] == "map" and group["corner_tiles_seed"] == "0"  # the panel's seed
    build_group = group.name
    assert bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True, mode="STOCHASTIC", scale=3.0,
                                                seed=5) == {"FINISHED"}
    # another seed than the build's: the index map group for seed 5; the unused seed-0 group is gone
    group = s.node_group
    assert group["corner_tiles_seed"] == "5" and [g.name for g in bpy.data.node_groups] == [group.name]
    assert build_group not in bpy.data.node_groups
    nodes = mat.node_tree.nodes
    gnodes = [n for n in nodes if n.bl_idname == "ShaderNodeGroup" and n.node_tree == group]
    assert len(gnodes) == 1
    bsdf = next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    assert any(lk.from_node == gnodes[0] and lk.to_node == bsdf and lk.to_socket.name == "Base Color"
               for lk in mat.node_tree.links)
    assert gnodes[0].inputs["Scale"].default_value == pytest.approx(3.0)
    after_add = _data_state(bpy)

    bpy.ops.ed.undo()
    assert _data_state(bpy) == after_build
    bpy.ops.ed.undo()
    assert _data_state(bpy) == before
    bpy.ops.ed.redo()
    assert _data_state(bpy) == after_build
    bpy.ops.ed.redo()
    assert _data_state(bpy) == after_add


def test_add_to_material_without_active_material(ui):
    bpy, _addon = ui
    img = _packed_example(bpy)
    _configure(bpy, img)
    assert bpy.ops.corner_tiles.build_tileset() == {"FINISHED"}
    ob, _ = _plane(bpy, "bare", material=False)
    before = _data_state(bpy)
    with pytest.raises(RuntimeError, match="bare has no active material; add a material first"):
        bpy.ops.corner_tiles.add_to_material("EXEC_DEFAULT", True)
    assert _data_state(bpy) == before

    bpy.context.view_layer.objects.active = None
    with pytest.raises(RuntimeError, match="Select an object with a material first"):
        bpy.ops.corner_tiles.add_to_material()
    assert _data_state(bpy) == before


def test_add_to_material_needs_a_built_tile_set(ui):
    bpy, _addon = ui
    _plane(bpy)
    with pytest.raises(RuntimeError, match="Build a tile set first"):
        bpy.ops.corner_tiles.add_to_material()


def test_build_with_too_small_image_reports_and_leaves_file_unchanged(ui):
    bpy, _addon = ui
    img = _packed_example(bpy, size=24, name="tiny")
    _configure(bpy, img, tile=TILE)
    _plane(bpy)
    bpy.ops.ed.undo_push(message="scene ready")
    before = _data_state(bpy)
    with pytest.raises(RuntimeError, match=r"too small for 32 px tiles"):
        bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True)
    assert _data_state(bpy) == before


def test_build_without_example_is_refused_by_poll(ui):
    bpy, _addon = ui
    before = _data_state(bpy)
    with pytest.raises(RuntimeError, match="Choose an example image first"):
        bpy.ops.corner_tiles.build_tileset()
    s = bpy.context.scene.corner_tiles
    s.source = "FILE"
    with pytest.raises(RuntimeError, match="Choose an example image file first"):
        bpy.ops.corner_tiles.build_tileset()
    s.filepath = "/nonexistent/corner_tiles/example.png"
    with pytest.raises(RuntimeError, match="example.png: the example image file does not exist"):
        bpy.ops.corner_tiles.build_tileset()
    assert _data_state(bpy) == before


def test_build_from_file_on_disk(ui, tmp_path):
    bpy, addon = ui
    from corner_tiles.core.texture.imageio import write_png
    import skimage.data

    path = tmp_path / "brick.png"
    write_png(path, skimage.data.brick()[:96, :96])
    s = bpy.context.scene.corner_tiles
    s.source, s.filepath, s.colors, s.tile_size, s.material_mode = "FILE", str(path), 2, TILE, "STOCHASTIC"
    assert bpy.ops.corner_tiles.build_tileset() == {"FINISHED"}
    assert Path(s.tileset_dir).name.startswith("brick_c2_t32")
    assert s.node_group is not None
    # Auto from the file's header (96 px: 16 px tiles), the folder named after what was built
    s.tile_size = 0
    assert addon.operators_tileset.auto_tile_size(addon.operators_tileset.settings_examples(s)) == 16
    assert bpy.ops.corner_tiles.build_tileset() == {"FINISHED"}
    meta = json.loads((Path(s.tileset_dir) / "tileset.json").read_text())
    assert (meta["colors"], meta["tile_size"]) == (2, 16) and Path(s.tileset_dir).name.startswith("brick_c2_t16")


def test_defaults_are_four_colors_and_the_automatic_tile_size(ui, monkeypatch):
    """Untouched settings build C = 4 with the tile size picked from the example size (a 128 px
    example gives 32 px tiles; 512 px would give 128): the operator passes tile_size=None to the API."""
    bpy, addon = ui
    ops = addon.operators_tileset
    s = bpy.context.scene.corner_tiles
    assert (s.colors, s.tile_size, addon.preferences.default_tile_size()) == (4, 0, 0)
    s.image = _packed_example(bpy, size=128)
    s.gutter, s.material_mode = 2, "STOCHASTIC"
    req = ops.gather(bpy.context)
    assert (req["colors"], req["tile_size"]) == (4, None) and req["out_dir"].name.startswith("gravel_c4_t32_g2_s0_")
    calls = []
    real = addon.api.build_tileset
    monkeypatch.setattr(addon.api, "build_tileset", lambda *a, **kw: calls.append(kw) or real(*a, **kw))
    bpy.ops.ed.undo_push(message="scene ready")
    before = _data_state(bpy)
    assert bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True) == {"FINISHED"}
    assert (calls[0]["colors"], calls[0]["tile_size"]) == (4, None)
    meta = json.loads((Path(s.tileset_dir) / "tileset.json").read_text())
    assert (meta["colors"], meta["tile_size"], meta["gutter"]) == (4, 32, 2)
    assert Path(s.tileset_dir) == req["out_dir"] and s.tileset_colors == 4 and s.node_group is not None
    bpy.ops.ed.undo()
    assert _data_state(bpy) == before
    s = bpy.context.scene.corner_tiles  # undo reloaded the scene
    # a preference overrides Auto; a scene value overrides both
    monkeypatch.setattr(addon.preferences, "default_tile_size", lambda context=None: 48)
    assert s.resolved_tile_size() == 48 and ops.gather(bpy.context)["tile_size"] == 48
    try:
        from test_ui_panels import Layout
    except ImportError:
        from tests.test_ui_panels import Layout
    lay = Layout(bpy)
    addon.panels.CORNER_TILES_PT_tileset.draw(SimpleNamespace(layout=lay), bpy.context)
    assert "Default: 48 px (preferences)" in lay.texts()
    s.tile_size = 64
    assert s.resolved_tile_size() == 64 and ops.gather(bpy.context)["tile_size"] == 64


def test_auto_tile_size_matches_the_builder(ui):
    """The add-on restates core's automatic tile size (so panels need not import the builder)."""
    _bpy, addon = ui
    ops, props = addon.operators_tileset, addon.properties
    from corner_tiles.core.texture import build

    assert props.DEFAULT_COLORS == build.DEFAULT_COLORS == 4
    for side in range(0, 4097):
        assert ops.auto_tile_size_for_side(side) == build.tile_size_for_side(side), side
    for side in (0, 50, 96, 200, 512, 1500):     # examples without courses: the size rule alone
        stand_in = np.broadcast_to(np.uint8(0), (side, side + 7))
        assert build.default_tile_size([stand_in]) == build.tile_size_for_side(side), side
    assert ops.auto_tile_size_for_side(512) == 128 and ops.auto_tile_size_for_side(128) == 32


def test_worker_thread_build_and_cancel(ui):
    """The interactive path without the event loop: pixels gathered in the main thread, the core
    build in a worker thread, the node group made back in the main thread; and a cancelled build
    that leaves nothing in the file."""
    bpy, addon = ui
    ops = addon.operators_tileset
    img = _packed_example(bpy)
    _configure(bpy, img)
    before = _data_state(bpy)

    job = ops.start_build(bpy.context)
    assert addon.jobs.current(ops.JOB_KIND) is job
    with pytest.raises(RuntimeError, match="being built already"):
        bpy.ops.corner_tiles.build_tileset()
    assert job.wait(60) and job.state == "finished", job.traceback
    assert addon.jobs.current(ops.JOB_KIND) is None
    assert _data_state(bpy) == before  # the worker touched no Blender data
    result, level, message, _status = ops.complete_build(bpy.context, job)  # what the modal does
    group = bpy.context.scene.corner_tiles.node_group
    assert result == {"FINISHED"} and level == "INFO" and group is not None and group.name in message

    bpy.context.scene.corner_tiles.seed = 8
    before = _data_state(bpy)
    job = ops.start_build(bpy.context)
    assert bpy.ops.corner_tiles.cancel_build() == {"FINISHED"}
    assert job.wait(60) and job.state == "cancelled"
    assert ops.complete_build(bpy.context, job)[:3] == ({"CANCELLED"}, "WARNING", "Tile set build cancelled")
    assert _data_state(bpy) == before

    # an artist's error raised in the worker reaches the report unchanged, nothing is made
    bpy.context.scene.corner_tiles.image = _packed_example(bpy, size=24, name="tiny")
    before = _data_state(bpy)
    job = ops.start_build(bpy.context)
    assert job.wait(60) and job.state == "failed"
    result, level, message, status = ops.complete_build(bpy.context, job)
    assert (result, level, status) == ({"CANCELLED"}, "ERROR", "Failed") and "too small for 32 px tiles" in message
    assert _data_state(bpy) == before
    with pytest.raises(RuntimeError, match="No tile set is being built"):
        bpy.ops.corner_tiles.cancel_build()


def test_several_examples_and_their_channel_maps(ui):
    bpy, _addon = ui
    a = _packed_example(bpy, name="a")
    b = _packed_example(bpy, name="b")
    s = _configure(bpy, a)
    with pytest.raises(RuntimeError, match="There is no image named 'nope'"):
        bpy.ops.corner_tiles.example_add(image="nope")
    assert bpy.ops.corner_tiles.example_add("EXEC_DEFAULT", True, image="b") == {"FINISHED"}
    assert [it.image for it in s.extra_examples] == [b]

    # a normal map on the first example only: refused, naming the example without one
    s.normal_image = _packed_example(bpy, name="a_normal")
    before = _data_state(bpy)
    with pytest.raises(RuntimeError, match="the normal map of b is missing"):
        bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True)
    assert _data_state(bpy) == before

    s.extra_examples[0].normal_image = _packed_example(bpy, name="b_normal")
    assert bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True) == {"FINISHED"}
    meta = json.loads((Path(s.tileset_dir) / "tileset.json").read_text())
    assert [src["size"] for src in meta["sources"]] == [[128, 128], [128, 128]]
    assert [ch["name"] for ch in meta["channels"]] == ["color", "normal"]

    assert bpy.ops.corner_tiles.example_remove("EXEC_DEFAULT", True) == {"FINISHED"}
    assert len(s.extra_examples) == 0
    with pytest.raises(RuntimeError, match="There is no further example to remove"):
        bpy.ops.corner_tiles.example_remove()


def test_switch_mode_on_the_material_node_keeps_links_and_values(ui):
    bpy, _addon = ui
    img = _packed_example(bpy)
    ob, mat = _plane(bpy)
    _configure(bpy, img)
    assert bpy.ops.corner_tiles.build_tileset() == {"FINISHED"}
    assert bpy.ops.corner_tiles.add_to_material(mode="STOCHASTIC", scale=3.0, seed=5) == {"FINISHED"}
    nt = mat.node_tree
    node = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeGroup")
    stochastic = node.node_tree
    with pytest.raises(RuntimeError, match="Make a Corner Tiles tiling node active"):
        bpy.ops.corner_tiles.set_tiling_mode(mode="DETERMINISTIC")
    nt.nodes.active = node
    meta_json, stochastic_name = stochastic["corner_tiles_tileset_json"], stochastic.name
    bpy.ops.ed.undo_push(message="material ready")
    links_before = sorted((lk.from_socket.name, lk.to_node.name, lk.to_socket.name)
                          for lk in nt.links if lk.from_node == node or lk.to_node == node)

    assert bpy.ops.corner_tiles.set_tiling_mode("EXEC_DEFAULT", True, mode="DETERMINISTIC") == {"FINISHED"}
    assert node.node_tree["corner_tiles_mode"] == "deterministic"
    assert node.node_tree["corner_tiles_tileset_json"] == meta_json
    assert stochastic_name not in bpy.data.node_groups  # no node shows it any more: removed
    links_after = sorted((lk.from_socket.name, lk.to_node.name, lk.to_socket.name)
                         for lk in nt.links if lk.from_node == node or lk.to_node == node)
    assert links_after == links_before and ("Color", "Principled BSDF", "Base Color") in links_after
    assert node.inputs["Scale"].default_value == pytest.approx(3.0)
    assert "Seed" not in node.inputs and node.node_tree["corner_tiles_seed"] == "5"  # index map, same seed

    mat_name = mat.name
    bpy.ops.ed.undo()
    mat = bpy.data.materials[mat_name]
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    assert node.node_tree["corner_tiles_mode"] == "stochastic"


def _fake_modal(cls, job):
    """A stand-in for the running operator instance (Blender makes those only from its event loop):
    the class's own modal/_end/_cleanup bound to a plain object."""
    import types

    reports = []
    fake = types.SimpleNamespace(_job=job, _timer=None, _announced=False,
                                 report=lambda level, msg: reports.append((set(level), msg)))
    for name in ("modal", "_end", "_cleanup", "cancel"):
        setattr(fake, name, types.MethodType(getattr(cls, name), fake))
    return fake, reports


def test_modal_loop_drives_progress_cancel_and_finish(ui):
    """The modal handler's logic with synthetic events: timer ticks copy progress into the window
    manager state, the job's end is announced on one tick and completed on the next, Esc cancels."""
    import threading

    bpy, addon = ui
    ops = addon.operators_tileset
    cls = ops.CORNER_TILES_OT_build_tileset
    _configure(bpy, _packed_example(bpy))
    state = bpy.context.window_manager.corner_tiles_job
    tick = SimpleNamespace(type="TIMER", value="NOTHING")
    esc = SimpleNamespace(type="ESC", value="PRESS")

    gate = threading.Event()
    real_work = ops._build_work

    def gated(request):  # hold the real build at its first progress report until released
        work = real_work(request)

        def run(progress, cancel):
            progress("read", 0.5)
            assert gate.wait(30)
            return work(progress, cancel)

        return run

    ops._build_work = gated
    try:
        job = ops.start_build(bpy.context)
        fake, reports = _fake_modal(cls, job)
        while job.snapshot()["stage"] != "read":
            threading.Event().wait(0.01)
        assert fake.modal(bpy.context, tick) == {"PASS_THROUGH"}
        assert state.running and state.message == "Reading examples..." and 0 < state.progress < 0.05
        assert fake.modal(bpy.context, SimpleNamespace(type="MOUSEMOVE", value="NOTHING")) == {"PASS_THROUGH"}
        gate.set()
        assert job.wait(60) and job.state == "finished"
        assert fake.modal(bpy.context, tick) == {"PASS_THROUGH"}  # announces the node group step
        assert state.message == "Making the node group..." and bpy.context.scene.corner_tiles.node_group is None
        assert fake.modal(bpy.context, tick) == {"FINISHED"}
        assert bpy.context.scene.corner_tiles.node_group is not None
        assert not state.running and state.message.startswith("Built ") and ops.jobs.current(ops.JOB_KIND) is None
        assert reports and reports[-1][0] == {"INFO"}

        # Esc while running: cancelled, reported as a warning, nothing made
        gate.clear()
        bpy.context.scene.corner_tiles.seed = 9
        before = _data_state(bpy)
        job = ops.start_build(bpy.context)
        fake, reports = _fake_modal(cls, job)
        assert fake.modal(bpy.context, esc) == {"PASS_THROUGH"} and job.cancel_requested()
        gate.set()
        assert job.wait(60) and job.state == "cancelled"
        assert fake.modal(bpy.context, tick) == {"CANCELLED"}
        assert reports == [({"WARNING"}, "Tile set build cancelled")] and state.message == "Cancelled"
        assert _data_state(bpy) == before and ops.jobs.current(ops.JOB_KIND) is None
    finally:
        gate.set()
        ops._build_work = real_work


def test_saved_file_is_self_contained(ui, tmp_path):
    """Build + add in the UI, save, delete the cache folder, reopen without the add-on: the group,
    its packed atlas and the tile set description are all in the .blend."""
    import shutil

    bpy, _addon = ui
    import corner_tiles

    img = _packed_example(bpy)
    _plane(bpy)
    s = _configure(bpy, img)
    assert bpy.ops.corner_tiles.build_tileset() == {"FINISHED"}
    assert bpy.ops.corner_tiles.add_to_material(mode="STOCHASTIC") == {"FINISHED"}
    group_name, folder = s.node_group.name, Path(s.tileset_dir)
    meta = json.loads((folder / "tileset.json").read_text())
    blend = tmp_path / "tiles.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    corner_tiles.unregister()
    try:
        shutil.rmtree(folder)
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.wm.open_mainfile(filepath=str(blend))
        group = bpy.data.node_groups[group_name]
        assert json.loads(group["corner_tiles_tileset_json"]) == meta
        tex = [n.image for n in group.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image is not None]
        atlas = meta["atlas_size"]
        assert any(list(i.size) == atlas for i in tex)
        for i in tex:
            assert i.packed_file is not None and len(i.pixels) == i.size[0] * i.size[1] * i.channels > 0
        used = [n for n in bpy.data.materials["plane material"].node_tree.nodes
                if n.bl_idname == "ShaderNodeGroup"]
        assert [n.node_tree.name for n in used] == [group_name]
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        corner_tiles.register()  # the fixture unregisters


def test_ui_and_api_name_the_same_folder_and_a_normal_map_makes_another(ui):
    """One naming for default tile-set folders: the Build button and api.build_tileset put the same
    inputs in the same folder, and inputs that differ only in a channel map in different ones."""
    bpy, addon = ui
    img = _packed_example(bpy, name="rock")
    normal = _packed_example(bpy, size=128, name="rock_n")
    s = _configure(bpy, img)
    s.normal_image = normal
    assert bpy.ops.corner_tiles.build_tileset("EXEC_DEFAULT", True) == {"FINISHED"}
    ui_dir = Path(s.tileset_dir)
    api_dir = addon.api.build_tileset(img, colors=2, tile_size=TILE, gutter=2, seed=7, channels={"normal": normal})
    assert api_dir == ui_dir
    plain = addon.api.build_tileset(img, colors=2, tile_size=TILE, gutter=2, seed=7)
    assert plain != ui_dir and plain.parent == ui_dir.parent
    assert plain.name.startswith("rock_c2_t32_g2_s7_")
    meta = json.loads((plain / "tileset.json").read_text())
    assert [ch["name"] for ch in meta["channels"]] == ["color"]
