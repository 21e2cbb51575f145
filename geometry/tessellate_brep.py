"""Watertight triangle meshes of trimmed B-rep bodies, within a tolerance measured by projection.

The promise, checked on every triangle returned: the distance from the flat triangle to its face's exact
surface, found by projecting sample points of the triangle onto the surface (closest point, Newton from
the uv guess), is at most ``tolerance``. The samples are the centroid, the three edge midpoints and the
three points ``(2/3, 1/6, 1/6)`` (barycentric). ``BodyMesh.mesh.max_deviation`` is the largest such
distance over the whole mesh, ``BodyMesh.face_deviation`` the largest per face.

How:

1. Edges are discretized once. Every edge's parameter list is refined until the 3D chord of each
   segment is within the tolerance of the edge curve (point-to-segment distance at 1/4, 1/2, 3/4 of the
   segment), its tangent turns by at most the angular tolerance, and, for every face using the edge, the
   image on the surface of the p-curve's ``(u, v)`` chord is within the tolerance of the image of the
   p-curve (so the trimmed domain is kept in ``(u, v)`` too). The polyline's 3D points are the edge
   curve's (the body's vertices at its ends) and both faces of the edge use them by index: the mesh is
   watertight by construction. A seam's two uses share its points with two ``(u, v)`` images; a
   degenerate edge (a pole) is one vertex seen at several ``(u, v)`` points along its collapsed row.
2. Each face is triangulated in a plane where the tolerance is about isotropic: ``(X(u), Y(v))``, two
   monotone warps whose slopes follow the surface's second fundamental form (the point spacing a flat
   triangle of the tolerance allows in each direction), its normal's turning rate (the angular tolerance)
   and, where the surface is flat, its first fundamental form. A cylinder is therefore meshed with
   triangles spanning its length. Interior points are seeded row by row, each row spaced by the local
   allowance, and the polygon with holes and the points are triangulated by a constrained Delaunay
   triangulation (``pythoncdt``, the CDT library of A. Amirkhanov, MPL-2.0).
3. Every triangle's deviation is measured by projection; where one fails, the surface point closest to
   its worst sample is inserted and the face is triangulated again, until none fails.

Details that matter: a pole's row gets a ``(u, v)`` point level with every interior point near it (all
of them the pole's one vertex), so the fan around the pole follows the meridians; knots where the surface
creases (multiplicity >= degree and the normals differ across) become constraint chains of points; which
triangles are inside is decided by the nesting depth across the boundary rings (topology, not point tests);
triangles already measured keep their measurement when a face is triangulated again.

A face that cannot be meshed (its trims cross in ``(u, v)``, the triangulation refuses it, or it cannot
reach the tolerance within the rounds allowed) is reported in ``BodyMesh.failures`` with its boundary
polygons as vertex indices of the mesh, so another mesher can fill it and stay stitched to its
neighbours (see :meth:`BodyMesh.with_face`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pythoncdt
from numpy.typing import NDArray

from . import _brep_kernels, parallel
from .brep import BRepBody, TrimmedFace
from .curve import BSplineCurve
from .errors import GeometryError, ParameterError
from .surface import BSplineSurface
from .tessellate import SAMPLES, Mesh
from .tolerances import (
    DEGENERATE_RTOL,
    MAX_TESSELLATION_TRIANGLES,
    MIN_TESSELLATION_RTOL,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: ``mapper(function, items) -> list``: the contract of the builtin ``map``, returning a list in the order of
#: ``items``. :func:`tessellate_body` maps its edges and its faces through one; the functions it passes are
#: module-level and their items and results picklable, so a mapper may run them in other processes.
Mapper = Callable[[Callable[[Any], Any], Sequence[Any]], list[Any]]


def serial_map(function: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    """The default :data:`Mapper`: ``[function(item) for item in items]`` on the calling thread."""
    return [function(item) for item in items]

#: Edges and seeded points aim at this fraction of the tolerance; the measurement is the promise.
_PLAN_FRACTION = 0.9
#: Chord fractions at which a segment's deviation from its curve is measured.
_CURVE_FRACTIONS = np.array([0.25, 0.5, 0.75])
#: Rounds of edge splitting and of point insertion before a face is given up.
_MAX_EDGE_ROUNDS = 40
#: Most polyline points of one edge. A real edge needs a few thousand at the finest tolerance accepted (a
#: circle of 1 m radius at 1e-3 mm: some 2,200); an edge whose p-curve's image stays farther from the edge
#: than the tolerance never converges, and doubling it up to MAX_TESSELLATION_TRIANGLES points took minutes
#: (dm1-id-214 at 1e-3 mm) before the same refusal.
_MAX_EDGE_POINTS = 100_000
_MAX_FACE_ROUNDS = 12
#: Samples of the surface's curvature per knot span in each direction (and in all, per direction).
_WARP_SAMPLES_PER_SPAN = 8
_MAX_WARP_SAMPLES = 256
#: Newton iterations of the closest-point projection, and the step (relative to the domain) below which
#: a point has converged.
_NEWTON_ITERATIONS = 8
_NEWTON_RTOL = 1e-12
#: Projections stop once a Newton step moves the foot point less than this fraction of the tolerance: the
#: distance they report is then too large by about (0.02 tol)^2 / (2 d), far below the tolerance.
_RESOLUTION_FRACTION = 0.02
#: Seeded points keep this distance (in warped units, where the allowed spacing is 1) from the boundary.
_BOUNDARY_CLEARANCE = 0.35
#: Points inserted closer than this (warped units) to an existing point are not inserted.
_MIN_INSERT_SPACING = 1e-6


# -- results ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FaceFailure:
    """A face the kernel could not mesh within the tolerance.

    Attributes
    ----------
    face : int
        Index of the face in the body.
    reason : str
        What went wrong.
    loops : tuple of (k_i,) int64
        The face's boundary polygons as vertex indices into :attr:`BodyMesh.mesh` ``.vertices``, outer loop
        first, each in the loop's direction (counter-clockwise in ``(u, v)`` for the outer loop), the closing
        segment implied. These are the shared edge polylines: a mesh of the face that uses exactly these
        boundary vertices is stitched to its neighbours.
    loop_uv : tuple of (k_i, 2) float64
        The ``(u, v)`` of each of those points on this face.
    meshed : bool
        Whether the mesh still holds triangles for this face (meshed, but above the tolerance), which
        :meth:`BodyMesh.with_face` replaces.
    """

    face: int
    reason: str
    loops: tuple[IntArray, ...]
    loop_uv: tuple[FloatArray, ...]
    meshed: bool = False


@dataclass(frozen=True)
class BodyMesh:
    """The mesh of a B-rep body and what was measured on it.

    Attributes
    ----------
    mesh : Mesh
        All faces' triangles. ``face_index`` is the body's face index, ``corner_uv`` each corner's ``(u, v)``
        on its face, triangles counter-clockwise about the outward normal (a reversed face's triangles are
        flipped). ``max_deviation`` is measured by projection (see the module docstring); it exceeds
        ``tolerance`` only when a face in :attr:`failures` kept its triangles.
    face_deviation : (n_faces,) float64
        Largest measured deviation of each face's triangles; NaN for a face without triangles.
    edge_vertices : tuple of (k_e,) int64
        For each body edge, the vertex indices of its polyline from its start vertex to its end vertex
        (one index repeated for a degenerate edge).
    edge_parameters : tuple of (k_e,) float64
        The edge curve's parameters of those vertices (the p-curves' parameters too).
    failures : tuple of FaceFailure
        Faces not meshed, or meshed above the tolerance.
    solids : tuple of (k,) int64
        For each solid of the body, the faces in its shells.
    """

    mesh: Mesh
    face_deviation: FloatArray
    edge_vertices: tuple[IntArray, ...]
    edge_parameters: tuple[FloatArray, ...]
    failures: tuple[FaceFailure, ...] = ()
    solids: tuple[IntArray, ...] = field(default_factory=tuple)

    def face_triangles(self, faces: int | Sequence[int] | IntArray) -> IntArray:
        """Indices of the triangles of one face or of several, ``(k,)``."""
        wanted = np.atleast_1d(np.asarray(faces, dtype=np.int64))
        return np.flatnonzero(np.isin(self.mesh.face_index, wanted))

    def solid_triangles(self, solid: int) -> IntArray:
        """``(k, 3)`` vertex indices of the triangles of the faces of ``solid``."""
        return self.mesh.triangles[self.face_triangles(self.solids[solid])]

    def with_face(self, face: int, points: FloatArray, triangles: IntArray, deviation: float) -> BodyMesh:
        """This mesh with ``face``'s triangles replaced by another mesher's.

        Parameters
        ----------
        face : int
            A face of :attr:`failures`.
        points : (n, 3) float64
            The new interior vertices of the face.
        triangles : (m, 3) int64
            Counter-clockwise about the outward normal; an index ``i < B`` is the ``i``-th boundary point
            (the face's failure ``loops`` concatenated in order, ``B`` points in all), an index ``B + j``
            is ``points[j]``.
        deviation : float
            The other mesher's measured deviation on this face.

        Returns
        -------
        BodyMesh
            Stitched: the boundary vertices are the neighbours' own. The face leaves :attr:`failures`.
        """
        failure = next((f for f in self.failures if f.face == face), None)
        if failure is None:
            raise ParameterError(f"face {face} is not among the failures", "face")
        boundary = np.concatenate(failure.loops) if failure.loops else np.zeros(0, dtype=np.int64)
        boundary_uv = np.concatenate(failure.loop_uv) if failure.loop_uv else np.zeros((0, 2))
        extra = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        local = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if local.size and (local.min() < 0 or local.max() >= boundary.size + extra.shape[0]):
            raise ParameterError("triangles index outside the boundary and the new points", "triangles")
        mesh = self.mesh
        start = mesh.vertices.shape[0]
        ids = np.concatenate((boundary, start + np.arange(extra.shape[0])))
        keep = mesh.face_index != face
        new_uv = np.concatenate((boundary_uv, np.full((extra.shape[0], 2), np.nan)))
        corner_uv = new_uv[local]
        normals = np.concatenate((mesh.normals, _flat_normals(mesh.vertices, extra, ids[local])))
        merged = replace(
            mesh,
            vertices=_readonly(np.concatenate((mesh.vertices, extra))),
            triangles=_readonly(np.concatenate((mesh.triangles[keep], ids[local]))),
            normals=_readonly(normals),
            uv=_readonly(np.concatenate((mesh.uv, np.full((extra.shape[0], 2), np.nan)))),
            face_index=_readonly(np.concatenate((mesh.face_index[keep], np.full(local.shape[0], face)))),
            corner_uv=_readonly(np.concatenate((mesh.corner_uv[keep], corner_uv))),
            max_deviation=float(max(np.nanmax(np.append(self.face_deviation[np.arange(self.face_deviation.size)
                                                                             != face], 0.0)), deviation)),
        )
        deviations = self.face_deviation.copy()
        deviations[face] = deviation
        return replace(
            self,
            mesh=merged,
            face_deviation=_readonly(deviations),
            failures=tuple(f for f in self.failures if f.face != face),
        )


def _flat_normals(vertices: FloatArray, extra: FloatArray, triangles: IntArray) -> FloatArray:
    """Unit normals of the ``extra`` vertices (indices from ``len(vertices)`` on) from the area-weighted
    normals of the ``triangles`` (``(m, 3)`` indices into ``vertices`` then ``extra``) around them."""
    first = vertices.shape[0]
    out = np.zeros((extra.shape[0], 3))
    if extra.shape[0] == 0 or triangles.shape[0] == 0:
        return out
    corners = np.concatenate((vertices, extra))[triangles]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    for k in range(3):
        mine = triangles[:, k] >= first
        np.add.at(out, triangles[mine, k] - first, cross[mine])
    length = np.linalg.norm(out, axis=1)
    return out / np.where(length == 0, 1.0, length)[:, None]


def _readonly(array: NDArray) -> NDArray:  # type: ignore[type-arg]
    array.setflags(write=False)
    return array


# -- projection -------------------------------------------------------------------------------------------
def closest_points(
    surface: BSplineSurface, points: FloatArray, uv_guess: FloatArray, resolution: float = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Closest points on ``surface`` to ``points`` by Newton's method from ``uv_guess``.

    Minimizes ``|S(u, v) - P|^2`` with the full Hessian (Gauss-Newton where it is not positive definite,
    damped where a partial derivative vanishes, as at a pole), the parameters kept inside the domain. A
    guess within the basin of the nearest foot point (a sample of a flat triangle whose corners lie on the
    surface, guessed by interpolating the corners' parameters) converges in a few steps.

    Parameters
    ----------
    surface : BSplineSurface
        3D.
    points : (n, 3) float64
    uv_guess : (n, 2) float64
    resolution : float
        Newton stops once a step moves the foot point less than this (3D); the distance returned is then
        that before the step, larger than the converged one by about ``resolution`` at most.

    Returns
    -------
    uv : (n, 2) float64
        Parameters of the foot points.
    distance : (n,) float64
        ``|S(uv) - P|``.
    """
    evaluator = surface.evaluator
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    guess = np.array(uv_guess, dtype=np.float64).reshape(-1, 2)
    guess[:, 0] = np.clip(guess[:, 0], *evaluator.domain_u)
    guess[:, 1] = np.clip(guess[:, 1], *evaluator.domain_v)
    uv = np.empty_like(guess)
    distance = np.empty(p.shape[0])
    args = (*evaluator.bspline_net, evaluator.rational, p, guess, _NEWTON_ITERATIONS, float(resolution), uv, distance)
    parallel.run(p.shape[0], _brep_kernels.closest_points, _brep_kernels.closest_points_parallel, *args)
    return uv, distance


def triangle_deviations(
    surface: BSplineSurface, corners: FloatArray, corner_uv: FloatArray, resolution: float = 0.0
) -> tuple[FloatArray, FloatArray, IntArray]:
    """Deviation of flat triangles from ``surface``, measured by projection at :data:`SAMPLES`.

    Parameters
    ----------
    surface : BSplineSurface
    corners : (m, 3, 3) float64
        The triangles' corners in 3D.
    corner_uv : (m, 3, 2) float64
        Their parameters on ``surface`` (the projection's guesses are interpolated from them).
    resolution : float
        Of the projections (see :func:`closest_points`).

    Returns
    -------
    deviation : (m,) float64
        Largest distance of a sample from the surface.
    worst_uv : (m, 2) float64
        Parameters of the surface point closest to the worst sample.
    worst_sample : (m,) int64
        Which of :data:`SAMPLES` it was.
    """
    m = corners.shape[0]
    deviation = np.zeros(m)
    worst_uv = np.zeros((m, 2))
    worst = np.zeros(m, dtype=np.int64)
    if m == 0:
        return deviation, worst_uv, worst
    evaluator = surface.evaluator
    args = (
        *evaluator.bspline_net,
        evaluator.rational,
        np.ascontiguousarray(corners, dtype=np.float64),
        np.ascontiguousarray(corner_uv, dtype=np.float64),
        SAMPLES,
        _NEWTON_ITERATIONS,
        float(resolution),
        deviation,
        worst_uv,
        worst,
    )
    parallel.run(m * SAMPLES.shape[0], _brep_kernels.triangle_deviations, _brep_kernels.triangle_deviations_parallel,
                 *args)
    return deviation, worst_uv, worst


# -- validation -------------------------------------------------------------------------------------------
def _check_tolerance(tolerance: object, extent: float) -> float:
    try:
        value = float(tolerance)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"tolerance must be a number, got {tolerance!r}", "tolerance") from None
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"tolerance must be finite and positive, got {value}", "tolerance")
    if value < MIN_TESSELLATION_RTOL * extent:
        raise ParameterError(
            f"tolerance={value!r} is below {MIN_TESSELLATION_RTOL:g} of the body's extent {extent:.6g}; "
            "rounding would dominate the measured deviation",
            "tolerance",
        )
    return value


def _check_angular(angular_tolerance: object) -> float:
    if angular_tolerance is None:
        return 0.0
    try:
        value = float(angular_tolerance)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(
            f"angular_tolerance must be a number (radians) or None, got {angular_tolerance!r}", "angular_tolerance"
        ) from None
    if not (np.isfinite(value) and 0.0 < value <= np.pi):
        raise ParameterError(f"angular_tolerance must be in (0, pi] radians, got {value}", "angular_tolerance")
    return value


# -- edges ----------------------------------------------------------------------------------------------
@dataclass
class _Use:
    """One use of an edge by a face: its p-curve (parametrized like the edge)."""

    face: int
    pcurve: BSplineCurve


@dataclass
class _Edge:
    """An edge to discretize: a 3D curve over ``(t0, t1)`` (or a degenerate one) and its uses."""

    curve: BSplineCurve | _ImageCurve | None
    t0: float
    t1: float
    start: int
    end: int
    uses: list[_Use]
    #: Set by the discretization: the parameters and the mesh vertex ids.
    parameters: FloatArray = field(default_factory=lambda: np.zeros(0))
    ids: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _pcurve_points(pcurve: BSplineCurve, t: FloatArray) -> FloatArray:
    lo, hi = pcurve.domain
    return pcurve.evaluate(np.clip(t, lo, hi))


def _on_surface(surface: BSplineSurface, uv: FloatArray) -> FloatArray:
    evaluator = surface.evaluator
    u = np.ascontiguousarray(np.clip(uv[:, 0], *evaluator.domain_u))
    v = np.ascontiguousarray(np.clip(uv[:, 1], *evaluator.domain_v))
    out = np.empty((u.size, 3))
    evaluator.points(u, v, out)
    return out


def _initial_parameters(
    curve: BSplineCurve | _ImageCurve, t0: float, t1: float, tol: float, angular: float
) -> FloatArray:
    """A first parameter list equidistributing the curvature's demand along the arc.

    A chord of length ``h`` on a curve of curvature ``kappa`` sags ``kappa h^2 / 8`` and turns the tangent by
    ``kappa h``: the points needed per unit of parameter are ``|C'| max(sqrt(kappa / (8 f tol)),
    kappa / angular)``, integrated over samples of every knot span and inverted, so a curve whose speed
    varies (a rational arc) is spaced by arc length, not by parameter. Kinks (knots of full multiplicity)
    stay break points.
    """
    knots = curve.knots
    breaks = np.unique(np.concatenate(([t0], knots[(knots > t0) & (knots < t1)], [t1])))
    per_span = 16
    fractions = np.linspace(0.0, 1.0, per_span + 1)
    lo, hi = breaks[:-1], breaks[1:]
    t = (lo[:, None] + (hi - lo)[:, None] * fractions).reshape(-1)
    ders = curve.derivatives(np.clip(t, *curve.domain), 2)
    first, second = ders[1], ders[2]
    speed = np.linalg.norm(first, axis=1)
    kappa = np.linalg.norm(np.cross(first, second), axis=1) / np.maximum(speed, 1e-300) ** 3
    density = speed * np.sqrt(kappa / (8.0 * _PLAN_FRACTION * tol))
    if angular > 0:
        density = np.maximum(density, speed * kappa / angular)
    density = density.reshape(lo.size, per_span + 1)
    steps = np.diff(t.reshape(lo.size, per_span + 1), axis=1)
    cumulative = np.concatenate((np.zeros((lo.size, 1)), np.cumsum(0.5 * (density[:, 1:] + density[:, :-1]) * steps,
                                                                   axis=1)), axis=1)
    grid = t.reshape(lo.size, per_span + 1)
    # one run of the demand over the whole range, broken only at kinks (knots of multiplicity >= degree,
    # where the tangent may jump): a ceiling per smooth knot span would add a point per span
    values, counts = np.unique(knots, return_counts=True)
    kinks = set(values[counts >= max(_curve_degree(curve), 1)].tolist())
    out = [np.array([t0])]
    run_t: list[FloatArray] = []
    run_c: list[FloatArray] = []
    offset = 0.0
    total_pieces = 0
    for i in range(lo.size):
        run_t.append(grid[i] if not run_t else grid[i][1:])
        run_c.append(offset + (cumulative[i] if not run_c else cumulative[i][1:]))
        offset += cumulative[i, -1]
        if i == lo.size - 1 or float(hi[i]) in kinks:
            ts, cs = np.concatenate(run_t), np.concatenate(run_c)
            total = cs[-1] - cs[0]
            pieces = int(np.clip(np.ceil(total), 1, 1 << 20))
            total_pieces += pieces
            if total_pieces > MAX_TESSELLATION_TRIANGLES:
                raise ParameterError(
                    f"tolerance={tol!r} would need more than {MAX_TESSELLATION_TRIANGLES} edge segments", "tolerance"
                )
            if pieces > 1 and total > 0:
                out.append(np.interp(cs[0] + total * np.arange(1, pieces) / pieces, cs, ts))
            out.append(np.array([hi[i]]))
            run_t, run_c, offset = [], [], 0.0
    return np.concatenate(out)


def _curve_degree(curve: BSplineCurve | _ImageCurve) -> int:
    """The degree of an edge's curve (of the p-curve for a standalone face's trim)."""
    return int(curve.degree) if isinstance(curve, BSplineCurve) else int(curve.pcurve.degree)


def _segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance of ``points[i]`` from the segment ``a[i] b[i]`` (any dimension)."""
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    s = np.clip(np.einsum("ij,ij->i", points - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


def _is_segment(curve: BSplineCurve | _ImageCurve) -> bool:
    """A straight segment with a parametrization that does not matter: degree 1 and two control points."""
    return isinstance(curve, BSplineCurve) and curve.degree == 1 and curve.n_control == 2


def _discretize_edge(
    edge: _Edge, surfaces: Sequence[BSplineSurface] | dict[int, BSplineSurface], tol: float, angular: float
) -> FloatArray:
    """Parameters of the edge's polyline (see step 1 of the module docstring); ``surfaces[use.face]`` is the
    surface of each of its uses."""
    curve = edge.curve
    if curve is None:
        return np.array([edge.t0, edge.t1])
    if _is_segment(curve) and all(_is_segment(use.pcurve) for use in edge.uses):
        # a straight edge whose p-curves are straight: its chord is the edge and the p-curves' chords
        # are the p-curves themselves, exactly
        return np.array([edge.t0, edge.t1])
    t = _initial_parameters(curve, edge.t0, edge.t1, tol, angular)
    lo_dom, hi_dom = curve.domain
    for _ in range(_MAX_EDGE_ROUNDS):
        points = curve.evaluate(np.clip(t, lo_dom, hi_dom))
        lo, hi = t[:-1], t[1:]
        ts = (lo[:, None] + (hi - lo)[:, None] * _CURVE_FRACTIONS).reshape(-1)
        inside = curve.evaluate(np.clip(ts, lo_dom, hi_dom))
        k = _CURVE_FRACTIONS.size
        a = np.repeat(points[:-1], k, axis=0)
        b = np.repeat(points[1:], k, axis=0)
        error = _segment_distance(inside, a, b).reshape(-1, k).max(axis=1)
        bad = error > tol
        if angular > 0:
            tangents = curve.derivatives(np.clip(t, lo_dom, hi_dom), 1)[1]
            tangents /= np.maximum(np.linalg.norm(tangents, axis=1), 1e-300)[:, None]
            cosine = np.clip(np.einsum("ij,ij->i", tangents[:-1], tangents[1:]), -1.0, 1.0)
            bad |= np.arccos(cosine) > angular
        # the polyline through the edge's own points, segment ends and the three inner ones
        guide = np.concatenate((points[:-1, None], inside.reshape(lo.size, k, 3), points[1:, None]), axis=1)
        # the guide's pieces for every image point of a segment: (segment, point, piece) rows
        starts = np.repeat(guide[:, :-1], k, axis=0).reshape(-1, 3)
        ends = np.repeat(guide[:, 1:], k, axis=0).reshape(-1, 3)
        for use in edge.uses:
            # the image on the surface of the p-curve's (u, v) chord must stay near the edge: its points'
            # distance from that polyline, a geometric test (a p-curve parametrized unevenly along a
            # straight line passes it)
            uv = _pcurve_points(use.pcurve, t)
            chord = (np.repeat(uv[:-1], k, axis=0) + _CURVE_FRACTIONS[np.tile(np.arange(k), lo.size)][:, None]
                     * np.repeat(uv[1:] - uv[:-1], k, axis=0))
            image = _on_surface(surfaces[use.face], chord)
            # each image point against the k + 1 pieces of its segment's guide at once: (segment * k, k + 1)
            stray = _segment_distance(np.repeat(image, k + 1, axis=0), starts, ends).reshape(-1, k + 1).min(axis=1)
            bad |= stray.reshape(-1, k).max(axis=1) > tol
        # a segment shorter than the parameter resolution is not split further
        bad &= (hi - lo) > 1e-12 * max(abs(edge.t1 - edge.t0), 1e-300)
        if not bad.any():
            break
        t = np.sort(np.concatenate((t, 0.5 * (lo[bad] + hi[bad]))))
        if t.size > min(_MAX_EDGE_POINTS, MAX_TESSELLATION_TRIANGLES):
            raise ParameterError(f"tolerance={tol!r} needs more edge segments than the limit", "tolerance")
    return t


# -- faces ----------------------------------------------------------------------------------------------
@dataclass
class _Boundary:
    """A face's boundary polygons: mesh vertex ids and ``(u, v)``, loop by loop."""

    ids: list[IntArray]
    uv: list[FloatArray]
    #: For each point on a pole (a degenerate edge's vertex), the unit direction of its row in ``(u, v)``,
    #: along which its ``(u, v)`` is free; zero elsewhere.
    free: list[FloatArray]
    #: For each loop, the positions where a pole's row starts (the row runs to the next position).
    rows: list[list[int]]


@dataclass
class _FaceResult:
    triangles: IntArray  # (m, 3) mesh ids
    corner_uv: FloatArray  # (m, 3, 2)
    deviation: FloatArray  # (m,)
    interior_uv: FloatArray  # (n, 2) the face's own new vertices
    corner_normals: FloatArray  # (m, 3, 3) unit normals of the surface (S_u x S_v) at each corner
    failure: str | None


def _warp_samples(knots: FloatArray, degree: int, a: float, b: float) -> FloatArray:
    inner = knots[(knots > a) & (knots < b)]
    breaks = np.unique(np.concatenate(([a], inner, [b])))
    per = max(1, min(_WARP_SAMPLES_PER_SPAN, _MAX_WARP_SAMPLES // max(breaks.size - 1, 1)))
    if breaks.size - 1 > _MAX_WARP_SAMPLES:
        breaks = np.linspace(a, b, _MAX_WARP_SAMPLES + 1)
        per = 1
    lo, hi = breaks[:-1], breaks[1:]
    fractions = np.arange(per) / per
    samples = (lo[:, None] + (hi - lo)[:, None] * fractions).reshape(-1)
    return np.concatenate((samples, [b]))


@dataclass
class _Warp:
    """Monotone warps ``X(u)``, ``Y(v)`` (piecewise linear through samples) and the local allowance."""

    us: FloatArray
    xs: FloatArray
    vs: FloatArray
    ys: FloatArray
    #: ``(len(us), len(vs))`` points per unit of u and of v the surface needs at each sample.
    density_u: FloatArray
    density_v: FloatArray

    def forward(self, uv: FloatArray) -> FloatArray:
        return np.column_stack((_interp(uv[:, 0], self.us, self.xs), _interp(uv[:, 1], self.vs, self.ys)))

    def backward(self, xy: FloatArray) -> FloatArray:
        return np.column_stack((_interp(xy[:, 0], self.xs, self.us), _interp(xy[:, 1], self.ys, self.vs)))


def _interp(x: FloatArray, xp: FloatArray, fp: FloatArray) -> FloatArray:
    """``np.interp`` extended linearly beyond the ends (points a rounding outside the box keep apart)."""
    out = np.interp(x, xp, fp)
    if xp.size >= 2:
        low, high = x < xp[0], x > xp[-1]
        if low.any():
            out[low] = fp[0] + (x[low] - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0])
        if high.any():
            out[high] = fp[-1] + (x[high] - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    return out


def _face_warp(surface: BSplineSurface, box: FloatArray, tol: float, angular: float, diameter: float) -> _Warp:
    """Step 2's warps from the fundamental forms sampled over ``box`` (``[[u0, v0], [u1, v1]]``)."""
    (u0, v0), (u1, v1) = box
    evaluator = surface.evaluator
    us = _warp_samples(surface.knots_u, surface.degree_u, u0, u1)
    vs = _warp_samples(surface.knots_v, surface.degree_v, v0, v1)
    gu, gv = np.meshgrid(np.clip(us, *evaluator.domain_u), np.clip(vs, *evaluator.domain_v), indexing="ij")
    ders = evaluator.derivatives(np.ascontiguousarray(gu.reshape(-1)), np.ascontiguousarray(gv.reshape(-1)), 2)
    su, sv = ders[1, 0], ders[0, 1]
    normal = np.cross(su, sv)
    length = np.linalg.norm(normal, axis=1)
    speed_u = np.linalg.norm(su, axis=1)
    speed_v = np.linalg.norm(sv, axis=1)
    valid = length > DEGENERATE_RTOL * np.maximum(speed_u * speed_v, 1e-300)
    normal = normal / np.where(valid, length, 1.0)[:, None]
    big_l = np.abs(np.einsum("ij,ij->i", ders[2, 0], normal))
    big_m = np.abs(np.einsum("ij,ij->i", ders[1, 1], normal))
    big_n = np.abs(np.einsum("ij,ij->i", ders[0, 2], normal))
    # |d^T II d| <= (L + M) du^2 + (N + M) dv^2; a flat triangle of side h in a metric where that bound is
    # |d|^2 deviates by h^2 / 6 (circumradius h / sqrt 3): unit spacing where h^2 / 6 = the planned tolerance
    bound_u = np.where(valid, big_l + big_m, 0.0)
    bound_v = np.where(valid, big_n + big_m, 0.0)
    planned = 6.0 * _PLAN_FRACTION * tol
    density_u = np.sqrt(bound_u / planned)
    density_v = np.sqrt(bound_v / planned)
    if angular > 0:
        density_u = np.maximum(density_u, bound_u / np.maximum(speed_u, 1e-300) / angular)
        density_v = np.maximum(density_v, bound_v / np.maximum(speed_v, 1e-300) / angular)
    # flat directions: spacing twice the face's diameter in 3D (no point is seeded there), so the warp stays
    # one-to-one and, where the face is flat both ways, isotropic in 3D
    density_u = np.maximum(density_u, 0.5 * speed_u / diameter).reshape(us.size, vs.size)
    density_v = np.maximum(density_v, 0.5 * speed_v / diameter).reshape(us.size, vs.size)
    per_u = np.maximum(density_u.max(axis=1), 1e-300)
    per_v = np.maximum(density_v.max(axis=0), 1e-300)
    xs = np.concatenate(([0.0], np.cumsum(0.5 * (per_u[1:] + per_u[:-1]) * np.diff(us))))
    ys = np.concatenate(([0.0], np.cumsum(0.5 * (per_v[1:] + per_v[:-1]) * np.diff(vs))))
    # keep the warps strictly increasing (a zero-width box direction: one sample apart)
    xs = xs + np.arange(xs.size) * 1e-12 * max(float(xs[-1]), 1.0)
    ys = ys + np.arange(ys.size) * 1e-12 * max(float(ys[-1]), 1.0)
    return _Warp(us, xs, vs, ys, density_u, density_v)


@dataclass
class _Region:
    """A face's domain in warped coordinates: the polygon with holes (shapely, prepared) and its lines."""

    polygon: object
    lines: object

    @classmethod
    def of(cls, rings: list[FloatArray], creases: list[FloatArray]) -> _Region:
        import shapely

        polygon = shapely.Polygon(rings[0], rings[1:])
        lines = shapely.MultiLineString([np.concatenate((ring, ring[:1])) for ring in rings] + creases)
        shapely.prepare(polygon)
        shapely.prepare(lines)
        return cls(polygon, lines)

    def inside(self, xy: FloatArray) -> NDArray[np.bool_]:
        import shapely

        return np.asarray(shapely.contains_xy(self.polygon, xy[:, 0], xy[:, 1]), dtype=bool)

    def clear(self, xy: FloatArray, distance: float) -> NDArray[np.bool_]:
        """Which points are inside and farther than ``distance`` from the boundary and the creases."""
        import shapely

        keep = self.inside(xy)
        if keep.any():
            rows = np.flatnonzero(keep)
            keep[rows] = ~np.asarray(shapely.dwithin(self.lines, shapely.points(xy[rows]), distance), dtype=bool)
        return keep


def _seed_points(warp: _Warp, boundary_xy: FloatArray, region: _Region) -> FloatArray:
    """Interior points in warped coordinates: rows spaced 1 apart in Y, each row spaced by its own allowance.

    Along a row at ``v``, the spacing in X is ``per_u(u) / density_u(u, v)`` (fewer points where the row
    needs fewer than the warp's worst row), offset by half a step on every other row (a triangular lattice).
    """
    (x0, y0), (x1, y1) = boundary_xy.min(axis=0), boundary_xy.max(axis=0)
    step = np.sqrt(3.0) / 2.0
    rows = np.arange(y0 + 0.5 * step, y1 - 0.25 * step, step)
    if rows.size == 0 or x1 - x0 < 1.0:
        return np.zeros((0, 2))
    if rows.size * (x1 - x0) > MAX_TESSELLATION_TRIANGLES:
        raise ParameterError("the tolerance would need more points than the limit", "tolerance")
    per_u = np.maximum(warp.density_u.max(axis=1), 1e-300)
    # a row's triangles reach the rows on either side: it takes the largest density of the band between them
    low = _interp(rows - step, warp.ys, warp.vs)
    high = _interp(rows + step, warp.ys, warp.vs)
    band = (warp.vs[None, :] >= low[:, None]) & (warp.vs[None, :] <= high[:, None])  # (rows, len(vs))
    local = np.where(band[:, None, :], warp.density_u[None, :, :], 0.0).max(axis=2)  # (rows, len(us))
    for ends in (low, high, _interp(rows, warp.ys, warp.vs)):
        j = np.clip(np.searchsorted(warp.vs, ends), 1, warp.vs.size - 1)
        w = ((ends - warp.vs[j - 1]) / np.maximum(warp.vs[j] - warp.vs[j - 1], 1e-300))[:, None]
        local = np.maximum(local, (1 - w) * warp.density_u[:, j - 1].T + w * warp.density_u[:, j].T)
    ratio = np.clip(local / per_u, 1e-3, 1.0)
    # the number of points along each row so far: the integral of ratio dX
    count = np.concatenate((np.zeros((rows.size, 1)), np.cumsum(0.5 * (ratio[:, 1:] + ratio[:, :-1])
                                                                 * np.diff(warp.xs), axis=1)), axis=1)
    points: list[FloatArray] = []
    for r in range(rows.size):
        offset = 0.5 if r % 2 else 0.0
        marks = np.arange(offset + 0.5, count[r, -1], 1.0)
        if marks.size:
            x = np.interp(marks, count[r], warp.xs)
            points.append(np.column_stack((x, np.full(x.size, rows[r]))))
    if not points:
        return np.zeros((0, 2))
    candidates = np.concatenate(points)
    return candidates[region.clear(candidates, _BOUNDARY_CLEARANCE)]


def _crease_knots(
    surface: BSplineSurface, direction: int, lo: float, hi: float, other: tuple[float, float]
) -> FloatArray:
    """Knots of full continuity loss (multiplicity >= degree) strictly inside ``(lo, hi)`` where the surface
    really creases (the normals on the two sides differ)."""
    knots = surface.knots_u if direction == 0 else surface.knots_v
    degree = surface.degree_u if direction == 0 else surface.degree_v
    values, counts = np.unique(knots, return_counts=True)
    span = hi - lo
    candidates = values[(counts >= degree) & (values > lo + 1e-9 * span) & (values < hi - 1e-9 * span)]
    if candidates.size == 0:
        return candidates
    ev = surface.evaluator
    along = np.linspace(other[0], other[1], 9)
    domain = ev.domain_u if direction == 0 else ev.domain_v
    eps = 1e-7 * (domain[1] - domain[0])
    # the normals on both sides of every candidate in one evaluation: (candidate, side, point along)
    shape = (candidates.size, 2, along.size)
    first = np.broadcast_to((candidates[:, None] + np.array([-eps, eps]))[:, :, None], shape).reshape(-1)
    second = np.broadcast_to(along, shape).reshape(-1)
    u, v = (first, second) if direction == 0 else (second, first)
    normals = ev.normals(np.ascontiguousarray(np.clip(u, *ev.domain_u)),
                         np.ascontiguousarray(np.clip(v, *ev.domain_v))).reshape(*shape, 3)
    below, above = (np.ascontiguousarray(normals[:, side].reshape(-1, 3)) for side in (0, 1))
    cosine = np.einsum("ij,ij->i", below, above).reshape(candidates.size, along.size)
    return np.asarray(candidates[np.any(cosine < 1.0 - 1e-8, axis=1)], dtype=np.float64)


def _crease_lines(
    surface: BSplineSurface, warp: _Warp, box: FloatArray, base_xy: FloatArray, region: _Region
) -> tuple[FloatArray, list[IntArray], list[FloatArray]]:
    """Points and constraint chains along the surface's creases inside the face (warped coordinates).

    Returns the new points, the chains (indices into ``base_xy`` for an end that meets a boundary vertex,
    ``len(base_xy) + i`` for ``new[i]``) and the crease lines (for the seeds' clearance).
    """
    import shapely

    ku = _crease_knots(surface, 0, box[0, 0], box[1, 0], (box[0, 1], box[1, 1]))
    kv = _crease_knots(surface, 1, box[0, 1], box[1, 1], (box[0, 0], box[1, 0]))
    if ku.size == 0 and kv.size == 0:
        return np.zeros((0, 2)), [], []
    xs = _interp(ku, warp.us, warp.xs) if ku.size else ku
    ys = _interp(kv, warp.vs, warp.ys) if kv.size else kv
    (x0, y0), (x1, y1) = base_xy.min(axis=0), base_xy.max(axis=0)
    lines = [np.array([[x, y0], [x, y1]]) for x in xs] + [np.array([[x0, y], [x1, y]]) for y in ys]
    scale = max(x1 - x0, y1 - y0, 1e-300)
    from scipy.spatial import cKDTree

    tree = cKDTree(base_xy)
    new: list[FloatArray] = []
    chains: list[IntArray] = []
    kept_lines: list[FloatArray] = []
    nb = base_xy.shape[0]
    count = 0
    for n, line in enumerate(lines):
        axis = 1 if n < xs.size else 0  # the coordinate that runs along the line
        cuts = ys if n < xs.size else xs
        pieces = shapely.intersection(region.polygon, shapely.LineString(line))
        for piece in getattr(pieces, "geoms", [pieces]):
            if piece.is_empty or piece.geom_type != "LineString":
                continue
            coords = np.asarray(piece.coords)
            t0, t1 = sorted((float(coords[0, axis]), float(coords[-1, axis])))
            ticks = np.unique(np.concatenate((np.linspace(t0, t1, max(2, int(np.ceil(t1 - t0)) + 1)),
                                              cuts[(cuts > t0) & (cuts < t1)])))
            pts = np.empty((ticks.size, 2))
            pts[:, axis] = ticks
            pts[:, 1 - axis] = line[0, 1 - axis]
            kept_lines.append(pts[[0, -1]])
            # an end on a boundary vertex is that vertex; any other point on or at the boundary is left out
            index = np.full(ticks.size, -2, dtype=np.int64)
            distance, nearest = tree.query(pts[[0, -1]])
            for end, slot in ((0, 0), (1, ticks.size - 1)):
                if distance[end] < 1e-9 * scale:
                    index[slot] = nearest[end]
            free = np.flatnonzero(index == -2)
            clear = region.clear(pts[free], 1e-9 * scale) if free.size else np.zeros(0, dtype=bool)
            for i in free[clear]:
                index[i] = nb + count
                new.append(pts[i])
                count += 1
            # chains run through consecutive kept points; a left-out point breaks them
            run: list[int] = []
            for i in range(ticks.size):
                if index[i] >= 0:
                    run.append(int(index[i]))
                    continue
                if len(run) >= 2:
                    chains.append(np.array(run, dtype=np.int64))
                run = []
            if len(run) >= 2:
                chains.append(np.array(run, dtype=np.int64))
    points = np.array(new).reshape(-1, 2)
    return points, chains, kept_lines


def _triangulate(xy: FloatArray, segments: IntArray, ring_segments: int) -> IntArray:
    """Constrained Delaunay triangulation of ``xy`` keeping ``segments``, the triangles outside dropped.

    The first ``ring_segments`` segments are the boundary rings, the rest (creases) only constrain. Inside
    is decided by topology, not by testing points against the polygon (a centroid a rounding from a
    boundary of nearly collinear points is no evidence): the triangles fall into regions that only ring
    segments separate; a region reaching the convex hull across a non-ring edge is outside, one whose hull
    edge is a ring segment is inside, and crossing a ring segment swaps the two (the nesting depth's parity).
    """
    triangulation = pythoncdt.Triangulation(
        pythoncdt.VertexInsertionOrder.AUTO, pythoncdt.IntersectingConstraintEdges.NOT_ALLOWED, 0.0
    )
    triangulation.insert_vertices(np.ascontiguousarray(xy, dtype=np.float64))  # type: ignore[call-overload]
    triangulation.insert_edges(np.ascontiguousarray(segments, dtype=np.uintc))  # type: ignore[call-overload]
    if ring_segments == segments.shape[0]:
        # rings only: the library's own depth count across the constraints is this very rule
        triangulation.erase_outer_triangles_and_holes()
        if triangulation.vertices_count() != xy.shape[0]:
            raise GeometryError("the triangulation added points (the trims cross in (u, v))", None)
        return np.asarray(triangulation.triangles_array()["vertices"], dtype=np.int64)
    triangulation.erase_super_triangle()
    if triangulation.vertices_count() != xy.shape[0]:
        raise GeometryError("the triangulation added points (the trims cross in (u, v))", None)
    triangles = np.asarray(triangulation.triangles_array()["vertices"], dtype=np.int64)
    m = triangles.shape[0]
    if m == 0:
        return triangles
    n = np.int64(xy.shape[0])
    edges = np.concatenate((triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]))
    keys = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    owner = np.tile(np.arange(m), 3)
    rings = segments[:ring_segments]
    ring_keys = np.unique(np.minimum(rings[:, 0], rings[:, 1]) * n + np.maximum(rings[:, 0], rings[:, 1]))
    on_ring = np.isin(keys, ring_keys)
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    shared = np.flatnonzero(sorted_keys[1:] == sorted_keys[:-1])
    first, second = owner[order[shared]], owner[order[shared + 1]]
    across_ring = on_ring[order[shared]]
    # regions: triangles joined across edges that are not ring segments
    import scipy.sparse.csgraph  # scipy loads where it is used: see geometry/__init__

    graph = scipy.sparse.coo_matrix(
        (np.ones(int((~across_ring).sum())), (first[~across_ring], second[~across_ring])), shape=(m, m)
    )
    count, region = scipy.sparse.csgraph.connected_components(graph, directed=False)
    # hull edges (one triangle) seed the depths: 0 across a free edge, 1 across a ring segment
    single = np.ones(keys.size, dtype=bool)
    single[order[shared]] = False
    single[order[shared + 1]] = False
    depth = np.full(count, -1, dtype=np.int64)
    hull_ring = single & on_ring
    hull_free = single & ~on_ring
    depth[np.unique(region[owner[hull_ring]])] = 1
    depth[np.unique(region[owner[hull_free]])] = 0
    # regions meet across ring segments: breadth-first from the seeded ones
    a, b = region[first[across_ring]], region[second[across_ring]]
    adjacency = scipy.sparse.coo_matrix((np.ones(a.size), (a, b)), shape=(count, count)).tocsr()
    adjacency = adjacency + adjacency.T
    frontier = np.flatnonzero(depth >= 0)
    while frontier.size:
        reached = np.unique(adjacency[frontier].indices)
        reached = reached[depth[reached] < 0]
        if reached.size == 0:
            break
        parent = adjacency[reached][:, frontier].tocsr()
        depth[reached] = depth[frontier[parent.argmax(axis=1).A.reshape(-1)]] + 1
        frontier = reached
    return triangles[depth[region] % 2 == 1]


class _Points:
    """A face's points, only ever appended: warped ``xy``, ``uv``, mesh id (``-1`` for a new interior
    vertex) and, for a pole, the unit ``(u, v)`` direction of its row (along which its ``(u, v)`` is free;
    zero elsewhere)."""

    def __init__(self, xy: FloatArray, uv: FloatArray, ids: IntArray, free: FloatArray) -> None:
        self.xy, self.uv, self.ids, self.free = xy, uv, ids, free

    @property
    def size(self) -> int:
        return int(self.xy.shape[0])

    def add(
        self, xy: FloatArray, uv: FloatArray, ids: IntArray | None = None, free: FloatArray | None = None
    ) -> IntArray:
        """Append points (new interior vertices unless ``ids`` says otherwise); their indices."""
        first = self.size
        count = xy.shape[0]
        self.xy = np.concatenate((self.xy, xy))
        self.uv = np.concatenate((self.uv, uv))
        self.ids = np.concatenate((self.ids, np.full(count, -1, dtype=np.int64) if ids is None else ids))
        self.free = np.concatenate((self.free, np.zeros((count, 2)) if free is None else free))
        return np.arange(first, self.size)


@dataclass
class _Row:
    """A pole's row in a ring: the ring positions of its two ends and the points put on it, by position along."""

    ring: int
    position: int
    start: int
    end: int
    along: list[float] = field(default_factory=list)
    points: list[int] = field(default_factory=list)


class _Rings:
    """The face's boundary rings as point indices, with the rows of its poles filled as interior points appear.

    A pole is one 3D vertex, so every point of its row in ``(u, v)`` is that vertex; the row gets a point
    level with each interior point near it, so the triangles of the fan around the pole run along the
    surface's meridians instead of across them.
    """

    def __init__(self, points: _Points, rings: list[IntArray], poles: list[list[int]]) -> None:
        self.points = points
        self.rings = rings
        self.rows: list[_Row] = []
        for r, positions in enumerate(poles):
            ring = rings[r]
            for position in positions:
                start, end = int(ring[position]), int(ring[(position + 1) % ring.size])
                if np.linalg.norm(points.xy[end] - points.xy[start]) > 0:
                    self.rows.append(_Row(r, position, start, end))

    def segments(self) -> IntArray:
        parts = []
        for r, ring in enumerate(self.rings):
            sequence = list(ring)
            for row in sorted((row for row in self.rows if row.ring == r), key=lambda row: -row.position):
                inner = [row.points[i] for i in np.argsort(row.along)]
                sequence[row.position + 1 : row.position + 1] = inner
            ordered = np.array(sequence, dtype=np.int64)
            parts.append(np.column_stack((ordered, np.roll(ordered, -1))))
        seg = np.concatenate(parts)
        return seg[seg[:, 0] != seg[:, 1]]

    def fill(self, xy: FloatArray, reach: float) -> None:
        """Put on each row the foot of every point of ``xy`` within ``reach`` of it (warped units)."""
        points = self.points
        for row in self.rows:
            a, b = points.xy[row.start], points.xy[row.end]
            ab = b - a
            length2 = float(ab @ ab)
            s = (xy - a) @ ab / length2
            foot = a + s[:, None] * ab
            near = (s > 0) & (s < 1) & (np.linalg.norm(xy - foot, axis=1) < reach)
            if not near.any():
                continue
            existing = np.array([0.0, 1.0] + row.along)
            scale = np.sqrt(length2)
            candidates = np.sort(s[near])
            keep: list[float] = []
            for value in candidates:
                if np.min(np.abs(existing - value)) * scale > _ROW_SPACING and (
                    not keep or (value - keep[-1]) * scale > _ROW_SPACING
                ):
                    keep.append(float(value))
            if not keep:
                continue
            along = np.array(keep)
            ua, ub = points.uv[row.start], points.uv[row.end]
            new_xy = a + along[:, None] * ab
            new_uv = ua + along[:, None] * (ub - ua)
            ids = np.full(along.size, points.ids[row.start])
            added = points.add(new_xy, new_uv, ids, np.repeat(points.free[row.start][None, :], along.size, axis=0))
            row.along.extend(keep)
            row.points.extend(int(i) for i in added)


#: Interior points within this of a pole's row (warped units) put a point on the row level with them; row
#: points keep this far apart.
_ROW_REACH = 1.5
_ROW_SPACING = 0.25


def _mesh_face(
    face: TrimmedFace,
    boundary: _Boundary,
    points3d: FloatArray,
    tol: float,
    angular: float,
) -> _FaceResult:
    """Steps 2 and 3 for one face. ``points3d`` holds the mesh's boundary vertices (indexed by ``boundary.ids``)."""
    surface = face.surface
    all_uv = np.concatenate(boundary.uv)
    all_ids = np.concatenate(boundary.ids)
    box = np.array([all_uv.min(axis=0), all_uv.max(axis=0)])
    diameter = float(np.linalg.norm(np.ptp(points3d[all_ids], axis=0)))
    if not diameter > 0:
        return _failed("the face's boundary is a single point")
    warp = _face_warp(surface, box, tol, angular, diameter)
    loop_xy = [warp.forward(uv) for uv in boundary.uv]
    xy_boundary = np.concatenate(loop_xy)
    # coincident boundary points (a loop touching itself or another at a vertex) are one point
    _, first_of, inverse = np.unique(xy_boundary, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    points = _Points(
        xy_boundary[first_of], all_uv[first_of], all_ids[first_of], np.concatenate(boundary.free)[first_of]
    )
    rings, start = [], 0
    for ring in loop_xy:
        rings.append(inverse[start : start + ring.shape[0]])
        start += ring.shape[0]
    rows = _Rings(points, rings, boundary.rows)
    extra_segments = np.zeros((0, 2), dtype=np.int64)
    try:
        region = _Region.of(loop_xy, [])
        crease_xy, chains, crease_lines = _crease_lines(surface, warp, box, points.xy, region)
        if chains:
            region = _Region.of(loop_xy, crease_lines)
            points.add(crease_xy, warp.backward(crease_xy))
            extra_segments = np.concatenate([np.column_stack((c[:-1], c[1:])) for c in chains])
        seeds = _seed_points(warp, points.xy, region)
    except GeometryError:
        raise
    except Exception as exc:  # shapely refuses an invalid polygon
        return _failed(f"the trims do not bound a valid region in (u, v): {exc}")
    if seeds.size:
        points.add(seeds, warp.backward(seeds))
        rows.fill(seeds, _ROW_REACH)
    evaluator = surface.evaluator
    deviation = np.zeros(0)
    tri = np.zeros((0, 3), dtype=np.int64)
    corner_uv = np.zeros((0, 3, 2))
    failure = None
    cache = _MeasureCache()
    p3 = np.zeros((0, 3))
    for _round in range(_MAX_FACE_ROUNDS):
        ring_segments = rows.segments()
        seg = np.concatenate((ring_segments, extra_segments))
        try:
            local = _triangulate(points.xy, seg, ring_segments.shape[0])
        except (RuntimeError, GeometryError) as exc:
            return _failed(f"constrained triangulation failed: {exc}")
        if p3.shape[0] < points.size:
            fresh = np.arange(p3.shape[0], points.size)
            new3d = points3d[np.maximum(points.ids[fresh], 0)]
            inner = fresh[points.ids[fresh] < 0]
            if inner.size:
                out = np.empty((inner.size, 3))
                evaluator.points(
                    np.ascontiguousarray(np.clip(points.uv[inner, 0], *evaluator.domain_u)),
                    np.ascontiguousarray(np.clip(points.uv[inner, 1], *evaluator.domain_v)),
                    out,
                )
                new3d[points.ids[fresh] < 0] = out
            p3 = np.concatenate((p3, new3d))
        # triangles with two corners on one vertex (a pole) are empty
        key = np.where(points.ids >= 0, points.ids, -2 - np.arange(points.size))[local]
        keep = (key[:, 0] != key[:, 1]) & (key[:, 1] != key[:, 2]) & (key[:, 0] != key[:, 2])
        local = local[keep]
        # a pole's (u, v) is free along its row: take the other corners' mean there for the guesses
        corner_uv = _pole_guess(points.uv[local], points.free[local])
        deviation, worst_uv, worst = cache.measure(surface, local, p3, corner_uv, _RESOLUTION_FRACTION * tol)
        bad = deviation > tol
        tri = local
        if not bad.any():
            break
        new_xy = _insertion_points(warp, worst_uv[bad], worst[bad], corner_uv[bad])
        new_xy = new_xy[region.clear(new_xy, 1e-9)]
        new_xy = _spaced(new_xy, points.xy)
        if new_xy.shape[0] == 0:
            failure = f"measured deviation {deviation.max():.3g} above the tolerance and no point left to insert"
            break
        points.add(new_xy, warp.backward(new_xy))
        rows.fill(new_xy, _ROW_REACH)
    else:
        failure = f"measured deviation {deviation.max():.3g} above the tolerance after {_MAX_FACE_ROUNDS} rounds"
    # mesh ids for boundary and pole points; new interior vertices -> -(1 + their rank), resolved at assembly
    interior = np.flatnonzero(points.ids < 0)
    rank = np.full(points.size, -1, dtype=np.int64)
    rank[interior] = np.arange(interior.size)
    mesh_ids = np.where(points.ids[tri] >= 0, points.ids[tri], -1 - rank[tri])
    # normals once per point of the face (the limit normal at a pole), then per corner
    used, inverse = np.unique(tri, return_inverse=True)
    normals = evaluator.normals(
        np.ascontiguousarray(np.clip(points.uv[used, 0], *evaluator.domain_u)),
        np.ascontiguousarray(np.clip(points.uv[used, 1], *evaluator.domain_v)),
    )
    corner_normals = normals[inverse.reshape(tri.shape)]
    return _FaceResult(mesh_ids, corner_uv, deviation, points.uv[interior], corner_normals, failure)


#: Triangle keys pack three point indices below this into one int64.
_KEY_BASE = np.int64(2**21)


def _insertion_points(warp: _Warp, worst_uv: FloatArray, worst: IntArray, corner_uv: FloatArray) -> FloatArray:
    """Where to insert a point in each failing triangle (warped coordinates).

    An edge midpoint sample (:data:`SAMPLES` 1 to 3) gets the edge's own midpoint in the plane of the
    triangulation, which splits that edge exactly (a point a rounding beside it would leave a sliver along
    it); an inner sample gets the foot of its projection.
    """
    out = warp.forward(worst_uv)
    on_edge = (worst >= 1) & (worst <= 3)
    if on_edge.any():
        rows = np.flatnonzero(on_edge)
        weights = SAMPLES[worst[rows]]
        corners = np.stack([warp.forward(corner_uv[rows, k]) for k in range(3)], axis=1)
        out[rows] = np.einsum("ik,ikd->id", weights, corners)
    return out


class _MeasureCache:
    """Deviations of the triangles already measured, keyed by their sorted corner indices (points are only
    ever appended, so a triangle that survives a re-triangulation keeps its key and its measurement)."""

    def __init__(self) -> None:
        self.keys = np.zeros(0, dtype=np.int64)
        self.deviation = np.zeros(0)
        self.worst_uv = np.zeros((0, 2))
        self.worst = np.zeros(0, dtype=np.int64)

    def measure(
        self, surface: BSplineSurface, local: IntArray, points: FloatArray, corner_uv: FloatArray, resolution: float
    ) -> tuple[FloatArray, FloatArray, IntArray]:
        ordered = np.sort(local, axis=1)
        if points.shape[0] >= _KEY_BASE:  # keys would overflow: measure everything
            self.keys = np.zeros(0, dtype=np.int64)
        keys = (ordered[:, 0] * _KEY_BASE + ordered[:, 1]) * _KEY_BASE + ordered[:, 2]
        position = np.searchsorted(self.keys, keys)
        position = np.minimum(position, max(self.keys.size - 1, 0))
        known = (self.keys[position] == keys) if self.keys.size else np.zeros(keys.size, dtype=bool)
        deviation = np.empty(keys.size)
        worst_uv = np.empty((keys.size, 2))
        worst = np.empty(keys.size, dtype=np.int64)
        deviation[known] = self.deviation[position[known]]
        worst_uv[known] = self.worst_uv[position[known]]
        worst[known] = self.worst[position[known]]
        fresh = np.flatnonzero(~known)
        if fresh.size:
            d, w, which = triangle_deviations(surface, points[local[fresh]], corner_uv[fresh], resolution)
            deviation[fresh] = d
            worst_uv[fresh] = w
            worst[fresh] = which
        order = np.argsort(keys)
        self.keys, self.deviation = keys[order], deviation[order]
        self.worst_uv, self.worst = worst_uv[order], worst[order]
        # a triangle's worst sample index refers to its corners in this call's order
        return deviation, worst_uv, worst


def _failed(reason: str) -> _FaceResult:
    return _FaceResult(np.zeros((0, 3), np.int64), np.zeros((0, 3, 2)), np.zeros(0), np.zeros((0, 2)),
                       np.zeros((0, 3, 3)), reason)


def _spaced(new: FloatArray, existing: FloatArray) -> FloatArray:
    """``new`` points without near duplicates among themselves or of ``existing``."""
    from scipy.spatial import cKDTree

    if new.shape[0] == 0:
        return new
    tree = cKDTree(existing)
    far = tree.query(new, k=1)[0] > _MIN_INSERT_SPACING
    new = new[far]
    if new.shape[0] > 1:
        rounded = np.round(new / _MIN_INSERT_SPACING)
        _, first = np.unique(rounded, axis=0, return_index=True)
        new = new[np.sort(first)]
    return new


def _pole_guess(corner_uv: FloatArray, corner_free: FloatArray) -> FloatArray:
    """Corner parameters for the projection's guesses: a pole corner slides along its row (direction
    ``corner_free``, ``(m, 3, 2)``, zero for other corners) to the foot of the other corners' mean."""
    out = np.array(corner_uv)
    is_pole = np.any(corner_free != 0, axis=2)
    rows = np.flatnonzero(is_pole.any(axis=1))
    if rows.size == 0:
        return out
    for k in range(3):
        hit = rows[is_pole[rows, k]]
        if hit.size == 0:
            continue
        others = [j for j in range(3) if j != k]
        mean = corner_uv[hit][:, others].mean(axis=1)
        direction = corner_free[hit, k]
        offset = np.einsum("ij,ij->i", mean - corner_uv[hit, k], direction)
        out[hit, k] = corner_uv[hit, k] + offset[:, None] * direction
    return out


# -- the body -------------------------------------------------------------------------------------------
def tessellate_body(
    body: BRepBody, tolerance: float, angular_tolerance: float | None = None, mapper: Mapper | None = None
) -> BodyMesh:
    """A watertight mesh of every face of ``body`` within ``tolerance`` (see the module docstring).

    Parameters
    ----------
    body : BRepBody
    tolerance : float
        Largest distance (model units) of a triangle from its face's surface, measured by projection.
    angular_tolerance : float, optional
        Largest turn (radians) of an edge's tangent between consecutive polyline points, and the spacing
        the faces' normals' turning allows.
    mapper : Mapper, optional
        Runs the independent work: the edges' discretization, then the faces' meshing (default
        :func:`serial_map`). Any mapper honouring the contract of :data:`Mapper` gives the same mesh, bit for
        bit (a mapper running items in other processes, such as ``service.occ.forked_map``, included).

    Returns
    -------
    BodyMesh
    """
    if not isinstance(body, BRepBody):
        raise ParameterError(f"body must be a BRepBody, got {type(body).__name__}", "body")
    extent = max(float(np.max(np.ptp(body.vertices, axis=0))) if body.n_vertices else 0.0, 1e-300)
    for face in body.faces:
        extent = max(extent, float(np.max(np.ptp(face.surface.control_points.reshape(-1, 3), axis=0))))
    tol = _check_tolerance(tolerance, extent)
    angular = _check_angular(angular_tolerance)
    uses = body.uses
    edges: list[_Edge] = []
    for e in range(body.n_edges):
        ref = [
            _Use(int(uses.face[j]), body.faces[int(uses.face[j])].loops[int(uses.loop[j])].curves[int(uses.trim[j])])
            for j in uses.of_edge(e)
        ]
        start, end = (int(x) for x in body.edge_vertices[e])
        edges.append(_Edge(body.edge_curves[e], float(body.edge_ranges[e, 0]), float(body.edge_ranges[e, 1]),
                           start, end, ref))
    fixed = [body.vertices[i] for i in range(body.n_vertices)]
    return _tessellate(body.faces, edges, np.array(fixed).reshape(-1, 3), tol, angular, angular_tolerance,
                       tuple(_solid_faces(body, s) for s in range(len(body.solids))), uses_of=_body_uses(body),
                       mapper=mapper)


def _solid_faces(body: BRepBody, solid: int) -> IntArray:
    shells = body.solids[solid]
    if len(shells) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.concatenate([body.shells[int(s)] for s in shells])).astype(np.int64)


def _body_uses(body: BRepBody) -> list[list[list[tuple[int, bool]]]]:
    """For each face, loop and trim: (edge, forward)."""
    return [[[(int(loop.edges[k]), bool(loop.forward[k])) for k in range(len(loop))] for loop in face.loops]
            for face in body.faces]


def tessellate_face(face: TrimmedFace, tolerance: float, angular_tolerance: float | None = None) -> BodyMesh:
    """A mesh of one standalone trimmed face (each trim its own edge, discretized through the surface).

    An untrimmed face (no loops) is bounded by its domain's four sides.
    """
    if not isinstance(face, TrimmedFace):
        raise ParameterError(f"face must be a TrimmedFace, got {type(face).__name__}", "face")
    extent = max(float(np.max(np.ptp(face.surface.control_points.reshape(-1, 3), axis=0))), 1e-300)
    tol = _check_tolerance(tolerance, extent)
    angular = _check_angular(angular_tolerance)
    if not face.loops:
        from .brep import Loop

        (a, b), (c, d) = face.surface.domain_u, face.surface.domain_v
        corners = np.array([[a, c], [b, c], [b, d], [a, d]])
        sides = [BSplineCurve(1, [0, 0, 1, 1], [corners[i], corners[(i + 1) % 4]]) for i in range(4)]
        face = TrimmedFace.construct_fast(face.surface, (Loop(sides),), face.reversed, face.tolerance)
    edges: list[_Edge] = []
    vertices: list[FloatArray] = []
    uses_of: list[list[tuple[int, bool]]] = []
    for loop in face.loops:
        first_vertex = len(vertices)
        trims = []
        k_count = len(loop)
        for k in range(k_count):
            start_uv = loop.ends[k, 0]
            vertices.append(face.evaluate(start_uv[0], start_uv[1]))
        for k in range(k_count):
            pcurve = loop.curves[k]
            t0, t1 = float(loop.ranges[k, 0]), float(loop.ranges[k, 1])
            a_vertex = first_vertex + k
            b_vertex = first_vertex + (k + 1) % k_count
            start, end = (a_vertex, b_vertex) if loop.forward[k] else (b_vertex, a_vertex)
            curve3d = _ImageCurve(face.surface, pcurve)
            edges.append(_Edge(curve3d, t0, t1, start, end, [_Use(0, pcurve)]))
            trims.append((len(edges) - 1, bool(loop.forward[k])))
        uses_of.append(trims)
    return _tessellate((face,), edges, np.array(vertices).reshape(-1, 3), tol, angular, angular_tolerance,
                       (np.array([0], dtype=np.int64),), uses_of=[uses_of])


class _ImageCurve:
    """``S(pcurve(t))``, the 3D curve of a standalone face's trim, as the edge discretizer reads curves."""

    def __init__(self, surface: BSplineSurface, pcurve: BSplineCurve) -> None:
        self.surface = surface
        self.pcurve = pcurve
        self.knots = pcurve.knots
        self.domain = pcurve.domain

    def evaluate(self, t: FloatArray) -> FloatArray:
        return _on_surface(self.surface, _pcurve_points(self.pcurve, t))

    def derivatives(self, t: FloatArray, order: int = 1) -> FloatArray:
        """``(order + 1, n, 3)``: the point and its first ``order <= 2`` derivatives (chain rule)."""
        c = self.pcurve.derivatives(np.clip(np.asarray(t, dtype=np.float64), *self.domain), 2)
        ev = self.surface.evaluator
        d = ev.derivatives(np.ascontiguousarray(np.clip(c[0][:, 0], *ev.domain_u)),
                           np.ascontiguousarray(np.clip(c[0][:, 1], *ev.domain_v)), 2)
        du, dv = c[1][:, :1], c[1][:, 1:]
        first = d[1, 0] * du + d[0, 1] * dv
        second = (d[2, 0] * du * du + 2 * d[1, 1] * du * dv + d[0, 2] * dv * dv
                  + d[1, 0] * c[2][:, :1] + d[0, 1] * c[2][:, 1:])
        return np.stack((d[0, 0], first, second))[: order + 1]


def _tessellate(
    faces: Sequence[TrimmedFace],
    edges: list[_Edge],
    fixed: FloatArray,
    tol: float,
    angular: float,
    angular_tolerance: float | None,
    solids: tuple[IntArray, ...],
    uses_of: list[list[list[tuple[int, bool]]]],
    mapper: Mapper | None = None,
) -> BodyMesh:
    run = serial_map if mapper is None else mapper
    surfaces = [face.surface for face in faces]
    # step 1: edges, their mesh ids (fixed vertices first, then each edge's interior points); each job carries
    # only the surfaces its edge's faces lie on
    edge_jobs = [_EdgeJob(edge, {use.face: surfaces[use.face] for use in edge.uses}, tol, angular) for edge in edges]
    parameters = run(_discretize_job, edge_jobs)
    if len(parameters) != len(edges):
        raise ParameterError(f"the mapper returned {len(parameters)} results for {len(edges)} edges", "mapper")
    points: list[FloatArray] = [fixed]
    next_id = fixed.shape[0]
    for edge, t in zip(edges, parameters):
        edge.parameters = t
        if edge.curve is None:
            edge.ids = np.array([edge.start, edge.start], dtype=np.int64)
            continue
        inner = edge.curve.evaluate(np.clip(t[1:-1], *edge.curve.domain))
        points.append(inner.reshape(-1, 3))
        edge.ids = np.concatenate(([edge.start], next_id + np.arange(t.size - 2), [edge.end])).astype(np.int64)
        next_id += t.size - 2
    boundary_points = np.concatenate(points)
    # steps 2 and 3, face by face
    boundaries = [_face_boundary(face, edges, uses_of[f]) for f, face in enumerate(faces)]
    jobs = [_FaceJob(face, boundary, boundary_points, tol, angular) for face, boundary in zip(faces, boundaries)]
    results: list[_FaceResult] = run(_FaceMesher(tol), jobs)
    if len(results) != len(jobs):
        raise ParameterError(f"the mapper returned {len(results)} results for {len(jobs)} faces", "mapper")
    # the body's total once more: a mapper running shares of the faces apart bounded each share only
    _check_body_triangles(sum(result.triangles.shape[0] for result in results), tol)
    return _assemble(faces, edges, boundary_points, boundaries, results, tol, angular_tolerance, solids)


@dataclass
class _EdgeJob:
    """One edge's discretization (:func:`_discretize_job`): the surfaces of its uses by face index."""

    edge: _Edge
    surfaces: dict[int, BSplineSurface]
    tol: float
    angular: float


def _discretize_job(job: _EdgeJob) -> FloatArray:
    """:func:`_discretize_edge` of one :class:`_EdgeJob` (a module-level function, for any :data:`Mapper`)."""
    return _discretize_edge(job.edge, job.surfaces, job.tol, job.angular)


@dataclass
class _FaceJob:
    """One face's meshing: the arguments of :func:`_mesh_face`."""

    face: TrimmedFace
    boundary: _Boundary
    points3d: FloatArray
    tol: float
    angular: float


class _FaceMesher:
    """:func:`_mesh_face` of a :class:`_FaceJob`, counting the triangles of the faces it has meshed.

    Each face's own work is bounded where it seeds; the count bounds the body's as faces add up, checked as
    each result arrives. A mapper that runs shares of the faces in other processes gives each a copy, which
    then bounds that share, and :func:`_tessellate` checks the total of all of them.
    """

    def __init__(self, tol: float) -> None:
        self.tol = tol
        self.triangles = 0

    def __call__(self, job: _FaceJob) -> _FaceResult:
        result = _mesh_face(job.face, job.boundary, job.points3d, job.tol, job.angular)
        self.triangles += result.triangles.shape[0]
        _check_body_triangles(self.triangles, self.tol)
        return result


def _check_body_triangles(count: int, tol: float) -> None:
    if count > MAX_TESSELLATION_TRIANGLES:
        raise ParameterError(
            f"tolerance={tol!r} needs more than {MAX_TESSELLATION_TRIANGLES} triangles for this body", "tolerance"
        )


def _face_boundary(face: TrimmedFace, edges: list[_Edge], trims: list[list[tuple[int, bool]]]) -> _Boundary:
    """The face's rings from the shared edge polylines: ids and ``(u, v)`` (the p-curves at the edges'
    parameters), a pole's row as its two ends."""
    ids_out, uv_out, rows_out = [], [], []
    directions: dict[int, FloatArray] = {}
    for i, loop in enumerate(face.loops):
        ids_parts, uv_parts, rows = [], [], []
        position = 0
        for k, (e, forward) in enumerate(trims[i]):
            edge = edges[e]
            pcurve = loop.curves[k]
            t = edge.parameters
            if edge.curve is None:
                # a pole: its row's two ends; points along it are added level with the interior ones
                ids = np.full(2, edge.start, dtype=np.int64)
                rows.append(position)
            else:
                ids = edge.ids
            uv = _pcurve_points(pcurve, t)
            if not forward:
                ids, uv = ids[::-1], uv[::-1]
            if edge.curve is None:
                step = uv[-1] - uv[0]
                length = float(np.linalg.norm(step))
                if length > 0:
                    directions[int(edge.start)] = step / length
            # each trim contributes its points but its last (the next trim's first)
            ids_parts.append(ids[:-1])
            uv_parts.append(uv[:-1])
            position += ids.size - 1
        ids_out.append(np.concatenate(ids_parts))
        uv_out.append(np.concatenate(uv_parts))
        rows_out.append(rows)
    free_out = []
    for ids in ids_out:
        free = np.zeros((ids.size, 2))
        for vertex, direction in directions.items():
            free[ids == vertex] = direction
        free_out.append(free)
    return _Boundary(ids_out, uv_out, free_out, rows_out)


def _assemble(
    faces: Sequence[TrimmedFace],
    edges: list[_Edge],
    boundary_points: FloatArray,
    boundaries: list[_Boundary],
    results: list[_FaceResult],
    tol: float,
    angular_tolerance: float | None,
    solids: tuple[IntArray, ...],
) -> BodyMesh:
    vertices = [boundary_points]
    uv_of = [np.full((boundary_points.shape[0], 2), np.nan)]
    next_id = boundary_points.shape[0]
    triangles, corner_uvs, face_index, deviations, corner_normals = [], [], [], [], []
    failures = []
    face_deviation = np.full(len(faces), np.nan)
    for f, (face, result) in enumerate(zip(faces, results)):
        count = result.interior_uv.shape[0]
        if count:
            interior = _on_surface(face.surface, result.interior_uv)
            vertices.append(interior)
            uv_of.append(result.interior_uv)
        tri = np.where(result.triangles >= 0, result.triangles, next_id + (-1 - result.triangles))
        next_id += count
        if face.reversed:
            tri = tri[:, ::-1]
            cuv = result.corner_uv[:, ::-1]
            cn = -result.corner_normals[:, ::-1]
        else:
            cuv = result.corner_uv
            cn = result.corner_normals
        triangles.append(tri)
        corner_normals.append(cn)
        corner_uvs.append(cuv)
        face_index.append(np.full(tri.shape[0], f, dtype=np.int64))
        deviations.append(result.deviation)
        if result.deviation.size:
            face_deviation[f] = float(result.deviation.max())
        if result.failure is not None:
            boundary = boundaries[f]
            failures.append(FaceFailure(f, result.failure, tuple(_readonly(ids.copy()) for ids in boundary.ids),
                                        tuple(_readonly(uv.copy()) for uv in boundary.uv), tri.shape[0] > 0))
    all_vertices = np.concatenate(vertices)
    all_triangles = np.concatenate(triangles) if triangles else np.zeros((0, 3), np.int64)
    all_corner_uv = np.concatenate(corner_uvs) if corner_uvs else np.zeros((0, 3, 2))
    all_faces = np.concatenate(face_index) if face_index else np.zeros(0, np.int64)
    all_uv = np.concatenate(uv_of)
    # boundary vertices take the (u, v) of the first triangle corner that uses them
    flat = all_triangles.reshape(-1)
    order = np.argsort(flat, kind="stable")
    first = np.concatenate(([True], flat[order][1:] != flat[order][:-1])) if flat.size else np.zeros(0, bool)
    chosen = order[first]
    missing = np.isnan(all_uv[flat[chosen], 0])
    all_uv[flat[chosen][missing]] = all_corner_uv.reshape(-1, 2)[chosen][missing]
    all_normals = np.concatenate(corner_normals) if corner_normals else np.zeros((0, 3, 3))
    total = np.zeros((all_vertices.shape[0], 3))
    np.add.at(total, all_triangles.reshape(-1), all_normals.reshape(-1, 3))
    length = np.linalg.norm(total, axis=1)
    normals = total / np.where(length == 0, 1.0, length)[:, None]
    max_angle = float("nan")
    if angular_tolerance is not None:
        max_angle = 0.0
        for i, j in ((0, 1), (1, 2), (0, 2)):
            cosine = np.einsum("ij,ij->i", all_normals[:, i], all_normals[:, j])
            if cosine.size:
                max_angle = max(max_angle, float(np.arccos(np.clip(cosine.min(), -1.0, 1.0))))
    max_dev = float(np.concatenate(deviations).max()) if deviations and np.concatenate(deviations).size else 0.0
    mesh = Mesh(
        vertices=_readonly(all_vertices),
        triangles=_readonly(all_triangles.astype(np.int64)),
        normals=_readonly(normals),
        uv=_readonly(all_uv),
        face_index=_readonly(all_faces),
        corner_uv=_readonly(all_corner_uv),
        max_deviation=max_dev,
        tolerance=tol,
        max_angle=max_angle,
        angular_tolerance=angular_tolerance,
    )
    return BodyMesh(
        mesh=mesh,
        face_deviation=_readonly(face_deviation),
        edge_vertices=tuple(_readonly(edge.ids) for edge in edges),
        edge_parameters=tuple(_readonly(edge.parameters) for edge in edges),
        failures=tuple(failures),
        solids=solids,
    )
