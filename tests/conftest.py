# SPDX-License-Identifier: GPL-3.0-or-later
"""Shared pytest setup.

Tests that need Blender are marked ``blender`` (pytest -m "not blender" runs the fast core suite).
bpy runs in this same process in background mode; the ``bpy_clean`` fixture gives each test factory
settings with user resources isolated in a temporary folder.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


# the repository is imported as the package ``corner_tiles`` (as Blender installs it), so that
# ``shader_nodes`` and ``addon`` (relative imports only) work in tests: ``corner_tiles.shader_nodes``
from examples.script_common import alias_repo_package  # noqa: E402

alias_repo_package()


def pytest_configure(config):
    config.addinivalue_line("markers", "blender: needs bpy (Blender as a Python module)")
    config.addinivalue_line("markers", "slow: takes more than a few seconds")


@pytest.fixture(scope="session")
def bpy_module(tmp_path_factory):
    os.environ.setdefault("BLENDER_USER_RESOURCES", str(tmp_path_factory.mktemp("blender_user")))
    try:
        import bpy
    except Exception as exc:  # a missing or broken bpy fails the Blender tests, never skips them
        pytest.fail(f"bpy (Blender as a Python module) cannot be imported: {type(exc).__name__}: {exc}. "
                    "Run `make venv`, or deselect the Blender tests with -m 'not blender'.", pytrace=False)
    return bpy


@pytest.fixture
def bpy_clean(bpy_module):
    bpy_module.ops.wm.read_factory_settings(use_empty=True)
    yield bpy_module
    bpy_module.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture
def ui(bpy_clean, tmp_path, monkeypatch):
    """Factory settings with the add-on registered and a cache folder of the test's own:
    yields (bpy, the corner_tiles.addon module)."""
    bpy = bpy_clean
    import corner_tiles

    corner_tiles.register()
    addon = sys.modules["corner_tiles.addon"]
    monkeypatch.setattr(addon.preferences, "cache_dir",
                        lambda context=None, create=True: str(tmp_path / "cache"))
    try:
        yield bpy, addon
    finally:
        corner_tiles.unregister()


@pytest.fixture
def cli_error(capsys):
    """Run ``python -m core`` with argv; assert it fails with status 2 and one ``error:`` line on
    stderr; return that line."""
    from core.cli import main

    def run(argv):
        rc = main(argv)
        err = capsys.readouterr().err.strip()
        assert rc == 2
        assert err.startswith("error: ") and "\n" not in err
        return err

    return run
