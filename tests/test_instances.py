# SPDX-License-Identifier: GPL-3.0-or-later
"""core.instances: the one instance model (hash of the id, rotation, scale, orientation).

The hash is checked three ways: numpy int64 (the reference), a float32 emulation of every node
variant ``shader_nodes.ops.NodeOps`` may emit for a primitive (exact integers, no Blender needed),
and real geometry nodes (marked ``blender``: the hash built by NodeOps, the float steps and the
rotation nodes of the scatter, evaluated and compared with numpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from core.tiling import formula
from core import instances as ins
from core.errors import CornerTilesError
from core.points.region import point_ids, points_in_region


def _region_ids(x0=-60.0, y0=-40.0, x1=60.0, y1=40.0, spacing=0.5, seed=3):
    pts, ids = points_in_region(None, x0, y0, x1, y1, spacing, seed, return_ids=True, max_points=None)
    return pts, ids


def _extreme_fields():
    """Id fields at and near the ends of their ranges, and random ones."""
    rng = np.random.default_rng(7)
    edge_a = np.array([0, 1, 1023, 1024, 2 ** 20 - 1, 2 ** 20, 2 ** 22, 2 ** 23 - 2, 2 ** 23 - 1])
    edge_k = np.array([0, 1, 63, 64, 1023, 1024, 2 ** 16 - 1])
    a, b, k = np.meshgrid(edge_a, edge_a, edge_k, indexing="ij")
    a, b, k = a.ravel(), b.ravel(), k.ravel()
    n = 20000
    return (np.concatenate([a, rng.integers(0, 2 ** 23, n)]), np.concatenate([b, rng.integers(0, 2 ** 23, n)]),
            np.concatenate([k, rng.integers(0, 2 ** 16, n)]))


# ----------------------------------------------------------------------------- ids

def test_fields_are_the_bit_fields_of_point_ids():
    rng = np.random.default_rng(1)
    i = rng.integers(-2 ** 22 + 1, 2 ** 22, 5000)
    j = rng.integers(-2 ** 22 + 1, 2 ** 22, 5000)
    k = rng.integers(0, 2 ** 16, 5000)
    ids = point_ids(i, j, k)
    a, b, kk = ins.id_fields(ids)
    assert np.array_equal(a, i + 2 ** 22) and np.array_equal(b, j + 2 ** 22) and np.array_equal(kk, k)
    assert np.array_equal(ins.ids_from_fields(a, b, kk), ids)
    # every field is exact in int32 attributes and float32 node math
    for v in (a, b, kk):
        assert v.max() < 2 ** 24 and np.array_equal(v.astype(np.float32).astype(np.int64), v)
        assert np.array_equal(v.astype(np.int32).astype(np.int64), v)
    fa, fb = ins.cell_fields(formula.NP, i, j)
    assert np.array_equal(fa, a) and np.array_equal(fb, b)


def test_bad_ids_seeds_and_fields_are_refused():
    with pytest.raises(CornerTilesError, match="2\\*\\*62"):
        ins.id_fields([-1])
    with pytest.raises(CornerTilesError, match="field k"):
        ins.ids_from_fields([0], [0], [2 ** 16])
    for bad in (-1, 2 ** 32, 1.5, True, "3"):
        with pytest.raises(CornerTilesError, match="32-bit unsigned"):
            ins.rotations([0], bad)
    with pytest.raises(CornerTilesError, match="stream"):
        ins.stream_hash(formula.NP, (0, 0), 4)
    for bad in ((2, 1), (-1, 1), (0, float("nan")), (1,), "ab"):
        with pytest.raises(CornerTilesError, match="scale range"):
            ins.scales([0], 0, bad)


# ----------------------------------------------------------------------------- the hash: exactness

class Float32NodeOps:
    """core.tiling.formula's primitives as float32 node math, in *every* variant NodeOps may emit
    (WRAP or Floored Modulo for mod; FLOOR of MULTIPLY by 2**-k, of MULTIPLY_ADD or of DIVIDE for
    floordiv); each variant must give the same integer, which is returned. Tracks the largest
    magnitude of any result."""

    def __init__(self):
        self.largest = 0.0

    @staticmethod
    def f(v):
        return np.asarray(v, np.float32)

    def _out(self, v):
        v = np.asarray(v, np.float32)
        assert np.all(np.isfinite(v)) and np.array_equal(v, np.floor(v)), "a non-integer value"
        self.largest = max(self.largest, float(np.abs(v).max(initial=0.0)))
        return v

    def const(self, v):
        return self.f(v)

    def add(self, a, b):
        return self._out(self.f(a) + self.f(b))

    def sub(self, a, b):
        return self._out(self.f(a) - self.f(b))

    def mul(self, a, b):
        return self._out(self.f(a) * self.f(b))

    def mod(self, a, m):
        a, mf = self.f(a), np.float32(m)
        floored = a - np.floor(a / mf) * mf
        small = np.abs(a) < 2 ** 23
        wrap = a - mf * np.floor((a + np.float32(0.5)) / mf)
        assert np.array_equal(floored[small], wrap[small])
        return self._out(floored)

    def floordiv(self, a, m):
        a, mf = self.f(a), np.float32(m)
        q = np.floor(a / mf)
        if m & (m - 1) == 0:
            assert np.array_equal(q, np.floor(a * np.float32(1.0 / m)))
        small = np.abs(a) < 2 ** 21
        madd = np.floor(a[small] * np.float32(1.0 / m) + np.float32(0.5 / m)) if np.ndim(a) else None
        if madd is not None:
            assert np.array_equal(q[small], madd)
        return self._out(q)

    def greater(self, a, b):
        return self._out((self.f(a) > self.f(b)).astype(np.float32))


@pytest.mark.parametrize("seed", [0, 1, 1023, 1024, 999_999, 2 ** 20 + 5, 2 ** 24 - 1])
def test_node_float32_math_gives_the_exact_hash(seed):
    a, b, k = _extreme_fields()
    ops = Float32NodeOps()
    for stream in range(ins.STREAMS):
        want = ins.instance_hash(formula.NP, a, b, k, np.int64(seed), stream)
        got = ins.instance_hash(ops, ops.f(a), ops.f(b), ops.f(k), ops.f(seed), stream)
        assert np.array_equal(got.astype(np.int64), want)
        assert want.min() >= 0 and want.max() < ins.HASH_RANGE
    # beyond the inputs themselves (a, b < 2**23, seed < 2**24) nothing reaches 2**23
    assert ops.largest < 2 ** 24


def test_intermediate_values_stay_small():
    """Every intermediate the hash forms from reduced values stays below 2**22 (P**2), so WRAP
    (GPU-safe below 2**21 for division errors of a few ulp) is exact; only the digit split of the
    inputs sees larger numbers, and divides them by powers of two (exact)."""
    seen = []

    class Spy:
        def __getattr__(self, name):
            fn = getattr(formula.NP, name)

            def call(*args):
                out = fn(*args)
                if name not in ("mod", "floordiv"):
                    seen.append(int(np.abs(out).max(initial=0)))
                elif name == "floordiv" or args[1] == ins.DIGIT:
                    assert args[1] in (ins.DIGIT,), "only digit splits divide"
                return out
            return call

    a, b, k = _extreme_fields()
    ins.instance_hash(Spy(), a, b, k, np.int64(2 ** 24 - 1), 0)
    assert max(seen) < ins.HASH_RANGE <= 2 ** 22


def test_rotation_and_scale_float32_within_1e6_for_every_hash():
    h = np.arange(ins.HASH_RANGE)  # every value the hash can take
    rot = ins.rotation_from_hash(h)
    assert rot.min() == 0.0 and rot.max() < 2 * math.pi
    assert np.abs(ins.rotation_float32(h).astype(np.float64) - rot).max() < 1e-6
    for lo, hi in ((0.8, 1.2), (1.0, 1.0), (0.0, 1.0), (0.5, 2.0), (0.1, 10.0)):
        s = ins.scale_from_hash(h, (lo, hi))
        assert s.min() >= lo and s.max() <= hi
        assert np.abs(ins.scale_float32(h, (lo, hi)).astype(np.float64) - s).max() < 1e-6


# ----------------------------------------------------------------------------- the hash: quality

def test_rotation_is_uniform_and_scale_respects_the_range():
    _, ids = _region_ids()
    n = len(ids)
    assert n > 40000
    rot = ins.rotations(ids, 3)
    assert rot.min() >= 0 and rot.max() < 2 * math.pi
    assert stats.kstest(rot / (2 * math.pi), "uniform").pvalue > 1e-3
    # a KS distance within what 99.9 % of uniform samples show
    assert stats.kstest(rot / (2 * math.pi), "uniform").statistic < 1.95 / math.sqrt(n)
    sc = ins.scales(ids, 3, (0.6, 1.4))
    assert sc.min() >= 0.6 and sc.max() <= 1.4
    assert stats.kstest((sc - 0.6) / 0.8, "uniform").pvalue > 1e-3
    counts = np.bincount((rot / (2 * math.pi) * 64).astype(int), minlength=64)
    assert stats.chisquare(counts).pvalue > 1e-3


def test_streams_neighbours_and_seeds_are_independent():
    _, ids = _region_ids(-25, -25, 25, 25)
    n = len(ids)
    a, b, k = ins.id_fields(ids)
    u = ins.unit(ins.hashes(ids, 3, (0,))[0])
    others = {
        "scale stream": ins.unit(ins.hashes(ids, 3, (1,))[0]),
        "pick stream": ins.unit(ins.hashes(ids, 3, (2,))[0]),
        "next point of the tile": ins.unit(ins.hashes(ins.ids_from_fields(a, b, k + 1), 3, (0,))[0]),
        "cell to the east": ins.unit(ins.hashes(ins.ids_from_fields(a + 1, b, k), 3, (0,))[0]),
        "cell to the north": ins.unit(ins.hashes(ins.ids_from_fields(a, b + 1, k), 3, (0,))[0]),
        "next seed": ins.unit(ins.hashes(ids, 4, (0,))[0]),
        "seed + 2**24": ins.unit(ins.hashes(ids, 3 + 2 ** 24, (0,))[0]),
    }
    for name, v in others.items():
        assert abs(np.corrcoef(u, v)[0, 1]) < 4.5 / math.sqrt(n), name
        # the joint distribution on a 16 x 16 grid (n is small against the 2**22 hash states)
        hist, _, _ = np.histogram2d(u, v, bins=16, range=((0, 1), (0, 1)))
        assert stats.chisquare(hist.ravel()).pvalue > 1e-4, name
        # the difference is uniform too (no shift structure between neighbours)
        assert stats.kstest((v - u) % 1.0, "uniform").pvalue > 1e-4, name


def test_seed_types_give_the_same_hash():
    ids = point_ids([3, -9], [4, 1], [0, 7])
    want = ins.rotations(ids, 12345)
    for seed in (np.int64(12345), np.uint32(12345), np.int32(12345)):
        assert np.array_equal(ins.rotations(ids, seed), want)
    assert np.array_equal(ins.rotations(list(ids), 12345), want)


def test_every_seed_digit_matters():
    _, ids = _region_ids(-10, -10, 10, 10)
    seeds = [0, 1, 1023, 1024, 2 ** 20, 2 ** 20 + 1, 2 ** 24 - 1, 2 ** 24, 2 ** 30, 2 ** 32 - 1]
    rows = [ins.hashes(ids, s, (0,))[0] for s in seeds]
    for p in range(len(seeds)):
        for q in range(p):
            assert np.mean(rows[p] == rows[q]) < 0.01, (seeds[p], seeds[q])


def test_hash_values_collide_no_more_than_random_22_bit_values():
    _, ids = _region_ids(-100, -100, 100, 100)
    h = ins.hashes(ids, 11, (0,))[0]
    n, m = len(h), ins.HASH_RANGE
    distinct = len(np.unique(h))
    expected = m * (1 - math.exp(-n / m))
    assert abs(distinct - expected) < 5 * math.sqrt(expected * math.exp(-n / m))


def test_picks_are_exact_integers_and_follow_the_weights():
    _, ids = _region_ids(-30, -30, 30, 30)
    n = len(ids)
    for count in (1, 2, 7, 1024):
        p = ins.picks(ids, 3, count)
        assert p.min() >= 0 and p.max() < count
        if 1 < count < 100:
            assert stats.chisquare(np.bincount(p, minlength=count)).pvalue > 1e-3
    # the node form (lanes, no product beyond 2**21) is the same integer, in float32 too
    a, b, k = _extreme_fields()
    ops = Float32NodeOps()
    for count in (3, 1000):
        st = ins.id_state(formula.NP, ins.seed_state(formula.NP, np.int64(99)), a, b, k)
        x, y = ins.stream_lanes(formula.NP, st, ins.STREAM_PICK)
        want = (ins.stream_hash(formula.NP, st, ins.STREAM_PICK) * count) // ins.HASH_RANGE
        assert np.array_equal(ins.pick_from_lanes(formula.NP, x, y, count), want)
        got = ins.pick_from_lanes(ops, ops.f(x), ops.f(y), ops.f(count))
        assert np.array_equal(got.astype(np.int64), want) and ops.largest < 2 ** 21
    weights = [1.0, 0.0, 3.0, 4.0]
    wp = ins.weighted_picks(ids, 3, weights)
    freq = np.bincount(wp, minlength=4) / n
    assert freq[1] == 0 and np.allclose(freq, np.array(weights) / 8, atol=4 / math.sqrt(n))
    for bad in (0, 1025, 2.0, True):
        with pytest.raises(CornerTilesError, match="pick from"):
            ins.picks(ids[:3], 3, bad)
    with pytest.raises(CornerTilesError, match="weights"):
        ins.weighted_picks(ids[:3], 3, [0, 0])


# ----------------------------------------------------------------------------- determinism

def test_same_id_same_transform_in_every_region():
    pts, ids = _region_ids(-30, -30, 30, 30, seed=5)
    big = ins.instances(ids, 5, pts[:, 0], pts[:, 1], scale_range=(0.5, 1.5),
                        normals=np.tile([0.3, -0.2, 1.0], (len(ids), 1)), alignment=0.7)
    sp, sids = points_in_region(None, -3.7, 11.2, 8.9, 20.1, 0.5, 5, return_ids=True)
    small = ins.instances(sids, 5, sp[:, 0], sp[:, 1], scale_range=(0.5, 1.5),
                          normals=np.tile([0.3, -0.2, 1.0], (len(sids), 1)), alignment=0.7)
    where = {int(v): r for r, v in enumerate(ids)}
    rows = np.array([where[int(v)] for v in sids])
    assert len(rows) > 100
    assert big[rows].tobytes() == small.tobytes()
    # the per-id functions agree with the record
    assert np.array_equal(ins.rotations(sids, 5), small["rotation"])
    assert np.array_equal(ins.scales(sids, 5, (0.5, 1.5)), small["scale"])


def test_known_values_are_pinned():
    """Changing the hash changes every user's instances: these values must not move by accident."""
    ids = point_ids([0, -1, 5, -4_000_000], [0, 2, -7, 4_000_000], [0, 3, 17, 65535])
    got = ins.hashes(ids, 3, (0, 1))
    assert got[0].tolist() == PINNED_ROTATION and got[1].tolist() == PINNED_SCALE


PINNED_ROTATION = [1815495, 306615, 721680, 2008679]
PINNED_SCALE = [2969500, 1966084, 483789, 2248371]


# ----------------------------------------------------------------------------- orientation

def _random_normals(n, rng):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.05
    return v


def test_quaternions_are_unit_and_alignment_blends_from_z_to_the_normal():
    rng = np.random.default_rng(3)
    n = 2000
    rot = rng.uniform(0, 2 * math.pi, n)
    normals = _random_normals(n, rng)
    unit_n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    ez = np.array([0.0, 0.0, 1.0])
    for f in (0.0, 0.25, 1.0):
        for spin in ins.SPINS:
            q = ins.orientation(rot, normals, f, spin)
            assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
            assert np.all(q[:, 0] >= 0)
            up = ins.quaternion_to_matrix(q) @ ez
            tilt = np.arccos(np.clip(up[:, 2], -1, 1))
            assert np.allclose(tilt, f * np.arccos(unit_n[:, 2]), atol=1e-9)
            if f == 1.0 and spin != "up":
                assert np.allclose(up, unit_n, atol=1e-12)  # the local +Z axis is the normal
            elif f == 1.0:  # "up": the aligned axis turned about world Z afterwards
                turned = Rotation.from_rotvec(np.stack([0 * rot, 0 * rot, rot], axis=1)).apply(unit_n)
                assert np.allclose(up, turned, atol=1e-12)
    # alignment 0: a pure rotation about Z by the instance's rotation
    q0 = ins.orientation(rot, normals, 0.0)
    want = ins.canonical(np.stack([np.cos(rot / 2), 0 * rot, 0 * rot, np.sin(rot / 2)], axis=1))
    assert np.allclose(q0, want, atol=1e-12)
    assert np.allclose(ins.orientation(rot), want, atol=1e-12)  # no normals: the same


def test_spin_turns_about_the_blended_normal_or_world_up():
    rng = np.random.default_rng(4)
    n = 500
    rot = rng.uniform(0, 2 * math.pi, n)
    normals = _random_normals(n, rng)
    align = ins.quaternion_to_matrix(ins.orientation(rot, normals, 0.6, "none"))
    m_normal = ins.quaternion_to_matrix(ins.orientation(rot, normals, 0.6, "normal"))
    m_up = ins.quaternion_to_matrix(ins.orientation(rot, normals, 0.6, "up"))
    spin = Rotation.from_rotvec(np.stack([0 * rot, 0 * rot, rot], axis=1)).as_matrix()
    assert np.allclose(m_normal, align @ spin, atol=1e-12)  # spin in the local frame, then the tilt
    assert np.allclose(m_up, spin @ align, atol=1e-12)  # the tilt, then a turn about world Z
    # "normal": a rotation by `rot` about the blended normal applied after the tilt
    axis = align[:, :, 2]
    about = Rotation.from_rotvec(axis * rot[:, None]).as_matrix()
    assert np.allclose(m_normal, about @ align, atol=1e-12)


def test_degenerate_normals():
    q = ins.align_quaternion(np.array([[0, 0, 1.0], [0, 0, -2.0], [0, 0, 0], [np.nan, 0, 1]]), 1.0)
    m = ins.quaternion_to_matrix(q)
    assert np.allclose(m[0], np.eye(3))
    assert np.allclose(m[1] @ [0, 0, 1], [0, 0, -1]) and np.allclose(m[1] @ [0, 1, 0], [0, 1, 0])  # about +Y
    assert np.allclose(m[2], np.eye(3)) and np.allclose(m[3], np.eye(3))  # no normal: no alignment
    with pytest.raises(CornerTilesError, match="alignment"):
        ins.align_quaternion(np.ones((2, 3)), 1.5)
    with pytest.raises(CornerTilesError, match="spin"):
        ins.orientation([0.0], None, 1.0, "around")
    with pytest.raises(CornerTilesError, match="normals"):
        ins.orientation([0.0, 1.0], np.ones((3, 3)))


def test_matrix_euler_and_quaternion_helpers_agree_with_scipy():
    rng = np.random.default_rng(5)
    q = ins.canonical(rng.normal(size=(3000, 4)))
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]])  # scipy: scalar last
    m = ins.quaternion_to_matrix(q)
    assert np.allclose(m, ref.as_matrix(), atol=1e-12)
    assert np.allclose(np.linalg.det(m), 1.0) and np.allclose(m @ m.transpose(0, 2, 1), np.eye(3), atol=1e-12)
    assert np.allclose(ins.matrix_to_quaternion(m), q, atol=1e-12)
    e = ins.quaternion_to_euler(q)
    assert np.allclose(e, ref.as_euler("xyz"), atol=1e-9)  # extrinsic x, y, z = Blender's XYZ
    assert np.allclose(ins.euler_to_quaternion(e), q, atol=1e-12)
    prod = ins.canonical(ins.quaternion_multiply(q[:10], q[10:20]))
    assert np.allclose(prod, ins.canonical((ref[:10] * ref[10:20]).as_quat()[:, [3, 0, 1, 2]]), atol=1e-12)
    t = ins.transform_matrices(rng.normal(size=(3000, 3)), q, np.full(3000, 2.0))
    assert np.allclose(t[:, :3, :3], 2 * m) and np.all(t[:, 3] == [0, 0, 0, 1])


def test_instances_rows():
    pts, ids = _region_ids(-5, -5, 5, 5)
    normals = np.tile([0.0, 0.5, 1.0], (len(ids), 1))
    rows = ins.instances(ids, 3, pts[:, 0], pts[:, 1], pts[:, 0] * 0.1, scale_range=(0.8, 1.2),
                         normals=normals, alignment=1.0)
    assert rows.dtype == ins.INSTANCE_DTYPE and len(rows) == len(ids)
    q = np.stack([rows["qw"], rows["qx"], rows["qy"], rows["qz"]], axis=1)
    assert np.allclose(ins.orientation(rows["rotation"], normals, 1.0), q)
    assert np.array_equal(rows["z"], pts[:, 0] * 0.1) and np.array_equal(rows["id"], ids)
    flat = ins.instances(ids, 3, pts[:, 0], pts[:, 1])
    assert np.all(flat["z"] == 0) and np.all(flat["scale"] == 1.0)
    qf = np.stack([flat["qw"], flat["qx"], flat["qy"], flat["qz"]], axis=1)
    assert np.array_equal(qf, ins.orientation(flat["rotation"])) and np.all(qf[:, 1:3] == 0)


# ----------------------------------------------------------------------------- geometry nodes

def _points_object(bpy, fields, normals):
    me = bpy.data.meshes.new("pts")
    n = len(fields[0])
    me.vertices.add(n)
    me.vertices.foreach_set("co", np.zeros(3 * n, np.float32))
    for name, v in zip(("f_a", "f_b", "f_k"), fields):
        me.attributes.new(name, "INT", "POINT").data.foreach_set("value", np.asarray(v, np.int32))
    me.attributes.new("nrm", "FLOAT_VECTOR", "POINT").data.foreach_set(
        "vector", np.asarray(normals, np.float32).ravel())
    me.update()
    ob = bpy.data.objects.new("pts", me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


@pytest.mark.blender
def test_geometry_nodes_reproduce_the_instance_model(bpy_clean):
    """The hash built by NodeOps from core.instances, the float steps as Math nodes and the
    orientation as the scatter's rotation nodes: ids exact, rotation/scale/quaternion within 1e-6."""
    bpy = bpy_clean
    from corner_tiles.shader_nodes.ops import NodeOps

    rng = np.random.default_rng(9)
    a, b, k = _extreme_fields()
    a, b, k = a[:4000], b[:4000], k[:4000]
    normals = _random_normals(len(a), rng)
    normals[:3] = [(0, 0, 1), (0, 0, -1), (1e-4, 0, 1)]
    seed, lo, hi, align = 1_234_567, 0.6, 1.7, 0.7
    ob = _points_object(bpy, (a, b, k), normals)

    ng = bpy.data.node_groups.new("eval", "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = ng.nodes, ng.links
    gi, go = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")

    def named(name, typ="INT"):
        n = nodes.new("GeometryNodeInputNamedAttribute")
        n.data_type = typ
        n.inputs["Name"].default_value = name
        return n.outputs["Attribute"]

    def fmath(op, x, y):
        n = nodes.new("ShaderNodeMath")
        n.operation = op
        for s, v in zip(n.inputs, (x, y)):
            if isinstance(v, (int, float)):
                s.default_value = v
            else:
                links.new(v, s)
        return n.outputs[0]

    seed_node = nodes.new("FunctionNodeInputInt")
    seed_node.integer = seed
    ops = NodeOps(ng)
    fa, fb, fk = (ops.input(named(nm), 0, 2 ** bits - 1) for nm, bits in zip(("f_a", "f_b", "f_k"), ins.FIELD_BITS))
    state = ins.id_state(ops, ins.seed_state(ops, ops.input(seed_node.outputs[0], 0, 2 ** 24 - 1)), fa, fb, fk)
    h_rot = ops.socket(ins.stream_hash(ops, state, ins.STREAM_ROTATION))
    h_scale = ops.socket(ins.stream_hash(ops, state, ins.STREAM_SCALE))
    count_node = nodes.new("FunctionNodeInputInt")
    count_node.integer = 7
    lanes = ins.stream_lanes(ops, state, ins.STREAM_PICK)
    pick = ops.socket(ins.pick_from_lanes(ops, *lanes, ops.input(count_node.outputs[0], 1, ins.MAX_PICK)))
    ops.finish()
    # the only remark NodeOps makes: mod 1024 of a seed >= 2**23 is a Floored Modulo (exact: 1024 = 2**10)
    assert all(note.startswith("mod 1024 of values up to 16777215") for note in ops.notes), ops.notes
    rot = fmath("MULTIPLY", fmath("DIVIDE", h_rot, float(ins.HASH_RANGE)), 2 * math.pi)
    scale = fmath("ADD", fmath("MULTIPLY", fmath("DIVIDE", h_scale, float(ins.HASH_RANGE)),
                               fmath("SUBTRACT", hi, lo)), lo)

    align_n = nodes.new("FunctionNodeAlignRotationToVector")
    align_n.axis, align_n.pivot_axis = "Z", "AUTO"
    align_n.inputs["Factor"].default_value = align
    links.new(named("nrm", "FLOAT_VECTOR"), align_n.inputs["Vector"])
    spin = nodes.new("FunctionNodeAxisAngleToRotation")
    spin.inputs["Axis"].default_value = (0.0, 0.0, 1.0)
    links.new(rot, spin.inputs["Angle"])
    outs = {"h_rot": (h_rot, "FLOAT"), "h_scale": (h_scale, "FLOAT"), "pick": (pick, "FLOAT"), "rot": (rot, "FLOAT"),
            "scale": (scale, "FLOAT"), "q_none": (align_n.outputs[0], "QUATERNION")}
    for name, space in (("q_normal", "LOCAL"), ("q_up", "GLOBAL")):
        rr = nodes.new("FunctionNodeRotateRotation")
        rr.rotation_space = space
        links.new(align_n.outputs[0], rr.inputs[0])
        links.new(spin.outputs[0], rr.inputs[1])
        outs[name] = (rr.outputs[0], "QUATERNION")
    geo = gi.outputs[0]
    for name, (sock, typ) in outs.items():
        st = nodes.new("GeometryNodeStoreNamedAttribute")
        st.data_type, st.domain = typ, "POINT"
        st.inputs["Name"].default_value = name
        links.new(geo, st.inputs["Geometry"])
        links.new(sock, st.inputs["Value"])
        geo = st.outputs[0]
    links.new(geo, go.inputs[0])
    mod = ob.modifiers.new("eval", "NODES")
    mod.node_group = ng
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    got = {}
    for name, (_, typ) in outs.items():
        attr = ev.data.attributes[name]
        width = 4 if typ == "QUATERNION" else 1
        buf = np.zeros(len(attr.data) * width, np.float32)
        attr.data.foreach_get("value", buf)
        got[name] = buf.reshape(-1, width) if width > 1 else buf

    ids = ins.ids_from_fields(a, b, k)
    want_rot, want_scale = ins.hashes(ids, seed, (ins.STREAM_ROTATION, ins.STREAM_SCALE))
    assert np.array_equal(got["h_rot"].astype(np.int64), want_rot)  # exact
    assert np.array_equal(got["h_scale"].astype(np.int64), want_scale)
    assert np.array_equal(got["pick"].astype(np.int64), ins.picks(ids, seed, 7))
    assert np.array_equal(got["rot"], ins.rotation_float32(want_rot))  # the documented float32 steps
    assert np.abs(got["rot"] - ins.rotation_from_hash(want_rot)).max() < 1e-6
    assert np.abs(got["scale"] - ins.scale_from_hash(want_scale, (lo, hi))).max() < 1e-6
    for name, spin_mode in (("q_none", "none"), ("q_normal", "normal"), ("q_up", "up")):
        q = ins.orientation(ins.rotation_from_hash(want_rot), normals, align, spin_mode)
        g = ins.canonical(got[name].astype(np.float64))
        err = np.minimum(np.abs(g - q).max(axis=1), np.abs(g + q).max(axis=1))
        assert err.max() < 1e-6, (name, err.max())
