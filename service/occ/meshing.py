"""OpenCascade's BRepMesh for imported B-reps (and for comparison), with the deviation measured.

:func:`mesh_shape` uses
``BRepMesh_IncrementalMesh(shape, tolerance, False, angular)`` (absolute
deflection: build123d's relative default left triangle centroids 6x the
tolerance away on a torus here, NOTES.md) on the shape converted to NURBS
(``BRepBuilderAPI_NurbsConvert``, exact for analytic faces), so every node's
UV parameters refer to a B-spline surface the kernel can evaluate. The
deviation is then measured, not assumed (:func:`measure_deviation`): at each
triangle's centroid and edge midpoints the distance to the face's surface is
found by Newton iteration on ``|S(u, v) - x|^2`` started from the UV of the
same point of the triangle in parameter space (an upper bound of the true
distance: it is the distance to an actual surface point). The result is a
:class:`service.mesh.MeshData`, welded per solid.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from OCP.BRep import BRep_Tool
from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
from OCP.BRepMesh import BRepMesh_IncrementalMesh
from OCP.BRepTools import BRepTools
from OCP.TopAbs import TopAbs_REVERSED
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS_Shape

from service.budget import MAX_TRIANGLES, check_triangle_count
from service.mesh import MeshData, vertex_normals, welded

from .bridge import BridgeError, iter_faces, surface_from_occ
from .failures import OCC_FAILURES

if TYPE_CHECKING:
    from geometry.surface import BSplineSurface

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


# -- OpenCascade meshing ---------------------------------------------------------------------
def mesh_shape(
    shape: TopoDS_Shape,
    tolerance: float,
    angular_tolerance: float,
    max_triangles: int = MAX_TRIANGLES,
    parallel: bool = False,
) -> MeshData:
    """Mesh every face with BRepMesh (absolute deflection) and measure the deviation.

    Parameters
    ----------
    shape : TopoDS_Shape
        Left unchanged: the mesh is made on a NURBS copy.
    tolerance : float
        Linear deflection (mm), absolute.
    angular_tolerance : float
        Angular deflection (radians).
    max_triangles : int
        The triangle budget: BRepMesh's triangles are counted face by face, before any array of this
        mesh is built, and more than this raises :class:`service.budget.TriangleBudgetExceeded`.
    parallel : bool
        BRepMesh's ``isInParallel``: faces meshed on OpenCascade's thread pool (the same triangles:
        tests/test_mesh_speed.py). The exports do not use it: a process forked after OpenCascade's pool
        started (a build123d boolean in the parent is enough) inherits the pool without its threads, and
        a parallel BRepMesh there waits for them forever; a worker cannot tell whether its parent started
        the pool (its thread count does not say: numpy's BLAS threads are there too), so meshing stays
        serial (tests/test_mesh_speed.py keeps the hang from coming back).

    Returns
    -------
    MeshData
        Normals from the exact surfaces, ``face_index`` in :func:`iter_faces`
        order, ``deviation`` measured as described in the module docstring.
    """
    try:
        nurbs = BRepBuilderAPI_NurbsConvert(shape, True).Shape()
        mesher = BRepMesh_IncrementalMesh(nurbs, tolerance, False, angular_tolerance, bool(parallel))
        if not mesher.IsDone():
            raise BridgeError("OpenCascade's BRepMesh failed on the shape", "file")
    except OCC_FAILURES as exc:
        raise BridgeError(f"OpenCascade's BRepMesh failed: {exc}", "file") from None
    all_vertices: list[FloatArray] = []
    all_normals: list[FloatArray] = []
    all_triangles: list[IntArray] = []
    all_faces: list[IntArray] = []
    all_bodies: list[IntArray] = []
    deviation = 0.0
    offset = 0
    faces = iter_faces(nurbs)
    total = 0
    for face in faces:  # count first: a mesh over the budget costs no arrays, normals or deviation
        counted = BRep_Tool.Triangulation_s(face, TopLoc_Location())
        total += 0 if counted is None else counted.NbTriangles()
        check_triangle_count(total, max_triangles)
    body_of = _bodies(nurbs, faces)
    for index, face in enumerate(faces):
        location = TopLoc_Location()
        triangulation = BRep_Tool.Triangulation_s(face, location)
        if triangulation is None or triangulation.NbTriangles() == 0:
            continue
        n_nodes = triangulation.NbNodes()
        n_triangles = triangulation.NbTriangles()
        if location.IsIdentity():  # the usual case: one call per node (a third of the time of three)
            nodes = np.array([triangulation.Node(i).Coord() for i in range(1, n_nodes + 1)], dtype=np.float64)
        else:
            transform = location.Transformation()
            nodes = np.array([_xyz(triangulation.Node(i).Transformed(transform)) for i in range(1, n_nodes + 1)])
        corners = np.array([triangulation.Triangle(i).Get() for i in range(1, n_triangles + 1)], dtype=np.int64) - 1
        reversed_face = face.Orientation() == TopAbs_REVERSED
        if reversed_face:
            corners = corners[:, [0, 2, 1]]
        normals = None
        surface = None
        if triangulation.HasUVNodes():
            uv = np.array([triangulation.UVNode(i).Coord() for i in range(1, n_nodes + 1)], dtype=np.float64)
            try:
                surface = surface_from_occ(BRep_Tool.Surface_s(face), BRepTools.UVBounds_s(face))
            except BridgeError:  # one face's surface that does not convert costs its exact normals, not the mesh
                surface = None
        if surface is not None:
            normals = surface_normals(surface, uv)
            if reversed_face:
                normals = -normals
            deviation = max(deviation, measure_deviation(surface, nodes, uv, corners))
        else:
            deviation = float("nan")
        if normals is None:
            normals = vertex_normals(nodes, corners)
        all_vertices.append(nodes)
        all_normals.append(normals)
        all_triangles.append(corners + offset)
        all_faces.append(np.full(n_triangles, index, dtype=np.int64))
        all_bodies.append(np.full(n_nodes, body_of[index], dtype=np.int64))
        offset += n_nodes
    if not all_triangles:
        raise BridgeError("BRepMesh produced no triangles (the shape has no faces)", "file")
    triangles = np.concatenate(all_triangles)
    mesh = MeshData(
        vertices=np.concatenate(all_vertices),
        triangles=triangles,
        normals=np.concatenate(all_normals),
        face_index=np.concatenate(all_faces),
        tolerance=float(tolerance),
        deviation=None if not np.isfinite(deviation) else float(deviation),
        mesher="occ",
    )
    return welded(mesh, np.concatenate(all_bodies))


def _bodies(shape: TopoDS_Shape, faces: list[Any]) -> list[int]:
    """For each face, the index of the solid (else shell) it belongs to; a free face is its own body."""
    from OCP.TopAbs import TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    owners = []
    for kind in (TopAbs_SOLID, TopAbs_SHELL):
        ancestry = TopTools_IndexedDataMapOfShapeListOfShape()
        TopExp.MapShapesAndAncestors_s(shape, TopAbs_FACE, kind, ancestry)
        owners.append(ancestry)
    result = []
    for index, face in enumerate(faces):
        body = -1 - index
        for level, ancestry in enumerate(owners):
            if ancestry.Contains(face):
                parents = ancestry.FindFromKey(face)
                if parents.Size():
                    body = hash((level, parents.First().__hash__()))
                    break
        result.append(body)
    return result


def _xyz(point: Any) -> tuple[float, float, float]:
    return point.X(), point.Y(), point.Z()


# -- measuring against the exact surface -----------------------------------------------------
def _surface_derivatives(surface: BSplineSurface, u: FloatArray, v: FloatArray, order: int) -> FloatArray:
    """``d[k][l]`` = d^(k+l) S / du^k dv^l at the paired parameters; shape (order+1, order+1, n, 3)."""
    return np.asarray(surface.derivatives(u, v, order))


def _clamp_uv(surface: BSplineSurface, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    return np.clip(u, u0, u1), np.clip(v, v0, v1)


def surface_normals(surface: BSplineSurface, uv: FloatArray) -> FloatArray:
    """Unit normals ``S_u x S_v`` at ``uv`` ((n, 2)); the kernel's ``normal`` handles poles."""
    u, v = _clamp_uv(surface, uv[:, 0], uv[:, 1])
    return np.asarray(surface.normal(u, v), dtype=np.float64).reshape(-1, 3)


def distinct_edges(triangles: IntArray, n_vertices: int) -> IntArray:
    """The distinct edges of ``triangles`` ((m, 3) indices below ``n_vertices``) as (k, 2) sorted pairs.

    The same rows in the same (lexicographic) order as ``np.unique(np.sort(edges, axis=1), axis=0)``, found
    as one int64 key ``a * n_vertices + b`` per edge: a 1-D unique, about 10x faster than the row-wise one.
    """
    edges = np.sort(np.concatenate((triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]])), axis=1)
    count = np.int64(max(int(n_vertices), 1))
    keys = np.unique(edges[:, 0].astype(np.int64) * count + edges[:, 1].astype(np.int64))
    return np.stack((keys // count, keys % count), axis=1)


def measure_deviation(surface: BSplineSurface, vertices: FloatArray, uv: FloatArray, triangles: IntArray,
                      iterations: int = 5) -> float:
    """Largest distance from the triangles' centroids and edge midpoints to ``surface``.

    Parameters
    ----------
    surface : BSplineSurface
        The exact surface the triangles approximate.
    vertices : (n, 3) float64
    uv : (n, 2) float64
        Parameters of the vertices on ``surface``.
    triangles : (m, 3) int64

    Each sample point ``x`` (triangle centroids, and the midpoint of every
    distinct edge) starts at the same combination of its corners' UV and
    takes up to ``iterations`` Newton steps on
    ``f(u, v) = |S(u, v) - x|^2 / 2`` (gradient ``[r.S_u, r.S_v]``, Hessian
    with the second derivatives), clamped to the domain, stopping early once
    no step moves by more than 1e-12 of the domain; the distance to the best
    surface point seen is the sample's deviation.
    """
    if triangles.shape[0] == 0:
        return 0.0
    # centroids, and the midpoint of every distinct edge (each is shared by two triangles)
    edges = distinct_edges(triangles, vertices.shape[0])
    points = np.concatenate((vertices[triangles].mean(axis=1), 0.5 * (vertices[edges[:, 0]] + vertices[edges[:, 1]])))
    params = np.concatenate((uv[triangles].mean(axis=1), 0.5 * (uv[edges[:, 0]] + uv[edges[:, 1]])))
    u, v = _clamp_uv(surface, params[:, 0], params[:, 1])
    span_u = max(surface.domain_u[1] - surface.domain_u[0], 1e-300)
    span_v = max(surface.domain_v[1] - surface.domain_v[0], 1e-300)
    best = np.full(points.shape[0], np.inf)
    active = np.arange(points.shape[0])
    for step in range(iterations + 1):
        d = _surface_derivatives(surface, u[active], v[active], 0 if step == iterations else 2)
        residual = d[0, 0] - points[active]
        best[active] = np.minimum(best[active], np.linalg.norm(residual, axis=1))
        if step == iterations:
            break
        su, sv = d[1, 0], d[0, 1]
        g_u = np.einsum("ij,ij->i", residual, su)
        g_v = np.einsum("ij,ij->i", residual, sv)
        h_uu = np.einsum("ij,ij->i", su, su) + np.einsum("ij,ij->i", residual, d[2, 0])
        h_uv = np.einsum("ij,ij->i", su, sv) + np.einsum("ij,ij->i", residual, d[1, 1])
        h_vv = np.einsum("ij,ij->i", sv, sv) + np.einsum("ij,ij->i", residual, d[0, 2])
        det = h_uu * h_vv - h_uv * h_uv
        ok = np.abs(det) > 1e-300
        safe = np.where(ok, det, 1.0)
        du = np.where(ok, -(h_vv * g_u - h_uv * g_v) / safe, 0.0)
        dv = np.where(ok, -(h_uu * g_v - h_uv * g_u) / safe, 0.0)
        new_u, new_v = _clamp_uv(surface, u[active] + du, v[active] + dv)
        moving = (np.abs(new_u - u[active]) > 1e-12 * span_u) | (np.abs(new_v - v[active]) > 1e-12 * span_v)
        u[active], v[active] = new_u, new_v
        active = active[moving]
        if active.size == 0:
            break
    # where the last steps landed (points that converged stopped being evaluated in the loop)
    final = _surface_derivatives(surface, u, v, 0)[0, 0]
    best = np.minimum(best, np.linalg.norm(final - points, axis=1))
    return float(best.max())
