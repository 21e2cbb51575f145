"""The kernel's trimmed-B-rep mesher on an imported OpenCascade shape, BRepMesh for the faces it refuses.

:func:`mesh_shape_kernel` is ``mesher="knotwork"`` for an imported B-rep part (issue 14):

1. :func:`service.occ.brep_bridge.body_from_shape` turns the shape into a kernel
   :class:`geometry.brep.BRepBody` (every face as NURBS with its trims, edges shared);
2. :func:`geometry.tessellate_brep.tessellate_body` meshes it: edges discretized once and shared by both
   faces (watertight by construction), every triangle's deviation measured by projection onto the exact
   surface; in a sandbox child the edges and faces are shared by one forked process per core
   (:func:`service.occ.forked_map.kernel_mapper`), the same mesh bit for bit;
3. a face the kernel could not mesh within the tolerance (:class:`geometry.tessellate_brep.FaceFailure`)
   is filled from OpenCascade's BRepMesh, for that face only: BRepMesh's interior nodes of the face
   (projected onto the kernel's surface, so their ``(u, v)`` are the kernel's) and the kernel's boundary
   polygon of the face (``FaceFailure.loops`` / ``loop_uv``: the neighbours' own edge polylines) are
   triangulated again by a constrained Delaunay triangulation in ``(u, v)``, so the face shares its
   boundary vertices with its neighbours and the mesh stays watertight; its deviation is measured by the
   same projection as the kernel's faces;
4. face indices are mapped back to the source shape's faces (``TopExp.MapShapes`` order, as
   :func:`service.occ.meshing.mesh_shape` numbers them), so face colours apply.

:func:`mesh_body_kernel` does steps 2-4 for a kernel body part (:attr:`service.model.Part.body`), its
OpenCascade faces those :func:`service.occ.bridge.shape_from_part` built from it.

Where the kernel cannot take the part at all (a face the bridge cannot convert, or a fill that fails),
the whole part is meshed by BRepMesh (:func:`service.occ.meshing.mesh_shape`) and the result says so:
an imported file is never refused because one of its faces is unusual.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pythoncdt
import shapely
from numpy.typing import NDArray
from OCP.BRep import BRep_Tool
from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
from OCP.BRepMesh import BRepMesh_IncrementalMesh
from OCP.TopAbs import TopAbs_EDGE
from OCP.TopExp import TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS, TopoDS_Face, TopoDS_Shape
from OCP.TopTools import TopTools_IndexedMapOfShape

from geometry.brep import BRepBody, TrimmedFace
from geometry.errors import GeometryError
from geometry.tessellate_brep import BodyMesh, FaceFailure, closest_points, tessellate_body, triangle_deviations
from service.budget import MAX_TRIANGLES, check_triangle_count
from service.mesh import MeshData

from .brep_bridge import body_from_shape
from .bridge import BridgeError, BuiltShape, iter_faces
from .failures import OCC_FAILURES
from .forked_map import kernel_mapper
from .meshing import mesh_shape

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: A BRepMesh node is kept for a fallback face only when it is farther than this fraction of the face's
#: shortest boundary segment (in ``(u, v)``) from the boundary: BRepMesh's own edge nodes lie on the exact
#: edge, a chord's sag inside the kernel's polygon, and would make slivers (or split a shared segment).
FILL_CLEARANCE = 0.05


@dataclass(frozen=True)
class KernelMeshing:
    """The result of :func:`mesh_shape_kernel`.

    Attributes
    ----------
    mesh : MeshData
        ``mesher`` is ``"knotwork"`` (some faces may be BRepMesh's, see ``fallback_faces``), or ``"occ"``
        when the whole part fell back to BRepMesh.
    fallback_faces : tuple of int
        Source faces (``TopExp.MapShapes`` order) meshed from BRepMesh's nodes and stitched to their
        neighbours; every face when the whole part fell back.
    warnings : tuple of str
        What fell back and why, for the export report.
    """

    mesh: MeshData
    fallback_faces: tuple[int, ...] = ()
    warnings: tuple[str, ...] = ()

#: What filling a refused face from BRepMesh may raise: the part is then meshed by BRepMesh whole.
_MESHING_FAILURES: tuple[type[Exception], ...] = (GeometryError, BridgeError, *OCC_FAILURES, RuntimeError,
                                                  ValueError)


def mesh_shape_kernel(
    shape: TopoDS_Shape, tolerance: float, angular_tolerance: float, max_triangles: int = MAX_TRIANGLES
) -> KernelMeshing:
    """Mesh ``shape`` with the kernel's tessellator (see the module docstring).

    Parameters
    ----------
    shape : TopoDS_Shape
        Left unchanged.
    tolerance : float
        Largest deviation (mm) of a triangle from its face, measured by projection.
    angular_tolerance : float
        Radians (see :func:`geometry.tessellate_brep.tessellate_body`).
    max_triangles : int
        The triangle budget (:class:`service.budget.TriangleBudgetExceeded` beyond it).

    Returns
    -------
    KernelMeshing
    """
    conversion = body_from_shape(shape)
    if conversion.failures:
        listed = "; ".join(f"face {f.face}: {f.reason}" for f in conversion.failures[:5])
        return _whole_part(shape, tolerance, angular_tolerance, max_triangles,
                           f"{len(conversion.failures)} face(s) could not be converted to kernel NURBS ({listed})")
    body = conversion.body
    if body.n_faces == 0:
        raise BridgeError("the shape has no faces to mesh", "file")
    source_faces = np.asarray(conversion.source_faces, dtype=np.int64)
    occ_faces = iter_faces(shape)
    return _mesh_body(body, [occ_faces[int(f)] for f in source_faces], source_faces, shape, tolerance,
                      angular_tolerance, max_triangles)


def mesh_body_kernel(body: BRepBody, built: BuiltShape, tolerance: float, angular_tolerance: float,
                     max_triangles: int = MAX_TRIANGLES) -> KernelMeshing:
    """Mesh a kernel body part (:attr:`service.model.Part.body`) as :func:`mesh_shape_kernel` meshes a shape.

    Parameters
    ----------
    body : BRepBody
    built : BuiltShape
        The body built by :func:`service.occ.bridge.shape_from_part` (``faces`` in body order): BRepMesh
        meshes its faces where the kernel cannot. ``face_index`` is the body's face index.
    """
    faces = list(built.faces)
    return _mesh_body(body, faces, np.arange(body.n_faces, dtype=np.int64), built.shape, tolerance,
                      angular_tolerance, max_triangles, faces)


def mesh_faces_in_order(shape: TopoDS_Shape, faces: Sequence[TopoDS_Face], tolerance: float,
                        angular_tolerance: float, max_triangles: int = MAX_TRIANGLES) -> MeshData:
    """:func:`service.occ.meshing.mesh_shape` with ``face_index`` the position of each face in ``faces``."""
    mesh = mesh_shape(shape, tolerance, angular_tolerance, max_triangles)
    order = iter_faces(shape)
    position = TopTools_IndexedMapOfShape()
    for face in faces:
        position.Add(face)
    mapping = np.array([position.FindIndex(face) - 1 for face in order], dtype=np.int64)
    if mesh.face_index is None or np.any(mapping < 0):
        raise BridgeError("the shape's faces are not the body's", "body")
    return replace(mesh, face_index=mapping[mesh.face_index])


def _mesh_body(body: BRepBody, occ_faces: Sequence[TopoDS_Face], source_faces: IntArray, shape: TopoDS_Shape,
               tolerance: float, angular_tolerance: float, max_triangles: int,
               order: Sequence[TopoDS_Face] | None = None) -> KernelMeshing:
    """The kernel's mesh of ``body``, ``occ_faces[i]`` the OpenCascade face of body face ``i`` (for BRepMesh),
    ``source_faces[i]`` the face index reported for it; ``order``: the face order of a whole-part fallback."""
    try:
        # in a sandbox child, the edges and faces are shared by forked children, one per core
        body_mesh = tessellate_body(body, tolerance, angular_tolerance, mapper=kernel_mapper())
    except GeometryError as exc:
        # also a ParameterError: the options were checked at the door, so this is the kernel's own limit (an
        # edge needing more segments than it allows, seen on dm1-id-214 at 1e-3 mm), which BRepMesh may not have
        return _whole_part(shape, tolerance, angular_tolerance, max_triangles, f"the kernel's tessellator: {exc}",
                           order)
    fallback: list[int] = []
    reasons: list[str] = []
    for failure in body_mesh.failures:
        source = int(source_faces[failure.face])
        try:
            points, triangles, deviation = fill_face(
                occ_faces[failure.face], body.faces[failure.face], failure, body_mesh, tolerance, angular_tolerance)
        except _MESHING_FAILURES as exc:
            return _whole_part(shape, tolerance, angular_tolerance, max_triangles,
                               f"face {source} could not be filled from BRepMesh ({exc}) after the kernel "
                               f"refused it ({failure.reason})", order)
        body_mesh = body_mesh.with_face(failure.face, points, triangles, deviation)
        fallback.append(source)
        reasons.append(f"face {source}: {failure.reason}")
    mesh = body_mesh.mesh
    check_triangle_count(int(mesh.triangles.shape[0]), max_triangles)
    data = MeshData(
        vertices=np.asarray(mesh.vertices, dtype=np.float64),
        triangles=np.asarray(mesh.triangles, dtype=np.int64),
        normals=np.asarray(mesh.normals, dtype=np.float64),
        face_index=source_faces[np.asarray(mesh.face_index, dtype=np.int64)],
        tolerance=float(tolerance),
        deviation=float(mesh.max_deviation),
        mesher="knotwork",
    )
    warnings: tuple[str, ...] = ()
    if fallback:
        warnings = (f"{len(fallback)} face(s) the kernel could not mesh were meshed by OpenCascade's BRepMesh "
                    f"and stitched to their neighbours: {'; '.join(reasons[:5])}",)
    return KernelMeshing(data, tuple(sorted(fallback)), warnings)


def _whole_part(shape: TopoDS_Shape, tolerance: float, angular_tolerance: float, max_triangles: int,
                why: str, order: Sequence[TopoDS_Face] | None = None) -> KernelMeshing:
    if order is None:
        mesh = mesh_shape(shape, tolerance, angular_tolerance, max_triangles)
    else:
        mesh = mesh_faces_in_order(shape, order, tolerance, angular_tolerance, max_triangles)
    faces = tuple(range(len(iter_faces(shape))))
    return KernelMeshing(mesh, faces, (f"meshed with OpenCascade's BRepMesh: {why}",))


def fill_face(occ_face: TopoDS_Face, face: TrimmedFace, failure: FaceFailure, body_mesh: BodyMesh,
              tolerance: float, angular_tolerance: float) -> tuple[FloatArray, IntArray, float]:
    """Triangles for a face the kernel refused, from BRepMesh's nodes inside the kernel's boundary polygon.

    Parameters
    ----------
    occ_face : TopoDS_Face
        The source face (left unchanged: BRepMesh meshes a NURBS copy).
    face : TrimmedFace
        Its kernel conversion (the surface the nodes are projected on, and ``reversed``).
    failure : FaceFailure
        The kernel's failure of this face: its boundary polygons as mesh vertex indices and ``(u, v)``.
    body_mesh : BodyMesh
        The kernel's mesh (the boundary vertices' 3D points).
    tolerance, angular_tolerance : float
        BRepMesh's deflections (absolute).

    Returns
    -------
    points : (n, 3) float64
        New interior vertices (on the exact surface).
    triangles : (m, 3) int64
        In :meth:`geometry.tessellate_brep.BodyMesh.with_face`'s numbering (boundary points first), counter-
        clockwise about the outward normal.
    deviation : float
        Largest distance of the triangles from the surface, measured by projection.
    """
    if not failure.loops or any(loop.size < 3 for loop in failure.loops):
        raise GeometryError("the face has no boundary polygon to fill", None)
    boundary_uv = np.concatenate(failure.loop_uv)
    boundary_ids = np.concatenate(failure.loops)
    interior_xyz, interior_guess = _brepmesh_interior(occ_face, tolerance, angular_tolerance)
    surface = face.surface
    interior_uv = np.zeros((0, 2))
    if interior_xyz.shape[0]:
        interior_uv, distance = closest_points(surface, interior_xyz, interior_guess)
        interior_uv = interior_uv[distance <= tolerance]
    interior_uv = _inside(interior_uv, failure.loop_uv)
    uv = np.concatenate((boundary_uv, interior_uv))
    segments, start = [], 0
    for loop in failure.loop_uv:
        k = loop.shape[0]
        ring = np.arange(start, start + k)
        segments.append(np.column_stack((ring, np.roll(ring, -1))))
        start += k
    triangles = _constrained_triangles(uv, np.concatenate(segments))
    if triangles.shape[0] == 0:
        raise GeometryError("the constrained triangulation of the face is empty", None)
    # counter-clockwise in (u, v) is S_u x S_v; a reversed face's outward normal is the opposite
    a, b, c = uv[triangles[:, 0]], uv[triangles[:, 1]], uv[triangles[:, 2]]
    clockwise = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    triangles[clockwise] = triangles[clockwise][:, [0, 2, 1]]
    if face.reversed:
        triangles = triangles[:, [0, 2, 1]]
    points = np.asarray(surface.evaluate(interior_uv[:, 0], interior_uv[:, 1]), dtype=np.float64).reshape(-1, 3)
    xyz = np.concatenate((np.asarray(body_mesh.mesh.vertices)[boundary_ids], points))
    # a degenerate edge (a pole) repeats one vertex: such triangles are empty
    key = np.concatenate((boundary_ids, -1 - np.arange(points.shape[0])))[triangles]
    triangles = triangles[(key[:, 0] != key[:, 1]) & (key[:, 1] != key[:, 2]) & (key[:, 0] != key[:, 2])]
    deviation, _, _ = triangle_deviations(surface, xyz[triangles], uv[triangles])
    return points, triangles, float(deviation.max()) if deviation.size else 0.0


def _brepmesh_interior(occ_face: TopoDS_Face, tolerance: float, angular_tolerance: float
                       ) -> tuple[FloatArray, FloatArray]:
    """BRepMesh's nodes of the face that lie on none of its edges: ``(n, 3)`` points and their ``(n, 2)`` UV."""
    nurbs = TopoDS.Face_s(BRepBuilderAPI_NurbsConvert(occ_face, True).Shape())
    BRepMesh_IncrementalMesh(nurbs, tolerance, False, angular_tolerance, False)
    location = TopLoc_Location()
    triangulation = BRep_Tool.Triangulation_s(nurbs, location)
    if triangulation is None or triangulation.NbNodes() == 0:
        return np.zeros((0, 3)), np.zeros((0, 2))
    n = triangulation.NbNodes()
    on_edge = np.zeros(n, dtype=bool)
    explorer = TopExp_Explorer(nurbs, TopAbs_EDGE)
    while explorer.More():
        polygon = BRep_Tool.PolygonOnTriangulation_s(TopoDS.Edge_s(explorer.Current()), triangulation, location)
        explorer.Next()
        if polygon is not None:
            nodes = polygon.Nodes()
            on_edge[[nodes.Value(i) - 1 for i in range(nodes.Lower(), nodes.Upper() + 1)]] = True
    transform = location.Transformation()
    inner = np.flatnonzero(~on_edge) + 1
    xyz = np.array([triangulation.Node(int(i)).Transformed(transform).Coord() for i in inner]).reshape(-1, 3)
    if not triangulation.HasUVNodes():
        raise GeometryError("BRepMesh gave no UV nodes", None)
    uv = np.array([triangulation.UVNode(int(i)).Coord() for i in inner]).reshape(-1, 2)
    return xyz, uv


def _inside(uv: FloatArray, loops: tuple[FloatArray, ...]) -> FloatArray:
    """The points of ``uv`` inside the polygon with holes, clear of its boundary (:data:`FILL_CLEARANCE`)."""
    if uv.shape[0] == 0:
        return uv
    polygon = shapely.Polygon(loops[0], [loop for loop in loops[1:]])
    lengths = np.concatenate([np.linalg.norm(np.roll(loop, -1, axis=0) - loop, axis=1) for loop in loops])
    positive = lengths[lengths > 0]
    clearance = FILL_CLEARANCE * float(positive.min()) if positive.size else 0.0
    inside = shapely.contains_xy(polygon, uv[:, 0], uv[:, 1])
    points = shapely.points(uv)
    clear = shapely.distance(polygon.boundary, points) > clearance
    kept = uv[inside & clear]
    if kept.shape[0] > 1:  # BRepMesh's nodes are distinct, but two may project to one (u, v)
        _, first = np.unique(np.round(kept / max(clearance, 1e-300)), axis=0, return_index=True)
        kept = kept[np.sort(first)]
    return kept


def _constrained_triangles(uv: FloatArray, segments: IntArray) -> IntArray:
    """Constrained Delaunay triangles of ``uv`` inside the rings ``segments`` (outer ring and holes)."""
    triangulation = pythoncdt.Triangulation(
        pythoncdt.VertexInsertionOrder.AUTO, pythoncdt.IntersectingConstraintEdges.NOT_ALLOWED, 0.0
    )
    triangulation.insert_vertices(np.ascontiguousarray(uv, dtype=np.float64))  # type: ignore[call-overload]
    triangulation.insert_edges(np.ascontiguousarray(segments, dtype=np.uintc))  # type: ignore[call-overload]
    triangulation.erase_outer_triangles_and_holes()
    if triangulation.vertices_count() != uv.shape[0]:
        raise GeometryError("the triangulation added points (the boundary crosses itself in (u, v))", None)
    return np.array(triangulation.triangles_array()["vertices"], dtype=np.int64)
