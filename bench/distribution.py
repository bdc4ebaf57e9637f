# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene-distribution benchmark: ``python -m core scatter`` throughput and peak memory.

Run: .venv/bin/python bench/distribution.py [--no-1e8]   (writes the "distribution" section of docs/benchmarks.md)
     .venv/bin/python bench/distribution.py --only dask [--dask-n 1e7] [--reps 3]   (the "distribution-dask" section)

Every case runs the real CLI in a fresh process (``python -c`` wrapper calling ``core.cli.main``)
and reports its wall time around ``main`` (startup imports excluded; measured separately), the
instances written, and the process's peak resident memory (``VmHWM`` of /proc/self/status: unlike
``ru_maxrss``, it does not carry over the size of the parent at fork). The output goes to a
temporary folder and is deleted after each case.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench._report import write_section  # noqa: E402

WRAPPER = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from core.cli import main
import core.distribution.engine, core.points.region, core.points.tiled, core.distribution.cli, scipy.spatial  # noqa
t1 = time.perf_counter()
r1 = resource.getrusage(resource.RUSAGE_SELF)
rc = main(sys.argv[1:])
t2 = time.perf_counter()
r2 = resource.getrusage(resource.RUSAGE_SELF)
from core.distribution.cluster import peak_rss_mb  # VmHWM: ru_maxrss would include the parent's size at fork
print(json.dumps({"rc": rc, "import_s": t1 - t0, "run_s": t2 - t1,
                  "cpu_s": (r2.ru_utime - r1.ru_utime) + (r2.ru_stime - r1.ru_stime),
                  "maxrss_mb": peak_rss_mb()}))
"""

LAYERS3 = ["trees:6:1", "bushes:2:2", "grass:0.3:3"]


def side_for(n: float, spacings) -> float:
    """Square side holding about n points at full density over the given layer spacings."""
    from core.points.hexagonal import expected_points

    per_area = sum(expected_points(1.0, s) for s in spacings)
    return math.sqrt(n / per_area)


def run_case(args: list[str], out: Path) -> dict:
    cmd = [sys.executable, "-c", WRAPPER, "scatter", *args, "--out", str(out), "--quiet", "--force"]
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"bench case failed: {' '.join(args)}\n{r.stderr}")
    res = json.loads(r.stdout.strip().splitlines()[-1])
    res["wall_s"] = wall
    res["bytes"] = out.stat().st_size if out.exists() else 0
    res["count"] = _count(out)
    if out.exists():
        out.unlink()
    return res


def _count(out: Path) -> int:
    if not out.exists():
        return 0
    if out.suffix == ".npy":
        import numpy as np
        return int(np.load(out, mmap_mode="r").shape[0])
    if out.suffix == ".json":  # the file ends with '"count": N }'
        with open(out, "rb") as fh:
            fh.seek(max(0, out.stat().st_size - 200))
            tail = fh.read().decode()
        return int(tail.rsplit('"count":', 1)[1].split()[0].rstrip(","))
    with open(out, "rb") as fh:
        n = sum(chunk.count(b"\n") for chunk in iter(lambda: fh.read(1 << 24), b""))
    return n - 1


def run_parallel(args: list[str], tmp: Path, parts: int) -> dict:
    """The same region as ``parts`` shards in parallel processes (--tile-of K N)."""
    outs = [tmp / f"part{k}.npy" for k in range(parts)]
    t = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", WRAPPER, "scatter", *args, "--tile-of", str(k), str(parts),
                               "--out", str(outs[k]), "--quiet", "--force"], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for k in range(parts)]
    results = []
    for p in procs:
        o, e = p.communicate()
        if p.returncode != 0:
            raise SystemExit(f"parallel case failed:\n{e}")
        results.append(json.loads(o.strip().splitlines()[-1]))
    wall = time.perf_counter() - t
    count = sum(_count(o) for o in outs)
    for o in outs:
        o.unlink()
    return {"wall_s": wall, "count": count, "maxrss_mb": max(r["maxrss_mb"] for r in results),
            "run_s": max(r["run_s"] for r in results)}


def _sha256(paths) -> str:
    import hashlib

    import numpy as np
    h = hashlib.sha256()
    for p in paths:
        a = np.load(p, mmap_mode="r")
        h.update(memoryview(np.ascontiguousarray(a)).cast("B"))
    return h.hexdigest()


def _run_cli(argv: list[str], env: dict | None = None) -> dict:
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", WRAPPER, *argv], cwd=ROOT, capture_output=True, text=True,
                       env=env)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"bench case failed: {' '.join(argv)}\n{r.stderr}")
    res = json.loads(r.stdout.strip().splitlines()[-1])
    res["wall_s"] = wall
    return res


def _median(v):
    v = sorted(v)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def bench_dask(n: float, reps: int) -> None:
    """Plain single process vs --dask local:1 and local:2 on the same region and grid (3 layers), and
    the single process with Dask's MALLOC_TRIM_THRESHOLD_=65536 (what workers get without the fix).
    Configurations interleaved, ``reps`` rounds, medians."""
    s = side_for(n, [6, 2, 0.3])
    column = 256.0
    args = (["scatter", "--region", "0", "0", f"{s:.6f}", f"{s:.6f}"] + sum((["--layer", la] for la in LAYERS3), [])
            + ["--column", str(column), "--quiet", "--force"])
    env_trim = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")
    env_plain = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    configs = ["single", "single_trim", "dask1", "dask2"]
    runs: dict[str, list[dict]] = {c: [] for c in configs}
    load0 = os.getloadavg()[0]
    digests = {}
    with tempfile.TemporaryDirectory(prefix="ct_bench_dask_") as td:
        tmp = Path(td)
        for rep in range(reps):
            for c in configs:
                if c.startswith("single"):
                    out = tmp / f"{c}.npy"
                    res = _run_cli(args + ["--out", str(out)], env_trim if c == "single_trim" else env_plain)
                    res["count"] = _count(out)
                    res["workers"] = {"(the process)": {"maxrss_mb": res["maxrss_mb"], "cpu_s": res["cpu_s"]}}
                    res["task_cpu_s"] = res["cpu_s"]
                    if rep == 0:
                        digests[c] = _sha256([out])
                    out.unlink()
                    out.with_name(out.name + ".json").unlink()
                else:
                    out = tmp / c
                    res = _run_cli(args + ["--dask", f"local:{c[-1]}", "--out", str(out)], env_plain)
                    doc = json.loads((out / "manifest.json").read_text())
                    res["count"] = doc["count"]
                    res["parts"] = len(doc["parts"])
                    res["workers"] = doc["run"]["workers"]
                    res["task_cpu_s"] = doc["run"]["cpu_s"]
                    res["startup_s"] = doc["run"]["total_wall_s"] - doc["run"]["wall_s"]
                    if rep == 0:
                        digests[c] = _sha256([out / p["file"] for p in doc["parts"]])
                    import shutil
                    shutil.rmtree(out)
                runs[c].append(res)
                rss = max(w["maxrss_mb"] for w in res["workers"].values())
                print(f"round {rep} {c:12s} wall {res['run_s']:6.2f} s  task CPU {res['task_cpu_s']:6.2f} s  "
                      f"peak {rss:4.0f} MB  {res['count']:,} instances", flush=True)
    load1 = os.getloadavg()[0]
    same = len(set(digests.values())) == 1
    count = runs["single"][0]["count"]
    labels = {"single": "plain single process", "single_trim": "single process, MALLOC_TRIM_THRESHOLD_=65536",
              "dask1": "--dask local:1", "dask2": "--dask local:2"}
    base = _median([r["run_s"] for r in runs["single"]])
    base_cpu = _median([r["task_cpu_s"] for r in runs["single"]])
    lines = [
        f"Region {s:.0f} x {s:.0f} (3 layers 6 / 2 / 0.3 with avoidance, `--column {column:g}`, default band "
        f"for that width), {count:,} instances, npy. Each configuration runs the real CLI in a fresh process; "
        f"the four are interleaved, {reps} rounds, medians. *wall* is the time inside `core.cli.main` "
        "(for Dask including starting the local cluster: *startup*); *task CPU* is the CPU time of the "
        "computing processes (the tasks' `process_time` for Dask, the whole process otherwise); *peak RSS* "
        "is per worker process (VmHWM). Load average (1 min) at start / end: "
        f"{load0:.1f} / {load1:.1f} on {os.cpu_count()} cores (shared machine: wall times wander).",
        "",
        "| configuration | parts | wall (s) | wall vs plain | startup (s) | task CPU (s) | CPU vs plain "
        "| busiest worker CPU (s) | instances/s of CPU | peak RSS per worker (MB) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in configs:
        rs = runs[c]
        wall = _median([r["run_s"] for r in rs])
        cpu = _median([r["task_cpu_s"] for r in rs])
        rss = max(w["maxrss_mb"] for r in rs for w in r["workers"].values())
        startup = _median([r.get("startup_s", 0.0) for r in rs])
        busiest = _median([max(w["cpu_s"] for w in r["workers"].values()) for r in rs])
        lines.append(f"| {labels[c]} | {rs[0].get('parts', 1)} | {wall:.2f} | {wall / base:.2f}x | "
                     f"{startup:.2f} | {cpu:.2f} | {cpu / base_cpu:.2f}x | {busiest:.2f} | {count / cpu:,.0f} | "
                     f"{rss:.0f} |")
    lines += [
        "",
        "*busiest worker CPU* is the CPU time of the worker that computed most: the wall time the tasks "
        "would take on free cores (the parts split the work evenly between the workers). When the load "
        "average is above the core count, the workers wait for CPU and the Dask wall times say more about "
        "the other work on the machine than about Dask.",
        "",
        "Outputs identical: " + ("yes -- the concatenated parts of both Dask runs have the sha256 of the single "
                                 "process's rows." if same else f"NO: {digests}"),
        "",
        "The MALLOC_TRIM_THRESHOLD_ row is the single process with the variable that Dask's nanny gives its "
        "workers by default: that is the slowdown a worker would see without `tune_malloc` (the Dask rows "
        "start their local cluster without the variable, and every task resets glibc's thresholds anyway).",
    ]
    write_section("distribution-dask", "Scene distribution on Dask (scatter --dask)",
                  f"python bench/distribution.py --only dask --dask-n {n:g} --reps {reps}", "\n".join(lines))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-1e8", action="store_true", help="skip the 10^8 case")
    ap.add_argument("--only", choices=("dask",), help="run only the Dask comparison")
    ap.add_argument("--dask-n", type=float, default=1e7, help="instances of the Dask comparison")
    ap.add_argument("--reps", type=int, default=3, help="rounds of the Dask comparison")
    opts = ap.parse_args()
    if opts.only == "dask":
        bench_dask(opts.dask_n, opts.reps)
        return 0
    rows = []
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="ct_bench_dist_") as td:
        tmp = Path(td)
        base = run_case(["--region", "0", "0", "1", "1", "--spacing", "1"], tmp / "b.npy")
        cases = [("1 layer (spacing 1)", 1e6, "npy"), ("1 layer (spacing 1)", 1e6, "csv"),
                 ("1 layer (spacing 1)", 1e6, "json"), ("1 layer (spacing 1)", 1e7, "npy"),
                 ("3 layers (6 / 2 / 0.3, avoidance)", 1e6, "npy"), ("3 layers (6 / 2 / 0.3, avoidance)", 1e7, "npy")]
        if not opts.no_1e8:
            cases.append(("1 layer (spacing 1)", 1e8, "npy"))
        for label, n, fmt in cases:
            if label.startswith("3"):
                s = side_for(n, [6, 2, 0.3])
                args = ["--region", "0", "0", f"{s:.6f}", f"{s:.6f}"] + sum((["--layer", la] for la in LAYERS3), [])
            else:
                s = side_for(n, [1.0])
                args = ["--region", "0", "0", f"{s:.6f}", f"{s:.6f}", "--spacing", "1"]
            r = run_case(args, tmp / f"out.{fmt}")
            r.update(label=label, n=n, fmt=fmt)
            rows.append(r)
            print(f"{label:36s} {n:8.0e} {fmt:4s} {r['count']:>11,} in {r['run_s']:7.2f} s "
                  f"= {r['count'] / r['run_s']:>10,.0f}/s, peak {r['maxrss_mb']:.0f} MB", flush=True)
        s = side_for(1e7, [1.0])
        par = run_parallel(["--region", "0", "0", f"{s:.6f}", f"{s:.6f}", "--spacing", "1"], tmp, os.cpu_count() or 2)
        print(f"parallel --tile-of x{os.cpu_count()}: {par}")
    load1 = os.getloadavg()[0]

    one_run = next(r for r in rows if r["n"] == 1e7 and r["fmt"] == "npy" and r["label"].startswith("1"))
    lines = [
        "`python -m core scatter` run in a fresh process per case; time around `core.cli.main` (imports "
        f"excluded: {base['import_s']:.2f} s), peak RSS of the whole process (Python + numpy/scipy alone: "
        f"{base['maxrss_mb']:.0f} MB). Output written to a temporary file, then deleted. Load average "
        f"(1 min) at start / end: {load0:.1f} / {load1:.1f} on {os.cpu_count()} cores -- other work shared "
        "the machine when it is above the core count, so treat the rates as lower bounds.",
        "",
        "| layers | target | format | instances | time (s) | instances/s | peak RSS (MB) | file (MB) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['label']} | {r['n']:.0e} | {r['fmt']} | {r['count']:,} | {r['run_s']:.2f} | "
                     f"{r['count'] / r['run_s']:,.0f} | {r['maxrss_mb']:.0f} | {r['bytes'] / 2**20:,.0f} |")
    lines += [
        "",
        f"Sharded: the 1e7 single-layer region as {os.cpu_count()} parallel `--tile-of K {os.cpu_count()}` "
        f"processes: {par['count']:,} instances in {par['wall_s']:.2f} s wall (incl. startup; slowest shard "
        f"{par['run_s']:.2f} s in `main`), peak {par['maxrss_mb']:.0f} MB per process. "
        + (f"Here that is no faster than one process ({one_run['run_s']:.2f} s in `main`): the shards "
           "compete for the same 2 cores, memory bandwidth and disk with each other and with other work; "
           "sharding pays off with processes on separate machines or cores that are free."
           if par["wall_s"] >= one_run["wall_s"] else
           f"One process took {one_run['wall_s']:.2f} s wall."),
        "",
        "Each case is a cold process: the small cases carry a one-time warm-up inside `main` (first "
        "allocations, lazily imported modules; about 0.7 s when measured by running a 1e6 case twice in "
        "one process: 1.57 s, then 0.83 s), which is why 1e6 shows a lower rate than 1e7 and 1e8.",
        "",
        "Memory stays bounded: one band (about 500k instances at full density, plus the margins of the "
        "larger layers) is computed and written at a time, so peak RSS does not grow with the region.",
    ]
    if opts.no_1e8:
        one = next(r for r in rows if r["n"] == 1e7 and r["fmt"] == "npy" and r["label"].startswith("1"))
        lines.append(f"\n1e8 not run (--no-1e8). Extrapolated, not measured: about "
                     f"{1e8 / (one['count'] / one['run_s']):.0f} s at the 1e7 rate.")
    write_section("distribution", "Scene distribution (scatter CLI)", "python bench/distribution.py",
                  "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
