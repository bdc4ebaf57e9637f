"""Benchmark: Cycles CPU render time of a plain repeating Image Texture vs the tiling group.

Run from the repo root: ``.venv/bin/python bench/shader.py``. Same scene, same atlas image, same
samples; (a) a plain Image Texture repeating the color atlas, (b) our group per color mode. Each
render is timed several times in one run and the median is reported as a ratio to (a). Writes the
"shader" section of docs/benchmarks.md.
"""

from __future__ import annotations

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


def main() -> None:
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
    for mode in [m for m in sn.available_modes() if m != "semi-stochastic"]:
        for source in ("nodes", "map"):
            t0 = time.perf_counter()
            try:
                group = sn.build_tiling_group(ts, name=f"bench {mode} {source}", mode=mode,
                                              index_source=source, seed=7)
            except CornerTilesError as exc:
                print(f"skip {mode}/{source}: {exc}")
                continue
            build = time.perf_counter() - t0
            math_nodes = sum(1 for n in group.nodes if n.bl_idname == "ShaderNodeMath")
            label = "map (default)" if source == "map" else "nodes (live seed)"
            variants.append((f"tiling group, {mode}, index from {label}", group,
                             f"{len(group.nodes)} ({math_nodes} Math)", f"{build:.1f} s"))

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
        "| shader | nodes in group | render wall time | ratio | render CPU time | ratio | group build time |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, nodes, t, ratio, c, cratio, build in rows:
        body.append(f"| {name} | {nodes} | {t * 1000:.0f} ms | {ratio:.2f}x | {c * 1000:.0f} ms | "
                    f"{cratio:.2f}x | {build} |")
    body.append("")
    body.append("Aim: at most 1.3x. *index from map (default)*: one Closest lookup in a packed 2039x2039 "
                "index image holding one full period of the tiling (computed by core.lattice; seed fixed at "
                "build time, so a new seed rebuilds the group: the build time column). This is what "
                "`add_tiling_material` and the UI make by default, for the deterministic and stochastic "
                "modes (both periodic with period 2039). *index from nodes (live seed)*: the tile index is "
                "computed per shading point by the Math nodes built from core.formula, with a live Seed "
                "input (`live_seed=True`, the UI's \"Live seed (slower render)\"; left unconnected here, so "
                "Cycles folds the seed schedule into constants at shader compile time). The two index-map "
                "rows run the same 41 nodes and differ only in the map's contents, so the gap between "
                "them shows the run-to-run variation of these timings.")
    text = "\n".join(body)
    print(text)
    write_section("shader", "Shader: tiling group vs plain Image Texture (Cycles CPU)",
                  ".venv/bin/python bench/shader.py", text)


if __name__ == "__main__":
    main()
