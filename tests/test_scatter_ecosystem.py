# SPDX-License-Identifier: GPL-3.0-or-later
"""Layers that avoid each other (issue #17): the scatters of one object form one ecosystem with
core.distribution's rules, tested instance by instance (ids and positions per layer).

Reference: core.distribution's own steps on the target (``points_in_region`` of each layer over
the plane, the shared sites of equal spacings split by ``core.instances.picks`` of the first
member's seed, ``near_any`` against the kept points of every larger layer) and, over the whole
plane, the CLI's own ``Distribution(world=footprint).query(footprint)`` (``scatter --world``: in
Blender nothing exists beyond the target, so the CLI's world is bounded by the same rectangle).
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.blender

HALF = 10.0
#: (name, spacing, seed, radius or None): an equal-spacing pair below a larger layer
LAYERS = (("trees", 2.0, 3, None), ("bushes", 0.8, 5, None), ("ferns", 0.8, 9, 0.15))


def _ground(bpy):
    me = bpy.data.meshes.new("ground")
    h = HALF
    me.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    ob = bpy.data.objects.new("ground", me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _rock(bpy, name):
    ob = bpy.data.objects.new(name, bpy.data.meshes.new(name))
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _reference(layers):
    """{name: (ids, xy)} of core.distribution's rules on the bounded target [-HALF, HALF)^2."""
    from corner_tiles.core import instances as ins
    from corner_tiles.core.distribution.engine import Layer, near_any
    from corner_tiles.core.points.region import points_in_region, resolve_pointtiles

    pt = resolve_pointtiles(None, None)
    objs = [Layer(n, s, seed, r) for n, s, seed, r in layers]
    order = sorted(range(len(objs)), key=lambda k: (-objs[k].spacing, k))
    kept = {}
    for li in order:
        la = objs[li]
        group = [k for k in order if objs[k].spacing == la.spacing]
        head = objs[group[0]]
        pts, ids = points_in_region(pt, -HALF, -HALF, HALF, HALF, la.spacing, head.seed, "deterministic",
                                    return_ids=True, max_points=None)
        xy = pts[:, :2]
        if len(group) > 1:
            mine = ins.picks(ids, head.seed, len(group)) == group.index(li)
            xy, ids = xy[mine], ids[mine]
        keep = np.ones(len(xy), bool)
        for lj, (_, oxy) in kept.items():
            r = la.r + objs[lj].r
            if lj in group or r <= 0 or not len(oxy):
                continue
            keep &= ~near_any(xy, oxy, r)
        kept[li] = (ids[keep], xy[keep])
    return {objs[k].name: kept[k] for k in range(len(objs))}


def footprint(ground):
    """The world rectangle the scatter uses: the target's XY bounding box as the Bound Box node gives
    it (float32), half-open ``[x0, x1) x [y0, y1)`` like core.distribution (scatter_nodes step 5)."""
    from corner_tiles.addon.scatter import world_footprint

    return tuple(float(np.float32(v)) for v in world_footprint(ground))


def _cli_world(ground, layers):
    """``scatter --world <footprint> --region <footprint>``: Distribution(world=footprint).query(footprint)."""
    from corner_tiles.core.distribution import Distribution, Layer

    fp = footprint(ground)
    return Distribution([Layer(n, s, seed, r) for n, s, seed, r in layers], world=fp).query(*fp)


def _layer_rows(api, ground, mods):
    return {name: api.export_scatter_transforms(ground, modifier=m) for name, m in mods.items()}


def _same(rows, ids, xy, what):
    o = np.argsort(rows["id"])
    r = rows[o]
    w = np.argsort(ids)
    assert np.array_equal(r["id"], ids[w]), (what, len(r), len(ids), len(np.setxor1d(r["id"], ids)))
    err = np.abs(np.c_[r["x"], r["y"]] - xy[w]).max() if len(r) else 0.0
    assert err < 2e-6, (what, err)
    return err


def test_three_layers_match_core_distribution_instance_by_instance(bpy_clean):
    bpy = bpy_clean
    from corner_tiles.addon import api
    from corner_tiles.addon.scatter import ecosystem

    ground = _ground(bpy)
    mods = {}
    # added smallest first: the add-on ranks the stack by spacing (larger first) as the CLI does
    for name, spacing, seed, radius in reversed(LAYERS):
        mods[name] = api.add_scatter(ground, _rock(bpy, name), spacing=spacing, seed=seed, radius=radius, name=name)
    assert [m.name for m in ecosystem(ground)] == ["trees", "ferns", "bushes"]  # equal spacings: stack order
    # the CLI's given order of the equal pair is the stack order
    cli_layers = (LAYERS[0], LAYERS[2], LAYERS[1])
    ref = _reference(cli_layers)
    rows = _layer_rows(api, ground, mods)
    for name in mods:
        _same(rows[name], *ref[name], name)
    assert len(rows["trees"]) > 50 and len(rows["bushes"]) > 100 and len(rows["ferns"]) > 100
    # the equal pair shares one set of sites: disjoint ids, together the sites minus what trees block
    assert not set(rows["bushes"]["id"]) & set(rows["ferns"]["id"])

    # the CLI itself over the WHOLE plane: a world bounded by the scatter's footprint (nothing exists
    # beyond the target in Blender), instance by instance
    cli = _cli_world(ground, cli_layers)
    for li, (name, *_rest) in enumerate(cli_layers):
        c = cli[cli["layer"] == li]
        _same(rows[name], c["id"], np.c_[c["x"], c["y"]], f"cli {name}")

    # every kept pair of different-spacing layers keeps the promised distance
    from scipy.spatial import cKDTree
    xy = {n: np.c_[rows[n]["x"], rows[n]["y"]] for n in rows}
    for low, r_low in (("bushes", 0.2), ("ferns", 0.15)):
        d, _ = cKDTree(xy["trees"]).query(xy[low])
        assert d.min() >= 0.5 + r_low - 1e-6

    # editing a lower layer never moves an upper one; and the lower one follows its new settings
    before = {n: rows[n]["id"].copy() for n in ("trees",)}
    ids = {it.name: it.identifier for it in mods["ferns"].node_group.interface.items_tree
           if getattr(it, "in_out", "") == "INPUT"}
    mods["ferns"][ids["Radius"]] = 0.4
    ground.update_tag()
    after = _layer_rows(api, ground, mods)
    assert np.array_equal(np.sort(after["trees"]["id"]), np.sort(before["trees"]))
    ref2 = _reference((LAYERS[0], LAYERS[2][:3] + (0.4,), LAYERS[1]))
    for name in mods:
        _same(after[name], *ref2[name], f"edited {name}")
    cli2 = _cli_world(ground, (LAYERS[0], LAYERS[2][:3] + (0.4,), LAYERS[1]))
    for li, name in enumerate(("trees", "ferns", "bushes")):
        c = cli2[cli2["layer"] == li]
        _same(after[name], c["id"], np.c_[c["x"], c["y"]], f"edited cli {name}")


def test_off_grid_plane_equals_the_cli_world_of_its_float32_footprint(bpy_clean):
    """A plane whose edges are not representable (x0 = -7.3 ...): the scatter's world is the float32
    bounding box, half-open; ``Distribution(world=that).query(that)`` gives the same instances."""
    bpy = bpy_clean
    from corner_tiles.addon import api

    me = bpy.data.meshes.new("odd")
    x0, y0, x1, y1 = -7.3, -4.1, 11.7, 8.9
    me.from_pydata([(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)], [], [(0, 1, 2, 3)])
    ground = bpy.data.objects.new("odd", me)
    bpy.context.scene.collection.objects.link(ground)
    layers = (("trees", 2.5, 7, None), ("bushes", 0.9, 2, 0.3), ("grass", 0.9, 11, None), ("moss", 0.35, 4, None))
    mods = {n: api.add_scatter(ground, _rock(bpy, n), spacing=s, seed=seed, radius=r, name=n)
            for n, s, seed, r in layers}
    fp = footprint(ground)
    assert fp != (x0, y0, x1, y1) and fp == tuple(float(np.float32(v)) for v in (x0, y0, x1, y1))
    rows = _layer_rows(api, ground, mods)
    cli = _cli_world(ground, layers)
    for li, (name, *_rest) in enumerate(layers):
        c = cli[cli["layer"] == li]
        _same(rows[name], c["id"], np.c_[c["x"], c["y"]], f"odd {name}")
        assert len(c) > 20, name


def test_culled_upper_instances_still_block_and_masked_ones_do_not(bpy_clean):
    bpy = bpy_clean
    from corner_tiles.addon import api
    from corner_tiles.addon.scatter import set_display, set_layer_masks

    ground = _ground(bpy)
    trees = api.add_scatter(ground, _rock(bpy, "t"), spacing=2.0, seed=3, name="trees")
    grass = api.add_scatter(ground, _rock(bpy, "g"), spacing=0.5, seed=1, name="grass")
    base = api.export_scatter_transforms(ground, modifier=grass)
    # the display of the upper layer changes nothing below
    set_display(ground, trees, "POINTS")
    assert np.array_equal(api.export_scatter_transforms(ground, modifier=grass), base)
    # viewport percentage of the upper layer (a sparse preview) changes nothing below
    ids = {it.name: it.identifier for it in trees.node_group.interface.items_tree
           if getattr(it, "in_out", "") == "INPUT"}
    trees[ids["Viewport Percent"]] = 10.0
    ground.update_tag()
    assert np.array_equal(api.export_scatter_transforms(ground, modifier=grass), base)
    # a mask that removes every tree: nothing blocks the grass any more
    set_layer_masks(ground, trees, altitude=(5.0, 6.0))
    free = api.export_scatter_transforms(ground, modifier=grass)
    assert len(api.export_scatter_transforms(ground, modifier=trees)) == 0
    assert len(free) > len(base)


def test_saved_ecosystem_evaluates_the_same_without_the_addon(bpy_clean, tmp_path):
    import os
    import subprocess
    import sys
    import textwrap

    bpy = bpy_clean
    from corner_tiles.addon import api

    ground = _ground(bpy)
    for name, spacing, seed, radius in LAYERS:
        api.add_scatter(ground, _rock(bpy, name), spacing=spacing, seed=seed, radius=radius, name=name)
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    want = sorted((i.object.original.name, round(i.matrix_world.translation.x, 5),
                   round(i.matrix_world.translation.y, 5))
                  for i in dg.object_instances if i.is_instance and i.parent and i.parent.original == ground)
    assert len(want) > 300
    blend = tmp_path / "eco.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "eco.txt"
    code = textwrap.dedent(f"""
        import sys, bpy
        assert 'corner_tiles' not in sys.modules
        bpy.ops.wm.open_mainfile(filepath={str(blend)!r})
        dg = bpy.context.evaluated_depsgraph_get()
        ob = bpy.data.objects['ground']
        rows = sorted((i.object.original.name, round(i.matrix_world.translation.x, 5),
                       round(i.matrix_world.translation.y, 5))
                      for i in dg.object_instances if i.is_instance and i.parent and i.parent.original == ob)
        open({str(out)!r}, 'w').write(repr(rows))
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=str(tmp_path), timeout=120)
    import ast
    assert ast.literal_eval(out.read_text()) == want


def test_layer_stack_follows_the_spacing_rank(ui):
    bpy, _addon = ui
    from corner_tiles.addon import api

    ground = _ground(bpy)
    small = api.add_scatter(ground, _rock(bpy, "s"), spacing=0.5, seed=1, name="small")
    big = api.add_scatter(ground, _rock(bpy, "b"), spacing=2.0, seed=2, name="big")
    assert [m.name for m in ground.modifiers] == ["big", "small"]
    layers = ground.corner_tiles_scatter.layers
    assert [la.modifier for la in layers] == ["big", "small"]
    # a spacing edit in the panel re-ranks the stack and the list
    next(la for la in layers if la.modifier == "small").spacing = 3.0
    assert [m.name for m in ground.modifiers] == ["small", "big"]
    assert [la.modifier for la in layers] == ["small", "big"]
    assert [m.name for m in api.scatter_layers(ground)] == ["small", "big"]
    # the per-layer radius setting reaches the modifier
    la = next(la for la in layers if la.modifier == "big")
    la.auto_radius = False
    la.radius = 0.3
    ids = {it.name: it.identifier for it in big.node_group.interface.items_tree if getattr(it, "in_out", "") == "INPUT"}
    assert big[ids["Auto Radius"]] == 0 and abs(big[ids["Radius"]] - 0.3) < 1e-6
    # equal spacings share sites: the second member's Sites inputs name the first's seed
    next(la for la in layers if la.modifier == "big").spacing = 3.0
    assert (small[ids["Sites Members"]], big[ids["Sites Members"]]) == (2, 2)
    assert small[ids["Sites Seed"]] == big[ids["Sites Seed"]] == 1
    assert sorted((small[ids["Sites Member"]], big[ids["Sites Member"]])) == [0, 1]
