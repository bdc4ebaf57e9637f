# SPDX-License-Identifier: GPL-3.0-or-later
"""What differs between the Blender versions Corner Tiles supports (4.2 LTS to 5.x), in one place.

The node builders (``shader_nodes``, ``addon.scatter_nodes``) and the add-on call these functions,
named for what they do, instead of testing ``bpy.app.version`` where they are. Each difference is
detected from what the running Blender has (a node type, a socket, an RNA property), not from the
version number, so a point release that back-ports a feature takes the newer path by itself.

Differences handled here (found by building and evaluating every tree on 4.2.23, 4.5.18 and 5.0.1):

* **Transform Geometry by a matrix**: Blender 5.0 has a ``Mode`` menu *socket*; 4.2 to 4.5 have a
  ``mode`` *property* on the node (``'MATRIX'``).
* **Hash Value** (``FunctionNodeHashValue``) and **Integer Math** exist from 4.3 on: not used. The
  scatter's per-instance rotation, scale and pick come from ``core.instances``' hash emitted as
  Math nodes (``shader_nodes.ops.NodeOps``, exact integers in float32), so 4.2, 4.3+ and 5.x
  build the same tree and give the same instances (the CLI's too).
* **Evaluated geometry from Python** (``Object.evaluated_geometry()``, ``bpy.types.GeometrySet``)
  exists from 4.3 on; before, instances are read from the depsgraph's object instances.
* **Camera Info** (``GeometryNodeCameraInfo``: projection matrix, focal length, orthographic) is
  what camera culling reads (:func:`camera_nodes`); 4.5 and 5.0 have it, 4.2 does not: there the
  projection comes from modifier inputs driven by simple-expression drivers (:func:`drive_camera`,
  :data:`DRIVEN_CAMERA`), which Blender evaluates without Python. The **Active Camera** input
  node (the scene camera, followed per frame) is used where it exists (:func:`active_camera`).
* **Data-block names**: at most 63 bytes before 5.0 (255 from 5.0). Names are fitted to 63 bytes on
  every version (:mod:`shader_nodes.names`), so a file looks the same in each.
"""

from __future__ import annotations

from typing import NamedTuple

NAME_LIMIT_BYTES = 63  # the shortest data-block name limit of the supported versions (4.x)


def _bpy():
    import bpy

    return bpy


def has_node_type(idname: str) -> bool:
    """Whether the running Blender knows node type ``idname``."""
    return hasattr(_bpy().types, idname)


def set_transform_matrix_mode(node) -> None:
    """Put a Transform Geometry node into matrix mode (its ``Transform`` input drives it)."""
    mode = node.inputs.get("Mode")
    if mode is not None:  # 5.0+: a menu socket
        mode.default_value = "Matrix"
    else:  # 4.2 .. 4.5: a node property
        node.mode = "MATRIX"


def has_camera_info() -> bool:
    """Whether geometry nodes can read a camera's projection (the Camera Info node)."""
    return has_node_type("GeometryNodeCameraInfo") and has_node_type("GeometryNodeInputActiveCamera")


def active_camera(b):
    """The scene's active camera as an Object socket (Active Camera node), or None where the node is
    missing. ``b`` is a :class:`shader_nodes.builders.NodeBuilder`."""
    if not has_node_type("GeometryNodeInputActiveCamera"):
        return None
    return b.node("GeometryNodeInputActiveCamera").outputs[0]


class CameraSockets(NamedTuple):
    """What culling reads of a camera: world transform and location, projection matrix (Blender's,
    with the scene's aspect and the lens shift), and whether there is a camera at all."""

    transform: object
    location: object
    projection: object
    valid: object


def camera_nodes(b, camera, driven=None) -> CameraSockets:
    """The :class:`CameraSockets` of the Object socket ``camera`` (None: no camera). An empty input
    (or an object that is no camera) gives ``valid`` False: Camera Info then reports a focal length
    and an orthographic scale of 0. Without Camera Info (4.2) the projection is made from the
    ``driven`` sockets ({"Driven Camera Scale X": socket, ...}, see :func:`drive_camera`), valid
    where the driven scale is positive; without them ``valid`` is False."""
    info = b.node("GeometryNodeObjectInfo", transform_space="ORIGINAL")
    if camera is not None:
        b.link(camera, info.inputs["Object"])
    if camera is not None and not has_camera_info() and driven and len(driven) == len(DRIVEN_CAMERA):
        projection, valid = _driven_projection(b, driven)
        return CameraSockets(info.outputs["Transform"], info.outputs["Location"], projection, valid)
    if camera is None or not has_camera_info():
        identity = b.node("FunctionNodeCombineMatrix").outputs[0]
        return CameraSockets(info.outputs["Transform"], info.outputs["Location"], identity, False)
    data = b.node("GeometryNodeCameraInfo", camera)
    if not all(name in data.outputs for name in ("Projection Matrix", "Focal Length", "Orthographic Scale")):
        b.tree.nodes.remove(data)  # a Camera Info of another make: no culling rather than a broken group
        identity = b.node("FunctionNodeCombineMatrix").outputs[0]
        return CameraSockets(info.outputs["Transform"], info.outputs["Location"], identity, False)
    lens = b.math("ADD", data.outputs["Focal Length"], data.outputs["Orthographic Scale"])
    return CameraSockets(info.outputs["Transform"], info.outputs["Location"], data.outputs["Projection Matrix"],
                         b.compare("GREATER_THAN", lens, 0.0))


#: the driven inputs (scatter_nodes.DRIVEN_CAMERA_INPUTS) -> driver expression over the variables of
#: :func:`drive_camera`: Blender's projection with sensor fit AUTO (0) / HORIZONTAL (1) / VERTICAL (2),
#: for perspective and orthographic cameras (``Object.calc_matrix_camera`` gives the same)
DRIVEN_CAMERA = {
    "Driven Camera Scale X": "(2*lens/sw if fit < 0.5 else (2*lens/sw if fit < 1.5 else 2*lens/sh/asp))"
                             " * (max(1, 1/asp) if fit < 0.5 else 1) if ortho < 0.5 else"
                             " 2/os * (max(1, 1/asp) if fit < 0.5 else (1 if fit < 1.5 else 1/asp))",
    "Driven Camera Scale Y": "(2*lens/sw * (max(1, asp) if fit < 0.5 else asp) if fit < 1.5 else 2*lens/sh)"
                             " if ortho < 0.5 else 2/os * (max(1, asp) if fit < 0.5 else (asp if fit < 1.5 else 1))",
    "Driven Camera Scale Fit": "(2*lens/sw if fit < 1.5 else 2*lens/sh) if ortho < 0.5 else 2/os",
    "Driven Camera Shift X": "sx",
    "Driven Camera Shift Y": "sy",
    "Driven Camera Orthographic": "1 if ortho > 0.5 else 0",
}


def _driven_projection(b, driven):
    """Projection matrix from the driven inputs: P00, P11 the scales, the shift terms
    ``2 shift P_rr / scale_fit`` (perspective: column 3; orthographic: column 4, negated), w = -z
    (perspective) or 1 (orthographic). Valid where the driven X scale is positive."""
    ortho = driven["Driven Camera Orthographic"]
    persp = b.math("SUBTRACT", 1.0, ortho)
    fit = b.math("MAXIMUM", driven["Driven Camera Scale Fit"], 1e-12)
    p00, p11 = driven["Driven Camera Scale X"], driven["Driven Camera Scale Y"]
    shift_x = b.math("DIVIDE", b.math("MULTIPLY", b.math("MULTIPLY", driven["Driven Camera Shift X"], 2.0), p00), fit)
    shift_y = b.math("DIVIDE", b.math("MULTIPLY", b.math("MULTIPLY", driven["Driven Camera Shift Y"], 2.0), p11), fit)
    matrix = b.node("FunctionNodeCombineMatrix")
    values = {"Column 1 Row 1": p00, "Column 2 Row 2": p11, "Column 3 Row 3": 1.0,
              "Column 3 Row 1": b.math("MULTIPLY", shift_x, persp),
              "Column 3 Row 2": b.math("MULTIPLY", shift_y, persp),
              "Column 4 Row 1": b.math("MULTIPLY", shift_x, b.math("MULTIPLY", ortho, -1.0)),
              "Column 4 Row 2": b.math("MULTIPLY", shift_y, b.math("MULTIPLY", ortho, -1.0)),
              "Column 3 Row 4": b.math("MULTIPLY", persp, -1.0), "Column 4 Row 4": ortho}
    for socket in matrix.inputs:
        if socket.name in values:
            b.set(socket, values[socket.name])
        elif socket.type == "VALUE":
            b.set(socket, 0.0)
    return matrix.outputs[0], b.compare("GREATER_THAN", p00, 0.0)


def drive_camera(mod, identifiers: dict, camera, scene) -> None:
    """Blender without Camera Info: drive the modifier's ``Driven Camera ...`` inputs
    (``identifiers``: input name -> identifier) from ``camera`` (an object), or from ``scene``'s
    camera (``scene.camera.data...``: it follows the scene camera) when ``camera`` is None. Simple
    expressions only, so they evaluate without Python (background renders, no add-on). Does
    nothing where Camera Info exists."""
    if has_camera_info():
        return
    target_id, prefix = (camera, "data.") if camera is not None else (scene, "camera.data.")
    id_type = "OBJECT" if camera is not None else "SCENE"
    variables = {"lens": prefix + "lens", "sw": prefix + "sensor_width", "sh": prefix + "sensor_height",
                 "fit": prefix + "sensor_fit", "ortho": prefix + "type", "os": prefix + "ortho_scale",
                 "sx": prefix + "shift_x", "sy": prefix + "shift_y"}
    for name, expression in DRIVEN_CAMERA.items():
        ident = identifiers.get(name)
        if ident is None:
            continue
        path = f'["{ident}"]'
        mod.id_data.driver_remove(f'modifiers["{mod.name}"]{path}')
        driver = mod.id_data.driver_add(f'modifiers["{mod.name}"]{path}').driver
        driver.type = "SCRIPTED"
        for var_name, data_path in variables.items():
            if var_name not in expression:
                continue
            var = driver.variables.new()
            var.name, var.type = var_name, "SINGLE_PROP"
            var.targets[0].id_type = id_type
            var.targets[0].id = target_id
            var.targets[0].data_path = data_path
        if "asp" in expression:  # the render aspect: resolution times pixel aspect, from the scene
            for var_name, data_path in (("rx", "render.resolution_x"), ("ry", "render.resolution_y"),
                                        ("px", "render.pixel_aspect_x"), ("py", "render.pixel_aspect_y")):
                var = driver.variables.new()
                var.name, var.type = var_name, "SINGLE_PROP"
                var.targets[0].id_type = "SCENE"
                var.targets[0].id = scene
                var.targets[0].data_path = data_path
            expression = expression.replace("asp", "(rx*px/(ry*py))")
        driver.expression = expression


def clear_camera_drivers(mod, identifiers: dict) -> None:
    """Remove the drivers :func:`drive_camera` put on ``mod`` (culling switched off)."""
    for name in DRIVEN_CAMERA:
        ident = identifiers.get(name)
        if ident is not None:
            mod.id_data.driver_remove(f'modifiers["{mod.name}"]["{ident}"]')


def has_evaluated_geometry(obj) -> bool:
    """Whether evaluated geometry can be read from Python (4.3+)."""
    return hasattr(_bpy().types, "GeometrySet") and hasattr(obj, "evaluated_geometry")


def evaluated_instance_count(obj, depsgraph) -> int:
    """Number of instances the evaluated ``obj`` carries in its own geometry."""
    ev = obj.evaluated_get(depsgraph)
    if has_evaluated_geometry(ev):
        gs = ev.evaluated_geometry()  # the point cloud lives as long as gs
        pc = gs.instances_pointcloud()
        n = 0 if pc is None else len(pc.points)
        del pc, gs
        return n
    return len(_probe_instances(obj, ())[0])


def evaluated_point_count(obj, depsgraph) -> int:
    """Number of points in the evaluated ``obj``'s own point cloud. 4.3+: read from the evaluated
    geometry set; 4.2: a temporary modifier turns the point cloud into vertices, counted and removed
    again (as :func:`evaluated_instances` does for instances)."""
    ev = obj.evaluated_get(depsgraph)
    if not has_evaluated_geometry(ev):
        return _probe_points(obj)
    gs = ev.evaluated_geometry()
    pc = gs.pointcloud
    n = 0 if pc is None else len(pc.points)
    del pc, gs
    return n


PROBE_GROUP = "CT Instance Probe (temporary)"
_PROBE_TRANSFORM = "ct_probe_transform"


def _column_major_matrices(flat, n):
    """Blender's 4x4 matrix attribute (column-major) as (n, 4, 4) row-major float64."""
    import numpy as np

    return flat.reshape(n, 4, 4).transpose(0, 2, 1).astype(np.float64)


def _read_attributes(attributes, n, names):
    import numpy as np

    out = {}
    for name in names:
        a = attributes.get(name)
        if a is None:
            continue
        if a.data_type == "FLOAT4X4":
            buf = np.empty(n * 16, np.float32)
            a.data.foreach_get("value", buf)
            out[name] = _column_major_matrices(buf, n)
            continue
        dtype, width, key = {"FLOAT": (np.float32, 1, "value"), "INT": (np.int32, 1, "value"),
                             "FLOAT_VECTOR": (np.float32, 3, "vector"),
                             "BOOLEAN": (bool, 1, "value")}.get(a.data_type, (None, 0, ""))
        if dtype is None:
            continue
        buf = np.empty(n * width, dtype)
        a.data.foreach_get(key, buf)
        out[name] = buf.reshape(n, width) if width > 1 else buf
    return out


def evaluated_instances(obj, depsgraph, names=()):
    """The instances of the evaluated ``obj``: (local transforms (n, 4, 4) row-major, {name: values}).

    ``names``: instance attributes to read (``id``, ``ct_rank``...; missing ones are left out).
    4.3+: read from the evaluated geometry set. 4.2: a temporary geometry-nodes modifier turns the
    instances into vertices that carry their transform and attributes, the evaluated mesh is read
    and the modifier and its group are removed again (the file is left as it was).
    """
    import numpy as np

    ev = obj.evaluated_get(depsgraph)
    if has_evaluated_geometry(ev):
        gs = ev.evaluated_geometry()  # the point cloud lives as long as gs
        pc = gs.instances_pointcloud()
        if pc is None or len(pc.points) == 0:
            return np.empty((0, 4, 4)), {}
        n = len(pc.points)
        attrs = _read_attributes(pc.attributes, n, ("instance_transform", *names))
        mats = attrs.pop("instance_transform")
        del pc, gs
        return mats, attrs
    return _probe_instances(obj, names)


def _probe_group():
    bpy = _bpy()
    ng = bpy.data.node_groups.new(PROBE_GROUP, "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = ng.nodes, ng.links
    gin, gout = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    xf = nodes.new("GeometryNodeInstanceTransform")
    store = nodes.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "FLOAT4X4", "INSTANCE"
    store.inputs["Name"].default_value = _PROBE_TRANSFORM
    links.new(gin.outputs[0], store.inputs["Geometry"])
    links.new(xf.outputs[0], store.inputs["Value"])
    only = nodes.new("GeometryNodeSeparateComponents")
    links.new(store.outputs[0], only.inputs[0])
    to_pts = nodes.new("GeometryNodeInstancesToPoints")
    links.new(only.outputs["Instances"], to_pts.inputs["Instances"])
    to_verts = nodes.new("GeometryNodePointsToVertices")
    links.new(to_pts.outputs[0], to_verts.inputs["Points"])
    links.new(to_verts.outputs[0], gout.inputs[0])
    return ng


def _probe_points(obj) -> int:
    bpy = _bpy()
    ng = bpy.data.node_groups.new(PROBE_GROUP, "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gin, gout = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    only = ng.nodes.new("GeometryNodeSeparateComponents")
    ng.links.new(gin.outputs[0], only.inputs[0])
    to_verts = ng.nodes.new("GeometryNodePointsToVertices")
    ng.links.new(only.outputs["Point Cloud"], to_verts.inputs["Points"])
    ng.links.new(to_verts.outputs[0], gout.inputs[0])
    return _probe(obj, ng, "CT point probe", lambda me: len(me.vertices))


def _probe(obj, ng, label, read):
    """``read(mesh)`` of ``obj`` evaluated with the probe group ``ng`` as a temporary last geometry
    nodes modifier ``label``; the modifier and the group are removed again whatever happens."""
    bpy = _bpy()
    mod = obj.modifiers.new(label, "NODES")
    try:
        mod.node_group = ng
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        ev = obj.evaluated_get(dg)
        me = ev.to_mesh()
        try:
            return read(me)
        finally:
            ev.to_mesh_clear()
    finally:
        obj.modifiers.remove(mod)
        bpy.data.node_groups.remove(ng)
        bpy.context.evaluated_depsgraph_get().update()


def _probe_instances(obj, names):
    import numpy as np

    def read(me):
        n = len(me.vertices)
        return n, _read_attributes(me.attributes, n, (_PROBE_TRANSFORM, *names))

    n, attrs = _probe(obj, _probe_group(), "CT instance probe", read)
    if n == 0 or _PROBE_TRANSFORM not in attrs:
        return np.empty((0, 4, 4)), {}
    return attrs.pop(_PROBE_TRANSFORM), attrs


def ensure_node_tree(block):
    """The node tree of a material or world, switching nodes on where needed (4.x makes them
    without a tree; from 5.0 every material and world has one)."""
    if block.node_tree is None:
        block.use_nodes = True
    return block.node_tree


def new_material(name: str):
    """A new material with its node tree (the default Principled BSDF and output) on every version."""
    mat = _bpy().data.materials.new(name)
    ensure_node_tree(mat)
    return mat


def eevee_engine_id() -> str:
    """The render engine id of EEVEE: ``BLENDER_EEVEE_NEXT`` in 4.2 to 4.5, ``BLENDER_EEVEE`` from 5.0."""
    items = _bpy().types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"
