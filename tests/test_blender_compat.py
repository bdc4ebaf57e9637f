# SPDX-License-Identifier: GPL-3.0-or-later
"""The version differences of ``shader_nodes.compat`` and the 63-byte names, on whichever Blender runs
the tests (``make test``: 5.0; ``make test-blender-matrix``: 4.2 LTS and 4.5 LTS too)."""

from __future__ import annotations

import numpy as np
import pytest

from corner_tiles.shader_nodes.names import fit_name


@pytest.mark.parametrize("text", ["short name", "Corner Tiles " + "gravel_" * 12 + " stochastic seed 4294967295",
                                  "é" * 50 + " color", "x" * 63, "x" * 64])
def test_fit_name_keeps_start_and_end_within_63_bytes(text):
    out = fit_name(text)
    assert len(out.encode("utf-8")) <= 63
    if len(text.encode("utf-8")) <= 63:
        assert out == text
    else:
        head, tail = out.split("..", 1)
        assert text.startswith(head) and text.endswith(tail) and len(tail.encode("utf-8")) >= 20
    assert len(fit_name(text, reserve=11).encode("utf-8")) <= 52


@pytest.mark.blender
def test_long_tile_set_names_stay_readable_and_distinct(bpy_clean, tmp_path):
    from corner_tiles.addon import api

    bpy = bpy_clean
    rng = np.random.default_rng(0)
    example = (rng.random((80, 80)) * 255).astype(np.uint8)
    folder = api.build_tileset(example, tmp_path / ("a_very_long_tile_set_folder_name_" * 3).rstrip("_"),
                               colors=2, tile_size=16, gutter=2, seed=0)
    groups = []
    for seed, letter in ((7, "g"), (8, "h")):
        me = bpy.data.meshes.new(letter)
        me.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
        me.uv_layers.new()
        ob = bpy.data.objects.new(letter * 63, me)  # the longest object name 4.x allows
        bpy.context.scene.collection.objects.link(ob)
        groups.append(api.add_tiling_material(ob, folder, mode="stochastic", seed=seed).node_tree)
    names = [g.name for g in groups] + [i.name for i in bpy.data.images] + [m.name for m in bpy.data.materials]
    assert all(len(n.encode("utf-8")) <= 63 for n in names), names
    assert groups[0].name.endswith("seed 7") and groups[1].name.endswith("seed 8"), [g.name for g in groups]
    assert groups[0].name.startswith("Corner Tiles a_very_long")
    images = [i.name for i in bpy.data.images]
    assert len(set(images)) == len(images) and not any("(building)" in n for n in images), images
    for ch in ("color", "packing", "index map"):
        assert sum(n.endswith(ch) for n in images) == 2, (ch, images)  # one per group, named by its role


@pytest.mark.blender
def test_transform_matrix_mode_moves_geometry(bpy_clean):
    """Transform Geometry in matrix mode, set the way the running Blender needs."""
    from corner_tiles.shader_nodes.compat import evaluated_instances, set_transform_matrix_mode

    bpy = bpy_clean
    ng = bpy.data.node_groups.new("t", "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    _gin, gout = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    pts = ng.nodes.new("GeometryNodePoints")
    pts.inputs["Count"].default_value = 1
    cube = ng.nodes.new("GeometryNodeMeshCube")
    iop = ng.nodes.new("GeometryNodeInstanceOnPoints")
    ng.links.new(pts.outputs[0], iop.inputs["Points"])
    ng.links.new(cube.outputs[0], iop.inputs["Instance"])
    comb = ng.nodes.new("FunctionNodeCombineTransform")
    comb.inputs["Translation"].default_value = (1.0, 2.0, 3.0)
    comb.inputs["Scale"].default_value = (2.0, 2.0, 2.0)
    xf = ng.nodes.new("GeometryNodeTransform")
    set_transform_matrix_mode(xf)
    ng.links.new(iop.outputs[0], xf.inputs["Geometry"])
    ng.links.new(comb.outputs[0], xf.inputs["Transform"])
    ng.links.new(xf.outputs[0], gout.inputs[0])
    me = bpy.data.meshes.new("m")
    ob = bpy.data.objects.new("o", me)
    bpy.context.scene.collection.objects.link(ob)
    ob.modifiers.new("t", "NODES").node_group = ng
    before = {k: len(getattr(bpy.data, k)) for k in ("node_groups", "meshes", "objects")}
    m, _ = evaluated_instances(ob, bpy.context.evaluated_depsgraph_get())
    assert {k: len(getattr(bpy.data, k)) for k in ("node_groups", "meshes", "objects")} == before
    assert len(ob.modifiers) == 1  # reading instances leaves the object as it was (4.2: a probe)
    assert m.shape == (1, 4, 4)
    np.testing.assert_allclose(m[0, :3, 3], (1, 2, 3), atol=1e-6)
    np.testing.assert_allclose(np.diag(m[0])[:3], (2, 2, 2), atol=1e-6)


@pytest.mark.blender
def test_failed_scatter_leaves_the_file_as_it_was(bpy_clean, monkeypatch):
    from corner_tiles.addon import scatter, scatter_nodes
    from corner_tiles.core.errors import CornerTilesError

    bpy = bpy_clean
    me = bpy.data.meshes.new("ground")
    me.from_pydata([(0, 0, 0), (4, 0, 0), (4, 4, 0), (0, 4, 0)], [], [(0, 1, 2, 3)])
    ground = bpy.data.objects.new("ground", me)
    bpy.context.scene.collection.objects.link(ground)
    rock = bpy.data.objects.new("rock", bpy.data.meshes.new("rock"))
    bpy.context.scene.collection.objects.link(rock)
    kinds = ("objects", "meshes", "node_groups", "images", "materials")

    def state():
        return {k: sorted(i.name for i in getattr(bpy.data, k)) for k in kinds}, [m.name for m in ground.modifiers]

    before = state()

    def broken(*args, **kwargs):
        raise RuntimeError("simulated fault while building the scatter tree")

    monkeypatch.setattr(scatter_nodes, "_build", broken)
    with pytest.raises(RuntimeError, match="simulated fault"):
        scatter.add_scatter(ground, rock, spacing=0.5)
    assert state() == before
    monkeypatch.undo()
    # a fault after the modifier exists (setting its inputs) is cleaned up too
    monkeypatch.setattr(scatter, "_add_layer", broken)
    with pytest.raises(RuntimeError, match="simulated fault"):
        scatter.add_scatter(ground, rock, spacing=0.5)
    assert state() == before
    monkeypatch.undo()
    mod = scatter.add_scatter(ground, rock, spacing=0.5)  # and it works afterwards
    assert scatter.scatter_instance_count(ground, mod) > 20
    with pytest.raises(CornerTilesError):
        scatter.add_scatter(ground, rock, spacing=-1.0)
    assert [m.name for m in ground.modifiers] == [mod.name]


@pytest.mark.blender
def test_register_refuses_with_a_message_where_the_bundled_libraries_cannot_import(bpy_clean, monkeypatch):
    import sys

    import corner_tiles

    for name in [m for m in sys.modules if m == "skimage" or m.startswith("skimage.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "skimage", None)  # as if its wheel did not fit this Python
    with pytest.raises(RuntimeError, match=r"Corner Tiles cannot start: .*Python 3\.\d+.*numpy .*Blender 4\.2 to 5\.0"):
        corner_tiles.register()
    assert not hasattr(bpy_clean.types.Scene, "corner_tiles")  # nothing registered
