"""Exact rational primitives: circles, arcs and joined Bezier pieces."""

from __future__ import annotations

from collections.abc import Sequence
from math import cos, pi, sin, sqrt

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .curve import BSplineCurve, check_control_points, check_weights
from .errors import ControlPointsError, GeometryError, ParameterError
from .knots import check_degree
from .tolerances import JOIN_RTOL

FloatArray = NDArray[np.float64]

#: Knots of the 9-point circle (four 90 degree arcs).
CIRCLE_KNOTS = (0.0, 0.0, 0.0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1.0, 1.0, 1.0)


def _vector(value: ArrayLike, size: int | None, field: str) -> FloatArray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError(f"{field} must be a list of numbers, got {value!r}", field) from None
    if array.ndim != 1 or (size is not None and array.size != size) or array.size not in (2, 3):
        want = f"{size}" if size is not None else "2 or 3"
        raise GeometryError(f"{field} must have {want} coordinates, got shape {array.shape}", field)
    if not np.all(np.isfinite(array)):
        raise GeometryError(f"{field} must be finite", field)
    return array


def _radius(radius: object) -> float:
    try:
        value = float(radius)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GeometryError(f"radius must be a number, got {radius!r}", "radius") from None
    if not (np.isfinite(value) and value > 0):
        raise GeometryError(f"radius must be finite and positive, got {value}", "radius")
    return value


def plane_frame(normal: ArrayLike, reference: ArrayLike | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Right-handed orthonormal ``(x, y, z)`` with ``z`` along ``normal``.

    ``x`` is ``reference`` made orthogonal to ``normal``; by default the world
    X axis (or Y when the normal is close to X) projected into the plane.
    """
    z = _vector(normal, 3, "normal")
    length = float(np.linalg.norm(z))
    if length == 0.0:
        raise GeometryError("normal must not be the zero vector", "normal")
    z = z / length
    if reference is None:
        guess = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    else:
        guess = _vector(reference, 3, "reference")
    x = guess - np.dot(guess, z) * z
    size = float(np.linalg.norm(x))
    if size <= 1e-12 * max(float(np.linalg.norm(guess)), 1e-300):
        raise GeometryError("reference must not be parallel to normal", "reference")
    x /= size
    return x, np.cross(z, x), z


def _frame(center: FloatArray, normal: ArrayLike | None, reference: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
    if center.size == 2:
        if normal is not None:
            raise GeometryError("normal must be omitted for a 2D center", "normal")
        if reference is None:
            return np.array([1.0, 0.0]), np.array([0.0, 1.0])
        ref = _vector(reference, 2, "reference")
        size = float(np.linalg.norm(ref))
        if size == 0.0:
            raise GeometryError("reference must not be the zero vector", "reference")
        x = ref / size
        return x, np.array([-x[1], x[0]])
    x, y, _ = plane_frame((0.0, 0.0, 1.0) if normal is None else normal, reference)
    return x, y


def circle(
    center: ArrayLike,
    radius: float,
    normal: ArrayLike | None = None,
    reference: ArrayLike | None = None,
) -> BSplineCurve:
    """The exact circle as a 9-point rational quadratic (The NURBS Book 7.3).

    Knots ``{0,0,0,1/4,1/4,1/2,1/2,3/4,3/4,1,1,1}``, weights 1 at even and
    ``sqrt(2)/2`` at odd indices. The circle lies in the plane through
    ``center`` orthogonal to ``normal`` (default +Z; omit it for a 2D center)
    and starts at ``center + radius * x`` where ``x`` comes from
    :func:`plane_frame` (``reference`` picks it); it runs counter-clockwise
    seen from the tip of ``normal``.
    """
    c = _vector(center, None, "center")
    r = _radius(radius)
    x, y = _frame(c, normal, reference)
    corners = np.array([(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)], dtype=np.float64)
    points = c + r * (corners[:, :1] * x + corners[:, 1:] * y)
    weights = np.where(np.arange(9) % 2 == 0, 1.0, sqrt(0.5))
    return BSplineCurve._from_valid(2, np.array(CIRCLE_KNOTS), points, weights)


def arc(
    center: ArrayLike,
    radius: float,
    normal: ArrayLike | None = None,
    start_angle: float = 0.0,
    end_angle: float = pi / 2,
    reference: ArrayLike | None = None,
) -> BSplineCurve:
    """A circular arc as a rational quadratic with as few pieces as A7.1 needs.

    Angles are in radians from ``x`` (see :func:`circle`), counter-clockwise
    about ``normal``; ``0 < end_angle - start_angle <= 2 pi``. One piece up to
    90 degrees, two up to 180, three up to 270, four beyond. Domain ``[0, 1]``.
    """
    c = _vector(center, None, "center")
    r = _radius(radius)
    try:
        theta0, theta1 = float(start_angle), float(end_angle)
    except (TypeError, ValueError):
        raise ParameterError("start_angle and end_angle must be numbers", "end_angle") from None
    if not (np.isfinite(theta0) and np.isfinite(theta1)):
        raise ParameterError("start_angle and end_angle must be finite", "end_angle")
    sweep = theta1 - theta0
    slack = 1e-12 * 2 * pi
    if not 0 < sweep <= 2 * pi + slack:
        raise ParameterError(f"end_angle - start_angle must be in (0, 2 pi], got {sweep!r}", "end_angle")
    sweep = min(sweep, 2 * pi)
    quarter = pi / 2
    pieces = (
        1
        if sweep <= quarter + slack
        else 2
        if sweep <= 2 * quarter + slack
        else 3
        if sweep <= 3 * quarter + slack
        else 4
    )
    x, y = _frame(c, normal, reference)
    step = sweep / pieces
    w1 = cos(step / 2)
    points = np.empty((2 * pieces + 1, c.size))
    weights = np.ones(2 * pieces + 1)
    for i in range(pieces + 1):
        angle = theta0 + i * step
        points[2 * i] = c + r * (cos(angle) * x + sin(angle) * y)
        if i < pieces:
            mid = angle + step / 2
            points[2 * i + 1] = c + (r / w1) * (cos(mid) * x + sin(mid) * y)
            weights[2 * i + 1] = w1
    interior = np.repeat(np.arange(1, pieces) / pieces, 2)
    knots = np.concatenate((np.zeros(3), interior, np.ones(3)))
    return BSplineCurve._from_valid(2, knots, points, weights)


def join_bezier(pieces: Sequence[ArrayLike | BSplineCurve]) -> BSplineCurve:
    """One B-spline from consecutive Bezier pieces of one degree.

    Each piece is a control polygon ``(p + 1, dim)`` or a Bezier
    :class:`BSplineCurve` (``p + 1`` control points, possibly rational); the
    last point of each must be the first of the next. Piece ``k`` spans
    ``[k, k + 1]``; interior knots have multiplicity ``p``. Two quadratic
    pieces give knots ``{0,0,0,1,1,2,2,2}`` and 5 control points. A rational
    piece's weights are scaled (which keeps its shape) to meet its
    neighbour's at the joint.
    """
    if isinstance(pieces, (str, bytes)) or not isinstance(pieces, Sequence) or len(pieces) == 0:
        raise ControlPointsError("pieces must be a non-empty list of Bezier control polygons", "pieces")
    polygons: list[FloatArray] = []
    weight_rows: list[FloatArray | None] = []
    for k, piece in enumerate(pieces):
        if isinstance(piece, BSplineCurve):
            if piece.n_control != piece.degree + 1:
                raise ControlPointsError(
                    f"pieces[{k}] is not a Bezier curve ({piece.n_control} control points for degree {piece.degree})",
                    f"pieces[{k}]",
                )
            polygons.append(np.array(piece.control_points))
            weight_rows.append(None if piece.weights is None else np.array(piece.weights))
        elif isinstance(piece, dict):
            polygons.append(check_control_points(piece.get("control_points", []), f"pieces[{k}].control_points"))
            weight_rows.append(check_weights(piece.get("weights"), polygons[-1].shape[0], f"pieces[{k}].weights"))
        else:
            polygons.append(check_control_points(piece, f"pieces[{k}]"))
            weight_rows.append(None)
    degree = polygons[0].shape[0] - 1
    check_degree(degree, "pieces[0] degree")
    dim = polygons[0].shape[1]
    for k, polygon in enumerate(polygons):
        if polygon.shape != (degree + 1, dim):
            raise ControlPointsError(
                f"pieces[{k}] must have {degree + 1} points of dimension {dim} like pieces[0], got {polygon.shape}",
                f"pieces[{k}]",
            )
    rational = any(w is not None for w in weight_rows)
    weights_list = [np.ones(degree + 1) if w is None else w for w in weight_rows]
    extent = max(float(np.max(np.ptp(np.vstack(polygons), axis=0))), 1e-300)
    points = [polygons[0]]
    weights = [weights_list[0]]
    for k in range(1, len(polygons)):
        gap = float(np.linalg.norm(polygons[k][0] - polygons[k - 1][-1]))
        if gap > JOIN_RTOL * extent:
            raise ControlPointsError(
                f"pieces[{k}] starts {gap:.3g} away from where pieces[{k - 1}] ends; "
                "consecutive pieces must share an end point",
                f"pieces[{k}]",
            )
        scaled = weights_list[k] * (weights[-1][-1] / weights_list[k][0])
        points.append(polygons[k][1:])
        weights.append(scaled[1:])
    control = np.vstack(points)
    count = len(polygons)
    interior = np.repeat(np.arange(1, count, dtype=np.float64), degree)
    knots = np.concatenate((np.zeros(degree + 1), interior, np.full(degree + 1, float(count))))
    return BSplineCurve._from_valid(degree, knots, control, np.concatenate(weights) if rational else None)
