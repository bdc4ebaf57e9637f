# SPDX-License-Identifier: GPL-3.0-or-later
"""Registering the add-on from the source tree (``import corner_tiles; corner_tiles.register()``).

Register/unregister twice in a row: every class and pointer property is there while registered and
gone afterwards; the property groups hold and keep values; preferences resolve without the add-on
being enabled (defaults, cache folder in the isolated user resources).
"""

import os
import sys

import pytest

pytestmark = pytest.mark.blender


def _snapshot(bpy):
    """What our registration could leave behind: RNA properties of the owner types, bpy.types names."""
    owners = (bpy.types.Scene, bpy.types.Object, bpy.types.WindowManager, bpy.types.AddonPreferences)
    props = {o.__name__: set(o.bl_rna.properties.keys()) for o in owners}
    return props, set(dir(bpy.types))


def test_register_unregister_twice_leaves_nothing(bpy_clean):
    bpy = bpy_clean
    import corner_tiles

    before = _snapshot(bpy)
    addon = None
    try:
        for _round in range(2):
            corner_tiles.register()
            addon = sys.modules["corner_tiles.addon"]
            props = addon.properties
            assert addon.registered_classes() == list(addon.CLASSES)
            for owner, attr, group in props.ATTACHMENTS:
                assert attr in owner.bl_rna.properties.keys(), (owner, attr)
                assert owner.bl_rna.properties[attr].fixed_type.identifier == group.bl_rna.identifier
            # operators (corner_tiles.*), panels and the UIList are there, with their idnames
            ops = {f"corner_tiles.{name}" for name in dir(bpy.ops.corner_tiles)}
            assert ops == {c.bl_idname for c in addon.CLASSES if issubclass(c, bpy.types.Operator)}
            assert {"corner_tiles.build_tileset", "corner_tiles.add_to_material",
                    "corner_tiles.scatter_add", "corner_tiles.scatter_remove", "corner_tiles.scatter_apply"} <= ops
            for c in addon.CLASSES:
                if issubclass(c, (bpy.types.Panel, bpy.types.UIList)):
                    assert hasattr(bpy.types, c.__name__), c
                if issubclass(c, bpy.types.Operator) and c.bl_idname != "corner_tiles.cancel_build":
                    assert c.bl_options >= {"REGISTER", "UNDO"}, c

            corner_tiles.unregister()
            assert addon.registered_classes() == []
            for owner, attr, _group in props.ATTACHMENTS:
                assert attr not in owner.bl_rna.properties.keys(), (owner, attr)
                assert not hasattr(owner, attr)
            assert _snapshot(bpy) == before
            assert dir(bpy.ops.corner_tiles) == []
    finally:
        if addon is not None and addon.registered_classes():
            corner_tiles.unregister()


def test_unregister_is_safe_to_repeat(bpy_clean):
    import corner_tiles

    corner_tiles.register()
    corner_tiles.unregister()
    corner_tiles.unregister()  # nothing registered: must not raise
    assert sys.modules["corner_tiles.addon"].registered_classes() == []


def test_property_groups_hold_values(bpy_clean):
    bpy = bpy_clean
    import corner_tiles

    corner_tiles.register()
    try:
        props = sys.modules["corner_tiles.addon"].properties
        scene = bpy.context.scene
        s = scene.corner_tiles
        assert (s.colors, s.tile_size, s.gutter, s.seed, s.source) == (4, 0, 4, 0, "IMAGE")
        s.seed = props.SEED_MAX_NODES
        s.colors = 3
        img = bpy.data.images.new("example", 8, 8)
        s.image = img
        assert (s.seed, s.colors, s.image.name) == (props.SEED_MAX_NODES, 3, "example")
        s.colors = 99  # clamped to the documented range, never stored out of range
        assert s.colors == props.COLORS_MAX
        # the seed field stops where the node sockets (and the API's check) stop
        s.seed = props.SEED_MAX_NODES + 1000
        assert s.seed == props.SEED_MAX_NODES
        import importlib

        materials = importlib.import_module("corner_tiles.addon.materials")
        assert materials.check_seed(s.seed) == s.seed
        with pytest.raises(Exception, match="seed must be from 0 to 16,777,215, not 16777216"):
            materials.check_seed(s.seed + 1)

        ob = bpy.data.objects.new("ground", None)
        scene.collection.objects.link(ob)
        layers = ob.corner_tiles_scatter.layers
        for name in ("grass", "rocks"):
            layer = layers.add()
            layer.name = name
        layers[1].spacing = 2.5
        assert [la.name for la in layers] == ["grass", "rocks"]
        assert layers[1].spacing == pytest.approx(2.5)
        assert layers[0].mode == "WORLD" and layers[0].density == pytest.approx(1.0)

        job = bpy.context.window_manager.corner_tiles_job
        job.progress = 0.25
        assert job.progress == pytest.approx(0.25) and not job.running
    finally:
        corner_tiles.unregister()


def test_preferences_without_enabled_addon(bpy_clean):
    bpy = bpy_clean
    import corner_tiles

    corner_tiles.register()
    try:
        prefs_mod = sys.modules["corner_tiles.addon"].preferences
        # bl_idname is the ROOT package (the one Blender enables), not the addon sub-package
        assert prefs_mod.CornerTilesPreferences.bl_idname == "corner_tiles"
        assert prefs_mod.ROOT_PACKAGE == corner_tiles.__name__
        assert prefs_mod.get_preferences() is None  # registered by script, not enabled as an add-on
        assert prefs_mod.default_tile_size() == prefs_mod.DEFAULT_TILE_SIZE == prefs_mod.AUTO_TILE_SIZE == 0
        s = bpy.context.scene.corner_tiles
        assert s.resolved_tile_size() is None  # Auto: the build picks it from the example size
        s.tile_size = 128
        assert s.resolved_tile_size() == 128

        # From the source tree there is no extension user folder: the fallback lies in the
        # (isolated) Blender user resources, and is only created when asked for.
        user_root = os.path.realpath(os.environ["BLENDER_USER_RESOURCES"])
        path = prefs_mod.cache_dir(create=False)
        assert os.path.realpath(path).startswith(user_root), path
        assert os.path.basename(path) == "cache"
        created = prefs_mod.cache_dir(create=True)
        assert os.path.isdir(created)
    finally:
        corner_tiles.unregister()


def test_unregister_stops_a_running_build(bpy_clean):
    """A tile-set build still running in its worker thread is cancelled and joined by unregister."""
    import threading

    import corner_tiles

    corner_tiles.register()
    addon = sys.modules["corner_tiles.addon"]
    started = threading.Event()

    def work(progress, cancel):
        started.set()
        while True:
            progress("tiles", 0.5)  # raises once cancelled
            threading.Event().wait(0.001)

    job = addon.jobs.Job(work).start()
    addon.jobs.set_current("tileset", job)
    assert started.wait(10)
    corner_tiles.unregister()
    assert job.done and job.state == "cancelled"
    assert addon.jobs.current("tileset") is None and addon.registered_classes() == []
