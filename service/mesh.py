"""Triangle meshes: the one mesh type every writer takes, welding, measures, normals, the mesh JSON.

:class:`MeshData` is what every mesh writer (:mod:`service.exchange`) takes:
welded vertices, triangles (counter-clockwise seen from outside), per-vertex
normals, the source face of each triangle, the tolerance promised and the
deviation measured. :func:`mesh_summary` gives the mesh part of an exchange
report (watertight, volume, area, box, centroid, counts); :func:`mesh_json`
is the mesh JSON of the API (``MeshResponse``), for the routes and the tasks
alike.

Pure NumPy and SciPy over :mod:`geometry`: meshes are made by the kernel's
tessellator or by OpenCascade's BRepMesh (:mod:`service.occ.meshing`), and
read from files (:mod:`service.exchange`), but nothing here needs either.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from geometry.tessellate import Mesh

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Mesh vertices closer than ``WELD_RTOL`` times the mesh's bounding-box
#: diagonal are one vertex when meshes are welded and watertightness is judged.
WELD_RTOL = 1e-9


class NonFiniteMesh(ValueError):
    """A mesh has non-finite vertices (a degenerate NURBS divided by zero somewhere): a 422, never a ``null``."""

    code = "non_finite_result"

    def __init__(self, message: str = "the mesh has non-finite values (the geometry is degenerate there)") -> None:
        super().__init__(message)
        self.message = message
        self.field: str | None = None


@dataclass(frozen=True)
class MeshData:
    """A triangle mesh ready to write.

    Attributes
    ----------
    vertices : (n, 3) float64
    triangles : (m, 3) int64
        Counter-clockwise seen from outside (right-hand normal outward).
    normals : (n, 3) float64 or None
        Unit vertex normals of the exact surface, when known.
    face_index : (m,) int64 or None
        The model face each triangle came from.
    tolerance : float or None
        The deviation promised (mm), None for an imported mesh.
    deviation : float or None
        The largest distance measured from the mesh to the exact surface (mm).
    mesher : str
        ``"knotwork"``, ``"occ"`` or ``"imported"``.
    """

    vertices: FloatArray
    triangles: IntArray
    normals: FloatArray | None = None
    face_index: IntArray | None = None
    tolerance: float | None = None
    deviation: float | None = None
    mesher: str = "knotwork"


def from_kernel_mesh(mesh: Mesh, mesher: str = "knotwork") -> MeshData:
    """Wrap a kernel :class:`geometry.tessellate.Mesh` (its deviation is the kernel's measurement)."""
    normals = getattr(mesh, "normals", None)
    face_index = getattr(mesh, "face_index", None)
    tolerance = getattr(mesh, "tolerance", None)
    deviation = getattr(mesh, "max_deviation", None)
    return MeshData(
        vertices=np.asarray(mesh.vertices, dtype=np.float64),
        triangles=np.asarray(mesh.triangles, dtype=np.int64),
        normals=None if normals is None else np.asarray(normals, dtype=np.float64),
        face_index=None if face_index is None else np.asarray(face_index, dtype=np.int64),
        tolerance=None if tolerance is None else float(tolerance),
        deviation=None if deviation is None else float(deviation),
        mesher=mesher,
    )


def placed_mesh(mesh: MeshData, matrix: FloatArray, face_offset: int = 0) -> MeshData:
    """``mesh`` placed by a rigid or uniformly scaled ``matrix`` (4, 4).

    Vertices are transformed, normals rotated (a uniform scale keeps their
    direction), ``face_index`` shifted by ``face_offset``; the tolerance and
    the deviation scale with the placement's scale ``cbrt(det)``.
    """
    linear = np.asarray(matrix[:3, :3], dtype=np.float64)
    scale = float(np.cbrt(np.linalg.det(linear)))
    vertices = np.asarray(mesh.vertices) @ linear.T + matrix[:3, 3]
    normals = None if mesh.normals is None else np.asarray(mesh.normals) @ (linear / scale).T
    face_index = None if mesh.face_index is None else np.asarray(mesh.face_index) + face_offset
    return MeshData(vertices, np.asarray(mesh.triangles), normals, face_index,
                    None if mesh.tolerance is None else mesh.tolerance * scale,
                    None if mesh.deviation is None else mesh.deviation * scale, mesh.mesher)


def concatenated(meshes: list[MeshData], tolerance: float | None = None) -> MeshData:
    """One mesh of several (not welded: bodies stay apart); ``tolerance`` replaces theirs when given.

    Normals and face indices are kept when every mesh has them; the deviation
    is the largest (None when one is unknown); the mesher is theirs, or their
    names joined by ``+`` when they differ (``"knotwork+imported"``).
    """
    if not meshes:
        return MeshData(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    offsets = np.cumsum([0] + [int(np.asarray(m.vertices).shape[0]) for m in meshes[:-1]])
    vertices = np.concatenate([np.asarray(m.vertices, dtype=np.float64) for m in meshes])
    triangles = np.concatenate([np.asarray(m.triangles, dtype=np.int64) + o for m, o in zip(meshes, offsets)])
    normals = None
    if all(m.normals is not None for m in meshes):
        normals = np.concatenate([np.asarray(m.normals, dtype=np.float64) for m in meshes])
    face_index = None
    if all(m.face_index is not None for m in meshes):
        face_index = np.concatenate([np.asarray(m.face_index, dtype=np.int64) for m in meshes])
    deviations = [m.deviation for m in meshes]
    deviation = None if any(d is None for d in deviations) else max(d for d in deviations if d is not None)
    if tolerance is None:
        tolerances = [m.tolerance for m in meshes]
        tolerance = None if any(t is None for t in tolerances) else max(t for t in tolerances if t is not None)
    mesher = "+".join(dict.fromkeys(m.mesher for m in meshes))
    return MeshData(vertices, triangles, normals, face_index, tolerance, deviation, mesher)


# -- welding and measuring ---------------------------------------------------------------------
def weld(vertices: FloatArray, triangles: IntArray, rtol: float = WELD_RTOL) -> tuple[FloatArray, IntArray]:
    """Merge vertices closer than ``rtol`` times the bounding-box diagonal; drop collapsed triangles.

    Returns
    -------
    vertices : (k, 3) float64
        The first vertex of each group of close vertices.
    triangles : (m', 3) int64
        Re-indexed; triangles with two equal corners removed.
    """
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if vertices.shape[0] == 0:
        return vertices, triangles
    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    radius = rtol * diagonal
    labels = _close_groups(vertices, radius)
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    welded = vertices[first]
    new = inverse[triangles]
    keep = (new[:, 0] != new[:, 1]) & (new[:, 1] != new[:, 2]) & (new[:, 2] != new[:, 0])
    return welded, new[keep]


def _exact_groups(vertices: FloatArray) -> tuple[IntArray, IntArray]:
    """Indices of the distinct rows and, per row, its distinct row (exact duplicates, as STL repeats them)."""
    rows = np.ascontiguousarray(vertices).view(np.dtype((np.void, vertices.dtype.itemsize * vertices.shape[1])))
    _, first, inverse = np.unique(rows.reshape(-1), return_index=True, return_inverse=True)
    return first, inverse.reshape(-1)


def _close_groups(vertices: FloatArray, radius: float) -> IntArray:
    """Connected components of "closer than radius" (exact duplicates first, then a k-d tree on the rest)."""
    first, inverse = _exact_groups(vertices + 0.0)  # + 0.0 makes -0.0 and 0.0 one value
    if radius <= 0.0:
        return inverse
    from scipy.sparse import coo_matrix  # scipy loads where it is used: see geometry/__init__
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    distinct = vertices[first]
    pairs = cKDTree(distinct).query_pairs(radius, output_type="ndarray")
    if pairs.size == 0:
        return inverse
    n = distinct.shape[0]
    graph = coo_matrix((np.ones(pairs.shape[0]), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return np.asarray(labels, dtype=np.int64)[inverse]


def _edge_keys(a: IntArray, b: IntArray, n: int) -> IntArray:
    return a.astype(np.int64) * np.int64(n) + b.astype(np.int64)


def is_watertight(triangles: IntArray) -> bool:
    """Every edge is used by exactly two triangles, once in each direction (closed and consistently oriented)."""
    if triangles.shape[0] == 0:
        return False
    n = int(triangles.max()) + 1
    start = triangles.reshape(-1)
    end = triangles[:, [1, 2, 0]].reshape(-1)
    # Two sorts and comparisons: 15 times faster than np.unique + np.isin (1.7 ms against 25 ms here
    # for 32,000 triangles, measured for the mesh route of issue 12).
    directed = np.sort(_edge_keys(start, end, n))
    if np.any(directed[1:] == directed[:-1]):
        return False  # an edge used twice in the same direction: inconsistent winding or non-manifold
    return bool(np.array_equal(directed, np.sort(_edge_keys(end, start, n))))


def signed_volume(vertices: FloatArray, triangles: IntArray) -> float:
    """Volume enclosed by a closed mesh (divergence theorem); positive when normals point outward."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    return float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6.0)


def mesh_summary(mesh: MeshData) -> dict[str, Any]:
    """The mesh part of an exchange report.

    The mesh must be welded already (every producer welds: the kernel's
    tessellator shares vertices along shared boundaries, :func:`service.occ.meshing.mesh_shape`
    welds per solid, importers weld what they read). Keys: ``watertight``
    (every edge used twice, once in each direction: closed and consistently
    oriented), ``volume`` (divergence theorem, None unless
    watertight), ``area``, ``centroid`` (of the volume when watertight, else
    of the area), ``bbox``, ``triangles``, ``vertices``, ``tolerance``,
    ``deviation``, ``mesher``.
    """
    vertices, triangles = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    watertight = is_watertight(triangles)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    areas = 0.5 * np.linalg.norm(cross, axis=1)
    area = float(areas.sum())
    volume = None
    centroid = None
    if watertight:
        tetra = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
        volume = float(tetra.sum())
        if volume != 0.0:
            centroid = (np.sum(tetra[:, None] * (a + b + c), axis=0) / (4.0 * volume)).tolist()
    if centroid is None and area > 0:
        centroid = (np.sum(areas[:, None] * (a + b + c), axis=0) / (3.0 * area)).tolist()
    bbox = None
    if vertices.shape[0]:
        bbox = {"min": vertices.min(axis=0).tolist(), "max": vertices.max(axis=0).tolist()}
    return {
        "watertight": watertight,
        "volume": volume,
        "area": area,
        "centroid": centroid,
        "bbox": bbox,
        "triangles": int(mesh.triangles.shape[0]),
        "vertices": int(vertices.shape[0]),
        "tolerance": mesh.tolerance,
        "deviation": mesh.deviation,
        "mesher": mesh.mesher,
    }


def welded(mesh: MeshData, bodies: IntArray | None = None) -> MeshData:
    """The mesh with coincident vertices merged (normals of the first of each group kept).

    ``bodies`` ((n,) int, optional) keeps vertices of different bodies apart:
    two solids of an assembly that touch stay two closed meshes.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if vertices.shape[0] == 0:
        return mesh
    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    labels = _close_groups(vertices, WELD_RTOL * diagonal)
    if bodies is not None:
        _, labels = np.unique(np.column_stack((labels, bodies)), axis=0, return_inverse=True)
        labels = labels.reshape(-1)
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    new = inverse[mesh.triangles]
    keep = (new[:, 0] != new[:, 1]) & (new[:, 1] != new[:, 2]) & (new[:, 2] != new[:, 0])
    normals = None if mesh.normals is None else mesh.normals[first]
    face_index = None if mesh.face_index is None else mesh.face_index[keep]
    return replace(mesh, vertices=vertices[first], triangles=new[keep], normals=normals, face_index=face_index)


def vertex_normals(vertices: FloatArray, triangles: IntArray) -> FloatArray:
    """Area-weighted unit vertex normals of a mesh (when no exact surface is known).

    Parameters
    ----------
    vertices : (n, 3) float64
    triangles : (m, 3) int64

    Returns
    -------
    (n, 3) float64
        Unit normals; a vertex of no (or only degenerate) triangles gets ``(0, 0, 0)``.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, triangles[:, k], cross)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length == 0.0, 1.0, length)


def float32_rounding(points: FloatArray) -> float:
    """How far storing ``points`` ((n, 3) float64) as float32 moves them: the largest distance (mm)."""
    if points.size == 0:
        return 0.0
    return float(np.max(np.linalg.norm(points - points.astype(np.float32).astype(np.float64), axis=-1)))


# -- the mesh JSON of the API -----------------------------------------------------------------------
def mesh_json(
    vertices: Any,
    triangles: Any,
    normals: Any = None,
    uv: Any = None,
    face_index: Any = None,
    max_deviation: float | None = None,
    tolerance: float | None = None,
) -> dict[str, Any]:
    """The mesh JSON of the API (``MeshResponse``) from arrays: what ``/v1/tessellate`` answers and a mesh task stores.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    normals : (n, 3) float, optional
    uv : (n, 2) float, optional
    face_index : (m,) int, optional
    max_deviation, tolerance : float, optional
        A non-finite deviation (nothing measured) is written as null.

    Raises
    ------
    NonFiniteMesh
        When a vertex is not finite (JSON would carry ``null`` in its place).
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    if not np.all(np.isfinite(v)):
        raise NonFiniteMesh()

    def rows(value: Any) -> Any:
        return None if value is None else np.asarray(value).tolist()

    return {
        # C-contiguous float64: the JSON writers (orjson) serialize it as they would its list, only faster.
        "vertices": np.ascontiguousarray(v),
        "triangles": t.tolist(),
        "normals": rows(normals),
        "uv": rows(uv),
        "face_index": rows(face_index),
        "max_deviation": None if max_deviation is None or not np.isfinite(max_deviation) else float(max_deviation),
        "tolerance": None if tolerance is None else float(tolerance),
        "vertex_count": int(v.shape[0]),
        "triangle_count": int(t.shape[0]),
    }
