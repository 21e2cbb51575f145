"""B-spline and NURBS surfaces: an immutable tensor-product value over the array algorithms.

The control net is ``(n_u + 1, n_v + 1, dim)``; rational surfaces are held
internally in homogeneous coordinates ``(w * P, w)``. Knot and degree
operations in one direction reuse :mod:`geometry.modify` by flattening the
other direction's rows to ``(n_dir + 1, n_other * W)`` ("a surface is a curve
whose control points are curves").
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _surface_kernels, modify
from .basis import basis_function_derivatives, basis_functions, check_order, check_parameters
from .curve import BSplineCurve, check_weight_coordinate
from .errors import ControlPointsError, FormatError, KnotVectorError, ParameterError, WeightsError
from .evaluation import SurfaceEvaluator
from .knots import check_degree, check_knots, check_times, exact_multiplicity, is_clamped, snap_knot_runs
from .tolerances import (
    MAX_COORDINATE,
    MAX_DEGREE,
    MAX_WEIGHT,
    MIN_WEIGHT,
    POINT_RTOL,
    QUADRATURE_RTOL,
    REMOVE_KNOT_TOLERANCE,
)

if TYPE_CHECKING:
    from .tessellate import Mesh

FloatArray = NDArray[np.float64]
Direction = Literal["u", "v"]


def _readonly(array: FloatArray) -> FloatArray:
    array.setflags(write=False)
    return array


def check_surface_points(points: ArrayLike, field: str = "control_points") -> FloatArray:
    """A control net as a C-contiguous ``(n_u + 1, n_v + 1, dim)`` float64 array of finite values."""
    try:
        array = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ControlPointsError(
            f"{field} must be a grid (n_u x n_v) of points of one dimension ({exc})", field
        ) from None
    if array.ndim != 3 or array.shape[2] < 1 or array.shape[0] < 1 or array.shape[1] < 1:
        raise ControlPointsError(f"{field} must be a grid of points (n_u, n_v, dim), got shape {array.shape}", field)
    finite = np.isfinite(array)
    if not finite.all():
        i, j, d = (int(x) for x in np.argwhere(~finite)[0])
        where = f"{field}[{i}][{j}][{d}]"
        raise ControlPointsError(f"{where} must be finite, got {array[i, j, d]}", where)
    huge = np.abs(array) > MAX_COORDINATE
    if huge.any():
        i, j, d = (int(x) for x in np.argwhere(huge)[0])
        where = f"{field}[{i}][{j}][{d}]"
        raise ControlPointsError(
            f"{where}={float(array[i, j, d])!r} is beyond the largest coordinate {MAX_COORDINATE:g}", where
        )
    return np.ascontiguousarray(array)


def _check_spans_an_area(points: FloatArray, field: str = "control_points") -> None:
    """Refuse a net (of 2 or more dimensions) whose points are all on one line or at one point.

    Every point of the surface is an affine combination of the control
    points, so such a surface has no area: no normal anywhere, no triangle
    to mesh, no face OpenCascade would call valid. (A pole, one collapsed
    row, is fine: the rest of the net spans a plane.)
    """
    if points.shape[2] < 2:
        return
    flat = points.reshape(-1, points.shape[2])
    centered = flat - flat.mean(axis=0)
    singular = np.linalg.svd(centered, compute_uv=False)
    if singular[0] == 0.0 or singular[1] <= POINT_RTOL * singular[0]:
        shape = "one point" if singular[0] == 0.0 else "one line"
        raise ControlPointsError(f"{field}: all control points lie on {shape}; the surface has no area", field)


def check_surface_weights(
    weights: ArrayLike | None, shape: tuple[int, int], field: str = "weights"
) -> FloatArray | None:
    """``None`` or a ``shape`` grid of finite positive weights."""
    if weights is None:
        return None
    try:
        array = np.array(weights, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise WeightsError(f"{field} must be a grid of numbers ({exc})", field) from None
    if array.shape != shape:
        raise WeightsError(
            f"{field} must have one value per control point, shape {shape}, got shape {array.shape}", field
        )
    bad = np.argwhere(~(np.isfinite(array) & (array > 0)))
    if bad.size:
        i, j = (int(x) for x in bad[0])
        where = f"{field}[{i}][{j}]"
        raise WeightsError(f"{where} must be finite and positive, got {array[i, j]}", where)
    bad = np.argwhere((array < MIN_WEIGHT) | (array > MAX_WEIGHT))
    if bad.size:
        i, j = (int(x) for x in bad[0])
        where = f"{field}[{i}][{j}]"
        raise WeightsError(f"{where}={float(array[i, j])!r} is outside [{MIN_WEIGHT:g}, {MAX_WEIGHT:g}]", where)
    return array


def _check_direction(direction: object) -> Direction:
    if direction not in ("u", "v"):
        raise ParameterError(f"direction must be 'u' or 'v', got {direction!r}", "direction")
    return "u" if direction == "u" else "v"


class BSplineSurface:
    """A tensor-product B-spline or NURBS surface.

    Parameters
    ----------
    degree_u, degree_v : int
        Between 1 and ``MAX_DEGREE``.
    knots_u : (n_u + degree_u + 2,) float
    knots_v : (n_v + degree_v + 2,) float
        Full knot vectors with repeats, non-decreasing.
    control_points : (n_u + 1, n_v + 1, dim) float
        ``control_points[i][j]`` multiplies ``N_i(u) N_j(v)``.
    weights : (n_u + 1, n_v + 1) float, optional
        Positive weights; ``None`` for a non-rational surface.

    The surface is defined on ``domain_u x domain_v``. Arrays are read-only
    and every operation returns a new surface.
    """

    __slots__ = (
        "degree_u",
        "degree_v",
        "knots_u",
        "knots_v",
        "control_points",
        "weights",
        "evaluator",
    )

    degree_u: int
    degree_v: int
    knots_u: FloatArray
    knots_v: FloatArray
    control_points: FloatArray
    weights: FloatArray | None
    #: How the kernels evaluate this surface (see :mod:`geometry.evaluation`).
    evaluator: SurfaceEvaluator

    def __init__(
        self,
        degree_u: int,
        degree_v: int,
        knots_u: ArrayLike,
        knots_v: ArrayLike,
        control_points: ArrayLike,
        weights: ArrayLike | None = None,
    ) -> None:
        pu = check_degree(degree_u, "degree_u")
        pv = check_degree(degree_v, "degree_v")
        points = check_surface_points(control_points)
        for name, count, degree in (("u", points.shape[0], pu), ("v", points.shape[1], pv)):
            if count < degree + 1:
                raise ControlPointsError(
                    f"control_points: degree_{name} = {degree} needs at least {degree + 1} control points "
                    f"in the {name} direction, got {count}",
                    "control_points",
                )
        ku = check_knots(knots_u, pu, points.shape[0], "knots_u")
        kv = check_knots(knots_v, pv, points.shape[1], "knots_v")
        w = check_surface_weights(weights, (points.shape[0], points.shape[1]))
        _check_spans_an_area(points)
        self._set(pu, pv, snap_knot_runs(ku), snap_knot_runs(kv), points, w)

    @classmethod
    def from_homogeneous(
        cls, degree_u: int, degree_v: int, knots_u: ArrayLike, knots_v: ArrayLike, points_w: ArrayLike
    ) -> BSplineSurface:
        """A NURBS surface from a homogeneous (weighted) net ``(w * P, w)``, checked as by the constructor.

        ``points_w`` is ``(n_u + 1, n_v + 1, dim + 1)`` with the weights last (geomdl's
        ``ctrlptsw``, splipy, verb). The result is rational and :attr:`homogeneous_points`
        gives the net back.
        """
        array = check_surface_points(points_w, "points_w")
        if array.shape[2] < 2:
            raise ControlPointsError(
                f"points_w must be (n_u, n_v, dim + 1) with the weights last, got shape {array.shape}", "points_w"
            )
        weights = check_weight_coordinate(array)
        return cls(degree_u, degree_v, knots_u, knots_v, array[..., :-1] / weights[..., None], weights)

    @classmethod
    def construct_fast(
        cls,
        degree_u: int,
        degree_v: int,
        knots_u: ArrayLike,
        knots_v: ArrayLike,
        control_points: ArrayLike,
        weights: ArrayLike | None = None,
    ) -> BSplineSurface:
        """A surface from arrays, without checking them (as scipy's ``BSpline.construct_fast``).

        Trusts its input: for internal code that already holds valid data
        (knot vectors that pass :func:`geometry.knots.check_knots` with their
        runs snapped, a finite net that spans an area, positive weights), such
        as the result of a kernel algorithm. Anything else must go through the
        constructor. The arrays are copied into C order and made read-only.
        """
        surface = cls.__new__(cls)
        surface._set(
            int(degree_u),
            int(degree_v),
            np.array(knots_u, dtype=np.float64, order="C"),
            np.array(knots_v, dtype=np.float64, order="C"),
            np.array(control_points, dtype=np.float64, order="C"),
            None if weights is None else np.array(weights, dtype=np.float64, order="C"),
        )
        return surface

    @classmethod
    def construct_fast_homogeneous(
        cls,
        degree_u: int,
        degree_v: int,
        knots_u: ArrayLike,
        knots_v: ArrayLike,
        homogeneous_points: FloatArray,
        rational: bool,
    ) -> BSplineSurface:
        """A surface from a homogeneous net ``(w * P, w)``, without checking it.

        ``homogeneous_points`` is ``(n_u + 1, n_v + 1, dim + 1)`` when ``rational``
        (the last coordinate holds the weights) and ``(n_u + 1, n_v + 1, dim)``
        otherwise. Trusts its input, as :meth:`construct_fast`.
        """
        if rational:
            w = homogeneous_points[..., -1]
            return cls.construct_fast(
                degree_u, degree_v, knots_u, knots_v, homogeneous_points[..., :-1] / w[..., None], w
            )
        return cls.construct_fast(degree_u, degree_v, knots_u, knots_v, homogeneous_points, None)

    def _set(
        self,
        pu: int,
        pv: int,
        knots_u: FloatArray,
        knots_v: FloatArray,
        points: FloatArray,
        weights: FloatArray | None,
    ) -> None:
        self.degree_u = pu
        self.degree_v = pv
        self.knots_u = _readonly(knots_u)
        self.knots_v = _readonly(knots_v)
        self.control_points = _readonly(points)
        self.weights = None if weights is None else _readonly(weights)
        self.evaluator = SurfaceEvaluator(pu, pv, self.knots_u, self.knots_v, self.control_points, self.weights)

    # -- properties --------------------------------------------------------
    @property
    def dim(self) -> int:
        """Dimension of the control points."""
        return int(self.control_points.shape[2])

    @property
    def n_control_u(self) -> int:
        return int(self.control_points.shape[0])

    @property
    def n_control_v(self) -> int:
        return int(self.control_points.shape[1])

    @property
    def domain_u(self) -> tuple[float, float]:
        """``(knots_u[degree_u], knots_u[n_u + 1])``."""
        return float(self.knots_u[self.degree_u]), float(self.knots_u[self.n_control_u])

    @property
    def domain_v(self) -> tuple[float, float]:
        """``(knots_v[degree_v], knots_v[n_v + 1])``."""
        return float(self.knots_v[self.degree_v]), float(self.knots_v[self.n_control_v])

    @property
    def is_rational(self) -> bool:
        return self.weights is not None

    @property
    def homogeneous_points(self) -> FloatArray:
        """The net in homogeneous coordinates ``(w * P, w)``, ``(n_u + 1, n_v + 1, dim + 1)`` float64.

        Weights are 1 for a non-rational surface. A new array on each access.
        """
        if self.weights is None:
            ones = np.ones(self.control_points.shape[:2] + (1,))
            return np.concatenate((self.control_points, ones), axis=2)
        return np.array(self.evaluator.net)

    def __repr__(self) -> str:
        kind = "NURBS" if self.is_rational else "B-spline"
        return (
            f"<BSplineSurface {kind} degrees=({self.degree_u}, {self.degree_v}) "
            f"n_control=({self.n_control_u}, {self.n_control_v}) dim={self.dim} "
            f"domain={self.domain_u}x{self.domain_v}>"
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BSplineSurface):
            return NotImplemented
        same_weights = (self.weights is None and other.weights is None) or (
            self.weights is not None and other.weights is not None and np.array_equal(self.weights, other.weights)
        )
        return (
            self.degree_u == other.degree_u
            and self.degree_v == other.degree_v
            and np.array_equal(self.knots_u, other.knots_u)
            and np.array_equal(self.knots_v, other.knots_v)
            and self.control_points.shape == other.control_points.shape
            and np.array_equal(self.control_points, other.control_points)
            and same_weights
        )

    __hash__ = None  # type: ignore[assignment]

    # -- evaluation --------------------------------------------------------
    def _parameters(self, u: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray, tuple[int, ...]]:
        pu = check_parameters(u, self.domain_u, "u")
        pv = check_parameters(v, self.domain_v, "v")
        try:
            bu, bv = np.broadcast_arrays(pu, pv)
        except ValueError:
            raise ParameterError(
                f"u and v must have broadcastable shapes, got {pu.shape} and {pv.shape}", "v"
            ) from None
        shape = bu.shape
        return np.ascontiguousarray(bu.reshape(-1)), np.ascontiguousarray(bv.reshape(-1)), shape

    def evaluate(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """Points of the surface at scattered parameters (The NURBS Book A3.5, A4.3).

        Parameters
        ----------
        u, v : float or arrays broadcastable to a shape S
            Inside ``domain_u`` and ``domain_v`` (rounding outside is clamped).

        Returns
        -------
        S + (dim,) float64
        """
        fu, fv, shape = self._parameters(u, v)
        out = np.empty((fu.size, self.dim))
        self.evaluator.points(fu, fv, out)
        return out.reshape(shape + (self.dim,))

    __call__ = evaluate

    def evaluate_grid(self, us: ArrayLike, vs: ArrayLike) -> FloatArray:
        """Points on the tensor grid ``us x vs``, sharing the basis work across rows and columns.

        Parameters
        ----------
        us : (m_u,) float
        vs : (m_v,) float

        Returns
        -------
        (m_u, m_v, dim) float64
            ``out[i, j] = S(us[i], vs[j])``.
        """
        gu = check_parameters(us, self.domain_u, "us")
        gv = check_parameters(vs, self.domain_v, "vs")
        if gu.ndim != 1 or gv.ndim != 1:
            raise ParameterError(
                f"us and vs must be flat lists of parameters, got shapes {gu.shape} and {gv.shape}",
                "us" if gu.ndim != 1 else "vs",
            )
        return self.evaluator.grid(np.ascontiguousarray(gu), np.ascontiguousarray(gv))

    def derivatives(self, u: ArrayLike, v: ArrayLike, order: int = 1) -> FloatArray:
        """Partial derivatives up to total ``order``, exact for NURBS (The NURBS Book A3.6, A4.4).

        Returns
        -------
        (order + 1, order + 1) + S + (dim,) float64
            ``out[k, l]`` is d^(k+l) S / du^k dv^l for ``k + l <= order`` and
            zero elsewhere; ``out[0, 0]`` is the point. At a knot the
            derivatives are those of the span to the right (to the left at the
            domain's end).
        """
        order = check_order(order)
        fu, fv, shape = self._parameters(u, v)
        ders = self.evaluator.derivatives(fu, fv, order)
        return ders.reshape((order + 1, order + 1) + shape + (self.dim,))

    def normal(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """Unit normals ``S_u x S_v / |S_u x S_v|`` of a 3D surface.

        Where ``S_u x S_v`` vanishes (a pole, where a whole boundary row of the
        net is one point, as when a revolved profile touches the axis) the limit
        normal is returned: with ``S_u = 0`` at ``v = v0`` the normal nearby is
        ``(v - v0) S_uv x S_v + O((v - v0)^2)``, so the direction of
        ``S_uv x S_v`` is taken, signed for the side of ``v0`` the domain lies
        on (and likewise with u and v exchanged). If that vanishes too the
        normal is taken a small step into the domain. Never NaN.

        Returns
        -------
        S + (3,) float64
        """
        if self.dim != 3:
            raise ControlPointsError(f"normals need a 3D surface, this one has dimension {self.dim}", "control_points")
        fu, fv, shape = self._parameters(u, v)
        return self.evaluator.normals(fu, fv).reshape(shape + (3,))

    # -- direction helpers -------------------------------------------------
    def _rows(self, direction: Direction) -> tuple[FloatArray, int, FloatArray, tuple[int, int]]:
        """Knots, degree and the net flattened to ``(n_dir + 1, n_other * W)`` for one direction."""
        net = self.evaluator.net
        cpts = net if direction == "u" else net.transpose(1, 0, 2)
        shape = (cpts.shape[1], cpts.shape[2])
        flat = np.ascontiguousarray(cpts).reshape(cpts.shape[0], -1)
        if direction == "u":
            return self.knots_u, self.degree_u, flat, shape
        return self.knots_v, self.degree_v, flat, shape

    def _with_rows(
        self, direction: Direction, knots: FloatArray, degree: int, flat: FloatArray, shape: tuple[int, int]
    ) -> BSplineSurface:
        cpts = flat.reshape(flat.shape[0], shape[0], shape[1])
        if direction == "u":
            return self.construct_fast_homogeneous(degree, self.degree_v, knots, self.knots_v, cpts, self.is_rational)
        return self.construct_fast_homogeneous(
            self.degree_u, degree, self.knots_u, knots, cpts.transpose(1, 0, 2), self.is_rational
        )

    def _inner_knot(self, direction: Direction, t: object, field: str = "t") -> float:
        knots, degree, _, _ = self._rows(direction)
        try:
            value = float(t)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ParameterError(f"{field} must be a number, got {t!r}", field) from None
        if not np.isfinite(value):
            raise ParameterError(f"{field} must be finite, got {value}", field)
        value = modify.snap_to_knot(knots, value)
        n = knots.size - degree - 2
        modify.check_inside(knots, degree, n, value, field)
        return value

    # -- knot and degree operations ---------------------------------------
    def insert_knot(self, direction: Direction, t: float, times: int = 1) -> BSplineSurface:
        """The same surface with ``t`` inserted ``times`` times in ``direction`` (Boehm, A5.3).

        ``t`` lies strictly inside that direction's domain; the new
        multiplicity may not exceed the degree.
        """
        direction = _check_direction(direction)
        times = check_times(times)
        t = self._inner_knot(direction, t)
        knots, degree, flat, shape = self._rows(direction)
        current = exact_multiplicity(knots, t)
        if current + times > degree:
            raise KnotVectorError(
                f"times: inserting {direction}={t!r} {times} times would make its multiplicity "
                f"{current + times}, above degree_{direction} = {degree} (it is {current} now)",
                "times",
            )
        new_knots, new_flat = modify.insert_knot(knots, degree, flat, t, times)
        return self._with_rows(direction, new_knots, degree, new_flat, shape)

    def refine(self, direction: Direction, knots: ArrayLike) -> BSplineSurface:
        """The same surface with all of ``knots`` inserted in ``direction`` (knot refinement, A5.5)."""
        direction = _check_direction(direction)
        try:
            values = np.sort(np.array(knots, dtype=np.float64).reshape(-1))
        except (TypeError, ValueError) as exc:
            raise KnotVectorError(f"knots must be a list of numbers ({exc})", "knots") from None
        if values.size == 0:
            return self
        snapped = np.array([self._inner_knot(direction, float(x), "knots") for x in values])
        old, degree, flat, shape = self._rows(direction)
        merged = np.sort(np.concatenate((old, snapped)))
        check_knots(merged, degree, flat.shape[0] + snapped.size, "knots")
        new_knots, new_flat = modify.refine_knots(old, degree, flat, snapped)
        return self._with_rows(direction, new_knots, degree, new_flat, shape)

    def split(self, direction: Direction, t: float) -> tuple[BSplineSurface, BSplineSurface]:
        """Two surfaces, on ``[start, t]`` and ``[t, end]`` of ``direction``, that together are this one.

        ``t`` lies strictly inside that direction's domain; each piece is clamped at ``t``
        (OpenCascade's ``Geom_BSplineSurface::Segment`` on either side).
        """
        direction = _check_direction(direction)
        t = self._inner_knot(direction, t)
        knots, degree, flat, shape = self._rows(direction)
        (left_knots, left), (right_knots, right) = modify.split(knots, degree, flat, t)
        return (
            self._with_rows(direction, left_knots, degree, left, shape),
            self._with_rows(direction, right_knots, degree, right, shape),
        )

    def remove_knot(
        self, direction: Direction, t: float, times: int = 1, tolerance: float = REMOVE_KNOT_TOLERANCE
    ) -> BSplineSurface:
        """The surface with the interior knot ``t`` of ``direction`` removed ``times`` times (A5.8 on the rows).

        Every row of the net across ``direction`` is one curve with the same knots: a removal is
        done when it keeps each of them within ``tolerance`` (model units) of the original, so
        the surface moves by at most ``tolerance``. Raises :class:`KnotRemovalError` unless all
        ``times`` removals pass. For NURBS the test runs on homogeneous points with the bound of
        The NURBS Book eq. 5.30, as for curves.
        """
        direction = _check_direction(direction)
        times = check_times(times)
        t = self._inner_knot(direction, t)
        knots, degree, flat, shape = self._rows(direction)
        new_knots, new_flat = modify.remove_knot_within(
            knots,
            degree,
            flat,
            t,
            times,
            tolerance,
            shape[1],
            self.weights,
            self.control_points,
            direction,
            f"the surface in {direction}",
        )
        return self._with_rows(direction, new_knots, degree, new_flat, shape)

    def elevate_degree(self, direction: Direction, times: int = 1) -> BSplineSurface:
        """The same surface with ``direction``'s degree raised by ``times`` (A5.10 via A5.9 on rows).

        An unclamped direction is clamped first (the shape on the domain is kept).
        """
        direction = _check_direction(direction)
        times = check_times(times)
        knots, degree, flat, shape = self._rows(direction)
        if degree + times > MAX_DEGREE:
            raise KnotVectorError(
                f"times: degree_{direction} = {degree} + {times} exceeds the maximum degree {MAX_DEGREE}", "times"
            )
        if not is_clamped(knots, degree):
            knots, flat = modify.clamp(knots, degree, flat)
        new_knots, new_flat = modify.elevate_degree(knots, degree, flat, times)
        return self._with_rows(direction, new_knots, degree + times, new_flat, shape)

    def clamp(self, direction: Direction | None = None) -> BSplineSurface:
        """The same surface with ``degree + 1`` equal end knots in ``direction`` (both when None)."""
        surface = self
        for d in ("u", "v") if direction is None else (_check_direction(direction),):
            knots, degree, flat, shape = surface._rows(d)  # type: ignore[arg-type]
            if not is_clamped(knots, degree):
                new_knots, new_flat = modify.clamp(knots, degree, flat)
                surface = surface._with_rows(d, new_knots, degree, new_flat, shape)  # type: ignore[arg-type]
        return surface

    def reverse(self, direction: Direction) -> BSplineSurface:
        """The same surface with ``direction`` traversed backwards on the same domain.

        ``reverse("u").evaluate(a + b - u, v) == evaluate(u, v)``; the normal flips.
        """
        direction = _check_direction(direction)
        knots, degree, flat, shape = self._rows(direction)
        new_knots, new_flat = modify.reverse(knots, degree, flat)
        return self._with_rows(direction, new_knots, degree, new_flat, shape)

    def transpose(self) -> BSplineSurface:
        """The same surface with u and v exchanged: ``transpose().evaluate(v, u) == evaluate(u, v)``."""
        return self.construct_fast(
            self.degree_v,
            self.degree_u,
            self.knots_v,
            self.knots_u,
            self.control_points.transpose(1, 0, 2),
            None if self.weights is None else self.weights.T,
        )

    def isocurve(self, direction: Direction, t: float) -> BSplineCurve:
        """The curve on the surface where ``direction`` is held at ``t`` (exact).

        ``isocurve("u", t)`` is ``v -> S(t, v)`` (OpenCascade's UIso) with the
        v knots; ``isocurve("v", t)`` is ``u -> S(u, t)`` with the u knots.
        """
        direction = _check_direction(direction)
        knots, degree, _, _ = self._rows(direction)
        n = knots.size - degree - 2
        value = float(check_parameters(t, (float(knots[degree]), float(knots[n + 1])), "t"))
        other_knots, other_degree = (self.knots_v, self.degree_v) if direction == "u" else (self.knots_u, self.degree_u)
        span, values = basis_functions(knots, degree, value)
        ones = np.flatnonzero(values == 1.0)
        if ones.size == 1 and np.count_nonzero(values) == 1:
            # the isocurve is a row of the net (a clamped end, a knot of full multiplicity): exact
            row = int(span) - degree + int(ones[0])
            points = self.control_points[row] if direction == "u" else self.control_points[:, row]
            weights = (
                None if self.weights is None else (self.weights[row] if direction == "u" else self.weights[:, row])
            )
            return BSplineCurve.construct_fast(other_degree, other_knots, points, weights)
        net = self.evaluator.net
        cpts = net if direction == "u" else np.ascontiguousarray(net.transpose(1, 0, 2))
        out = np.empty((cpts.shape[1], cpts.shape[2]))
        _surface_kernels.contract_direction(knots, degree, cpts, value, out)
        return BSplineCurve.construct_fast_homogeneous(other_degree, other_knots, out, self.is_rational)

    def transform(self, matrix: ArrayLike, translation: ArrayLike | None = None) -> BSplineSurface:
        """The surface under the affine map ``x -> matrix @ x + translation`` (exact: maps the net)."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (self.dim, self.dim) or not np.all(np.isfinite(m)):
            raise ControlPointsError(f"matrix must be a finite {self.dim}x{self.dim} array", "matrix")
        shift = np.zeros(self.dim) if translation is None else np.asarray(translation, dtype=np.float64)
        if shift.shape != (self.dim,) or not np.all(np.isfinite(shift)):
            raise ControlPointsError(f"translation must be {self.dim} finite numbers", "translation")
        return self.construct_fast(
            self.degree_u, self.degree_v, self.knots_u, self.knots_v, self.control_points @ m.T + shift, self.weights
        )

    # -- integrals -----------------------------------------------------------
    def _quadrature_nodes(self, nodes: int) -> tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
        """Gauss-Legendre nodes and weights on every knot span, per direction: ``((tu, wu), (tv, wv))``."""
        x, w = np.polynomial.legendre.leggauss(nodes)

        def direction(knots: FloatArray, domain: tuple[float, float]) -> tuple[FloatArray, FloatArray]:
            a, b = domain
            breaks = np.unique(np.concatenate(([a], knots[(knots > a) & (knots < b)], [b])))
            lo, hi = breaks[:-1, None], breaks[1:, None]
            t = (0.5 * (hi - lo) * x + 0.5 * (hi + lo)).reshape(-1)
            weights = (0.5 * (hi - lo) * w).reshape(-1)
            return np.ascontiguousarray(np.clip(t, a, b)), weights

        return direction(self.knots_u, self.domain_u), direction(self.knots_v, self.domain_v)

    def _first_derivative_rows(self, tu: FloatArray, tv: FloatArray) -> Iterator[tuple[slice, FloatArray]]:
        """``S``, ``S_u``, ``S_v`` on the grid ``tu x tv``, a block of ``tu`` rows at a time.

        Yields ``(rows, ders)`` with ``ders`` of shape ``(3, len(rows), len(tv), dim)``. The grid
        shares the basis work: each direction's basis functions and first derivatives are computed
        once (A2.3) and the net is contracted one direction after the other, instead of evaluating
        every point on its own. For NURBS the quotient rule (A4.4) is applied to the homogeneous
        derivatives.
        """
        pu, pv = self.degree_u, self.degree_v
        spans_u, ders_u = basis_function_derivatives(self.knots_u, pu, tu, 1)
        spans_v, ders_v = basis_function_derivatives(self.knots_v, pv, tv, 1)
        net = self.evaluator.net
        n_v = net.shape[1]
        width = net.shape[2]
        columns = (spans_v[:, None] - pv + np.arange(pv + 1)).reshape(-1)
        rows_v = np.repeat(np.arange(tv.size), pv + 1)
        import scipy.sparse  # scipy loads where it is used: see geometry/__init__

        basis_v = [
            scipy.sparse.csr_array((ders_v[:, k, :].reshape(-1), (rows_v, columns)), shape=(tv.size, n_v))
            for k in (0, 1)
        ]
        flat = net.reshape(net.shape[0], n_v * width)
        # Rows per block: keep the (rows, len(tv), width) arrays to a few million numbers.
        block = max(1, min(tu.size, 4_000_000 // max(1, tv.size * width * (pu + 1))))
        offsets = np.arange(pu + 1)
        for start in range(0, tu.size, block):
            rows = slice(start, min(start + block, tu.size))
            index = spans_u[rows, None] - pu + offsets
            gathered = flat[index]  # (b, pu + 1, n_v * width)
            along_u = [np.einsum("br,brc->bc", ders_u[rows, k, :], gathered) for k in (0, 1)]
            count = index.shape[0]
            out = np.empty((3, count, tv.size, width))
            for slot, (k, l) in enumerate(((0, 0), (1, 0), (0, 1))):
                t = along_u[k].reshape(count, n_v, width).transpose(1, 0, 2).reshape(n_v, count * width)
                out[slot] = (basis_v[l] @ t).reshape(tv.size, count, width).transpose(1, 0, 2)
            if self.is_rational:
                w = out[..., -1:]
                point = out[0, ..., :-1] / w[0]
                du = (out[1, ..., :-1] - w[1] * point) / w[0]
                dv = (out[2, ..., :-1] - w[2] * point) / w[0]
                yield rows, np.stack((point, du, dv))
            else:
                yield rows, out

    def _integrals(self, nodes: int) -> FloatArray:
        """Area, 3 x signed volume, the area moments and the volume moments, by one quadrature.

        ``[A, V3, Mx, My, Mz, Qx, Qy, Qz]`` with ``A = int |N|``, ``V3 = int S . N``,
        ``M = int S |N|`` and ``Q_i = int S_i^2 N_i`` where ``N = S_u x S_v`` and the integrals
        run over the parameter domain.
        """
        (tu, wu), (tv, wv) = self._quadrature_nodes(nodes)
        total = np.zeros(8)
        for rows, ders in self._first_derivative_rows(tu, tv):
            point, du, dv = ders
            normal = np.cross(du, dv)
            length = np.linalg.norm(normal, axis=-1)
            weight = wu[rows, None] * wv[None, :]
            total[0] += np.sum(weight * length)
            total[1] += np.sum(weight * np.einsum("abi,abi->ab", point, normal))
            total[2:5] += np.einsum("ab,abi->i", weight * length, point)
            total[5:8] += np.einsum("ab,abi->i", weight, point * point * normal)
        return total

    def _converged_integrals(self, nodes: int | None) -> FloatArray:
        """:meth:`_integrals` with ``nodes`` per span, or from 16 nodes up by half until two agree.

        Agreement is to ``QUADRATURE_RTOL``, with at most 256 nodes. The integrand is analytic on each
        span pair (a square root or a rational function is integrated exactly by no fixed count, but
        converges fast).
        """
        if self.dim != 3:
            raise ControlPointsError("integrals need a 3D surface", "control_points")
        if nodes is not None:
            if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or not 1 <= nodes <= 1024:
                raise ParameterError(f"nodes must be an integer in [1, 1024], got {nodes!r}", "nodes")
            return self._integrals(int(nodes))
        count = 16
        previous = self._integrals(count)
        while count < 256:
            # Growing by half (not doubling) confirms a converged result at a third of the cost.
            count = min(256, count + count // 2)
            current = self._integrals(count)
            # each quantity against its own size; the moments also against the area times the net's extent
            scale = np.abs(current)
            scale[2:] = np.maximum(scale[2:], abs(current[0]) * float(np.max(np.abs(self.control_points))))
            if np.all(np.abs(current - previous) <= QUADRATURE_RTOL * np.maximum(scale, 1e-300)):
                return current
            previous = current
        return previous

    def area(self, nodes: int | None = None) -> float:
        """Surface area ``integral |S_u x S_v| du dv`` by Gauss-Legendre quadrature on every knot span.

        ``nodes`` per span and direction, or by default from 16 up (by half each time) until two
        results agree to ``QUADRATURE_RTOL``.
        """
        return float(self._converged_integrals(nodes)[0])

    def signed_volume(self, nodes: int | None = None) -> float:
        """``(1/3) * integral of S . (S_u x S_v) du dv`` (the divergence theorem).

        For a closed surface whose normals ``S_u x S_v`` point outward this is the enclosed
        volume; quadrature as in :meth:`area`.
        """
        return float(self._converged_integrals(nodes)[1] / 3.0)

    def mass_properties(self, nodes: int | None = None) -> dict[str, Any]:
        """Area, signed volume and their first moments in one quadrature (as in :meth:`area`).

        Returns ``{"area", "signed_volume", "area_moment" (3,), "volume_moment" (3,)}`` where
        ``area_moment = int S |N|`` (divide by the area for the area centroid) and
        ``volume_moment_i = (1/2) int S_i^2 N_i`` (the divergence theorem applied to
        ``x_i e_i``; summed over the faces of a closed, outward oriented surface and divided
        by the volume it is the volume centroid).
        """
        values = self._converged_integrals(nodes)
        return {
            "area": float(values[0]),
            "signed_volume": float(values[1] / 3.0),
            "area_moment": values[2:5].copy(),
            "volume_moment": values[5:8] / 2.0,
        }

    # -- tessellation ------------------------------------------------------
    def tessellate(self, tolerance: float, angular_tolerance: float | None = None) -> Mesh:
        """A triangle mesh within ``tolerance`` of the surface (see :func:`geometry.tessellate.tessellate_surface`)."""
        from .tessellate import tessellate_surface

        return tessellate_surface(self, tolerance, angular_tolerance)

    # -- wire format -------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The wire format: ``{"type": "bspline_surface", "degree_u", "degree_v", "knots_u", "knots_v",
        "control_points", "weights"}``."""
        return {
            "type": "bspline_surface",
            "degree_u": self.degree_u,
            "degree_v": self.degree_v,
            "knots_u": self.knots_u.tolist(),
            "knots_v": self.knots_v.tolist(),
            "control_points": self.control_points.tolist(),
            "weights": None if self.weights is None else self.weights.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Any) -> BSplineSurface:
        """Read the wire format of :meth:`to_dict`, naming the field that is wrong."""
        if not isinstance(data, dict):
            raise FormatError(f"a surface must be an object, got {type(data).__name__}", None)
        kind = data.get("type", "bspline_surface")
        if kind != "bspline_surface":
            raise FormatError(f"type must be 'bspline_surface', got {kind!r}", "type")
        required = ("degree_u", "degree_v", "knots_u", "knots_v", "control_points")
        missing = [k for k in required if k not in data]
        if missing:
            raise FormatError(f"{missing[0]} is required", missing[0])
        unknown = sorted(set(data) - {"type", "weights", *required})
        if unknown:
            raise FormatError(f"{unknown[0]} is not a field of a surface", unknown[0])
        return cls(
            data["degree_u"],
            data["degree_v"],
            data["knots_u"],
            data["knots_v"],
            data["control_points"],
            data.get("weights"),
        )
