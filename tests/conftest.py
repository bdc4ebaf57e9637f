"""Shared pytest setup.

Tests that need Blender are marked ``blender`` (pytest -m "not blender" runs the fast core suite).
bpy runs in this same process in background mode; the ``bpy_clean`` fixture gives each test factory
settings with user resources isolated in a temporary folder.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _alias_package(name: str = "corner_tiles"):
    """Make the repository importable as the package ``corner_tiles`` (as Blender installs it).

    ``shader_nodes`` and ``addon`` use relative imports (``from ..core import ...``), as Blender's
    extension rules require, so tests import them as ``corner_tiles.shader_nodes`` etc. Importing the
    root package does not import bpy.
    """
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(
        name, ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


_alias_package()


def pytest_configure(config):
    config.addinivalue_line("markers", "blender: needs bpy (Blender as a Python module)")
    config.addinivalue_line("markers", "slow: takes more than a few seconds")


@pytest.fixture(scope="session")
def bpy_module(tmp_path_factory):
    os.environ.setdefault("BLENDER_USER_RESOURCES", str(tmp_path_factory.mktemp("blender_user")))
    bpy = pytest.importorskip("bpy")
    return bpy


@pytest.fixture
def bpy_clean(bpy_module):
    bpy_module.ops.wm.read_factory_settings(use_empty=True)
    yield bpy_module
    bpy_module.ops.wm.read_factory_settings(use_empty=True)
