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
    ob.data.materials.clear()
    ob.data.materials.append(mat)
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

    _material(bpy, ob, plain)
    base = _time_render(bpy)
    rows = [("plain Image Texture (repeat)", "-", 1, base, 1.0, "-")]
    for mode in [m for m in sn.available_modes() if m != "semi-stochastic"]:
        t0 = time.perf_counter()
        group = sn.build_tiling_group(ts, name=f"bench {mode}", mode=mode)
        build = time.perf_counter() - t0
        math_nodes = sum(1 for n in group.nodes if n.bl_idname == "ShaderNodeMath")

        def tiled(nt, group=group):
            g = nt.nodes.new("ShaderNodeGroup")
            g.node_tree = group
            g.inputs["Scale"].default_value = 4
            g.inputs["Seed"].default_value = 7
            return g.outputs["Color"]

        _material(bpy, ob, tiled)
        t = _time_render(bpy)
        rows.append((f"tiling group, {mode}", f"{len(group.nodes)} ({math_nodes} Math)", 1, t, t / base,
                     f"{build:.1f} s"))
    body = [
        f"Scene: one plane filling a {RES}x{RES} orthographic view, Principled BSDF + sun, Cycles CPU, "
        f"{SAMPLES} samples, 2 threads, denoising off; color atlas of a synthetic C=3 set (64 px tiles, "
        f"4 px gutter, 816x816 px), 4 tiles per UV unit. Median of {REPEATS} renders after a warm-up, "
        "all in one process.",
        "",
        "| shader | nodes in group | | render time | ratio to plain | group build time |",
        "|---|---|---|---|---|---|",
    ]
    for name, nodes, _, t, ratio, build in rows:
        body.append(f"| {name} | {nodes} | | {t * 1000:.0f} ms | {ratio:.2f}x | {build} |")
    body.append("")
    body.append("Aim: at most 1.3x. The Seed and Scale inputs are left unconnected here, so Cycles folds "
                "the seed schedule into constants at shader compile time; a linked Seed costs more.")
    text = "\n".join(body)
    print(text)
    write_section("shader", "Shader: tiling group vs plain Image Texture (Cycles CPU)",
                  ".venv/bin/python bench/shader.py", text)


if __name__ == "__main__":
    main()
