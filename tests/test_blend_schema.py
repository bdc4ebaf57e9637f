# SPDX-License-Identifier: GPL-3.0-or-later
"""A .blend saved by the current release (tests/data/schema_v1.blend, made by
tests/data/make_schema_blend.py) still loads, carries the schema version and keys of
``shader_nodes.schema``, renders as it did, and the add-on finds its data in it again.

Opened without the add-on first (a saved file renders on its own: packed images, node groups,
the point-tile object), then with it registered (scene settings, scatter layers, the tiling node).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.blender

DATA = Path(__file__).parent / "data"


def _maker():
    """tests/data/make_schema_blend.py as a module (its render settings made the recorded figures)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_schema_blend", DATA / "make_schema_blend.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _files():
    return sorted(DATA.glob("schema_v*.blend"))


def _skip_if_saved_by_a_newer_blender(bpy, blend: Path):
    """Blender opens files of its own and older versions only (5.0 writes a header 4.x cannot read):
    on the older Blenders of ``make test-blender-matrix`` a file saved by a newer one is skipped."""
    saved_by = tuple(int(v) for v in json.loads(blend.with_suffix(".json").read_text())["blender"].split("."))
    if saved_by[:2] > tuple(bpy.app.version[:2]):
        pytest.skip(f"{blend.name} was saved by Blender {'.'.join(map(str, saved_by))}; "
                    f"Blender {bpy.app.version_string} cannot open newer files")


@pytest.mark.parametrize("blend", _files(), ids=lambda p: p.stem)
def test_saved_file_loads_with_its_schema_and_renders(bpy_clean, tmp_path, blend):
    bpy = bpy_clean
    from corner_tiles.shader_nodes import schema

    _skip_if_saved_by_a_newer_blender(bpy, blend)
    expected = json.loads(blend.with_suffix(".json").read_text())
    copy = tmp_path / blend.name  # never touch the reference file
    shutil.copyfile(blend, copy)
    bpy.ops.wm.open_mainfile(filepath=str(copy))

    # -- the keys, as shader_nodes.schema documents them
    tiling = [g for g in bpy.data.node_groups if schema.is_tiling_group(g)]
    assert len(tiling) == 1
    group = tiling[0]
    assert schema.schema_version(group) == expected["schema_version"] <= schema.SCHEMA_VERSION
    assert schema.mode_of(group) in schema.MODES and schema.index_source_of(group) in schema.INDEX_SOURCES
    settings = (schema.mode_of(group), schema.index_source_of(group), schema.seed_of(group))
    assert settings == ("deterministic", "nodes", 3)
    assert json.loads(group[schema.META_KEY])["colors"] == 2 and isinstance(group[schema.NOTES_KEY], str)
    owned = [img for img in bpy.data.images if img.get(schema.OWNER_KEY) == group.name]
    assert owned and all(img.packed_file is not None for img in owned)  # renders without the tile set folder
    assert not Path(group[schema.GROUP_KEY]).exists()
    mat = bpy.data.objects["Ground"].active_material
    roles = sorted(n[schema.NODE_KEY] for n in mat.node_tree.nodes if schema.NODE_KEY in n)
    assert roles == ["group", "uv"] and set(roles) <= set(schema.NODE_ROLES)
    shared = [g for g in bpy.data.node_groups if schema.SUBGROUP_KEY in g]
    assert shared and all(json.loads(g[schema.SUBGROUP_INFO]) for g in shared)

    scatter = [g for g in bpy.data.node_groups if g.name.startswith(schema.SCATTER_GROUP_PREFIX)]
    assert len(scatter) == 1
    sg = scatter[0]
    assert schema.schema_version(sg) == expected["schema_version"]
    # the builder key: an int in files of the hand-bumped BUILDER_VERSION era (schema_v1.blend), the code
    # digest text since; either way it is only compared, never interpreted
    assert sg[schema.TILING_KEY] == "stochastic" and isinstance(sg[schema.BUILDER_KEY], (int, str))
    tiles = [o for o in bpy.data.objects if o.name.startswith(schema.POINT_TILES_PREFIX)]
    assert len(tiles) == 1 and tiles[0][schema.POINTTILES_KEY] == sg[schema.POINTTILES_KEY]
    assert tiles[0][schema.TILE_SIDE_KEY] > 0
    attrs = tiles[0].data.attributes
    assert all(a in attrs for a in (schema.ATTR_RANK, schema.ATTR_TILE, schema.ATTR_OFFSET, schema.ATTR_COUNT))
    written = {k for idb in [*bpy.data.node_groups, *bpy.data.images, *bpy.data.objects] for k in idb.keys()
               if k.startswith("corner_tiles_")}
    written |= {k for n in mat.node_tree.nodes for k in n.keys() if k.startswith("corner_tiles_")}
    assert written <= set(schema.KEYS), written - set(schema.KEYS)  # no key outside the schema

    # -- it evaluates and renders as when it was saved (no add-on registered)
    from corner_tiles.addon import scatter as sc

    ground = bpy.data.objects["Ground"]
    assert sc.scatter_instance_count(ground, ground.modifiers[0]) == expected["instances"]
    maker = _maker()
    assert maker.RENDER == expected["render_size"]
    rgb = maker.render(tmp_path)  # the render the recorded figures came from, same settings
    assert np.allclose(rgb.reshape(-1, 3).mean(axis=0), expected["render_mean_rgb"], atol=0.02)
    assert abs(float(rgb.std()) - expected["render_std"]) < 0.02  # the texture shows, not a flat color
    assert not np.any(np.all(np.isclose(rgb, (1.0, 0.0, 1.0), atol=0.05), axis=-1))  # no missing-texture pink


def test_saved_file_with_the_addon_registered(ui, tmp_path):
    bpy, _addon = ui
    import importlib

    materials = importlib.import_module("corner_tiles.addon.materials")
    sc = importlib.import_module("corner_tiles.addon.scatter")
    blend = _files()[-1]
    _skip_if_saved_by_a_newer_blender(bpy, blend)
    copy = tmp_path / blend.name
    shutil.copyfile(blend, copy)
    bpy.ops.wm.open_mainfile(filepath=str(copy))
    s = bpy.context.scene.corner_tiles
    assert s.node_group is not None and (s.colors, s.tile_size, s.gutter, s.seed) == (2, 16, 2, 1)
    ground = bpy.data.objects["Ground"]
    layers = ground.corner_tiles_scatter.layers
    assert [la.modifier for la in layers] == [ground.modifiers[0].name]
    assert layers[0].spacing == pytest.approx(0.5) and layers[0].seed == 2
    node = next(n for n in ground.active_material.node_tree.nodes if n.get("corner_tiles_node") == "group")
    assert materials.tiling_node_settings(node) == {"tileset_dir": s.node_group["corner_tiles_tileset"],
                                                          "mode": "deterministic", "live_seed": True, "seed": 3}
    # a live seed is only a value: this works although the tile set folder is gone
    materials.update_tiling_node(node, seed=4)
    assert node.inputs["Seed"].default_value == 4
    layers[0].spacing = 1.0  # editing the layer still drives the saved modifier
    assert sc.scatter_instance_count(ground, ground.modifiers[0]) < 74
