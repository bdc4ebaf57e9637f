# SPDX-License-Identifier: GPL-3.0-or-later
"""Texture tile-set builds for the add-on (internal; scripts use ``addon.api.build_tileset``).

* :func:`build_tileset` -- examples (paths, arrays or ``bpy`` images) and channel maps checked,
  read, built by ``core.texture.build`` and written atomically to a folder;
* :func:`inputs_digest`, :func:`default_tileset_dir` -- the default folder of a build, named by one
  function for the UI and the API (a hash of every input, channel maps included).
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path
from typing import Any, Callable

import bpy
import numpy as np

from ..core.errors import CornerTilesError
from .images import image_source, is_image

ProgressFn = Callable[[str, float], None]
CancelFn = Callable[[], bool]


def _slug(text: str) -> str:
    return (re.sub(r"[^A-Za-z0-9]+", "_", str(text)).strip("_") or "tileset")[:40]


def inputs_digest(parts) -> str:
    """Short hash of what goes into a build: ``parts`` = ``[(role, source), ...]`` with the examples
    first, then each channel (by name) for every example; a source is a file (its bytes), a pixel
    array (shape and bytes) or a text such as ``skimage:gravel``. One folder per distinct input: a
    rebuilt example, or the same example with another normal map, never lands in an old tile set."""
    h = hashlib.sha256()
    for role, src in parts:
        h.update(str(role).encode())
        if isinstance(src, Path):
            with open(src, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
        elif isinstance(src, np.ndarray):
            h.update(str(src.shape).encode())
            h.update(np.ascontiguousarray(src).tobytes())
        else:
            h.update(str(src).encode())
    return h.hexdigest()[:10]


def default_tileset_dir(name: str, colors: int, tile_size, gutter: int, seed: int, digest: str,
                        context=None) -> Path:
    """``<cache>/tilesets/<name>_c<C>_t<T>_g<G>_s<seed>_<digest>`` (cache: the preferences' folder;
    ``digest``: :func:`inputs_digest`). The UI and the API name their folders with this one function."""
    from . import preferences
    root = Path(preferences.cache_dir(context, create=True)) / "tilesets"
    return root / f"{_slug(name)}_c{colors}_t{tile_size}_g{gutter}_s{seed}_{digest}"


def build_tileset(examples: Any, out_dir: str | os.PathLike | None = None, *, colors: int | None = None,
                  tile_size: int | None = None, gutter: int = 4, seed: int = 0,
                  channels: dict[str, Any] | None = None, progress: ProgressFn | None = None,
                  cancel: CancelFn | None = None) -> Path:
    """Build a texture tile set and write it to a folder; returns the folder.

    ``examples``: one or a list of example textures -- file paths (PNG, JPEG, TIFF; 8/16 bit),
    ``skimage:gravel|grass|brick``, ``bpy.types.Image`` (packed, generated or edited images are
    read from their pixels, 16-bit/float kept as 16 bit) or uint8/uint16 arrays (row 0 = top).
    ``channels``: extra maps cut with the same seams, ``{"normal": src, "roughness": src, ...}``;
    a source, or a list with one source per example. ``colors``: corner colors C (2..4; the set has
    C^4 tiles), None = ``core.texture.build.DEFAULT_COLORS`` (4). ``tile_size``: px, even, >= 16;
    None = automatic from the example size (``core.texture.build.default_tile_size``: the largest
    multiple of 16 up to 128 px whose tile + overlap fits three times into the smallest example side,
    e.g. 128 px for a 512 px example, 32 px for a 128 px one). ``out_dir``: default a new folder under the
    add-on preferences' cache folder (``tilesets/<example>_c<C>_t<T>_g<G>_s<seed>_<hash>``).
    ``progress(stage, fraction)``: stages read, corners, edges, tiles, atlas, write.
    ``cancel()``: polled at every progress step; when it returns True the build stops with
    ``CornerTilesError("... cancelled")`` and nothing is written. Exceptions raised by ``progress``
    propagate the same way. Blender images must be passed from the main thread (paths and arrays
    may be built from any thread).
    """
    from ..core.texture import build as tbuild
    from ..core.texture.tileset_io import write_tileset
    from .limits import check_colors, check_gutter, check_seed, check_tile_size
    from .messages import os_error

    # the numbers first, with the ranges of the panel's fields (addon.limits): nothing is read yet
    colors, tile_size = check_colors(colors), check_tile_size(tile_size)
    gutter, seed = check_gutter(gutter), check_seed(seed, "the tile set seed")
    if out_dir is not None and not isinstance(out_dir, (str, os.PathLike)):
        raise CornerTilesError(f"out_dir must be a folder path, not {type(out_dir).__name__}")
    for fn_name, fn in (("progress", progress), ("cancel", cancel)):
        if fn is not None and not callable(fn):
            raise CornerTilesError(f"{fn_name} must be a function, not {type(fn).__name__}")
    if isinstance(examples, (str, os.PathLike, np.ndarray)) or is_image(examples):
        examples = [examples]
    exs = list(examples)
    if not exs:
        raise CornerTilesError("at least one example image is needed")
    per_example: list[dict] = [{} for _ in exs]
    for name, src in (channels or {}).items():
        if isinstance(src, (list, tuple)):
            if len(src) != len(exs):
                raise CornerTilesError(f"channel {name!r}: {len(src)} images given for {len(exs)} examples; "
                                       "give one per example")
            srcs = list(src)
        elif len(exs) == 1:
            srcs = [src]
        else:
            raise CornerTilesError(f"channel {name!r}: with {len(exs)} examples give a list of one image per example")
        for d, s in zip(per_example, srcs):
            d[name] = s
    loaded, names, parts, channel_parts = [], [], [], {}
    for k, (ex, chans) in enumerate(zip(exs, per_example)):
        src, nm = image_source(ex, f"example {k + 1}")
        ch = {n: image_source(s, f"{nm} {n}")[0] for n, s in chans.items()}
        names.append(nm)
        parts.append(("example", src))
        for n, c in ch.items():
            channel_parts.setdefault(n, []).append(c)
        try:
            loaded.append(tbuild.load_example(src, ch, name=nm) if not isinstance(src, Path)
                          else tbuild.load_example(src, ch))
        except CornerTilesError:
            raise
        except OSError as exc:
            raise os_error(exc, "read", exc.filename or src) from None

    def step(stage: str, fraction: float) -> None:
        if cancel is not None and cancel():
            raise CornerTilesError("the tile set build was cancelled")
        if progress is not None:
            progress(stage, fraction)

    ts = tbuild.build_tileset(loaded, colors, tile_size, gutter=gutter, seed=seed, progress=step)
    step("write", 0.0)
    if out_dir is None:
        digest = inputs_digest(parts + [(n, c) for n in sorted(channel_parts) for c in channel_parts[n]])
        try:
            out = default_tileset_dir(names[0], int(ts.meta["colors"]), int(ts.meta["tile_size"]), int(gutter),
                                      int(seed), digest)
        except CornerTilesError:
            raise
        except OSError as exc:  # the cache folder cannot be made
            raise os_error(exc, "make the cache folder", exc.filename or "for tile sets") from None
    else:
        out = Path(bpy.path.abspath(str(out_dir))) if str(out_dir).startswith("//") else Path(out_dir)
    try:
        write_tileset(ts, out)  # atomic: on failure nothing is left under out (or an old set stays)
    except CornerTilesError:  # core's own message (core.errors.OutputError is also an OSError)
        raise
    except OSError as exc:  # read-only or missing folder, disk full, a path through a file...
        raise os_error(exc, "write the tile set to", out) from None
    if progress is not None:
        progress("write", 1.0)
    return out.resolve()
