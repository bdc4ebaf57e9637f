# SPDX-License-Identifier: GPL-3.0-or-later
"""``scatter ... --dask local:N | tcp://HOST:PORT --out DIR/``: one task per part on a Dask cluster.

The driver (this process) makes the grid of the *whole* region (:func:`core.distribution.parts.grid_for`),
cuts it into parts (:func:`~core.distribution.parts.part_of`, plan order), sends the
:class:`~core.distribution.engine.Distribution` once to every worker (``Client.scatter(broadcast=True)``)
and submits one task per part. Each task computes its cells and streams them with the public part
writer (:func:`core.distribution.writers.open_writer`) to ``part-KKKKK.<fmt>`` inside a temporary
folder next to ``DIR``; when every part is done the driver writes ``manifest.json`` and renames the
folder to ``DIR`` (:class:`core.atomic.AtomicDir`: an error or Ctrl-C leaves no ``DIR``, and an
earlier ``DIR`` stays as it was). The parts concatenated in manifest order are the single-process
output of the same grid: byte for byte for npy (the data after each header), row for row for
Parquet and csv.

Workers must see the same folder as the driver (a local cluster does; a remote one needs a shared
file system mounted at the same path) and import the same ``core`` (the checkout on
``PYTHONPATH`` or the package installed, with the same dask/distributed versions).

**Worker environment.** Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``
(``distributed.nanny.pre-spawn-environ``). Any value of that variable turns off glibc's dynamic
mmap threshold, so every numpy array above 128 KiB is mapped and unmapped again at each
allocation: this code then runs 2-4x slower (docs/benchmarks.md). A local cluster is started with
the variable removed (config ``distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_: null``),
and every task first calls :func:`tune_malloc`, which on glibc sets the thresholds back to the
values the dynamic default reaches (``M_MMAP_THRESHOLD`` 32 MiB, ``M_TRIM_THRESHOLD`` 64 MiB), so
workers of a remote cluster started with Dask's defaults run at full speed too (to start such
workers without the variable, see docs/distribution.md).
"""

from __future__ import annotations

import json
import os
import re
import sys
import time
from pathlib import Path

from ..errors import CornerTilesError

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "corner-tiles-scatter-manifest"
MANIFEST_VERSION = 2  # 2: parts with the columns z, qw, qx, qy, qz (issue #16)
DASK_PINS = "dask==2025.12.0 distributed==2025.12.0"
MAX_LOCAL_WORKERS = 256
WAIT_FOR_WORKERS_S = 60
#: mallopt parameters (glibc malloc.h) and the values set in a worker (the dynamic default's ceiling).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 64 << 20
_TCP = re.compile(r"^(tcp|tls)://[^\s/:]+(:\d{1,5})?/?$")


def check_address(address: str) -> tuple[str, object]:
    """``local:N`` -> ("local", N); ``tcp://HOST:PORT`` (or tls://) -> ("remote", address)."""
    a = str(address).strip()
    if a.startswith("local:"):
        try:
            n = int(a[6:])
        except ValueError:
            n = 0
        if not 1 <= n <= MAX_LOCAL_WORKERS:
            raise CornerTilesError(f"--dask {address}: local:N needs a number of workers N from 1 to "
                                   f"{MAX_LOCAL_WORKERS}")
        return "local", n
    if _TCP.match(a):
        return "remote", a
    raise CornerTilesError(f"--dask {address!r}: give local:N (N worker processes here) or tcp://HOST:PORT "
                           "(a running Dask scheduler)")


def check_replaceable(target) -> None:
    """An existing ``--out`` folder is replaced as a whole, so it must be empty or an earlier
    ``--dask`` output (its ``manifest.json`` says so): never a folder of other files."""
    p = target.path
    if p is None or not p.is_dir():
        return
    try:
        names = [e.name for e in os.scandir(p)]
    except OSError:
        return  # check_output's probe names the problem
    if not names:
        return
    try:
        fmt = json.loads((p / MANIFEST).read_text()).get("format")
    except (OSError, ValueError, AttributeError):
        fmt = None
    if fmt != MANIFEST_FORMAT:
        raise CornerTilesError(f"--out {target.given}: the folder exists and holds files that are not a scatter "
                               f"--dask output (no {MANIFEST}); --dask replaces the whole folder, so give a new "
                               "or empty folder")


def require_dask():
    """``(dask, distributed)``, or one line naming the packages to install."""
    try:
        import dask
        import distributed
    except ImportError:
        raise CornerTilesError(f"--dask needs the packages dask and distributed: pip install {DASK_PINS} "
                               "(or pip install -r requirements-extras.txt)") from None
    return dask, distributed


def tune_malloc() -> str | None:
    """Undo what ``MALLOC_TRIM_THRESHOLD_`` does to glibc's malloc in this process (module docstring).
    Returns the variable's value (None: not set, nothing done)."""
    value = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    if value is None or not sys.platform.startswith("linux"):
        return value
    try:
        import ctypes
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)
        libc.mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    except (OSError, AttributeError):  # not glibc
        pass
    return value


def job_of(dist, tiles=None, method: str = "fpo", density=None, density_rect=None) -> dict:
    """What a worker needs to make ``dist`` again, as plain data (no class of ours is pickled, so the
    tasks run whatever name the driver imported this package under): layers, mode, scale range, the
    point set (a path or a bundled method), the density image array and its extent."""
    import uuid

    t = dist.terrain
    terrain = None if t is None else {"image": t._raw, "extent": tuple(t.extent), "height_range": tuple(t.height_range),
                                      "registration": t.registration}
    return {"token": uuid.uuid4().hex,
            "layers": [(la.name, la.spacing, int(la.seed), la.radius, la.slope, la.altitude, la.align)
                       for la in dist.layers], "terrain": terrain, "align": dist.align,
            "mode": dist.mode, "scale_range": tuple(dist.scale_range), "tiles": None if tiles is None else str(tiles),
            "method": method, "density": density, "density_rect": None if density_rect is None else tuple(density_rect),
            "world": dist.world}


_DISTRIBUTIONS: dict[str, object] = {}


def _distribution(job: dict):
    """The Distribution of ``job`` (made once per worker process and job)."""
    d = _DISTRIBUTIONS.get(job["token"])
    if d is None:
        from ..points.region import resolve_pointtiles
        from .engine import Distribution, Layer
        pt = resolve_pointtiles(job["tiles"], None) if job["tiles"] else resolve_pointtiles(None, None, job["method"])
        terrain = None
        if job.get("terrain") is not None:
            from ..terrain import Terrain
            tj = job["terrain"]
            terrain = Terrain(tj["image"], tj["extent"], tj["height_range"], registration=tj["registration"])
        d = Distribution([Layer(*la) for la in job["layers"]], mode=job["mode"], pointtiles=pt,
                         density=job["density"], density_rect=job["density_rect"], scale_range=job["scale_range"],
                         terrain=terrain, align=job.get("align", 0.0), world=job.get("world"))
        _DISTRIBUTIONS.clear()
        _DISTRIBUTIONS[job["token"]] = d
    return d


def compute_part(job: dict, part: dict, path: str, fmt: str, density_info=None) -> dict:
    """A Dask task: write part ``part`` (:meth:`Part.to_dict`) of the distribution of ``job``
    (:func:`job_of`) to ``path``; returns its count and what it cost (wall and CPU seconds, peak
    memory of the worker process). Arguments and result are plain data."""
    from .parts import Part
    from .writers import describe, open_writer, write_cells

    malloc_env = tune_malloc()
    t0, c0 = time.perf_counter(), time.process_time()
    dist = _distribution(job)
    p = Part.from_dict(part)
    with open_writer(path, describe(dist, p.grid, p, density=density_info, terrain=job.get("terrain_info")),
                     fmt, prototypes=job.get("prototypes")) as w:
        write_cells(dist, p.cells(), w)
    return {"index": p.index, "count": w.count, "bytes": os.path.getsize(path),
            "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
            "maxrss_mb": peak_rss_mb(),
            "worker": f"{os.uname().nodename}:{os.getpid()}", "malloc_trim_threshold": malloc_env}


# Tasks are pickled by reference to compute_part under a module name the workers can import. A
# checkout on the workers' PYTHONPATH imports this file as core.distribution.cluster, also when the
# driver imported it under another name (the tests and Blender import it as corner_tiles.core, the
# same modules); the installed package (pip install ., which leaves its dist-info) has only
# corner_tiles.core, so its own name stays.
_CANONICAL = "core.distribution.cluster"


def _importable_name() -> str:
    if __name__ == _CANONICAL or not __name__.endswith("." + _CANONICAL):
        return __name__
    from importlib import metadata

    try:
        installed = metadata.distribution("corner-tiles").locate_file("corner_tiles/core/distribution/cluster.py")
        if os.path.exists(installed) and os.path.samefile(installed, __file__):
            return __name__
    except (metadata.PackageNotFoundError, OSError, TypeError):
        pass
    return _CANONICAL


compute_part.__module__ = _importable_name()


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB: ``VmHWM`` from /proc/self/status where there is
    one (``ru_maxrss`` also counts the size of the parent when this process was forked, e.g. the
    Dask nanny's), else ``ru_maxrss``."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 2 ** 20 if sys.platform == "darwin" else r / 1024


def part_name(k: int, n: int, fmt: str) -> str:
    return f"part-{k:0{max(5, len(str(n - 1)))}d}.{fmt}"


def _connect(kind: str, value, dask, quiet: bool):
    import logging

    from distributed import Client, LocalCluster

    if kind == "local":
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
            saved = os.environ.pop("MALLOC_TRIM_THRESHOLD_", None)  # the workers inherit our environment
            try:
                cluster = LocalCluster(n_workers=value, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
            finally:
                if saved is not None:
                    os.environ["MALLOC_TRIM_THRESHOLD_"] = saved
        return cluster, Client(cluster)
    try:
        client = Client(value, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise CornerTilesError(f"--dask {value}: cannot reach the Dask scheduler ({exc.__class__.__name__}: "
                               f"{str(exc).splitlines()[0] if str(exc) else 'no answer'})") from None
    try:
        client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS_S)
    except (OSError, TimeoutError):
        client.close()
        raise CornerTilesError(f"--dask {value}: the scheduler has had no worker for {WAIT_FOR_WORKERS_S} s") from None
    return None, client


def run_dask(args, dist, grid, target, fmt: str, density_info=None, job=None, terrain_info=None) -> int:
    """``scatter --dask``: module docstring. ``target``: the checked output folder."""
    from ..atomic import AtomicDir, write_text
    from .progress import Progress, note_empty
    from .parts import part_of
    from .writers import describe

    dask, _ = require_dask()
    if job is not None:
        job = dict(job, terrain_info=terrain_info)
    kind, value = check_address(args.dask)
    t_start = time.perf_counter()
    cluster, client = _connect(kind, value, dask, args.quiet)
    try:
        threads = sum(client.nthreads().values())
        if threads < 1:
            raise CornerTilesError(f"--dask {args.dask}: the cluster has no workers")
        if args.parts is not None:
            from .. import validate
            n = validate.whole(args.parts, "--parts", 1, validate.MAX_PARTS)
        else:
            n = max(1, min(grid.slots, 4 * threads))
        parts = [part_of(grid, k, n) for k in range(n)]
        if grid.slots < n:
            note_empty(f"--dask --parts {n}", grid, n, None)
        est = dist.expected_count(*grid.region)
        progress = Progress(int(est), enabled=not args.quiet)
        t_submit = time.perf_counter()
        with AtomicDir(target, no_clobber=args.no_clobber) as tmp:
            job_future = client.scatter(job, broadcast=True)
            futures = [client.submit(compute_part, job_future, p.to_dict(), str(tmp / part_name(p.index, n, fmt)),
                                     fmt, density_info, pure=False, key=f"corner-tiles-part-{p.index}-{os.getpid()}")
                       for p in parts]
            from distributed import as_completed
            results: dict[int, dict] = {}
            done_area = 0.0
            try:
                for fut in as_completed(futures):
                    try:
                        r = fut.result()
                    except RuntimeError as exc:
                        if "deserializ" not in str(exc):
                            raise
                        raise CornerTilesError(
                            f"--dask {args.dask}: the cluster cannot load the task; the scheduler and every worker "
                            "need this project importable as core (the checkout on PYTHONPATH, or installed) and "
                            f"the same dask and distributed ({DASK_PINS})") from None
                    results[r["index"]] = r
                    done_area += sum((c[2] - c[0]) * (c[3] - c[1]) for c in parts[r["index"]].cells())
                    progress.update(int(done_area * dist.density_per_area()), sum(x["count"] for x in results.values()))
            except BaseException:
                client.cancel(futures)
                raise
            wall = time.perf_counter() - t_submit
            stats = [results[k] for k in range(n)]
            manifest = _manifest(args, dist, grid, parts, stats, fmt, density_info, describe, threads, wall,
                                 time.perf_counter() - t_start, terrain_info)
            if fmt == "usd":  # one stage that references every part
                from .usd import write_parts_stage
                manifest["stage"] = write_parts_stage(tmp, manifest["parts"]).name
            write_text(tmp / MANIFEST, json.dumps(manifest, indent=1) + "\n", option=None)
        total = manifest["count"]
        progress.update(int(est), total, final=True)
        if not args.quiet:
            print(f"wrote {total:,} instances ({fmt}) in {n} parts with {threads} Dask worker thread(s) to "
                  f"{args.out} ({MANIFEST} lists them)", file=sys.stderr)
            slow = [s for s in stats if s["malloc_trim_threshold"] is not None]
            if slow:
                print(f"note: {len(slow)} part(s) ran on workers started with MALLOC_TRIM_THRESHOLD_="
                      f"{slow[0]['malloc_trim_threshold']}; the tasks reset glibc's thresholds themselves "
                      "(docs/distribution.md, worker environment)", file=sys.stderr)
        return 0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _manifest(args, dist, grid, parts, stats, fmt, density_info, describe, threads, wall, total_wall,
              terrain_info=None) -> dict:
    from .engine import layer_spec
    head = describe(dist, grid, None, density=density_info, terrain=terrain_info)
    equivalent = ["python", "-m", "core", "scatter", "--region", *(repr(v) for v in grid.region),
                  *sum((["--layer", layer_spec(la)] for la in dist.layers), []),
                  "--mode", dist.mode, "--scale-range", *(repr(v) for v in dist.scale_range),
                  "--band", repr(grid.band)] + (["--column", repr(grid.column)] if grid.column is not None else [])
    if args.tiles:
        equivalent += ["--tiles", str(args.tiles)]
    elif args.method != "fpo":
        equivalent += ["--method", args.method]
    if density_info:
        equivalent += ["--density", density_info["image"],
                       "--density-extent", *(repr(v) for v in density_info["extent"])]
    terrain = head.get("terrain")
    if terrain:
        equivalent += ["--terrain", terrain["image"], "--terrain-extent", *(repr(v) for v in terrain["extent"]),
                       "--terrain-height", *(repr(v) for v in terrain["height_range"]),
                       "--terrain-registration", terrain["registration"]]
    if dist.align:
        equivalent += ["--align", repr(dist.align)]
    if dist.world is not None:
        equivalent += ["--world", *(repr(v) for v in dist.world)]
    equivalent += ["--format", fmt]
    return dict(
        head, format=MANIFEST_FORMAT, version=MANIFEST_VERSION, part_format=fmt,
        count=sum(s["count"] for s in stats),
        parts=[{"index": p.index, "file": part_name(p.index, len(parts), fmt), "count": s["count"],
                "bytes": s["bytes"], "first": p.first, "stop": p.stop,
                "bounds": list(p.bounds) if p.bounds else None} for p, s in zip(parts, stats)],
        single_process=" ".join(equivalent) + " --out FILE  (same rows, same order)",
        run={"dask": args.dask, "threads": threads, "wall_s": round(wall, 3), "total_wall_s": round(total_wall, 3),
             "cpu_s": round(sum(s["cpu_s"] for s in stats), 3),
             "workers": _per_worker(stats)},
    )


def _per_worker(stats) -> dict:
    out: dict[str, dict] = {}
    for s in stats:
        w = out.setdefault(s["worker"], {"parts": 0, "count": 0, "cpu_s": 0.0, "maxrss_mb": 0.0,
                                         "malloc_trim_threshold": s["malloc_trim_threshold"]})
        w["parts"] += 1
        w["count"] += s["count"]
        w["cpu_s"] = round(w["cpu_s"] + s["cpu_s"], 3)
        w["maxrss_mb"] = max(w["maxrss_mb"], round(s["maxrss_mb"], 1))
    return out


def read_manifest(folder) -> dict:
    """The manifest of a ``--dask`` output folder (checked format)."""
    doc = json.loads((Path(folder) / MANIFEST).read_text())
    if doc.get("format") != MANIFEST_FORMAT:
        raise CornerTilesError(f"{folder}: not a scatter --dask output ({MANIFEST} format {doc.get('format')!r})")
    return doc


def concatenate_npy(folder):
    """All rows of an npy ``--dask`` output folder, in manifest order (one array; for tests and small worlds)."""
    import numpy as np

    from .engine import DTYPE
    doc = read_manifest(folder)
    arrays = [np.load(Path(folder) / p["file"]) for p in doc["parts"]]
    return np.concatenate(arrays) if arrays else np.empty(0, DTYPE)

