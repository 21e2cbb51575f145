"""Triangle meshes of surfaces and polylines of curves, within a measured tolerance.

The promise, checked on every triangle of every mesh returned: the distance
between the flat triangle and the exact surface *at the same parameters* is
at most ``tolerance`` at the triangle's centroid, its three edge midpoints and
the three points ``(2/3, 1/6, 1/6)`` (barycentric, mapped through the
triangle's corner parameters ``corner_uv``). ``Mesh.max_deviation`` is the
largest such distance measured on the final mesh.

How:

1. The domain is cut at the knots into Bezier cells. Second derivatives
   sampled over each cell predict, in closed form, the error of a ``ku x kv``
   split (the linear interpolant of a quadratic misses it by
   ``(1/2) sum l_i l_j Q(x_i - x_j)``); the cheapest split within the target
   is taken, recursing first where the curvature varies inside a cell. Cells
   split anisotropically and by any count, so the mesh follows the curvature.
2. Cells are triangulated conformingly: every vertex a neighbour puts on a
   cell's side (a hanging vertex) is a vertex of the cell's triangles, so
   there are no T-junction cracks; the same error model picks each cell's
   diagonal and its strip of triangles. Vertices are keyed by the integer
   index of their parameter lines, so a seam (``u = a`` and ``u = b`` of a
   full revolution) shares vertices by parameter, not by distance, and a pole
   row is one vertex whose degenerate triangles are dropped.
3. The deviation of every triangle is measured; cells with a failing
   triangle are split again, until none fails (unchanged triangles keep their
   measurement).

Refused up front, with a :class:`ParameterError` on ``tolerance``: a
tolerance below ``MIN_TESSELLATION_RTOL`` of the extent, and any request
whose plan would exceed ``MAX_TESSELLATION_TRIANGLES`` (counted before the
memory is spent). Triangles of no area, where the surface itself is
degenerate (a patch of the net collapsed), are left out.

Several faces (:func:`tessellate_surfaces`) are meshed together: a boundary
curve two faces share (same control points and weights, knots equal up to an
affine map, possibly reversed) is sampled identically on both and its
vertices are shared, so the merged mesh is watertight.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import _mesh_kernels, parallel
from .curve import BSplineCurve
from .errors import ControlPointsError, GeometryError, ParameterError
from .surface import BSplineSurface
from .tolerances import (
    MAX_TESSELLATION_TRIANGLES,
    MIN_TESSELLATION_RTOL,
    SEAM_RTOL,
    ZERO_AREA_RTOL,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Barycentric sample points of the promise: centroid, edge midpoints, (2/3, 1/6, 1/6).
SAMPLES = np.array(
    [
        [1 / 3, 1 / 3, 1 / 3],
        [0.5, 0.5, 0.0],
        [0.0, 0.5, 0.5],
        [0.5, 0.0, 0.5],
        [2 / 3, 1 / 6, 1 / 6],
        [1 / 6, 2 / 3, 1 / 6],
        [1 / 6, 1 / 6, 2 / 3],
    ]
)

#: Planned cells aim at this fraction of the tolerance (the prediction is
#: second order; the measurement is the promise).
_PLAN_FRACTION = 0.95
#: Cells that failed the measurement are re-planned at this fraction.
_FIX_FRACTION = 0.5
#: A cell whose predicted error varies more than this across it is split in
#: four and planned again, rather than planned for its worst spot.
_SPREAD = 1.5
#: The finest cell, relative to the domain's length in its direction.
_MIN_CELL_RTOL = 1e-9
#: Line parameters closer than this (relative to the domain) are one line.
_LINE_RTOL = 1e-12
_MAX_ROUNDS = 40
_MAX_SPLIT = 4096


def _readonly(array: NDArray) -> NDArray:  # type: ignore[type-arg]
    array.setflags(write=False)
    return array


def _unique(values: IntArray) -> IntArray:
    """Sorted distinct integers (a sort: numpy's hashing ``unique`` is slow on many distinct keys)."""
    ordered = np.sort(values)
    if ordered.size == 0:
        return ordered
    return ordered[np.concatenate(([True], ordered[1:] != ordered[:-1]))]


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh of one or more surfaces.

    Attributes
    ----------
    vertices : (N, 3) float64
        Points on the exact surfaces.
    triangles : (M, 3) int64
        Vertex indices, counter-clockwise seen from the side ``normals`` point to.
    normals : (N, 3) float64
        Unit normals of the exact surface at each vertex (the limit normal at a
        pole; the normalized sum of the faces' normals where faces meet; on a
        crease inside a face, a knot of full multiplicity, the normal of the
        span after it), oriented like the triangles: outward for a closed solid.
    uv : (N, 2) float64
        Parameters of each vertex on its face (for a seam vertex, those on the
        side ``u = u0`` / ``v = v0``; for a pole, the side's first corner).
    face_index : (M,) int64
        Which input surface each triangle belongs to.
    corner_uv : (M, 3, 2) float64
        Each triangle's corner parameters on its own face; differs from
        ``uv[triangles]`` only at seams and poles. The promise is measured
        through these.
    max_deviation : float
        The largest measured distance (see the module docstring); always
        ``<= tolerance``.
    tolerance : float
        The promised bound.
    max_angle : float
        Largest angle (radians) between exact normals at a triangle's corners
        (taken just inside the triangle, so creases and poles count once).
        ``<= angular_tolerance`` when one was given; NaN when none was.
    angular_tolerance : float or None
    """

    vertices: FloatArray
    triangles: IntArray
    normals: FloatArray
    uv: FloatArray
    face_index: IntArray
    corner_uv: FloatArray
    max_deviation: float
    tolerance: float
    max_angle: float = float("nan")
    angular_tolerance: float | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def area(self) -> float:
        """Total area of the triangles."""
        p = self.vertices[self.triangles]
        return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())

    def signed_volume(self) -> float:
        """Volume enclosed by a closed mesh (divergence theorem); positive when it faces outward."""
        p = self.vertices[self.triangles]
        return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


@dataclass(frozen=True)
class Polyline:
    """An adaptive polyline of a curve.

    Attributes
    ----------
    points : (N, dim) float64
        ``points[i] = curve(parameters[i])``.
    parameters : (N,) float64
        Increasing, from the domain's start to its end.
    max_deviation : float
        Largest distance between a segment and the curve at the same parameter,
        measured at each segment's 1/4, 1/2 and 3/4 points; ``<= tolerance``.
    tolerance : float
    """

    points: FloatArray
    parameters: FloatArray
    max_deviation: float
    tolerance: float


# -- validation ---------------------------------------------------------------------


def _check_tolerance(tolerance: object, extent: float, field: str = "tolerance") -> float:
    try:
        value = float(tolerance)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{field} must be a number, got {tolerance!r}", field) from None
    if not (np.isfinite(value) and value > 0):
        raise ParameterError(f"{field} must be finite and positive, got {value}", field)
    floor = MIN_TESSELLATION_RTOL * extent
    if value < floor:
        raise ParameterError(
            f"{field}={value!r} is below {MIN_TESSELLATION_RTOL:g} of the geometry's extent {extent:.6g}; "
            "rounding would dominate the measured deviation",
            field,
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


# -- curves -------------------------------------------------------------------------

_CURVE_FRACTIONS = np.array([0.25, 0.5, 0.75])


def tessellate_curve(curve: BSplineCurve, tolerance: float) -> Polyline:
    """An adaptive polyline within ``tolerance`` of ``curve``.

    Every knot span is cut into as many segments as its sampled second
    derivative predicts (``|C''| h^2 / 8``), then any segment whose measured
    deviation (at 1/4, 1/2, 3/4 of it, against the curve at the same
    parameter) exceeds the tolerance is cut again, until none does.
    """
    if not isinstance(curve, BSplineCurve):
        raise ControlPointsError(f"curve must be a BSplineCurve, got {type(curve).__name__}", "curve")
    extent = max(float(np.max(np.ptp(curve.control_points, axis=0))), 1e-300)
    tol = _check_tolerance(tolerance, extent)
    a, b = curve.domain
    breaks = np.unique(np.concatenate(([a], curve.knots[(curve.knots > a) & (curve.knots < b)], [b])))
    lo, hi = breaks[:-1], breaks[1:]
    # plan from second derivatives at 5 points per span
    fractions = np.linspace(0.05, 0.95, 5)
    t = (lo[:, None] + (hi - lo)[:, None] * fractions).reshape(-1)
    second = np.linalg.norm(curve.derivatives(t, 2)[2], axis=-1).reshape(lo.size, -1).max(axis=1)
    pieces = np.ceil(np.sqrt(second * (hi - lo) ** 2 / 8.0 / (_PLAN_FRACTION * tol)))
    pieces = np.clip(pieces, 1, _MAX_SPLIT).astype(np.int64)
    if int(pieces.sum()) > MAX_TESSELLATION_TRIANGLES:
        raise ParameterError(
            f"tolerance={tol!r} would need about {int(pieces.sum())} segments, more than the limit "
            f"{MAX_TESSELLATION_TRIANGLES}",
            "tolerance",
        )
    starts, ends = _split_segments(lo, hi, pieces)
    done_lo: list[FloatArray] = []
    done_hi: list[FloatArray] = []
    worst = 0.0
    min_width = _MIN_CELL_RTOL * (b - a)
    for _ in range(_MAX_ROUNDS):
        if starts.size == 0:
            break
        ends_points = curve.evaluate(np.concatenate((starts, ends)))
        p0, p1 = ends_points[: starts.size], ends_points[starts.size :]
        ts = starts[:, None] + (ends - starts)[:, None] * _CURVE_FRACTIONS
        exact = curve.evaluate(np.clip(ts, a, b))
        flat = p0[:, None] + _CURVE_FRACTIONS[:, None] * (p1 - p0)[:, None]
        deviation = np.linalg.norm(exact - flat, axis=-1).max(axis=1)
        bad = deviation > tol
        if np.any(bad & (ends - starts <= min_width)):
            raise GeometryError(f"tolerance={tol!r} cannot be reached: segments shrink below rounding", "tolerance")
        good = ~bad
        done_lo.append(starts[good])
        done_hi.append(ends[good])
        if np.any(good):
            worst = max(worst, float(deviation[good].max()))
        if not np.any(bad):
            starts = starts[:0]
            break
        ratio = deviation[bad] / (_FIX_FRACTION * tol)
        pieces = np.clip(np.ceil(np.sqrt(ratio)), 2, 64).astype(np.int64)
        starts, ends = _split_segments(starts[bad], ends[bad], pieces)
        total = sum(x.size for x in done_lo) + starts.size
        if total > MAX_TESSELLATION_TRIANGLES:
            raise ParameterError(
                f"tolerance={tol!r} needs more than {MAX_TESSELLATION_TRIANGLES} segments", "tolerance"
            )
    else:
        raise GeometryError(f"tolerance={tol!r} was not reached in {_MAX_ROUNDS} rounds", "tolerance")
    lows = np.concatenate(done_lo)
    order = np.argsort(lows, kind="stable")
    parameters = np.concatenate((lows[order], [b]))
    points = curve.evaluate(parameters)
    return Polyline(_readonly(points), _readonly(parameters), worst, tol)


def _split_segments(lo: FloatArray, hi: FloatArray, pieces: IntArray) -> tuple[FloatArray, FloatArray]:
    """Cut ``[lo_i, hi_i]`` into ``pieces_i`` equal parts, keeping the end values exact."""
    owner = np.repeat(np.arange(lo.size), pieces)
    first = np.cumsum(pieces) - pieces
    index = np.arange(owner.size) - first[owner]
    count = pieces[owner].astype(np.float64)
    width = (hi - lo)[owner]
    starts = lo[owner] + width * (index / count)
    ends = lo[owner] + width * ((index + 1) / count)
    starts[index == 0] = lo[owner][index == 0]
    last = index == pieces[owner] - 1
    ends[last] = hi[owner][last]
    return starts, ends


# -- surfaces: one face ----------------------------------------------------------------


class _Face:
    """A surface being meshed: its structure (seams, poles) and its current cells."""

    def __init__(self, surface: BSplineSurface, index: int) -> None:
        if not isinstance(surface, BSplineSurface):
            raise ControlPointsError(
                f"surfaces[{index}] must be a BSplineSurface, got {type(surface).__name__}", f"surfaces[{index}]"
            )
        if surface.dim != 3:
            raise ControlPointsError(
                f"surfaces[{index}] must be a 3D surface to be meshed, got dimension {surface.dim}",
                f"surfaces[{index}]",
            )
        self.surface = surface
        self.index = index
        self.a, self.b = surface.domain_u
        self.c, self.d = surface.domain_v
        points = surface.control_points.reshape(-1, 3)
        self.extent = max(float(np.max(np.ptp(points, axis=0))), 1e-300)
        self.breaks_u = _breaks(surface.knots_u, self.a, self.b)
        self.breaks_v = _breaks(surface.knots_v, self.c, self.d)
        self.sides = [
            surface.isocurve("v", self.c),
            surface.isocurve("u", self.b),
            surface.isocurve("v", self.d),
            surface.isocurve("u", self.a),
        ]
        tol = SEAM_RTOL * self.extent
        self.poles = np.array([_is_point(side, tol) for side in self.sides])
        self.closed_u = bool(not self.poles[1] and not self.poles[3] and _same_curve(self.sides[3], self.sides[1], tol))
        self.closed_v = bool(not self.poles[0] and not self.poles[2] and _same_curve(self.sides[0], self.sides[2], tol))
        self.injected: list[FloatArray] = [np.empty(0) for _ in range(4)]
        self.cells = np.empty((0, 4))
        self.second = np.empty((0, 3, 3))

    # parameters along side s: u for sides 0 and 2, v for 1 and 3
    def side_range(self, side: int) -> tuple[float, float]:
        return (self.a, self.b) if side % 2 == 0 else (self.c, self.d)

    def side_parameters(self, side: int) -> FloatArray:
        """Parameters of the cell corners (and injected points) on boundary ``side``."""
        cells = self.cells
        if side == 0:
            on = cells[:, 2] == self.c
            values = cells[on][:, :2]
        elif side == 2:
            on = cells[:, 3] == self.d
            values = cells[on][:, :2]
        elif side == 1:
            on = cells[:, 1] == self.b
            values = cells[on][:, 2:]
        else:
            on = cells[:, 0] == self.a
            values = cells[on][:, 2:]
        return np.unique(np.concatenate((values.reshape(-1), self.injected[side])))


def _breaks(knots: FloatArray, a: float, b: float) -> FloatArray:
    return np.unique(np.concatenate(([a], knots[(knots > a) & (knots < b)], [b])))


def _is_point(curve: BSplineCurve, tol: float) -> bool:
    points = curve.control_points
    return bool(np.max(np.linalg.norm(points - points[0], axis=1)) <= tol)


def _same_curve(first: BSplineCurve, second: BSplineCurve, tol: float) -> bool:
    """The two curves are one: same knots, control points within ``tol``, proportional weights."""
    if first.degree != second.degree or first.knots.shape != second.knots.shape:
        return False
    if not np.array_equal(first.knots, second.knots):
        return False
    if np.max(np.linalg.norm(first.control_points - second.control_points, axis=1)) > tol:
        return False
    wa = np.ones(first.n_control) if first.weights is None else first.weights
    wb = np.ones(second.n_control) if second.weights is None else second.weights
    ratio = wa / wb
    return bool(np.max(np.abs(ratio / ratio[0] - 1.0)) <= 1e-9)


def _second_derivatives(
    surface: BSplineSurface, u: FloatArray, v: FloatArray, angular: bool
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """``S_uu, S_uv, S_vv`` and (when ``angular``) the unit normal's derivatives ``n_u, n_v``."""
    ders = surface.evaluator.derivatives(np.ascontiguousarray(u), np.ascontiguousarray(v), 2)
    suu, suv, svv = ders[2, 0], ders[1, 1], ders[0, 2]
    if not angular:
        zero = np.zeros_like(suu)
        return suu, suv, svv, zero, zero
    su, sv = ders[1, 0], ders[0, 1]
    n = np.cross(su, sv)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    safe = np.where(length == 0.0, 1.0, length)
    unit = n / safe
    dn_u = np.cross(suu, sv) + np.cross(su, suv)
    dn_v = np.cross(suv, sv) + np.cross(su, svv)
    nu = (dn_u - unit * np.einsum("ij,ij->i", unit, dn_u)[:, None]) / safe
    nv = (dn_v - unit * np.einsum("ij,ij->i", unit, dn_v)[:, None]) / safe
    nu[length[:, 0] == 0.0] = 0.0
    nv[length[:, 0] == 0.0] = 0.0
    return suu, suv, svv, nu, nv


#: Where each cell's curvature is sampled for planning (cell-relative u, v): the centre first
#: (it doubles as the cell's error model for triangulating), then the rest of a 3 x 3 lattice.
#: (Five samples, centre and an X, gave 4 % more triangles on the torus.)
_SAMPLE_POINTS = np.array(
    [[0.5, 0.5]] + [[a, b] for a in (1 / 6, 0.5, 5 / 6) for b in (1 / 6, 0.5, 5 / 6) if (a, b) != (0.5, 0.5)]
)


#: Cells planned per batch (bounds the memory of the curvature samples).
_PLAN_CHUNK = 32_768


def _plan(
    face: _Face, cells: FloatArray, tol: float, angular: float, fraction: float
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """``ku, kv, spread`` and the centre's ``(S_uu, S_uv, S_vv)`` for ``cells`` (rows ``u0, u1, v0, v1``)."""
    if cells.shape[0] > _PLAN_CHUNK:
        parts = [
            _plan(face, cells[i : i + _PLAN_CHUNK], tol, angular, fraction)
            for i in range(0, cells.shape[0], _PLAN_CHUNK)
        ]
        return (
            np.concatenate([p[0] for p in parts]),
            np.concatenate([p[1] for p in parts]),
            np.concatenate([p[2] for p in parts]),
            np.concatenate([p[3] for p in parts]),
        )
    m = _SAMPLE_POINTS.shape[0]
    uu = (cells[:, 0:1] + (cells[:, 1:2] - cells[:, 0:1]) * _SAMPLE_POINTS[None, :, 0]).reshape(-1)
    vv = (cells[:, 2:3] + (cells[:, 3:4] - cells[:, 2:3]) * _SAMPLE_POINTS[None, :, 1]).reshape(-1)
    suu, suv, svv, nu, nv = _second_derivatives(face.surface, uu, vv, angular > 0)
    count = cells.shape[0]
    shape = (count, m, 3)
    ku = np.empty(count, dtype=np.int64)
    kv = np.empty(count, dtype=np.int64)
    diagonal = np.empty(count, dtype=np.int8)
    spread = np.empty(count)
    a, b, c = suu.reshape(shape), suv.reshape(shape), svv.reshape(shape)
    _mesh_kernels.plan_cells(
        np.ascontiguousarray(cells[:, 1] - cells[:, 0]),
        np.ascontiguousarray(cells[:, 3] - cells[:, 2]),
        np.ascontiguousarray(a),
        np.ascontiguousarray(b),
        np.ascontiguousarray(c),
        np.ascontiguousarray(nu.reshape(shape)),
        np.ascontiguousarray(nv.reshape(shape)),
        fraction * tol,
        fraction * angular,
        _MAX_SPLIT,
        ku,
        kv,
        diagonal,
        spread,
    )
    centre = np.ascontiguousarray(np.stack((a[:, 0], b[:, 0], c[:, 0]), axis=1))
    return ku, kv, spread, centre


def _split_cells(cells: FloatArray, ku: IntArray, kv: IntArray) -> tuple[FloatArray, IntArray]:
    """Children of each cell on a ``ku x kv`` grid (exact shared boundaries) and their parents."""
    us, ue = _split_segments(cells[:, 0], cells[:, 1], ku)
    vs, ve = _split_segments(cells[:, 2], cells[:, 3], kv)
    first_u = np.cumsum(ku) - ku
    first_v = np.cumsum(kv) - kv
    counts = ku * kv
    parent = np.repeat(np.arange(cells.shape[0]), counts)
    local = np.arange(parent.size) - (np.cumsum(counts) - counts)[parent]
    iu = first_u[parent] + local // kv[parent]
    iv = first_v[parent] + local % kv[parent]
    children = np.column_stack((us[iu], ue[iu], vs[iv], ve[iv]))
    return children, parent


def _initial_cells(face: _Face, tol: float, angular: float) -> None:
    """Plan the face's cells from its Bezier patches (step 1 of the module docstring)."""
    bu, bv = face.breaks_u, face.breaks_v
    if 2 * (bu.size - 1) * (bv.size - 1) > MAX_TESSELLATION_TRIANGLES:
        raise ParameterError(
            f"surfaces[{face.index}] has {(bu.size - 1) * (bv.size - 1)} knot spans; its mesh would need more than "
            f"{MAX_TESSELLATION_TRIANGLES} triangles",
            "tolerance",
        )
    grid_u, grid_v = np.meshgrid(np.arange(bu.size - 1), np.arange(bv.size - 1), indexing="ij")
    iu, iv = grid_u.reshape(-1), grid_v.reshape(-1)
    active = np.column_stack((bu[iu], bu[iu + 1], bv[iv], bv[iv + 1]))
    leaves: list[FloatArray] = []
    seconds: list[FloatArray] = []
    total = 0
    min_u = _MIN_CELL_RTOL * (face.b - face.a)
    min_v = _MIN_CELL_RTOL * (face.d - face.c)
    for _ in range(64):
        if active.shape[0] == 0:
            break
        ku, kv, spread, centre = _plan(face, active, tol, angular, _PLAN_FRACTION)
        finished = (ku == 1) & (kv == 1)
        recurse = (~finished) & (spread > _SPREAD) & (ku * kv >= 8)
        recurse &= (active[:, 1] - active[:, 0] > 4 * min_u) & (active[:, 3] - active[:, 2] > 4 * min_v)
        planned = ~finished & ~recurse
        # count before allocating: a hostile tolerance must not exhaust memory
        total += int(finished.sum()) + int((ku[planned] * kv[planned]).sum())
        if 2 * total > MAX_TESSELLATION_TRIANGLES:
            raise ParameterError(
                f"tolerance={tol!r} would need more than {MAX_TESSELLATION_TRIANGLES} triangles for "
                f"surfaces[{face.index}]",
                "tolerance",
            )
        leaves.append(active[finished])
        seconds.append(centre[finished])
        if np.any(planned):
            children, _ = _split_cells(active[planned], ku[planned], kv[planned])
            leaves.append(children)
            # each child's own centre (sharing the parent's cost 4 % more triangles on the torus)
            seconds.append(_centre_second(face, children))
        two = np.full(int(recurse.sum()), 2, dtype=np.int64)
        active, _ = _split_cells(active[recurse], two, two)
    face.cells = np.concatenate(leaves) if leaves else np.empty((0, 4))
    face.second = np.ascontiguousarray(np.concatenate(seconds)) if seconds else np.empty((0, 3, 3))


def _centre_second(face: _Face, cells: FloatArray) -> FloatArray:
    """``(S_uu, S_uv, S_vv)`` at each cell's centre, ``(n, 3, 3)``: the triangulation's error model."""
    if cells.shape[0] == 0:
        return np.empty((0, 3, 3))
    suu, suv, svv, _, _ = _second_derivatives(
        face.surface, 0.5 * (cells[:, 0] + cells[:, 1]), 0.5 * (cells[:, 2] + cells[:, 3]), False
    )
    return np.ascontiguousarray(np.stack((suu, suv, svv), axis=1))


def _refine(face: _Face, failing: IntArray, tol: float, angular: float) -> None:
    """Split the cells with a failing triangle: re-planned at a lower target, at least in two."""
    if failing.size == 0:
        return
    cells = face.cells[failing]
    ku, kv, _, _ = _plan(face, cells, tol, angular, _FIX_FRACTION)
    # the prediction said these were fine; at least halve them where the error lies
    width = cells[:, 1] - cells[:, 0]
    height = cells[:, 3] - cells[:, 2]
    second = face.second[failing]
    along_u = np.linalg.norm(second[:, 0], axis=1) * width**2
    along_v = np.linalg.norm(second[:, 2], axis=1) * height**2
    stuck = (ku == 1) & (kv == 1)
    ku = np.where(stuck & (along_u >= 0.25 * along_v), 2, ku)
    kv = np.where(stuck & (along_v >= 0.25 * along_u), 2, kv)
    min_u = _MIN_CELL_RTOL * (face.b - face.a)
    min_v = _MIN_CELL_RTOL * (face.d - face.c)
    ku = np.where(width / ku < min_u, 1, ku)
    kv = np.where(height / kv < min_v, 1, kv)
    if np.any((ku == 1) & (kv == 1)):
        raise GeometryError(
            f"tolerance={tol!r} cannot be reached on surfaces[{face.index}]: cells shrink below rounding", "tolerance"
        )
    if 2 * (face.cells.shape[0] + int((ku * kv).sum())) > MAX_TESSELLATION_TRIANGLES:
        raise ParameterError(
            f"tolerance={tol!r} needs more than {MAX_TESSELLATION_TRIANGLES} triangles for surfaces[{face.index}]",
            "tolerance",
        )
    children, _ = _split_cells(cells, ku, kv)
    keep = np.ones(face.cells.shape[0], dtype=bool)
    keep[failing] = False
    face.cells = np.concatenate((face.cells[keep], children))
    face.second = np.concatenate((face.second[keep], _centre_second(face, children)))


def _lines(values: FloatArray, fixed: FloatArray, length: float) -> FloatArray:
    """Sorted distinct line parameters, values closer than ``_LINE_RTOL * length`` made one (knots win)."""
    lines = np.unique(values)
    if lines.size < 2:
        return lines
    close = np.diff(lines) <= _LINE_RTOL * length
    if not np.any(close):
        return lines
    starts = np.concatenate(([True], ~close))
    group = np.cumsum(starts) - 1
    representative = lines[starts].copy()
    fixed_in = np.isin(lines, fixed)
    representative[group[fixed_in]] = lines[fixed_in]
    return representative


@dataclass
class _FaceMesh:
    """One face's triangles in the face's own vertex keys."""

    keys: IntArray  # (M, 3) canonical vertex keys
    corner_uv: FloatArray  # (M, 3, 2)
    owner: IntArray  # (M,) cell of each triangle
    vertex_keys: IntArray  # (V,) sorted distinct keys
    vertex_uv: FloatArray  # (V, 2)
    triangles: IntArray  # (M, 3) indices into vertex_keys
    side_vertices: list[tuple[FloatArray, IntArray]]  # per side: parameters and local vertex indices


def _triangulate(face: _Face) -> _FaceMesh:
    """Conforming triangles of the face's cells (step 2 of the module docstring)."""
    cells = face.cells
    length_u = face.b - face.a
    length_v = face.d - face.c
    us = _lines(np.concatenate((cells[:, 0], cells[:, 1], face.injected[0], face.injected[2])), face.breaks_u, length_u)
    vs = _lines(np.concatenate((cells[:, 2], cells[:, 3], face.injected[1], face.injected[3])), face.breaks_v, length_v)
    nu_lines, nv_lines = us.size, vs.size

    def index(lines: FloatArray, values: FloatArray) -> IntArray:
        # every value is within _LINE_RTOL of its line: the nearest line
        i = np.clip(np.searchsorted(lines, values), 1, lines.size - 1)
        return np.where(np.abs(values - lines[i - 1]) <= np.abs(lines[i] - values), i - 1, i).astype(np.int64)

    grid = np.column_stack(
        (index(us, cells[:, 0]), index(us, cells[:, 1]), index(vs, cells[:, 2]), index(vs, cells[:, 3]))
    )
    # every vertex there is: cell corners and the points other faces put on this face's boundary
    corner_u = np.concatenate((grid[:, 0], grid[:, 1], grid[:, 1], grid[:, 0]))
    corner_v = np.concatenate((grid[:, 2], grid[:, 2], grid[:, 3], grid[:, 3]))
    extra_u: list[IntArray] = []
    extra_v: list[IntArray] = []
    for side in range(4):
        values = face.injected[side]
        if values.size == 0:
            continue
        if side % 2 == 0:
            extra_u.append(index(us, values))
            extra_v.append(np.full(values.size, 0 if side == 0 else nv_lines - 1, dtype=np.int64))
        else:
            extra_v.append(index(vs, values))
            extra_u.append(np.full(values.size, nu_lines - 1 if side == 1 else 0, dtype=np.int64))
    if extra_u:
        corner_u = np.concatenate([corner_u, *extra_u])
        corner_v = np.concatenate([corner_v, *extra_v])
    mapped_u = np.where(corner_u == nu_lines - 1, 0, corner_u) if face.closed_u else corner_u
    mapped_v = np.where(corner_v == nv_lines - 1, 0, corner_v) if face.closed_v else corner_v
    horizontal = _unique(mapped_v * nu_lines + corner_u)
    vertical = _unique(mapped_u * nv_lines + corner_v)

    def line_of(values: IntArray, last: int, closed: bool) -> IntArray:
        return np.where(values == last, 0, values) if closed else values

    row0 = line_of(grid[:, 2], nv_lines - 1, face.closed_v)
    row1 = line_of(grid[:, 3], nv_lines - 1, face.closed_v)
    col0 = line_of(grid[:, 0], nu_lines - 1, face.closed_u)
    col1 = line_of(grid[:, 1], nu_lines - 1, face.closed_u)
    lo = np.empty((cells.shape[0], 4), dtype=np.int64)
    hi = np.empty((cells.shape[0], 4), dtype=np.int64)
    lo[:, 0] = np.searchsorted(horizontal, row0 * nu_lines + grid[:, 0], side="right")
    hi[:, 0] = np.searchsorted(horizontal, row0 * nu_lines + grid[:, 1], side="left")
    lo[:, 2] = np.searchsorted(horizontal, row1 * nu_lines + grid[:, 0], side="right")
    hi[:, 2] = np.searchsorted(horizontal, row1 * nu_lines + grid[:, 1], side="left")
    lo[:, 3] = np.searchsorted(vertical, col0 * nv_lines + grid[:, 2], side="right")
    hi[:, 3] = np.searchsorted(vertical, col0 * nv_lines + grid[:, 3], side="left")
    lo[:, 1] = np.searchsorted(vertical, col1 * nv_lines + grid[:, 2], side="right")
    hi[:, 1] = np.searchsorted(vertical, col1 * nv_lines + grid[:, 3], side="left")
    counts = np.maximum(hi - lo, 0)
    flat_counts = counts.reshape(-1)
    offsets = (np.cumsum(flat_counts) - flat_counts).reshape(counts.shape)
    total = int(flat_counts.sum())
    source = np.repeat(lo.reshape(-1) - offsets.reshape(-1), flat_counts) + np.arange(total)
    is_horizontal = np.repeat(np.tile(np.array([True, False, True, False]), cells.shape[0]), flat_counts)
    hanging = np.where(
        is_horizontal,
        horizontal[np.minimum(source, max(horizontal.size - 1, 0))] % nu_lines if horizontal.size else 0,
        vertical[np.minimum(source, max(vertical.size - 1, 0))] % nv_lines if vertical.size else 0,
    ).astype(np.int64)
    capacity = 4 * cells.shape[0] + total
    keys = np.empty((capacity, 3), dtype=np.int64)
    corner_uv = np.empty((capacity, 3, 2))
    owner = np.empty(capacity, dtype=np.int64)
    steiner_base = nu_lines * nv_lines
    count = _mesh_kernels.triangulate_cells(
        grid,
        face.second,
        face.poles,
        nu_lines,
        nv_lines,
        np.ascontiguousarray(offsets),
        np.ascontiguousarray(counts),
        hanging,
        us,
        vs,
        steiner_base,
        keys,
        corner_uv,
        owner,
    )
    keys, corner_uv, owner = keys[:count], corner_uv[:count], owner[:count]
    # canonical keys: poles first, then seams
    steiner = keys >= steiner_base
    iu = np.where(steiner, 0, keys // nv_lines)
    iv = np.where(steiner, 0, keys % nv_lines)
    pole_base = steiner_base + cells.shape[0]
    canonical = keys.copy()
    grid_key = ~steiner
    if face.closed_u:
        iu = np.where(grid_key & (iu == nu_lines - 1), 0, iu)
    if face.closed_v:
        iv = np.where(grid_key & (iv == nv_lines - 1), 0, iv)
    canonical = np.where(grid_key, iu * nv_lines + iv, canonical)
    for side, hit in (
        (0, grid_key & (iv == 0)),
        (2, grid_key & (iv == nv_lines - 1)),
        (3, grid_key & (iu == 0)),
        (1, grid_key & (iu == nu_lines - 1)),
    ):
        if face.poles[side]:
            canonical = np.where(hit, pole_base + side, canonical)
    # drop triangles that collapse (two corners on one pole)
    alive = (
        (canonical[:, 0] != canonical[:, 1])
        & (canonical[:, 1] != canonical[:, 2])
        & (canonical[:, 0] != canonical[:, 2])
    )
    canonical, corner_uv, owner = canonical[alive], corner_uv[alive], owner[alive]
    vertex_keys, inverse = np.unique(canonical, return_inverse=True)
    triangles = inverse.reshape(-1, 3).astype(np.int64)
    vertex_uv = np.empty((vertex_keys.size, 2))
    is_grid = vertex_keys < steiner_base
    gk = vertex_keys[is_grid]
    vertex_uv[is_grid, 0] = us[gk // nv_lines]
    vertex_uv[is_grid, 1] = vs[gk % nv_lines]
    is_steiner = (vertex_keys >= steiner_base) & (vertex_keys < pole_base)
    sc = cells[vertex_keys[is_steiner] - steiner_base]
    vertex_uv[is_steiner, 0] = 0.5 * (sc[:, 0] + sc[:, 1])
    vertex_uv[is_steiner, 1] = 0.5 * (sc[:, 2] + sc[:, 3])
    for side in range(4):
        at = vertex_keys == pole_base + side
        if np.any(at):
            vertex_uv[at] = (face.a, face.c) if side in (0, 3) else (face.b, face.c) if side == 1 else (face.a, face.d)
    # boundary vertices per side (for welding shared edges between faces)
    side_vertices: list[tuple[FloatArray, IntArray]] = []
    grid_local = np.flatnonzero(is_grid)
    giu = gk // nv_lines
    giv = gk % nv_lines
    for side in range(4):
        if face.poles[side]:
            side_vertices.append((np.empty(0), np.empty(0, dtype=np.int64)))
            continue
        if side == 0:
            on = giv == 0
            params = us[giu[on]]
        elif side == 2:
            on = giv == (0 if face.closed_v else nv_lines - 1)
            params = us[giu[on]]
        elif side == 3:
            on = giu == 0
            params = vs[giv[on]]
        else:
            on = giu == (0 if face.closed_u else nu_lines - 1)
            params = vs[giv[on]]
        local = grid_local[on]
        # a pole at either end of this side is one of its vertices too (the corner collapsed into it)
        lo_side, hi_side = (3, 1) if side % 2 == 0 else (0, 2)
        start, end = face.side_range(side)
        for adjacent, at in ((lo_side, start), (hi_side, end)):
            if face.poles[adjacent]:
                where = np.searchsorted(vertex_keys, pole_base + adjacent)
                if where < vertex_keys.size and vertex_keys[where] == pole_base + adjacent:
                    params = np.append(params, at)
                    local = np.append(local, where)
        order = np.argsort(params, kind="stable")
        side_vertices.append((params[order], local[order]))
    return _FaceMesh(canonical, corner_uv, owner, vertex_keys, vertex_uv, triangles, side_vertices)


# -- several faces: shared boundary curves --------------------------------------------


@dataclass
class _SharedEdge:
    """Boundary sides of several faces that are one curve, with maps to the first one's parameter."""

    members: list[tuple[int, int, bool]]  # (face, side, reversed relative to the first)


def _find_shared_edges(faces: list[_Face]) -> list[_SharedEdge]:
    """Group boundary sides that are the same curve (up to an affine reparametrization, possibly reversed)."""
    candidates: list[tuple[int, int, BSplineCurve, FloatArray]] = []
    for f, face in enumerate(faces):
        for side in range(4):
            if face.poles[side]:
                continue
            if (face.closed_u and side in (1, 3)) or (face.closed_v and side in (0, 2)):
                continue
            curve = face.sides[side]
            lo, hi = curve.domain
            ends = curve.evaluate(np.array([lo, 0.5 * (lo + hi), hi]))
            candidates.append((f, side, curve, ends))
    if len(candidates) < 2:
        return []
    scale = max(face.extent for face in faces)
    tol = SEAM_RTOL * scale
    from scipy.spatial import cKDTree

    # key: midpoint plus the two ends in a canonical order (so a reversed curve has the same key)
    keys = []
    for _, _, _, ends in candidates:
        first, last = ends[0], ends[2]
        pair = (first, last) if tuple(first) <= tuple(last) else (last, first)
        keys.append(np.concatenate((ends[1], pair[0], pair[1])))
    tree = cKDTree(np.array(keys))
    # curves within tol of each other have their three key points within tol each (convex hull)
    pairs = tree.query_pairs(r=4 * tol, output_type="ndarray")
    parent = list(range(len(candidates)))
    reverse_of = [False] * len(candidates)

    def find(i: int) -> tuple[int, bool]:
        flipped = False
        while parent[i] != i:
            flipped ^= reverse_of[i]
            i = parent[i]
        return i, flipped

    for i, j in pairs:
        fi, si, ci, _ = candidates[int(i)]
        fj, sj, cj, _ = candidates[int(j)]
        if fi == fj:
            continue
        relation = _curve_relation(ci, cj, tol)
        if relation is None:
            continue
        ri, fli = find(int(i))
        rj, flj = find(int(j))
        if ri == rj:
            continue
        parent[rj] = ri
        reverse_of[rj] = fli ^ flj ^ relation
    groups: dict[int, list[tuple[int, int, bool]]] = {}
    for k, (f, side, _, _) in enumerate(candidates):
        root, flipped = find(k)
        groups.setdefault(root, []).append((f, side, flipped))
    return [_SharedEdge(members) for members in groups.values() if len(members) > 1]


def _curve_relation(first: BSplineCurve, second: BSplineCurve, tol: float) -> bool | None:
    """``False`` if the curves are one with the same direction, ``True`` if reversed, ``None`` if not one."""
    if first.degree != second.degree or first.n_control != second.n_control:
        return None

    def normalized(curve: BSplineCurve) -> FloatArray:
        a, b = curve.domain
        return (curve.knots - a) / (b - a)

    ka, kb = normalized(first), normalized(second)
    wa = np.ones(first.n_control) if first.weights is None else first.weights
    wb = np.ones(second.n_control) if second.weights is None else second.weights
    for flipped in (False, True):
        k2 = (1.0 - kb[::-1]) if flipped else kb
        p2 = second.control_points[::-1] if flipped else second.control_points
        w2 = wb[::-1] if flipped else wb
        if np.max(np.abs(ka - k2)) > 1e-12:
            continue
        if np.max(np.linalg.norm(first.control_points - p2, axis=1)) > tol:
            continue
        ratio = wa / w2
        if np.max(np.abs(ratio / ratio[0] - 1.0)) > 1e-9:
            continue
        return flipped
    return None


def _to_reference(faces: list[_Face], edge: _SharedEdge, member: int, t: FloatArray) -> FloatArray:
    """Parameters of a member side mapped to the first member's parameter."""
    f0, s0, _ = edge.members[0]
    f, s, flipped = edge.members[member]
    a0, b0 = faces[f0].side_range(s0)
    a, b = faces[f].side_range(s)
    x = (t - a) / (b - a)
    if flipped:
        x = 1.0 - x
    return a0 + x * (b0 - a0)


def _from_reference(faces: list[_Face], edge: _SharedEdge, member: int, t: FloatArray) -> FloatArray:
    f0, s0, _ = edge.members[0]
    f, s, flipped = edge.members[member]
    a0, b0 = faces[f0].side_range(s0)
    a, b = faces[f].side_range(s)
    x = (t - a0) / (b0 - a0)
    if flipped:
        x = 1.0 - x
    values = a + x * (b - a)
    values[x <= 0.0] = a
    values[x >= 1.0] = b
    return values


def _synchronize(faces: list[_Face], edges: list[_SharedEdge]) -> None:
    """Give every side of a shared edge the union of the points all its sides have."""
    for edge in edges:
        f0, s0, _ = edge.members[0]
        a0, b0 = faces[f0].side_range(s0)
        union = np.concatenate(
            [_to_reference(faces, edge, k, faces[f].side_parameters(s)) for k, (f, s, _) in enumerate(edge.members)]
        )
        union = _lines(np.clip(union, a0, b0), np.array([a0, b0]), b0 - a0)
        for k, (f, s, _) in enumerate(edge.members):
            faces[f].injected[s] = _from_reference(faces, edge, k, union)


# -- measuring ---------------------------------------------------------------------


def _deviations(surface: BSplineSurface, corners: FloatArray, corner_uv: FloatArray) -> FloatArray:
    """Per triangle, the largest distance flat-vs-exact at the :data:`SAMPLES` (same parameters)."""
    out = np.empty(corners.shape[0])
    if corners.shape[0] == 0:
        return out
    measured = (
        surface.is_rational,
        np.ascontiguousarray(corners, dtype=np.float64),
        np.ascontiguousarray(corner_uv, dtype=np.float64),
        SAMPLES,
        out,
    )
    evaluator = surface.evaluator
    patches = evaluator.bezier_net
    if patches is not None:
        args: tuple[object, ...] = (*patches, *measured)
        serial, parallel_kernel = (
            _mesh_kernels.bezier_triangle_deviations,
            _mesh_kernels.bezier_triangle_deviations_parallel,
        )
    else:
        args = (*evaluator.bspline_net, *measured)
        serial, parallel_kernel = _mesh_kernels.triangle_deviations, _mesh_kernels.triangle_deviations_parallel
    parallel.run(out.size * SAMPLES.shape[0], serial, parallel_kernel, *args)
    return out


def _corner_angles(surface: BSplineSurface, corner_uv: FloatArray) -> FloatArray:
    """Per triangle, the largest angle between exact normals at its corners, taken just inside it."""
    if corner_uv.shape[0] == 0:
        return np.empty(0)
    centre = corner_uv.mean(axis=1, keepdims=True)
    inside = corner_uv + 1e-7 * (centre - corner_uv)
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    u = np.ascontiguousarray(np.clip(inside[..., 0].reshape(-1), a, b))
    v = np.ascontiguousarray(np.clip(inside[..., 1].reshape(-1), c, d))
    n = surface.evaluator.normals(u, v).reshape(-1, 3, 3)
    dots = np.stack(
        (
            np.einsum("ij,ij->i", n[:, 0], n[:, 1]),
            np.einsum("ij,ij->i", n[:, 1], n[:, 2]),
            np.einsum("ij,ij->i", n[:, 0], n[:, 2]),
        ),
        axis=1,
    )
    return np.arccos(np.clip(dots.min(axis=1), -1.0, 1.0))


class _MeasureCache:
    """Measurements of the previous round, reused for triangles that did not change.

    A triangle is the same when its corner positions and corner parameters
    are bitwise the same (then so is every sample); refining a few cells
    leaves most triangles so. The previous round is indexed (hashed and
    sorted) only when a next round asks for it.
    """

    _MIX = np.random.default_rng(0x5EED).integers(1, 2**62, 15, dtype=np.int64) | 1

    def __init__(self) -> None:
        self.data: FloatArray | None = None
        self.deviation = np.empty(0)
        self.angle = np.empty(0)

    @classmethod
    def _hash(cls, data: FloatArray) -> IntArray:
        with np.errstate(over="ignore"):
            return (data.view(np.int64) * cls._MIX).sum(axis=1)

    def measure(
        self, surface: BSplineSurface, corners: FloatArray, corner_uv: FloatArray, angular: bool
    ) -> tuple[FloatArray, FloatArray]:
        data = np.ascontiguousarray(np.concatenate((corners.reshape(-1, 9), corner_uv.reshape(-1, 6)), axis=1))
        deviation = np.empty(data.shape[0])
        angle = np.zeros(data.shape[0])
        known = np.zeros(data.shape[0], dtype=bool)
        if self.data is not None and self.data.shape[0]:
            old_hashes = self._hash(self.data)
            order = np.argsort(old_hashes, kind="stable")
            old_hashes = old_hashes[order]
            hashes = self._hash(data)
            at = order[np.clip(np.searchsorted(old_hashes, hashes), 0, old_hashes.size - 1)]
            known = np.all(self.data[at] == data, axis=1)
            deviation[known] = self.deviation[at[known]]
            angle[known] = self.angle[at[known]]
        new = ~known
        deviation[new] = _deviations(surface, corners[new], corner_uv[new])
        if angular:
            angle[new] = _corner_angles(surface, corner_uv[new])
        self.data, self.deviation, self.angle = data, deviation, angle
        return deviation, angle


# -- the driver ----------------------------------------------------------------------


def tessellate_surface(surface: BSplineSurface, tolerance: float, angular_tolerance: float | None = None) -> Mesh:
    """A watertight-where-closed triangle mesh within ``tolerance`` of ``surface``.

    Parameters
    ----------
    surface : BSplineSurface
        3D.
    tolerance : float
        Largest allowed distance between a triangle and the surface at the same
        parameters (see the module docstring), in model units.
    angular_tolerance : float, optional
        Largest allowed angle (radians) between the exact normals at a
        triangle's corners.

    Returns
    -------
    Mesh
        A closed surface (a torus, a full revolution of a profile that starts
        and ends on the axis) gives a closed mesh oriented outward.
    """
    return tessellate_surfaces([surface], tolerance, angular_tolerance)


def tessellate_surfaces(
    surfaces: Sequence[BSplineSurface], tolerance: float, angular_tolerance: float | None = None
) -> Mesh:
    """One mesh of several faces, watertight across the boundary curves they share.

    Faces whose boundary sides are the same curve (same control points and
    weights, knots equal up to an affine map, possibly reversed) are sampled
    identically along it and share the vertices there. Each face keeps its
    own orientation unless the faces' windings disagree across a shared edge,
    in which case faces are flipped to agree; a closed result is oriented
    outward (positive signed volume).
    """
    if isinstance(surfaces, BSplineSurface):
        surfaces = [surfaces]
    if isinstance(surfaces, (str, bytes)) or not isinstance(surfaces, Sequence) or len(surfaces) == 0:
        raise ControlPointsError("surfaces must be a non-empty list of surfaces", "surfaces")
    faces = [_Face(s, i) for i, s in enumerate(surfaces)]
    extent = max(face.extent for face in faces)
    tol = _check_tolerance(tolerance, extent)
    angular = _check_angular(angular_tolerance)
    for face in faces:
        _initial_cells(face, tol, angular)
    edges = _find_shared_edges(faces) if len(faces) > 1 else []
    caches = [_MeasureCache() for _ in faces]
    for _ in range(_MAX_ROUNDS):
        if edges:
            for face in faces:
                face.injected = [np.empty(0) for _ in range(4)]
            _synchronize(faces, edges)
        meshes = [_triangulate(face) for face in faces]
        assembled = _assemble(faces, meshes, edges)
        vertices, triangles, face_of, corner_uv, owner = assembled
        any_bad = False
        worst = 0.0
        worst_angle = 0.0
        for f, face in enumerate(faces):
            mine = face_of == f
            corners = vertices[triangles[mine]]
            deviation, angles = caches[f].measure(face.surface, corners, corner_uv[mine], angular > 0)
            bad = deviation > tol
            if angular > 0:
                bad |= angles > angular
                if angles.size:
                    worst_angle = max(worst_angle, float(angles.max()))
            if deviation.size:
                worst = max(worst, float(deviation.max()))
            if np.any(bad):
                any_bad = True
                _refine(face, np.unique(owner[mine][bad]), tol, angular)
        total = sum(face.cells.shape[0] for face in faces)
        if 2 * total > MAX_TESSELLATION_TRIANGLES:
            raise ParameterError(
                f"tolerance={tol!r} needs more than {MAX_TESSELLATION_TRIANGLES} triangles", "tolerance"
            )
        if not any_bad:
            break
    else:
        raise GeometryError(f"tolerance={tol!r} was not reached in {_MAX_ROUNDS} rounds", "tolerance")
    return _finish(faces, meshes, assembled, tol, worst, worst_angle if angular > 0 else float("nan"), angular)


def _assemble(
    faces: list[_Face], meshes: list[_FaceMesh], edges: list[_SharedEdge]
) -> tuple[FloatArray, IntArray, IntArray, FloatArray, IntArray]:
    """Merge the faces' vertices (shared edges welded by parameter) and evaluate them."""
    offsets = np.cumsum([0] + [m.vertex_keys.size for m in meshes])
    n_local = int(offsets[-1])
    if edges:
        rows: list[IntArray] = []
        cols: list[IntArray] = []
        for edge in edges:
            f0, s0, _ = edge.members[0]
            ref_params, ref_local = meshes[f0].side_vertices[s0]
            ref_ids = ref_local + offsets[f0]
            for k in range(1, len(edge.members)):
                f, s, _ = edge.members[k]
                params, local = meshes[f].side_vertices[s]
                mapped = _to_reference(faces, edge, k, params)
                # nearest reference vertex by parameter (the sets agree after synchronizing)
                i = np.clip(np.searchsorted(ref_params, mapped), 1, max(ref_params.size - 1, 1))
                if ref_params.size == 1:
                    nearest = np.zeros(mapped.size, dtype=np.int64)
                else:
                    nearest = np.where(np.abs(mapped - ref_params[i - 1]) <= np.abs(ref_params[i] - mapped), i - 1, i)
                a0, b0 = faces[f0].side_range(s0)
                close = np.abs(ref_params[nearest] - mapped) <= 1e-9 * (b0 - a0)
                rows.append(ref_ids[nearest[close]])
                cols.append(local[close] + offsets[f])
        import scipy.sparse.csgraph  # scipy loads where it is used: see geometry/__init__

        graph = scipy.sparse.coo_array(
            (np.ones(sum(r.size for r in rows)), (np.concatenate(rows), np.concatenate(cols))), shape=(n_local, n_local)
        )
        _, label = scipy.sparse.csgraph.connected_components(graph, directed=False)
        # the representative of each merged vertex: its first local vertex
        first = np.full(label.max() + 1, n_local, dtype=np.int64)
        np.minimum.at(first, label, np.arange(n_local))
        rank = np.empty(first.size, dtype=np.int64)
        rank[np.argsort(first)] = np.arange(first.size)
        global_of = rank[label]
        representative = np.sort(first)
    else:
        global_of = np.arange(n_local)
        representative = np.arange(n_local)
    face_of_local = np.repeat(np.arange(len(meshes)), np.diff(offsets))
    uv_local = np.concatenate([m.vertex_uv for m in meshes]) if meshes else np.empty((0, 2))
    vertices = np.empty((representative.size, 3))
    for f, face in enumerate(faces):
        pick = np.flatnonzero(face_of_local[representative] == f)
        if pick.size:
            uv = uv_local[representative[pick]]
            out = np.empty((pick.size, 3))
            face.surface.evaluator.points(np.ascontiguousarray(uv[:, 0]), np.ascontiguousarray(uv[:, 1]), out)
            vertices[pick] = out
    triangles = np.concatenate([global_of[m.triangles + offsets[f]] for f, m in enumerate(meshes)])
    face_of = np.concatenate([np.full(m.triangles.shape[0], f, dtype=np.int64) for f, m in enumerate(meshes)])
    corner_uv = np.concatenate([m.corner_uv for m in meshes])
    owner = np.concatenate([m.owner for m in meshes])
    # a weld can collapse a triangle whose corners were distinct on its face; a degenerate
    # surface (a patch of the net collapsed to a point or a curve) has triangles of no area
    alive = (
        (triangles[:, 0] != triangles[:, 1])
        & (triangles[:, 1] != triangles[:, 2])
        & (triangles[:, 0] != triangles[:, 2])
    )
    p = vertices[triangles]
    doubled = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    extent = max(face.extent for face in faces)
    alive &= doubled > 2.0 * (ZERO_AREA_RTOL * extent) ** 2
    return vertices, triangles[alive], face_of[alive], corner_uv[alive], owner[alive]


def _finish(
    faces: list[_Face],
    meshes: list[_FaceMesh],
    assembled: tuple[FloatArray, IntArray, IntArray, FloatArray, IntArray],
    tol: float,
    worst: float,
    worst_angle: float,
    angular: float,
) -> Mesh:
    vertices, triangles, face_of, corner_uv, _ = assembled
    # drop vertices no triangle uses (a face's boundary vertex merged away)
    used = np.zeros(vertices.shape[0], dtype=bool)
    used[triangles.reshape(-1)] = True
    renumber = np.cumsum(used) - 1
    vertices = vertices[used]
    triangles = renumber[triangles]
    flip = _orientation(triangles, face_of, len(faces))
    # vertex uv and normals: from the faces' own parameters of each vertex
    normals = np.zeros_like(vertices)
    uv = np.full((vertices.shape[0], 2), np.nan)
    first_face = np.full(vertices.shape[0], -1, dtype=np.int64)
    for f, face in enumerate(faces):
        mine = face_of == f
        if not np.any(mine):
            continue
        ids = triangles[mine].reshape(-1)
        cuv = corner_uv[mine].reshape(-1, 2)
        ids, position = np.unique(ids, return_index=True)
        params = cuv[position]
        # a pole or seam vertex: use the face's canonical parameters for it
        params = _canonical_uv(face, params)
        n = face.surface.evaluator.normals(np.ascontiguousarray(params[:, 0]), np.ascontiguousarray(params[:, 1]))
        normals[ids] += (-1.0 if flip[f] else 1.0) * n
        unset = first_face[ids] < 0
        uv[ids[unset]] = params[unset]
        first_face[ids[unset]] = f
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = normals / np.where(length == 0.0, 1.0, length)
    oriented = triangles.copy()
    flipped_tri = flip[face_of]
    oriented[flipped_tri] = oriented[flipped_tri][:, ::-1]
    cuv = corner_uv.copy()
    cuv[flipped_tri] = cuv[flipped_tri][:, ::-1]
    if _is_closed(oriented):
        p = vertices[oriented]
        volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0
        if volume < 0:
            oriented = oriented[:, ::-1].copy()
            cuv = cuv[:, ::-1].copy()
            normals = -normals
    return Mesh(
        _readonly(np.ascontiguousarray(vertices)),
        _readonly(np.ascontiguousarray(oriented, dtype=np.int64)),
        _readonly(np.ascontiguousarray(normals)),
        _readonly(np.ascontiguousarray(uv)),
        _readonly(np.ascontiguousarray(face_of, dtype=np.int64)),
        _readonly(np.ascontiguousarray(cuv)),
        float(worst),
        float(tol),
        float(worst_angle),
        None if angular <= 0 else float(angular),
    )


def _canonical_uv(face: _Face, params: FloatArray) -> FloatArray:
    """Seam vertices on the ``u = a`` / ``v = c`` side, pole vertices at their side's first corner."""
    out = params.copy()
    if face.closed_u:
        out[out[:, 0] == face.b, 0] = face.a
    if face.closed_v:
        out[out[:, 1] == face.d, 1] = face.c
    if face.poles[0]:
        out[out[:, 1] == face.c] = (face.a, face.c)
    if face.poles[2]:
        out[out[:, 1] == face.d] = (face.a, face.d)
    if face.poles[3]:
        out[out[:, 0] == face.a] = (face.a, face.c)
    if face.poles[1]:
        out[out[:, 0] == face.b] = (face.b, face.c)
    return out


def _edges_of(triangles: IntArray) -> IntArray:
    return np.concatenate((triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]))


def _is_closed(triangles: IntArray) -> bool:
    """Every edge used exactly twice, once in each direction."""
    if triangles.shape[0] == 0:
        return False
    directed = _edges_of(triangles)
    n = int(triangles.max()) + 1
    forward = np.sort(directed[:, 0] * n + directed[:, 1])
    if np.any(forward[1:] == forward[:-1]):
        return False
    backward = np.sort(directed[:, 1] * n + directed[:, 0])
    return bool(np.array_equal(forward, backward))


def _orientation(triangles: IntArray, face_of: IntArray, n_faces: int) -> NDArray[np.bool_]:
    """Which faces to flip so windings agree across shared edges (breadth first over faces)."""
    flip = np.zeros(n_faces, dtype=bool)
    if n_faces == 1 or triangles.shape[0] == 0:
        return flip
    directed = _edges_of(triangles)
    faces3 = np.tile(face_of, 3)
    n = int(triangles.max()) + 1
    lo = np.minimum(directed[:, 0], directed[:, 1])
    hi = np.maximum(directed[:, 0], directed[:, 1])
    key = lo * n + hi
    forward = directed[:, 0] < directed[:, 1]
    order = np.argsort(key, kind="stable")
    key, forward, faces3 = key[order], forward[order], faces3[order]
    same = np.flatnonzero((key[1:] == key[:-1]) & (faces3[1:] != faces3[:-1]))
    # (face i, face j, agree?): agree when the shared edge runs in opposite directions
    pairs = np.column_stack((faces3[same], faces3[same + 1], forward[same] != forward[same + 1]))
    if pairs.size == 0:
        return flip
    neighbours: dict[int, list[tuple[int, bool]]] = {}
    for i, j, agree in np.unique(pairs, axis=0):
        neighbours.setdefault(int(i), []).append((int(j), bool(agree)))
        neighbours.setdefault(int(j), []).append((int(i), bool(agree)))
    seen = np.zeros(n_faces, dtype=bool)
    for start in range(n_faces):
        if seen[start]:
            continue
        seen[start] = True
        queue = [start]
        while queue:
            f = queue.pop()
            for g, agree in neighbours.get(f, []):
                if not seen[g]:
                    seen[g] = True
                    flip[g] = flip[f] if agree else not flip[f]
                    queue.append(g)
    return flip
