# SPDX-License-Identifier: GPL-3.0-or-later
"""The scene distribution uses the one instance model (core.instances): rotation, scale, orientation."""

from __future__ import annotations

import numpy as np

from core import instances
from core.tiling import formula
from core.distribution import DTYPE, FIELDS, Distribution, Layer


def test_the_table_hashes_equal_the_ops_definition_for_every_stream():
    rng = np.random.default_rng(5)
    n = 20000
    ids = (rng.integers(0, 2 ** 23, n) << 39) | (rng.integers(0, 2 ** 23, n) << 16) | rng.integers(0, 2 ** 16, n)
    ids[:4] = [0, 2 ** 62 - 1, (2 ** 22 << 39) | (2 ** 22 << 16), (2 ** 23 - 1) << 39]
    for seed in (0, 1, 5, 2 ** 24 - 1, 2 ** 32 - 1, 123456789):
        fa, fb, fk = instances.id_fields(ids)
        a = [np.asarray(instances.instance_hash(formula.NP, fa, fb, fk, np.int64(seed), s), np.int64)
             for s in (0, 1, 2, 3)]
        b = instances.hashes(ids, seed, (0, 1, 2, 3))
        for x, y in zip(a, b):
            assert x.dtype == y.dtype == np.int64 and np.array_equal(x, y)


def test_rows_are_the_instance_model():
    assert FIELDS == ("x", "y", "z", "qw", "qx", "qy", "qz", "rotation", "scale", "layer", "id")
    assert DTYPE.names == FIELDS
    d = Distribution([Layer("trees", 6, 1), Layer("grass", 1.0, 9)], scale_range=(0.5, 2.0))
    rows = d.query(-30, -20, 40, 50)
    for li, seed in ((0, 1), (1, 9)):
        r = rows[rows["layer"] == li]
        assert len(r) > 50
        assert np.array_equal(r["rotation"], instances.rotations(r["id"], seed))
        assert np.array_equal(r["scale"], instances.scales(r["id"], seed, (0.5, 2.0)))
        q = np.stack([r[k] for k in ("qw", "qx", "qy", "qz")], 1)
        assert np.array_equal(q, instances.orientation(r["rotation"]) + 0.0)  # bit for bit (no -0.0)
        assert (r["z"] == 0).all()
        # the same rows as core.instances.instances() (its dtype plus the layer)
        ref = instances.instances(r["id"], seed, r["x"], r["y"], scale_range=(0.5, 2.0))
        for f in ref.dtype.names:
            assert np.allclose(r[f], ref[f], rtol=0, atol=1e-15), f


def test_the_z_orientation_fast_path_is_bit_for_bit():
    from core.distribution.engine import _z_orientation

    rng = np.random.default_rng(3)
    rot = np.concatenate([[0.0, np.pi / 2, np.pi, 1.5 * np.pi, np.nextafter(2 * np.pi, 0)],
                          instances.rotations(rng.integers(0, 2 ** 62, 200000), 11)])
    w, z = _z_orientation(rot)
    ref = instances.orientation(rot) + 0.0
    assert np.array_equal(w, ref[:, 0]) and np.array_equal(z, ref[:, 3])
    assert not np.any(ref[:, 1:3])
