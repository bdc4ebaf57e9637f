# SPDX-License-Identifier: GPL-3.0-or-later
"""Build the Corner Tiles extension zips (one per platform) into ``dist/``.

    .venv/bin/python tools/build_extension.py                      # all four platforms
    .venv/bin/python tools/build_extension.py --platform linux-x64 # just one (what the tests use)

Steps:

1. Download the bundled wheels (scipy, scikit-image and their dependencies except numpy, which
   Blender ships) into ``wheels/`` with ``pip download --only-binary=:all: --no-deps``, for
   Python 3.11 and each platform. Wheels already in ``wheels/`` are not downloaded again.
2. Write the ``wheels = [...]`` list of ``blender_manifest.toml`` from the files (all-platform
   build), or check that it matches them (single-platform build).
3. Run Blender's extension CLI (``blender_ext.py``, shipped inside the bpy wheel and runnable with
   plain Python; the same code as ``blender --command extension``): ``validate``, then
   ``build --split-platforms --output-dir dist/``, then ``validate`` on every zip.

Errors (no network, CLI missing, manifest out of date) print one ``error:`` line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = "blender_manifest.toml"
PYTHON_VERSION = "3.11"  # Blender 4.2 .. 5.0 embed Python 3.11

# Blender platform -> the pip --platform tags used to pick wheels. pip expands a macOS tag to the
# older macOS versions, but not a manylinux tag to older glibc ones, so Linux lists them: Blender
# 4.2+ needs glibc 2.28, and scipy 1.15.3 is tagged manylinux_2_17 (manylinux2014).
PLATFORMS = {
    "linux-x64": ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_24_x86_64",
                  "manylinux_2_17_x86_64", "manylinux2014_x86_64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_12_0_arm64",),
    "macos-x64": ("macosx_11_0_x86_64",),
}

# Pinned to the versions in requirements.txt / the project .venv (tests check they agree).
# numpy is deliberately absent: Blender ships it and extensions must not replace it.
WHEEL_PINS = {
    "scipy": "1.15.3",  # the newest scipy that imports with numpy 1.24 (Blender 4.2 ships 1.24.3)
    "scikit-image": "0.26.0",
    # scikit-image 0.26 run-time dependencies besides numpy/scipy:
    "imageio": "2.38.2",
    "pillow": "13.0.0",
    "tifffile": "2026.3.3",
    "networkx": "3.6.1",
    "lazy-loader": "0.6",
    "packaging": "26.4",
}

_WHEELS_BLOCK = re.compile(r"^wheels\s*=\s*\[.*?\]\s*$", re.MULTILINE | re.DOTALL)


class BuildError(Exception):
    """A problem the person running the build can fix; the message says what and how."""


# ----------------------------------------------------------------------------- wheel names

def normalize_name(name: str) -> str:
    """Distribution name as it appears in wheel file names (PEP 427/503: ``scikit_image``)."""
    return re.sub(r"[-_.]+", "_", name).lower()


def wheel_fields(filename: str) -> tuple[str, str, str]:
    """(normalized name, version, platform tag) of a wheel file name."""
    parts = filename[: -len(".whl")].split("-")
    if len(parts) not in (5, 6):
        raise BuildError(f"{filename} is not a wheel file name (name-version-python-abi-platform.whl).")
    return normalize_name(parts[0]), parts[1], parts[-1]


def blender_platforms_of_tag(platform_tag: str) -> set[str] | None:
    """Blender platforms a wheel platform tag runs on; ``None`` for pure wheels (``any``)."""
    if platform_tag == "any":
        return None
    found = set()
    for tag in platform_tag.split("."):  # compressed tag sets: manylinux_2_27_x86_64.manylinux_2_28_x86_64
        system = ("linux" if tag.startswith(("manylinux", "musllinux", "linux")) else
                  "windows" if tag.startswith("win") else
                  "macos" if tag.startswith("macosx") else None)
        if system is None:
            continue
        if tag.endswith(("x86_64", "amd64")):
            found.add(f"{system}-x64")
        elif tag.endswith(("arm64", "aarch64")):
            found.add(f"{system}-arm64")
        elif tag.endswith("universal2"):
            found.update({"macos-x64", "macos-arm64"})
    return found


def wheels_for(files: list[str], platforms: list[str]) -> list[str]:
    """The pinned wheels among ``files`` that the given platforms need (pure wheels included)."""
    pins = {normalize_name(n): v for n, v in WHEEL_PINS.items()}
    chosen = []
    for f in files:
        name, version, tag = wheel_fields(f)
        if pins.get(name) != version:
            continue
        plats = blender_platforms_of_tag(tag)
        if plats is None or plats & set(platforms):
            chosen.append(f)
    return sorted(chosen)


def missing_pins(files: list[str], platform: str) -> list[str]:
    """``name==version`` of the pins that have no wheel for ``platform`` in ``files``."""
    have = set()
    for f in files:
        name, version, tag = wheel_fields(f)
        plats = blender_platforms_of_tag(tag)
        if plats is None or platform in plats:
            have.add((name, version))
    return [f"{n}=={v}" for n, v in WHEEL_PINS.items() if (normalize_name(n), v) not in have]


# ----------------------------------------------------------------------------- download

def download_wheels(wheel_dir: Path, platforms: list[str]) -> None:
    """Fetch the pinned wheels missing from ``wheel_dir`` for each platform (pip, no deps)."""
    wheel_dir.mkdir(parents=True, exist_ok=True)
    for platform in platforms:
        existing = [p.name for p in wheel_dir.glob("*.whl")]
        missing = missing_pins(existing, platform)
        if not missing:
            print(f"wheels for {platform}: all {len(WHEEL_PINS)} present in {wheel_dir.name}/")
            continue
        print(f"wheels for {platform}: downloading {', '.join(missing)}")
        with tempfile.TemporaryDirectory(prefix="corner_tiles_wheels_") as tmp:
            cmd = [
                sys.executable, "-m", "pip", "download", "--disable-pip-version-check",
                "--only-binary=:all:", "--no-deps",
                "--python-version", PYTHON_VERSION, "--implementation", "cp",
                *(arg for tag in PLATFORMS[platform] for arg in ("--platform", tag)),
                "--dest", tmp, *missing,
            ]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                tail = " | ".join(line.strip() for line in (res.stderr or res.stdout).strip().splitlines()[-3:])
                raise BuildError(
                    f"could not download the {platform} wheels ({', '.join(missing)}) with pip: {tail}. "
                    f"Check the network connection, or put the wheels into {wheel_dir} by hand."
                )
            for f in Path(tmp).glob("*.whl"):
                shutil.move(str(f), wheel_dir / f.name)
        still = missing_pins([p.name for p in wheel_dir.glob("*.whl")], platform)
        if still:
            raise BuildError(f"pip found no {platform} wheel for {', '.join(still)} (Python {PYTHON_VERSION}).")


# ----------------------------------------------------------------------------- manifest

def manifest_wheels_text(wheels: list[str]) -> str:
    body = "".join(f'  "./wheels/{w}",\n' for w in wheels)
    return f"wheels = [\n{body}]"


def read_manifest(source_dir: Path) -> dict:
    path = source_dir / MANIFEST
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise BuildError(f"{path} not found: run this from a Corner Tiles checkout.") from None
    except tomllib.TOMLDecodeError as exc:
        raise BuildError(f"{path} is not valid TOML: {exc}.") from None


def write_manifest_wheels(path: Path, wheels: list[str]) -> bool:
    """Replace the ``wheels = [...]`` block of the manifest; True when the file changed."""
    text = path.read_text(encoding="utf-8")
    if not _WHEELS_BLOCK.search(text):
        raise BuildError(f"{path} has no 'wheels = [...]' list to update.")
    new = _WHEELS_BLOCK.sub(lambda _m: manifest_wheels_text(wheels), text, count=1)
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


def manifest_wheel_names(manifest: dict) -> list[str]:
    return sorted(os.path.basename(w) for w in manifest.get("wheels", []))


# ----------------------------------------------------------------------------- Blender CLI

def find_cli(explicit: str | None = None) -> Path:
    """``blender_ext.py`` from the bpy wheel (``bpy/<ver>/scripts/addons_core/bl_pkg/cli``)."""
    if explicit:
        path = Path(explicit)
        if not path.is_file():
            raise BuildError(f"extension CLI {path} does not exist.")
        return path
    spec = importlib.util.find_spec("bpy")  # locates the package without importing Blender
    if spec is not None and spec.submodule_search_locations:
        for base in spec.submodule_search_locations:
            hits = sorted(Path(base).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
            if hits:
                return hits[-1]
    raise BuildError(
        "Blender's extension CLI (bpy/<version>/scripts/addons_core/bl_pkg/cli/blender_ext.py) was not "
        f"found for {sys.executable}: install bpy (make venv) or pass --cli PATH."
    )


def valid_tags_file(cli: Path) -> Path | None:
    """The tag list Blender itself validates with (``blender --command extension`` uses it)."""
    tags = cli.parents[3] / "modules" / "_bpy_internal" / "extensions" / "tags.py"
    return tags if tags.is_file() else None


def run_cli(cli: Path, args: list[str]) -> str:
    tags = valid_tags_file(cli)
    sub, rest = args[0], args[1:]
    cmd = [sys.executable, str(cli), sub, *([f"--valid-tags={tags}"] if tags else []), *rest]
    res = subprocess.run(cmd, capture_output=True, text=True)
    out = (res.stdout + res.stderr).strip()
    if res.returncode != 0:
        raise BuildError(f"blender_ext.py {sub} failed: {out.replace(chr(10), ' | ')}")
    return out


# ----------------------------------------------------------------------------- build

def stage_single_platform(source_dir: Path, stage: Path, platforms: list[str], wheels: list[str]) -> None:
    """Copy the package to ``stage`` with a manifest restricted to ``platforms`` and their wheels.

    The CLI splits by the manifest's ``platforms`` and needs every listed wheel on disk, so a build
    of only some platforms (without the others' wheels) goes through a staged copy.
    """
    heavy = {".venv", ".git", "dist", "wheels", "out", ".pytest_cache", "__pycache__"}
    shutil.copytree(source_dir, stage, ignore=lambda d, names: [n for n in names if n in heavy])
    (stage / "wheels").mkdir()
    for w in wheels:
        src = source_dir / "wheels" / w
        try:
            os.link(src, stage / "wheels" / w)
        except OSError:
            shutil.copy2(src, stage / "wheels" / w)
    text = (stage / MANIFEST).read_text(encoding="utf-8")
    text = _WHEELS_BLOCK.sub(lambda _m: manifest_wheels_text(wheels), text, count=1)
    text, n = re.subn(r"^platforms\s*=\s*\[.*?\]", "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]",
                      text, count=1, flags=re.MULTILINE | re.DOTALL)
    if n != 1:
        raise BuildError(f"{source_dir / MANIFEST} has no 'platforms = [...]' list.")
    (stage / MANIFEST).write_text(text, encoding="utf-8")


def build(source_dir: Path, out_dir: Path, platforms: list[str] | None, cli_path: str | None = None,
          download: bool = True) -> list[Path]:
    """Download wheels, sync/check the manifest, validate and build. Returns the zips."""
    cli = find_cli(cli_path)
    manifest = read_manifest(source_dir)
    declared = list(manifest.get("platforms", []))
    if set(declared) != set(PLATFORMS):
        raise BuildError(f"{MANIFEST} platforms {declared} differ from the ones this tool builds {list(PLATFORMS)}.")
    selected = platforms or declared
    for p in selected:
        if p not in PLATFORMS:
            raise BuildError(f"unknown platform {p!r}: choose from {', '.join(PLATFORMS)}.")
    wheel_dir = source_dir / "wheels"
    if download:
        download_wheels(wheel_dir, selected)
    files = sorted(p.name for p in wheel_dir.glob("*.whl")) if wheel_dir.is_dir() else []
    for p in selected:
        if missing := missing_pins(files, p):
            raise BuildError(f"no {p} wheel in {wheel_dir} for {', '.join(missing)} (run without --no-download).")
    wanted = wheels_for(files, selected)
    stale = sorted(set(files) - set(wheels_for(files, list(PLATFORMS))))
    if stale:
        print(f"note: ignoring {len(stale)} unpinned wheel(s) in wheels/: {', '.join(stale)}")

    listed = manifest_wheel_names(manifest)
    full = set(selected) == set(declared)
    if full:
        if write_manifest_wheels(source_dir / MANIFEST, wanted):
            print(f"updated the wheel list in {MANIFEST} ({len(wanted)} wheels)")
    else:
        listed_here = wheels_for(listed, selected)
        if listed_here != wanted:
            raise BuildError(
                f"the wheel list in {MANIFEST} does not match wheels/ for {', '.join(selected)}: "
                f"listed {sorted(set(listed_here) - set(wanted)) or 'nothing extra'}, "
                f"not listed {sorted(set(wanted) - set(listed_here)) or 'nothing'}. "
                "Run tools/build_extension.py without --platform to refresh it."
            )

    out_dir.mkdir(parents=True, exist_ok=True)
    version = manifest.get("version", "")
    ext_id = manifest.get("id", "")
    targets = [out_dir / f"{ext_id}-{version}-{p.replace('-', '_')}.zip" for p in selected]
    for t in targets:
        t.unlink(missing_ok=True)

    def validate_and_build(src: Path) -> None:
        print(run_cli(cli, ["validate", str(src)]))
        print(run_cli(cli, ["build", "--split-platforms", "--source-dir", str(src), "--output-dir", str(out_dir)]))

    if full:
        validate_and_build(source_dir)
    else:
        with tempfile.TemporaryDirectory(prefix="corner_tiles_stage_") as tmp:
            stage = Path(tmp) / "corner_tiles"
            stage_single_platform(source_dir, stage, selected, wanted)
            validate_and_build(stage)

    for t in targets:
        if not t.is_file():
            raise BuildError(f"the CLI reported success but {t} was not written.")
        run_cli(cli, ["validate", str(t)])
    return targets


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Build the Corner Tiles Blender extension zips into dist/.")
    parser.add_argument("--platform", action="append", choices=list(PLATFORMS),
                        help="build only this platform (repeatable); default: all four")
    parser.add_argument("--output-dir", default=str(ROOT / "dist"), help="where the zips go (default: dist/)")
    parser.add_argument("--source-dir", default=str(ROOT), help=argparse.SUPPRESS)
    parser.add_argument("--cli", help="path to blender_ext.py (default: the one in the installed bpy wheel)")
    parser.add_argument("--no-download", action="store_true", help="use only wheels already in wheels/")
    args = parser.parse_args(argv)
    try:
        zips = build(Path(args.source_dir).resolve(), Path(args.output_dir).resolve(), args.platform,
                     cli_path=args.cli, download=not args.no_download)
    except BuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for z in zips:
        print(f"{z}  {z.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
