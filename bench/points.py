# SPDX-License-Identifier: GPL-3.0-or-later
"""Point-set benchmark (issues #5, #18): FPO, CCVT and baselines at n = 1024 and 4096.

Run: .venv/bin/python bench/points.py [--quick] [--pairs K]
         [--reference-fpo 'PATH ARGS'] [--reference-ccvt 'PATH ARGS']
(writes the "points" section of docs/benchmarks.md)

Without a reference: for each method δX, δ̄X (relative to d_max), ψ6 in both conventions (thesis
bond angles; PSA ring edges, the convention of docs/reference-figures.md), wall and CPU time,
peak traced memory, iterations and how the run ended, and δX of the 1/4 and 1/2 prefixes of the
progressive order. FPO: the default engine (locally updated Delaunay triangulation) for three
seeds, the kNN engine for one. Baselines: uniform random, and scipy's ``qmc.PoissonDisk`` (not
periodic: measured as an open set, border points left out, as in docs/reference-figures.md).
Absolute figures only: no ratio against figures measured elsewhere. FPO runs with its default
``kernel="auto"`` (compiled with numba when installed, loaded before timing) and once with
``kernel="numpy"``; the compile cost is measured on whole processes with an empty and then a warm
``NUMBA_CACHE_DIR`` (the side-by-side pairs run on that warm cache).

Side by side (only with a reference the user built and names; the project never ships, builds or
downloads one): ``--reference-fpo`` / ``--reference-ccvt`` take a command line, split like a shell
would, with the placeholders ``{n}``, ``{seed}``, ``{init}`` (a text file of the n initial points,
one "x y" line each, the same points the project starts from) and, for CCVT, ``{pps}`` (samples per
site). The command must print the final points as "x y" lines on stdout (both sides are measured
by ``core.points.measures``) and may print ``iterations N`` on stderr. Each pair runs the reference
and the project (``bench/points.py --child``, the optimiser alone in a fresh interpreter) as
separate processes, one after the other, alternating which goes first; the table gives medians
over the pairs of the CPU time of the whole process (user + system, from ``wait4``: interpreter
start and imports included), of the ratio within each pair, and of the peak resident memory.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from bench._report import write_section  # noqa: E402


def run(fn, mem_fn=None):
    """Time ``fn`` (wall and CPU), then trace the peak memory of ``mem_fn`` (a short run of the same
    thing: the peak is reached in every round, and tracemalloc would distort the timing)."""
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    tracemalloc.start()
    (mem_fn or fn)()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, wall, cpu, peak / 2 ** 20


def row(name, n, pts, wall, cpu, mem, iters="–", torus=True, prefix=True):
    from core.points.measures import measure
    from core.points.progressive import prefix_quality, progressive_rank

    if torus:
        m = measure(pts)
        psi_b, psi_p = f"{m['psi6_bond']:.3f}", f"{m['psi6_psa']:.3f}"
    else:
        m = measure(pts, torus=False, rect=(0, 0, 1, 1))
        psi_b = psi_p = "–"
    pq = "–"
    if prefix:
        q = prefix_quality(pts, progressive_rank(pts), fractions=(0.25, 0.5))
        r = prefix_quality(pts, progressive_rank(pts, method="greedy"), fractions=(0.25, 0.5))
        pq = (f"{q[0.25]['delta_min']:.3f} / {q[0.5]['delta_min']:.3f} "
              f"(greedy {r[0.25]['delta_min']:.3f} / {r[0.5]['delta_min']:.3f})")
    t = f"{wall:.2f} s / {cpu:.2f} s" if wall is not None else "–"
    return (f"| {name} | {len(pts)} | {m['delta_min']:.3f} | {m['delta_avg']:.3f} | {psi_b} | "
            f"{psi_p} | {t} | {mem:.0f} MB | {iters} | {pq} |")


# ---------------------------------------------------------------------------------------------------
# side by side with a user-built reference: whole processes, interleaved pairs
# ---------------------------------------------------------------------------------------------------
def _child(argv):
    """``--child fpo|ccvt N SEED INIT OUT [PPS]``: run the project's optimiser alone (defaults:
    the target ends the run) on the points of INIT and write the result to OUT."""
    method, n, seed, init, out = argv[:5]
    pts0 = np.loadtxt(init).reshape(-1, 2)
    assert len(pts0) == int(n)
    # "optimiser alone" is timed after a tiny run of the same method has imported numba and loaded
    # the compiled kernel (that tiny run, about 10-30 ms, stays in the whole-process figure)
    if method == "fpo":
        from core.points.fpo import AUTO_KERNEL_MIN_POINTS, fpo

        small = int(n) < AUTO_KERNEL_MIN_POINTS  # kernel="auto" stays on numpy there
        fpo(np.random.default_rng(0).random((300, 2)), max_iterations=1, kernel="numpy" if small else "auto")
        c0 = time.process_time()
        pts, info = fpo(pts0, seed=int(seed))
    else:
        from core.points.ccvt import AUTO_KERNEL_MIN_SAMPLES, ccvt, kernel_module

        small = int(n) * int(argv[5]) < AUTO_KERNEL_MIN_SAMPLES
        ccvt(np.random.default_rng(0).random((16, 2)), points_per_site=64, max_iterations=1,
             kernel="numpy" if small or kernel_module("auto") is None else "numba")
        c0 = time.process_time()
        pts, info = ccvt(pts0, seed=int(seed), points_per_site=int(argv[5]))
    c1 = time.process_time()
    np.savetxt(out, pts, fmt="%.17g")
    print(f"iterations {info['iterations']} stopped {info['stopped']} kernel {info.get('kernel')} "
          f"optimiser_cpu {c1 - c0:.4f}", file=sys.stderr)


GNU_TIME = "/usr/bin/time"  # reports the peak RSS of the measured process itself (see _process)


def _process(cmd, stdout_path, env=None):
    """Run ``cmd``; returns (CPU seconds user + system, peak RSS in MiB or None, wall seconds, stderr).

    CPU comes from ``wait4``. The peak RSS that ``wait4`` reports for a child forked from this
    (large) interpreter includes this process's memory before the exec, so it is taken from GNU
    time, whose own child starts small; without GNU time it is not reported."""
    with open(stdout_path, "w") as out, tempfile.TemporaryFile("w+") as err, \
            tempfile.NamedTemporaryFile("r", suffix=".rss") as rss_file:
        timed = os.access(GNU_TIME, os.X_OK) and sys.platform.startswith("linux")
        full = [GNU_TIME, "-f", "%M", "-o", rss_file.name, *cmd] if timed else cmd
        w = time.perf_counter()
        p = subprocess.Popen(full, stdout=out, stderr=err, cwd=ROOT, env=env)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - w
        p.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        text = err.read()
        rss = None
        if timed:
            found = re.findall(r"^(\d+)\s*$", rss_file.read(), re.M)
            rss = int(found[-1]) / 1024 if found else None
    if p.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed (exit {p.returncode}): {text.strip()[-500:]}")
    return ru.ru_utime + ru.ru_stime, rss, wall, text


def _iterations(text):
    m = re.search(r"iterations\s+(\d+)", text)
    return int(m.group(1)) if m else None


def _optimiser_cpu(text):
    m = re.search(r"optimiser_cpu\s+([0-9.]+)", text)
    return float(m.group(1)) if m else None


def _kernel(text):
    m = re.search(r"kernel\s+(\S+)", text)
    return m.group(1) if m else "?"


def jit_rows(cache_dir, n=1024, seed=1, reps=3):
    """FPO child processes with an empty numba cache (``NUMBA_CACHE_DIR`` = ``cache_dir``, the
    first run compiles and stores the kernels) and then warm (loads them): rows of the table, and
    the environment the side-by-side pairs then run in (warm cache)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        init = os.path.join(tmp, "init.txt")
        np.savetxt(init, np.random.default_rng(seed).random((n, 2)), fmt="%.17g")
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "fpo", str(n), str(seed), init,
               os.path.join(tmp, "o.txt")]
        cold, _, _, text = _process(cmd, os.path.join(tmp, "out.txt"), env)
        kern = _kernel(text)
        warm = [_process(cmd, os.path.join(tmp, "out.txt"), env)[0] for _ in range(reps)]
        numpy_env = dict(env, CORNER_TILES_FPO_KERNEL="numpy")
        plain = [_process(cmd, os.path.join(tmp, "out.txt"), numpy_env)[0] for _ in range(max(1, reps - 2))]
        # CCVT's kernels (256 sites x 1024 samples: 2^18, where kernel="auto" takes numba)
        np.savetxt(init, np.random.default_rng(seed).random((256, 2)), fmt="%.17g")
        ccmd = [sys.executable, str(Path(__file__).resolve()), "--child", "ccvt", "256", str(seed), init,
                os.path.join(tmp, "o.txt"), "1024"]
        ccold, _, _, ctext = _process(ccmd, os.path.join(tmp, "out.txt"), env)
        cwarm = [_process(ccmd, os.path.join(tmp, "out.txt"), env)[0] for _ in range(reps)]
    w = statistics.median(warm)
    cw = statistics.median(cwarm)
    rows.append(f"| FPO {n}, seed {seed}, kernel {kern}, empty cache (compiles) | {cold:.2f} s | "
                f"{cold - w:.2f} s |")
    rows.append(f"| FPO {n}, seed {seed}, kernel {kern}, warm cache (median of {reps}) | {w:.2f} s | – |")
    rows.append(f"| FPO {n}, seed {seed}, kernel numpy (median of {len(plain)}) | "
                f"{statistics.median(plain):.2f} s | – |")
    rows.append(f"| CCVT 256 sites, 1024 samples per site, kernel {_kernel(ctext)}, empty cache (compiles) | "
                f"{ccold:.2f} s | {ccold - cw:.2f} s |")
    rows.append(f"| CCVT 256 sites, 1024 samples per site, kernel {_kernel(ctext)}, warm cache (median of {reps}) | "
                f"{cw:.2f} s | – |")
    return rows, env


def side_by_side(method, template, n, seeds, pairs, pps=None, env=None):
    """Interleaved pairs (reference, project) on the same initial points; returns table rows."""
    from core.points.measures import measure

    ref_cpu, our_cpu, ratios, ref_mem, our_mem, ref_it, our_it, ref_q, our_q = ([] for _ in range(9))
    opt_ratios, our_opt = [], []
    kernels = set()
    with tempfile.TemporaryDirectory() as tmp:
        k = 0
        for rep in range(pairs):
            for seed in seeds:
                init = os.path.join(tmp, f"init_{n}_{seed}.txt")
                np.savetxt(init, np.random.default_rng(seed).random((n, 2)), fmt="%.17g")
                fill = {"n": n, "seed": seed, "init": init, "pps": pps}
                ref_cmd = [a.format(**fill) for a in shlex.split(template)]
                our_cmd = [sys.executable, str(Path(__file__).resolve()), "--child", method, str(n), str(seed),
                           init, os.path.join(tmp, "ours.txt")] + ([str(pps)] if pps else [])
                order = [("ref", ref_cmd), ("ours", our_cmd)]
                if k % 2:
                    order.reverse()  # alternate which side runs first
                k += 1
                res = {}
                for side, cmd in order:
                    res[side] = _process(cmd, os.path.join(tmp, f"{side}_stdout.txt"),
                                         env if side == "ours" else None)
                rc, rm, _, rtext = res["ref"]
                oc, om, _, otext = res["ours"]
                ref_cpu.append(rc)
                our_cpu.append(oc)
                ratios.append(oc / rc)
                if _optimiser_cpu(otext) is not None:
                    our_opt.append(_optimiser_cpu(otext))
                    opt_ratios.append(our_opt[-1] / rc)
                ref_mem.append(rm)
                our_mem.append(om)
                if rep == 0:  # quality and iterations do not depend on the repetition
                    rp = np.mod(np.loadtxt(os.path.join(tmp, "ref_stdout.txt")).reshape(-1, 2), 1.0)
                    rp[rp >= 1.0] = 0.0
                    ref_q.append(measure(rp))
                    our_q.append(measure(np.loadtxt(os.path.join(tmp, "ours.txt")).reshape(-1, 2)))
                    ref_it.append(_iterations(rtext))
                    our_it.append(_iterations(otext))
                    kernels.add(_kernel(otext))

    def q(ms, key):
        return f"{min(m[key] for m in ms):.3f}–{max(m[key] for m in ms):.3f}"

    def its(v):
        return ", ".join("?" if x is None else str(x) for x in v)

    def med(v):
        v = [x for x in v if x is not None]
        return statistics.median(v) if v else float("nan")

    what = f"{method.upper()} {n}" + (f", {pps} samples per site" if pps else "")
    lo, hi = min(ratios), max(ratios)
    opt = (f"{med(our_opt):.2f} s, {med(opt_ratios):.2f}x ({min(opt_ratios):.2f}–{max(opt_ratios):.2f})"
           if opt_ratios else "–")
    return [
        f"| {what} | reference | {med(ref_cpu):.2f} s | – | – | {med(ref_mem):.0f} MiB | {its(ref_it)} | "
        f"{q(ref_q, 'delta_min')} | {q(ref_q, 'delta_avg')} |",
        f"| {what} | this project" + (f" (kernel {', '.join(sorted(kernels))})" if method == "fpo" else "")
        + f" | {med(our_cpu):.2f} s | {med(ratios):.1f}x ({lo:.1f}–{hi:.1f}) | {opt} | "
        f"{med(our_mem):.0f} MiB | {its(our_it)} | {q(our_q, 'delta_min')} | {q(our_q, 'delta_avg')} |",
    ]


def iteration_rows(template, n, seeds, env=None):
    """FPO iterations to the target over more seeds than the timed pairs (one process each side,
    same initial points): a row of medians and ranges, and the per-seed lists."""
    ref_it, our_it = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            init = os.path.join(tmp, "init.txt")
            np.savetxt(init, np.random.default_rng(seed).random((n, 2)), fmt="%.17g")
            ref_cmd = [a.format(n=n, seed=seed, init=init, pps=None) for a in shlex.split(template)]
            our_cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "fpo", str(n), str(seed),
                       init, os.path.join(tmp, "ours.txt")]
            ref_it.append(_iterations(_process(ref_cmd, os.path.join(tmp, "r.txt"))[3]))
            our_it.append(_iterations(_process(our_cmd, os.path.join(tmp, "o.txt"), env)[3]))

    def summary(v):
        v = [x for x in v if x is not None]
        return (f"{statistics.median(v):g} (mean {statistics.mean(v):.1f}, {min(v)}–{max(v)})"
                if v else "?")

    return [f"| FPO {n}, seeds {seeds[0]}–{seeds[-1]} | {summary(ref_it)} | {summary(our_it)} | "
            f"{', '.join(map(str, ref_it))} | {', '.join(map(str, our_it))} |"]


def startup_rows(env=None, reps=5):
    """CPU time of whole `python -m core` processes for small requests (median of ``reps``)."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        pts = os.path.join(tmp, "p.txt")
        np.savetxt(pts, np.random.default_rng(0).random((256, 2)))
        for label, argv in (("`python -m core --help`", ["--help"]),
                            ("`points measure` (256 points)", ["points", "measure", pts]),
                            ("`points optimize --method fpo --n 64`",
                             ["points", "optimize", "--method", "fpo", "--n", "64",
                              "--out", os.path.join(tmp, "o.txt")])):
            cpu = []
            for _ in range(reps):
                c, _, _, _ = _process([sys.executable, "-m", "core", *argv], os.path.join(tmp, "out.txt"), env)
                cpu.append(c)
            rows.append(f"| {label} | {statistics.median(cpu):.2f} s ({min(cpu):.2f}–{max(cpu):.2f}) |")
    return rows


# ---------------------------------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="n = 1024 only, one seed per engine")
    ap.add_argument("--reference-fpo", metavar="'PATH ARGS'",
                    help="command of a reference FPO you built ({n} {seed} {init}); points on stdout")
    ap.add_argument("--iteration-seeds", type=int, default=10, metavar="K",
                    help="with --reference-fpo: also count FPO iterations on seeds 1..K, both sides "
                         "(0: skip; default 10)")
    ap.add_argument("--reference-ccvt", metavar="'PATH ARGS'",
                    help="command of a reference CCVT you built ({n} {seed} {init} {pps}); points on stdout")
    ap.add_argument("--pairs", type=int, default=1,
                    help="side-by-side repetitions per seed (default 1: three pairs, seeds 1, 2, 3)")
    ap.add_argument("--no-write", action="store_true", help="print only, leave docs/benchmarks.md alone")
    args = ap.parse_args(argv)

    from scipy.stats import qmc

    from core.points.ccvt import ccvt
    from core.points.fpo import fpo
    from core.points.measures import d_max

    quick = args.quick
    sizes = (1024,) if quick else (1024, 4096)
    rows = []
    for n in sizes:
        init = np.random.default_rng(n).random((n, 2))
        rows.append(row("uniform random", n, init, None, None, 0.0, prefix=False))
        r = 0.725 * d_max(n)
        (pd, wall, cpu, mem) = run(lambda: qmc.PoissonDisk(d=2, radius=r, seed=n).fill_space())
        rows.append(row("scipy qmc.PoissonDisk fill_space, r = 0.725 d_max (open square)", n, pd,
                        wall, cpu, mem, torus=False, prefix=False))
        # load (or compile) the kernels of both schedules before timing: 300 points, so that
        # kernel="auto" takes them
        for schedule in ("sequential", "batched"):
            fpo(np.random.default_rng(0).random((300, 2)), max_iterations=1, schedule=schedule)
        for engine, seeds, kernel, schedule in (
                ("dynamic", (0, 1, 2), "auto", "auto"), ("dynamic", (0,), "auto", "batched"),
                ("dynamic", (0,), "numpy", "auto"), ("knn", (0,), "auto", "auto")):
            for seed in seeds if not quick else seeds[:1]:
                init = np.random.default_rng(1000 * n + seed).random((n, 2))
                kw = dict(seed=seed, engine=engine, kernel=kernel, schedule=schedule)
                (res, wall, cpu, mem) = run(lambda: fpo(init, **kw), lambda: fpo(init, max_iterations=3, **kw))
                pts, info = res
                label = (f"locally updated Delaunay (default), kernel {info['kernel']}, {info['schedule']}"
                         if engine == "dynamic" else "kNN engine (the plane's engine)")
                rows.append(row(f"FPO (ours, {label}), seed {seed}", n, pts, wall, cpu, mem,
                                f"{info['iterations']} ({info['stopped']})"))
        for pps in ((256, 512) if n > 1024 or quick else (256, 512, 1024)):
            init = np.random.default_rng(2000 * n).random((n, 2))
            (res, wall, cpu, mem) = run(lambda: ccvt(init, seed=0, points_per_site=pps),
                                        lambda: ccvt(init, seed=0, points_per_site=pps, max_iterations=2))
            pts, info = res
            rows.append(row(f"CCVT (ours), {pps} samples per site", n, pts, wall, cpu, mem,
                            f"{info['iterations']} ({info['stopped']})"))
    head = ("| method | n | δX | δ̄X | ψ6 thesis (bond) | ψ6 PSA (ring) | time wall / CPU | "
            "peak traced mem | iterations (end) | prefix δX 1/4 / 1/2 |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    body = (
        "All sets on the unit torus unless marked open; δX, δ̄X relative to d_max = "
        "sqrt(2/(sqrt(3) n)). ψ6 thesis = bond-angle form (eq. 4.3), ψ6 PSA = ring-edge form "
        "(docs/reference-figures.md uses PSA's). Time: wall clock and CPU time of the optimisation "
        "in this process (the machine is shared, so wall time can be inflated). Peak memory: "
        "tracemalloc peak of a short run of the same call (2-3 iterations; the peak is reached "
        "every round), the arrays only. Iterations: how many, and what ended the run (FPO: the "
        "target δX 0.925, or `converged`; CCVT: the swap tolerance; no iteration cap is set). "
        "Prefix: δX (relative to d_max of the prefix) of the first 1/4 and 1/2 of the progressive "
        "order (`progressive_rank`, the ranks every optimised set carries), and of the plain greedy "
        "farthest-point order (`progressive_rank(..., method=\"greedy\")`). Engines: the default "
        "keeps one toroidal Delaunay triangulation updated locally (core/points/torus_dt.py); the "
        "kNN engine (used in the plane for tile windows) finds empty circles from nearest "
        "neighbours. Iteration counts vary with the seed.\n\n"
        + head + "\n" + "\n".join(rows) + "\n"
    )
    refs = [(m, t) for m, t in (("fpo", args.reference_fpo), ("ccvt", args.reference_ccvt)) if t]
    cache = tempfile.TemporaryDirectory()
    jit, env = jit_rows(cache.name)
    body += (
        "\n### The compiled kernels: compile cost\n\n"
        "`fpo()` runs the triangulation updates and re-insertion passes compiled with numba when numba is "
        "installed (`kernel=\"auto\"`; optional, `requirements-extras.txt` / `pip install .[fast]`), else "
        "the numpy methods; both give bit-identical points; `ccvt()` likewise its pair re-splits and "
        "centroids. numba stores the machine code (`cache=True`); "
        "the first process on a machine compiles it. CPU = user + system of the whole `bench/points.py "
        "--child` process (start-up, imports, numba import and cache load included), with a fresh "
        "`NUMBA_CACHE_DIR`; compile cost = empty-cache run minus the warm median. The side-by-side "
        "pairs below run with this warm cache.\n\n"
        "| run | CPU, whole process | compile cost |\n|---|---|---|\n" + "\n".join(jit) + "\n")
    if refs:
        side = []
        for method, template in refs:
            for n in ((1024,) if quick or method == "ccvt" else (1024, 4096)):
                side += side_by_side(method, template, n, (1, 2, 3), max(1, args.pairs),
                                     pps=1024 if method == "ccvt" else None, env=env)
        pairs = 3 * max(1, args.pairs)
        body += (
            "\n### Side by side with the reference implementations\n\n"
            f"Reference commands given to this run: {', '.join(f'`--reference-{m}`' for m, _ in refs)} "
            "(built by the user outside the project, not part of it). Same initial points (seeds 1, 2, 3, "
            f"`default_rng(seed).random((n, 2))`) on both sides; {pairs} interleaved pairs per row (one "
            "process each, alternating which runs first); CPU = user + system time of the whole process "
            "(from wait4: interpreter start, imports and file input/output included; the project side is "
            "`bench/points.py --child`, the optimiser alone with its defaults), median over the pairs; "
            "ratio = median of the per-pair ratios (range in brackets); memory = median peak resident "
            "set (a Python process with numpy and scipy starts at about 70 MiB); iterations per seed "
            "1, 2, 3; δX, δ̄X: range over the seeds, both measured by core.points.measures. Optimiser "
            "alone: CPU of the optimiser call inside the project's process (`time.process_time`; "
            "start-up, imports, numba's import and kernel load (done by a tiny run of the same method "
            "first) and file input/output left out), median, and its per-pair ratio to the reference's "
            "whole process (whose start-up is about a millisecond).\n\n"
            "| case | side | CPU (median) | project / reference | optimiser alone / reference | peak RSS "
            "| iterations | δX | δ̄X |\n"
            "|---|---|---|---|---|---|---|---|---|\n" + "\n".join(side) + "\n")
        if args.reference_fpo and args.iteration_seeds:
            seeds = tuple(range(1, args.iteration_seeds + 1))
            its = []
            for n in ((1024,) if quick else (1024, 4096)):
                its += iteration_rows(args.reference_fpo, n, seeds, env)
            body += (
                "\nFPO iterations to the target δX 0.925 over more seeds (one process per side and "
                "seed, same initial points; the counts scatter widely with the seed, so three seeds "
                "cannot rank the two): median (mean, range).\n\n"
                "| case | reference | this project | reference per seed | this project per seed |\n"
                "|---|---|---|---|---|\n" + "\n".join(its) + "\n")
    body += (
        "\n### CLI start-up\n\nCPU time (user + system) of the whole `python -m core ...` process, median "
        "of 5 (range):\n\n| request | CPU |\n|---|---|\n" + "\n".join(startup_rows(env)) + "\n\n"
        "Reference figures quoted elsewhere (docs/reference-figures.md, C++/PSA, another day): FPO 1024: "
        "δX 0.925, δ̄X 0.933, ψ6 PSA 0.414, 0.26 s (62 it.); FPO 4096: 0.925 / 0.932 / 0.420, 2.5 s (131 "
        "it.); CCVT 1024 (1024 samples per site): 0.710 / 0.856 / 0.404, 4.7 s. They are not divided "
        "into this run's times: ratios come only from the side-by-side table, when a reference is given."
    )
    cmd = ".venv/bin/python bench/points.py" + (" --quick" if quick else "")
    for m, _ in refs:
        cmd += f" --reference-{m} '...'"
    if args.pairs != 1:
        cmd += f" --pairs {args.pairs}"
    if not args.no_write:
        write_section("points", "Point sets: FPO, CCVT, baselines (issues #5, #18)", cmd, body)
    print(body)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        _child(sys.argv[2:])
    else:
        main()
