"""B-spline and NURBS surfaces: an immutable tensor-product value over the array algorithms.

The control net is ``(n_u + 1, n_v + 1, dim)``; rational surfaces are held
internally in homogeneous coordinates ``(w * P, w)``. Knot and degree
operations in one direction reuse :mod:`geometry.modify` by flattening the
other direction's rows to ``(n_dir + 1, n_other * W)`` ("a surface is a curve
whose control points are curves").
"""

from __future__ import annotations

from collections.abc import Iterator
from math import comb
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray

from . import _kernels, _parallel, _surface_kernels, modify
from .basis import _check_order, basis_function_derivatives, basis_functions, check_parameters
from .curve import BSplineCurve, _check_times, _multiplicity_exact, _snap_runs
from .errors import ControlPointsError, FormatError, KnotVectorError, ParameterError, WeightsError
from .knots import check_degree, check_knots, is_clamped
from .tolerances import (
    BEZIER_CACHE_BYTES,
    DEGENERATE_RTOL,
    MAX_COORDINATE,
    MAX_DEGREE,
    MAX_WEIGHT,
    MIN_WEIGHT,
    PARALLEL_MIN_POINTS,
    POINT_RTOL,
    QUADRATURE_RTOL,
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


def homogeneous_net(points: FloatArray, weights: FloatArray | None) -> FloatArray:
    """``(w * P, w)`` for NURBS nets, the points themselves otherwise."""
    if weights is None:
        return np.ascontiguousarray(points)
    return np.ascontiguousarray(np.concatenate((points * weights[..., None], weights[..., None]), axis=2))


def rational_surface_derivatives(hders: FloatArray) -> FloatArray:
    """Derivatives of ``S = A / w`` from those of the homogeneous surface (The NURBS Book A4.4).

    Parameters
    ----------
    hders : (K + 1, K + 1) + S + (dim + 1,)
        ``hders[k, l]`` is d^(k+l)/du^k dv^l of ``(A, w)``; entries with
        ``k + l > K`` are ignored.

    Returns
    -------
    (K + 1, K + 1) + S + (dim,) float64, zero where ``k + l > K``.
    """
    order = hders.shape[0] - 1
    a = hders[..., :-1]
    w = hders[..., -1:]
    out = np.zeros_like(a)
    for k in range(order + 1):
        for m in range(order + 1 - k):
            value = a[k, m].copy()
            for j in range(1, m + 1):
                value -= comb(m, j) * w[0, j] * out[k, m - j]
            for i in range(1, k + 1):
                value -= comb(k, i) * w[i, 0] * out[k - i, m]
                inner = np.zeros_like(value)
                for j in range(1, m + 1):
                    inner += comb(m, j) * w[i, j] * out[k - i, m - j]
                value -= comb(k, i) * inner
            out[k, m] = value / w[0, 0]
    return out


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
        "_cpts",
        "_tables",
        "_patches",
    )

    degree_u: int
    degree_v: int
    knots_u: FloatArray
    knots_v: FloatArray
    control_points: FloatArray
    weights: FloatArray | None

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
        self._set(pu, pv, _snap_runs(ku), _snap_runs(kv), points, w)

    @classmethod
    def _from_valid(
        cls,
        degree_u: int,
        degree_v: int,
        knots_u: FloatArray,
        knots_v: FloatArray,
        control_points: FloatArray,
        weights: FloatArray | None,
    ) -> BSplineSurface:
        """Unchecked constructor for data the kernel produced itself."""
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
    def _from_homogeneous(
        cls, degree_u: int, degree_v: int, knots_u: FloatArray, knots_v: FloatArray, cpts: FloatArray, rational: bool
    ) -> BSplineSurface:
        if rational:
            w = cpts[..., -1]
            return cls._from_valid(degree_u, degree_v, knots_u, knots_v, cpts[..., :-1] / w[..., None], w)
        return cls._from_valid(degree_u, degree_v, knots_u, knots_v, cpts, None)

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
        self._cpts = _readonly(homogeneous_net(points, weights))
        self._tables: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None
        self._patches: tuple[Any, ...] | None = None

    @property
    def _span_tables(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        # Built on first evaluation (idempotent, so racing threads agree).
        if self._tables is None:
            self._tables = (
                _kernels.span_table(self.knots_u, self.degree_u, self.n_control_u - 1),
                _kernels.span_table(self.knots_v, self.degree_v, self.n_control_v - 1),
            )
        return self._tables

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
        self._points(fu, fv, out)
        return out.reshape(shape + (self.dim,))

    __call__ = evaluate

    @property
    def _bezier_patches(self) -> tuple[Any, ...]:
        """The net cut into Bezier patches for :func:`_surface_kernels.bezier_points` (built on first use).

        ``(net, breaks_u, breaks_v, inv_u, inv_v, table_u, table_v)``, or an
        empty tuple when the patches would take more than
        ``BEZIER_CACHE_BYTES`` (the B-spline kernel is used then).
        """
        if self._patches is None:
            self._patches = _bezier_decomposition(self)
        return self._patches

    def _points(self, u: FloatArray, v: FloatArray, out: FloatArray) -> None:
        """Fill ``out`` with points at valid, contiguous parameters (all cores for large batches)."""
        patches = self._bezier_patches
        if patches:
            _parallel.run(
                u.size,
                _surface_kernels.bezier_points,
                _surface_kernels.bezier_points_parallel,
                *patches,
                self.is_rational,
                u,
                v,
                out,
            )
            return
        table_u, table_v = self._span_tables
        args = (
            self.knots_u,
            self.degree_u,
            self.knots_v,
            self.degree_v,
            self._cpts,
            table_u,
            table_v,
            self.is_rational,
            u,
            v,
            out,
        )
        _parallel.run(u.size, _surface_kernels.surface_points, _surface_kernels.surface_points_parallel, *args)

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
        pu, pv = self.degree_u, self.degree_v
        spans_u = np.empty(gu.size, dtype=np.int64)
        basis_u = np.empty((gu.size, pu + 1))
        _kernels.basis_table(self.knots_u, pu, self.n_control_u - 1, np.ascontiguousarray(gu), spans_u, basis_u)
        spans_v = np.empty(gv.size, dtype=np.int64)
        basis_v = np.empty((gv.size, pv + 1))
        _kernels.basis_table(self.knots_v, pv, self.n_control_v - 1, np.ascontiguousarray(gv), spans_v, basis_v)
        out = np.empty((gu.size, gv.size, self.dim))
        args = (pu, pv, self._cpts, self.is_rational, spans_u, basis_u, spans_v, basis_v, out)
        # the parallel kernel splits the rows: a single row stays on this thread
        work = gu.size * gv.size if gu.size > 1 else 0
        _parallel.run(work, _surface_kernels.surface_grid, _surface_kernels.surface_grid_parallel, *args)
        return out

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
        order = _check_order(order)
        fu, fv, shape = self._parameters(u, v)
        ders = self._derivatives(fu, fv, order)
        return ders.reshape((order + 1, order + 1) + shape + (self.dim,))

    def _derivatives(self, u: FloatArray, v: FloatArray, order: int) -> FloatArray:
        """``(order + 1, order + 1, len(u), dim)`` derivatives at valid flat parameters."""
        if order <= 2:
            return self._low_derivatives(u, v, order)
        hders = np.zeros((order + 1, order + 1, u.size, self._cpts.shape[2]))
        _surface_kernels.surface_derivatives(
            self.knots_u, self.degree_u, self.knots_v, self.degree_v, self._cpts, u, v, order, hders
        )
        return rational_surface_derivatives(hders) if self.is_rational else hders

    def _low_derivatives(self, u: FloatArray, v: FloatArray, order: int) -> FloatArray:
        """Orders 0 to 2 by the fused kernel (rational quotient rule inside it)."""
        flat = np.zeros((u.size, 6, self.dim))
        table_u, table_v = self._span_tables
        args = (
            self.knots_u,
            self.degree_u,
            self.knots_v,
            self.degree_v,
            self._cpts,
            table_u,
            table_v,
            self.is_rational,
            np.ascontiguousarray(u, dtype=np.float64),
            np.ascontiguousarray(v, dtype=np.float64),
            order,
            flat,
        )
        _parallel.run(
            u.size, _surface_kernels.surface_low_derivatives, _surface_kernels.surface_low_derivatives_parallel, *args
        )
        out = np.zeros((order + 1, order + 1, u.size, self.dim))
        for slot, (k, m) in enumerate(((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))):
            if k + m <= order:
                out[k, m] = flat[:, slot]
        return out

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
        return self._normals(fu, fv).reshape(shape + (3,))

    def _normals(self, u: FloatArray, v: FloatArray) -> FloatArray:
        ders = self._derivatives(u, v, 1)
        su, sv = ders[1, 0], ders[0, 1]
        n = np.cross(su, sv)
        length = np.linalg.norm(n, axis=1)
        scale_u, scale_v = self._derivative_scales()
        nu = np.linalg.norm(su, axis=1)
        nv = np.linalg.norm(sv, axis=1)
        bad = (
            (length <= DEGENERATE_RTOL * scale_u * scale_v)
            | (nu <= DEGENERATE_RTOL * scale_u)
            | (nv <= DEGENERATE_RTOL * scale_v)
        )
        if np.any(bad):
            idx = np.flatnonzero(bad)
            second = self._derivatives(np.ascontiguousarray(u[idx]), np.ascontiguousarray(v[idx]), 2)
            n[idx] = self._limit_normals(u[idx], v[idx], second, nu[idx], nv[idx], scale_u, scale_v)
            length = np.linalg.norm(n, axis=1)
        return n / np.where(length == 0.0, 1.0, length)[:, None]

    def _derivative_scales(self) -> tuple[float, float]:
        """Typical sizes of ``|S_u|`` and ``|S_v|``: the net's extent over the domain's length."""
        extent = float(np.max(np.ptp(self.control_points.reshape(-1, self.dim), axis=0)))
        extent = max(extent, 1e-300)
        a, b = self.domain_u
        c, d = self.domain_v
        return extent / (b - a), extent / (d - c)

    def _limit_normals(
        self,
        u: FloatArray,
        v: FloatArray,
        ders: FloatArray,
        nu: FloatArray,
        nv: FloatArray,
        scale_u: float,
        scale_v: float,
    ) -> FloatArray:
        su, sv, suv = ders[1, 0], ders[0, 1], ders[1, 1]
        suu, svv = ders[2, 0], ders[0, 2]
        out = np.cross(su, sv)
        (a, b), (c, d) = self.domain_u, self.domain_v
        # S_u ~ 0 (pole row v = v0): n ~ sign * (S_uv x S_v) [+ S_u x S_vv terms vanish with S_u]
        side_v = np.where(v >= 0.5 * (c + d), -1.0, 1.0)[:, None]
        side_u = np.where(u >= 0.5 * (a + b), -1.0, 1.0)[:, None]
        small_u = nu <= DEGENERATE_RTOL * scale_u
        small_v = nv <= DEGENERATE_RTOL * scale_v
        first = np.where(small_u[:, None], side_v * np.cross(suv, sv), out)
        first = np.where(small_v[:, None], side_u * np.cross(su, suv), first)
        both = small_u & small_v
        if np.any(both):
            # both first derivatives vanish: n ~ (du S_uu + dv S_uv) x (du S_uv + dv S_vv) along the diagonal
            du = side_u[both]
            dv = side_v[both]
            first[both] = np.cross(du * suu[both] + dv * suv[both], du * suv[both] + dv * svv[both])
        length = np.linalg.norm(first, axis=1)
        still = length <= DEGENERATE_RTOL**2 * scale_u * scale_v
        if np.any(still):
            # no usable expansion: the normal a small step into the domain
            step_u = 1e-6 * (b - a)
            step_v = 1e-6 * (d - c)
            uu = np.clip(u[still] + side_u[still, 0] * step_u, a, b)
            vv = np.clip(v[still] + side_v[still, 0] * step_v, c, d)
            near = self._derivatives(uu, vv, 1)
            first[still] = np.cross(near[1, 0], near[0, 1])
            length = np.linalg.norm(first, axis=1)
            zero = length == 0.0
            if np.any(zero):
                first[zero] = (0.0, 0.0, 1.0)
        return first

    # -- direction helpers -------------------------------------------------
    def _rows(self, direction: Direction) -> tuple[FloatArray, int, FloatArray, tuple[int, int]]:
        """Knots, degree and the net flattened to ``(n_dir + 1, n_other * W)`` for one direction."""
        cpts = self._cpts if direction == "u" else self._cpts.transpose(1, 0, 2)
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
            return self._from_homogeneous(degree, self.degree_v, knots, self.knots_v, cpts, self.is_rational)
        return self._from_homogeneous(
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
        times = _check_times(times)
        t = self._inner_knot(direction, t)
        knots, degree, flat, shape = self._rows(direction)
        current = _multiplicity_exact(knots, t)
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

    def elevate_degree(self, direction: Direction, times: int = 1) -> BSplineSurface:
        """The same surface with ``direction``'s degree raised by ``times`` (A5.10 via A5.9 on rows).

        An unclamped direction is clamped first (the shape on the domain is kept).
        """
        direction = _check_direction(direction)
        times = _check_times(times)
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
        return self._from_valid(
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
            return BSplineCurve._from_valid(other_degree, other_knots, points, weights)
        cpts = self._cpts if direction == "u" else np.ascontiguousarray(self._cpts.transpose(1, 0, 2))
        out = np.empty((cpts.shape[1], cpts.shape[2]))
        _surface_kernels.contract_direction(knots, degree, cpts, value, out)
        return BSplineCurve._from_homogeneous(other_degree, other_knots, out, self.is_rational)

    def transform(self, matrix: ArrayLike, translation: ArrayLike | None = None) -> BSplineSurface:
        """The surface under the affine map ``x -> matrix @ x + translation`` (exact: maps the net)."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (self.dim, self.dim) or not np.all(np.isfinite(m)):
            raise ControlPointsError(f"matrix must be a finite {self.dim}x{self.dim} array", "matrix")
        shift = np.zeros(self.dim) if translation is None else np.asarray(translation, dtype=np.float64)
        if shift.shape != (self.dim,) or not np.all(np.isfinite(shift)):
            raise ControlPointsError(f"translation must be {self.dim} finite numbers", "translation")
        return self._from_valid(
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
        n_v = self._cpts.shape[1]
        width = self._cpts.shape[2]
        columns = (spans_v[:, None] - pv + np.arange(pv + 1)).reshape(-1)
        rows_v = np.repeat(np.arange(tv.size), pv + 1)
        basis_v = [
            scipy.sparse.csr_array((ders_v[:, k, :].reshape(-1), (rows_v, columns)), shape=(tv.size, n_v))
            for k in (0, 1)
        ]
        flat = self._cpts.reshape(self._cpts.shape[0], n_v * width)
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


def _bezier_decomposition(surface: BSplineSurface) -> tuple[Any, ...]:
    """Bezier patches of the (clamped) surface, A5.6 on the rows and then on the columns."""
    pu, pv = surface.degree_u, surface.degree_v
    width = surface._cpts.shape[2]
    spans_u = np.unique(surface.knots_u[pu : surface.n_control_u + 1]).size - 1
    spans_v = np.unique(surface.knots_v[pv : surface.n_control_v + 1]).size - 1
    if spans_u * spans_v * (pu + 1) * (pv + 1) * width * 8 > BEZIER_CACHE_BYTES:
        return ()
    clamped = surface.clamp()
    nu, nv = clamped.n_control_u, clamped.n_control_v
    breaks_u, pieces_u = modify.decompose(clamped.knots_u, pu, clamped._cpts.reshape(nu, -1))
    # (spans_u, pu + 1, nv, W) -> columns along v: (nv, spans_u * (pu + 1) * W)
    columns = pieces_u.reshape(spans_u, pu + 1, nv, width).transpose(2, 0, 1, 3).reshape(nv, -1)
    breaks_v, pieces_v = modify.decompose(clamped.knots_v, pv, np.ascontiguousarray(columns))
    net = pieces_v.reshape(spans_v, pv + 1, spans_u, pu + 1, width).transpose(2, 0, 3, 1, 4)

    def table(breaks: FloatArray) -> NDArray[np.int64]:
        cells = 2 * (breaks.size - 1)
        edges = breaks[0] + (breaks[-1] - breaks[0]) * (np.arange(cells) / cells)
        return np.clip(np.searchsorted(breaks, edges, side="right") - 1, 0, breaks.size - 2).astype(np.int64)

    parts = (
        np.ascontiguousarray(net),
        np.ascontiguousarray(breaks_u),
        np.ascontiguousarray(breaks_v),
        1.0 / np.diff(breaks_u),
        1.0 / np.diff(breaks_v),
        table(breaks_u),
        table(breaks_v),
    )
    for part in parts:
        part.setflags(write=False)
    return parts


def _warmup() -> None:
    """Run every surface kernel once on tiny inputs (fills numba's on-disk cache).

    Batches of ``PARALLEL_MIN_POINTS`` reach the parallel kernels too.
    """
    from . import primitives, tessellate
    from .knots import open_uniform_knots

    knots = open_uniform_knots(4, 3)
    net = np.random.default_rng(0).random((4, 4, 3))
    t = np.linspace(0.0, 1.0, PARALLEL_MIN_POINTS)
    for weights in (None, np.full((4, 4), 2.0)):
        surface = BSplineSurface(3, 3, knots, knots, net, weights)
        surface.evaluate(t, t[::-1])
        surface.evaluate(0.5, 0.5)
        surface.evaluate_grid(t[:200], t[:200])
        surface.evaluate_grid(t[:3], t[:3])
        for order in (0, 1, 2, 3):
            surface.derivatives(t[:10], t[:10], order)
        surface.derivatives(t, t, 2)
        surface.normal(t[:10], t[:10])
        surface.isocurve("u", 0.3)
        surface.isocurve("v", 0.0)
        # the B-spline kernels (used when a surface's Bezier patches would be too large)
        table_u, table_v = surface._span_tables
        out = np.empty((t.size, 3))
        for kernel in (_surface_kernels.surface_points, _surface_kernels.surface_points_parallel):
            kernel(
                surface.knots_u, 3, surface.knots_v, 3, surface._cpts, table_u, table_v, surface.is_rational, t, t, out
            )
        corners = np.zeros((4, 3, 3))
        corner_uv = np.full((4, 3, 2), 0.5)
        for kernel in (_surface_kernels.triangle_deviations, _surface_kernels.triangle_deviations_parallel):
            kernel(
                surface.knots_u,
                3,
                surface.knots_v,
                3,
                surface._cpts,
                table_u,
                table_v,
                surface.is_rational,
                corners,
                corner_uv,
                tessellate.SAMPLES,
                np.empty(4),
            )
    torus = primitives.torus(3.0, 1.0)
    tessellate.tessellate_surface(torus, 0.1)
    tessellate.tessellate_surface(torus, 0.01, angular_tolerance=0.5)
    tessellate.tessellate_surface(primitives.sphere(1.0), 0.05)
    tessellate.tessellate_curve(primitives.circle((0.0, 0.0, 0.0), 1.0), 0.01)
