# SPDX-License-Identifier: GPL-3.0-or-later
"""core/ must work without Blender: import it in a fresh interpreter where bpy cannot be imported."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

BLOCK_BPY = r"""
import sys, importlib, pkgutil
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "bpy" or name.startswith(("bpy.", "bmesh", "mathutils")):
            raise ImportError("bpy is blocked in this test")
sys.meta_path.insert(0, Block())
import core
names = [m.name for m in pkgutil.walk_packages(core.__path__, "core.") if not m.name.endswith("__main__")]
for n in names:
    importlib.import_module(n)
import core.cli
core.cli.build_parser()  # every sub-command module imports too
assert "bpy" not in sys.modules
print("ok", len(names))
"""


def test_core_imports_without_bpy():
    out = subprocess.run([sys.executable, "-c", BLOCK_BPY], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")
