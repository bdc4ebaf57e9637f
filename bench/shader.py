# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: node-group build times, and Cycles CPU render time of the tiling group vs a plain Image Texture.

Run from the repo root: ``.venv/bin/python bench/shader.py [--only build|render]``.

* build: wall time of building each kind of node group (index-map group, live-seed group C=2/4
  stochastic/deterministic, the geometry-nodes scatter group) in a fresh file, and again in the
  same file (shared sub-formula groups reused), median of a few rounds; nodes per tree. Writes
  the "shader-build" section of docs/benchmarks.md.
* render: same scene, same atlas image, same samples; (a) a plain Image Texture repeating the
  color atlas, (b) our group per color mode. Each render is timed several times in one run and the
  median is reported as a ratio to (a). Writes the "shader" section.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import conftest  # noqa: E402,F401  (makes the repo importable as corner_tiles)

from bench._report import write_section  # noqa: E402

RES, SAMPLES, REPEATS = 384, 16, 5
BUILD_ROUNDS = 5


def _scene(bpy, res=RES):
    from test_shader_group import _camera_scene, _plane

    bpy.ops.wm.read_factory_settings(use_empty=True)
    ob = _plane(bpy, (0, 0), (1, 1))
    _camera_scene(bpy, ob, res)
    scene = bpy.context.scene
    scene.cycles.samples = SAMPLES
    scene.render.threads_mode = "FIXED"
    scene.render.threads = 2
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.rotation_euler = (0.5, 0.3, 0)
    scene.collection.objects.link(sun)
    return ob


def _material(bpy, ob, color_socket_fn):
    mat = bpy.data.materials.new("bench")
    nt = mat.node_tree
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    nt.links.new(color_socket_fn(nt), bsdf.inputs["Base Color"])
    return mat


def _time_render(bpy, repeats=REPEATS):
    bpy.ops.render.render()  # warm-up: scene/shader compilation
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        bpy.ops.render.render()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _tree_nodes(tree) -> list[tuple[str, int]]:
    """(name, node count) of ``tree`` and of every node group nested in it (each once)."""
    out, todo, seen = [], [tree], set()
    while todo:
        t = todo.pop(0)
        if t.name in seen:
            continue
        seen.add(t.name)
        out.append((t.name, len(t.nodes)))
        todo += [n.node_tree for n in t.nodes if getattr(n, "node_tree", None) is not None]
    return out


def build_times() -> str:
    """The build-time table (markdown body of the "shader-build" section)."""
    import bpy

    import corner_tiles.shader_nodes as sn
    from corner_tiles.addon import scatter_nodes
    from corner_tiles.core.points.region import resolve_pointtiles
    from test_shader_group import make_tileset

    tmp = Path(tempfile.mkdtemp(prefix="ct-bench-build-"))
    sets = {c: make_tileset(tmp / f"c{c}", c, tile_size=16, gutter=2) for c in (2, 4)}
    pt = resolve_pointtiles(None, None)

    def tiling(c, mode, source):
        def build(k):
            return sn.build_tiling_group(sets[c], name=f"bench {k}", mode=mode, index_source=source, seed=7 + k)
        return build

    def scatter(mode):
        def build(k):  # one scatter group per (point tile set, tiling) and file: no second build
            return None if k else scatter_nodes.ensure_scatter_group(pt, mode)
        return build

    kinds = [(f"index map (default), C=2, {m}", tiling(2, m, "map")) for m in ("deterministic", "stochastic")]
    kinds += [(f"live seed, C={c}, {m}", tiling(c, m, "nodes"))
              for c in (2, 4) for m in ("deterministic", "stochastic")]
    kinds += [(f"scatter (geometry nodes), C={pt.colors}, {m}", scatter(m)) for m in ("deterministic", "stochastic")]
    rows = []
    for label, build in kinds:
        first, again, trees = [], [], None

        def timed(k):
            t, c = time.perf_counter(), time.process_time()
            ng = build(k)
            return ng, (time.perf_counter() - t, time.process_time() - c)

        for rnd in range(BUILD_ROUNDS + 1):  # round 0: warm-up (first use of a tree type, imports)
            bpy.ops.wm.read_factory_settings(use_empty=True)
            ng, t1 = timed(0)
            trees = _tree_nodes(ng)
            ng, t2 = timed(1)
            if rnd:
                first.append(t1)
                if ng is not None:
                    again.append(t2)
        top, nested = trees[0][1], [n for _, n in trees[1:]]
        nodes = f"{top}" + (f" + {' + '.join(map(str, nested))}" if nested else "")

        def med(ts):
            if not ts:
                return "-"
            return f"{statistics.median(t for t, _ in ts):.2f} s ({statistics.median(c for _, c in ts):.2f} s)"

        rows.append((label, nodes, top + sum(nested), med(first), med(again)))
        print(f"{label}: {nodes} nodes, {rows[-1][3]}", flush=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    body = [
        f"Wall time of one build call, median of {BUILD_ROUNDS} rounds after a warm-up round, each in a fresh "
        "empty file; synthetic "
        "tile sets (16 px tiles C=2, 8 px C=4), seed 7, the bundled point tile set for the scatter. "
        "*again*: a second group of the same kind in the same file (another seed), when the shared "
        "sub-formula groups already exist. Nodes: the group's own tree + each node group nested in it "
        "(scatter: the scatter tree + `CT Tile Index` + its shared groups). CPU: all threads of this process "
        "(Blender's tree updates use worker threads, so it can exceed the wall time). The machine is shared "
        "with other jobs: between runs these figures moved by up to 2x (the scatter rows 0.25-0.7 s).",
        "",
        "| group | nodes (tree + nested groups) | nodes in all | first build: wall (CPU) | again, same file |",
        "|---|---|---|---|---|",
    ]
    for label, nodes, total, t1, t2 in rows:
        body.append(f"| {label} | {nodes} | {total} | {t1} | {t2} |")
    body += [
        "",
        "Where the time goes (profiled): every `nodes.new`, `links.new` and property write makes Blender "
        "update the whole tree, so a tree of n nodes costs ~n^2 to build (a new Math node: 0.1-0.3 ms in a "
        "200-node tree, 4 ms at 1000 nodes). The deterministic lattice math (36 lattice-point fields: the "
        "4 corners' 5x5 stencils; 4 corner colors) is therefore built as Group nodes of two small shared "
        "groups, `CT Lattice Field` and `CT Deterministic Color C<C>`, made once per file (same core.tiling.formula "
        "functions, same values: tests/test_shader_build.py, the zero-mismatch bakes of "
        "tests/test_shader_group.py). The index-map "
        "groups have 41 nodes; their time is the numpy tiling of one 2039x2039 period (core.tiling.lattice, "
        "computed in 64-row bands) and its PNG encoding.",
        "",
        "Before this (commit a2862dc, all Math nodes inline, index map in one block and PNG level 6; this "
        "script, this machine, 2026-12-14, CPU time): live seed deterministic 706 (C=2) / 722 (C=4) nodes "
        "1.6 / 1.5 s; scatter deterministic 199 + 672 nodes 1.9 s; index map deterministic 1.8 s, stochastic "
        "0.7 s; live seed stochastic and the stochastic scatter as now.",
    ]
    return "\n".join(body)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("build", "render"), help="run one of the two benchmarks")
    args = parser.parse_args()
    if args.only != "render":
        text = build_times()
        print(text)
        write_section("shader-build", "Shader and scatter node groups: build time",
                      ".venv/bin/python bench/shader.py --only build", text)
    if args.only != "build":
        render_times()


def render_times() -> None:
    import bpy

    import corner_tiles.shader_nodes as sn
    from corner_tiles.core.errors import CornerTilesError
    from test_shader_group import make_tileset

    tmp = Path(tempfile.mkdtemp(prefix="ct-bench-shader-"))
    ts = make_tileset(tmp / "set", 3, tile_size=64, gutter=4)
    ob = _scene(bpy)
    img = bpy.data.images.load(str(ts / "color.png"))

    def plain(nt):
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = img
        mapping = nt.nodes.new("ShaderNodeMapping")
        tc = nt.nodes.new("ShaderNodeTexCoord")
        nt.links.new(tc.outputs["UV"], mapping.inputs["Vector"])
        mapping.inputs["Scale"].default_value = (4, 4, 1)
        nt.links.new(mapping.outputs[0], tex.inputs["Vector"])
        return tex.outputs["Color"]

    variants = [("plain Image Texture (repeat)", None, "-", "-")]
    for mode in [m for m in sn.MODES if m != "semi-stochastic"]:
        for source in ("nodes", "map"):
            t0 = time.perf_counter()
            try:
                group = sn.build_tiling_group(ts, name=f"bench {mode} {source}", mode=mode,
                                              index_source=source, seed=7)
            except CornerTilesError as exc:
                print(f"skip {mode}/{source}: {exc}")
                continue
            build = time.perf_counter() - t0
            trees = _tree_nodes(group)
            math_nodes = sum(1 for name, _ in trees for n in bpy.data.node_groups[name].nodes
                             if n.bl_idname == "ShaderNodeMath")
            label = "map (default)" if source == "map" else "nodes (live seed)"
            variants.append((f"tiling group, {mode}, index from {label}", group,
                             f"{' + '.join(str(n) for _, n in trees)} ({math_nodes} Math)", f"{build:.1f} s"))

    def tiled(group):
        def fn(nt):
            g = nt.nodes.new("ShaderNodeGroup")
            g.node_tree = group
            g.inputs["Scale"].default_value = 4
            if "Seed" in g.inputs:
                g.inputs["Seed"].default_value = 7
            return g.outputs["Color"]
        return fn

    mats = []
    for name, group, _, _ in variants:
        mats.append(_material(bpy, ob, plain if group is None else tiled(group)))
    # interleave the variants (A B C A B C ...) so machine load drifts hit all alike
    times = [[] for _ in variants]
    cpu = [[] for _ in variants]
    for rep in range(REPEATS + 1):
        for k, mat in enumerate(mats):
            ob.data.materials.clear()
            ob.data.materials.append(mat)
            t, c = time.perf_counter(), time.process_time()
            bpy.ops.render.render()
            if rep:  # first round: warm-up (shader compilation, image loading)
                times[k].append(time.perf_counter() - t)
                cpu[k].append(time.process_time() - c)
    base = statistics.median(times[0])
    base_cpu = statistics.median(cpu[0])
    rows = []
    for (name, group, nodes, build), ts_k, cpu_k in zip(variants, times, cpu):
        t, c = statistics.median(ts_k), statistics.median(cpu_k)
        rows.append((name, nodes, t, t / base, c, c / base_cpu, build))
    body = [
        f"Scene: one plane filling a {RES}x{RES} orthographic view, Principled BSDF + sun, Cycles CPU, "
        f"{SAMPLES} samples, 2 threads, denoising off; color atlas of a synthetic C=3 set (64 px tiles, "
        f"4 px gutter, 648x648 px), 4 tiles per UV unit. Median of {REPEATS} renders per variant after a "
        "warm-up round, variants interleaved, all in one process. The machine is shared with other jobs, "
        "so wall times wander between runs; CPU time (all render threads of this process) is the steadier "
        "measure.",
        "",
        "| shader | nodes in group (+ nested groups) | render wall time | ratio | render CPU time | ratio "
        "| group build time |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, nodes, t, ratio, c, cratio, build in rows:
        body.append(f"| {name} | {nodes} | {t * 1000:.0f} ms | {ratio:.2f}x | {c * 1000:.0f} ms | "
                    f"{cratio:.2f}x | {build} |")
    body.append("")
    body.append("Aim: at most 1.3x. *index from map (default)*: one Closest lookup in a packed 2039x2039 "
                "index image holding one full period of the tiling (computed by core.tiling.lattice; seed fixed at "
                "build time, so a new seed rebuilds the group: the build time column). This is what "
                "`add_tiling_material` and the UI make by default, for the deterministic and stochastic "
                "modes (both periodic with period 2039). *index from nodes (live seed)*: the tile index is "
                "computed per shading point by the Math nodes built from core.tiling.formula, with a live Seed "
                "input (`live_seed=True`, the UI's \"Live seed (slower render)\"; left unconnected here, so "
                "Cycles folds the seed schedule into constants at shader compile time). The two index-map "
                "rows run the same 41 nodes and differ only in the map's contents, so the gap between "
                "them shows the run-to-run variation of these timings.")
    text = "\n".join(body)
    print(text)
    write_section("shader", "Shader: tiling group vs plain Image Texture (Cycles CPU)",
                  ".venv/bin/python bench/shader.py --only render", text)


if __name__ == "__main__":
    main()
