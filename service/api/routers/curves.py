"""``/v1/curves/*``: evaluation, fitting, primitives and knot operations.

Pure kernel work (NumPy and numba, which release the GIL). Small requests run
on the event loop, large ones in the thread pool (:func:`kernel_call`).
Limits are checked before any computation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import APIRouter

from geometry import (
    MAX_DEGREE,
    BSplineCurve,
    FitError,
    GeometryError,
    KnotRemovalError,
    approximate,
    arc,
    circle,
    interpolate,
    interpolation_parameters,
    join_bezier,
)
from service.api.deps import SettingsDep
from service.api.errors import JSON, APIError, StrictJSONRoute, field_error
from service.api.inputs import as_array, check_count, curve_from, curve_json, finite_rows, kernel_call, params_error
from service.api.schemas.common import error_responses
from service.api.schemas.curves import (
    ApproximateRequest,
    ApproximateResponse,
    ArcRequest,
    CircleRequest,
    CurveLengthRequest,
    CurveLengthResponse,
    CurveResponse,
    EvaluateCurveRequest,
    EvaluateCurveResponse,
    InsertKnotRequest,
    InterpolateRequest,
    InterpolateResponse,
    JoinBezierRequest,
    ParamCount,
    RemoveKnotRequest,
    SplitCurveRequest,
    SplitCurveResponse,
)
from service.settings import Settings

router = APIRouter(
    prefix="/v1/curves", tags=["curves"], route_class=StrictJSONRoute, responses=error_responses(413, 422)
)


def _evaluate_work(body: EvaluateCurveRequest) -> int:
    count = body.params.count if isinstance(body.params, ParamCount) else len(body.params)
    return count * (body.derivatives + 1) + len(body.curve.control_points)


def _evaluate_curve(body: EvaluateCurveRequest, settings: Settings) -> JSON:
    curve = curve_from(body.curve, "curve", settings)
    count = body.params.count if isinstance(body.params, ParamCount) else len(body.params)
    check_count(
        "params", "values (parameters times derivative orders)", count * (body.derivatives + 1), settings.max_params
    )
    if isinstance(body.params, ParamCount):
        params = np.linspace(curve.domain[0], curve.domain[1], body.params.count)
    else:
        params = np.asarray(body.params, dtype=np.float64)
    try:
        if body.derivatives:
            values = (
                curve.derivatives(params, body.derivatives)
                if params.size
                else np.empty((body.derivatives + 1, 0, curve.dim))
            )
        else:
            values = curve.evaluate(params)[None] if params.size else np.empty((1, 0, curve.dim))
    except GeometryError as exc:
        raise params_error(exc) from None
    rows = finite_rows(values, "the curve")
    return JSON({"params": params, "points": rows[0], "derivatives": rows[1:]})


@router.post(
    "/evaluate",
    operation_id="evaluateCurve",
    response_model=EvaluateCurveResponse,
    summary="Points and derivatives of a curve",
)
async def evaluate_curve(body: EvaluateCurveRequest, settings: SettingsDep) -> JSON:
    """The curve's points (and derivatives up to ``derivatives``, exact for NURBS) at the parameters."""
    return await kernel_call(_evaluate_work(body), _evaluate_curve, body, settings)


def _interpolate_curve(body: InterpolateRequest, settings: Settings) -> JSON:
    check_count("points", "points", len(body.points), settings.max_points)
    if body.knots is not None:
        check_count("knots", "knots", len(body.knots), settings.max_points + 2 * (MAX_DEGREE + 1))
    points = as_array(body.points)
    try:
        curve = interpolate(
            points,
            body.degree,
            body.parametrization,
            body.start_derivative,
            body.end_derivative,
            body.closed,
            parameters=body.parameters,
            knots=body.knots,
            end_condition=body.end_condition,
        )
        if body.parameters is None:
            parameters = interpolation_parameters(points, body.parametrization, body.closed)
        else:
            parameters = np.asarray(body.parameters, dtype=np.float64)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curve": curve_json(curve), "parameters": np.ascontiguousarray(parameters)})


@router.post(
    "/interpolate",
    operation_id="interpolateCurve",
    response_model=InterpolateResponse,
    summary="The B-spline through the points",
)
async def interpolate_curve(body: InterpolateRequest, settings: SettingsDep) -> JSON:
    """Global interpolation (The NURBS Book A9.1); ``closed`` gives a periodic curve.

    ``parameters`` and ``knots`` take the place of the computed ones (scipy's ``make_interp_spline(x, y,
    t=...)``), checked against each other (Schoenberg-Whitney); ``end_condition`` gives natural or
    not-a-knot cubics.
    """
    return await kernel_call(len(body.points), _interpolate_curve, body, settings)


def _approximate_curve(body: ApproximateRequest, settings: Settings) -> JSON:
    check_count("points", "points", len(body.points), settings.max_points)
    check_count("n_control", "control points", body.n_control, settings.max_control_points)
    try:
        fit = approximate(as_array(body.points), body.degree, body.n_control, body.parametrization, body.weights)
    except FitError as exc:
        raise _fit_error(exc, body.degree, body.n_control, len(body.points)) from None
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON(
        {
            "curve": curve_json(fit.curve),
            "parameters": np.ascontiguousarray(fit.parameters),
            "max_error": fit.max_error,
            "mean_error": fit.mean_error,
            "max_deviation": fit.max_deviation,
            "condition": fit.condition if np.isfinite(fit.condition) else None,
        }
    )


def _fit_error(exc: FitError, degree: int, n_control: int, points: int) -> APIError:
    """A refused fit: ``ill_conditioned`` when ``n_control`` is in range but the parameters do not determine
    that many control points (the kernel's singular or ill-conditioned system), else the kernel's error."""
    if exc.field == "n_control" and degree + 1 <= n_control <= points:
        return field_error(exc, None, code="ill_conditioned")
    return field_error(exc, None)


@router.post(
    "/approximate",
    operation_id="approximateCurve",
    response_model=ApproximateResponse,
    summary="Least-squares B-spline fit",
)
async def approximate_curve(body: ApproximateRequest, settings: SettingsDep) -> JSON:
    """Least squares with both end points fixed (The NURBS Book A9.7).

    ``max_error`` is measured at the data's parameters, ``max_deviation`` bounds the curve between
    them too. A fit whose system is ill-conditioned (more control points than the parameters
    determine) is refused: 422, code ``ill_conditioned``, field ``n_control``.
    """
    return await kernel_call(len(body.points), _approximate_curve, body, settings)


def _make_circle(body: CircleRequest) -> JSON:
    try:
        curve = circle(body.center, body.radius, body.normal, body.reference)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curve": curve.to_dict()})


@router.post("/circle", operation_id="makeCircle", response_model=CurveResponse, summary="An exact NURBS circle")
async def make_circle(body: CircleRequest) -> JSON:
    """The 9-point rational quadratic circle (The NURBS Book 7.3)."""
    return await kernel_call(1, _make_circle, body)


def _make_arc(body: ArcRequest) -> JSON:
    try:
        curve = arc(body.center, body.radius, body.normal, body.start_angle, body.end_angle, body.reference)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curve": curve.to_dict()})


@router.post("/arc", operation_id="makeArc", response_model=CurveResponse, summary="An exact NURBS arc")
async def make_arc(body: ArcRequest) -> JSON:
    """A circular arc with as few rational quadratic pieces as A7.1 needs; angles in radians."""
    return await kernel_call(1, _make_arc, body)


def _insert_knot(body: InsertKnotRequest, settings: Settings) -> JSON:
    curve = curve_from(body.curve, "curve", settings)
    check_count("times", "new control points", curve.n_control + body.times, settings.max_control_points)
    try:
        refined = curve.insert_knot(body.t, body.times)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curve": refined.to_dict()})


@router.post(
    "/insert-knot", operation_id="insertKnot", response_model=CurveResponse, summary="Insert a knot (shape unchanged)"
)
async def insert_knot(body: InsertKnotRequest, settings: SettingsDep) -> JSON:
    """Boehm's knot insertion (The NURBS Book A5.1): the same curve with ``t`` inserted ``times`` times."""
    return await kernel_call(len(body.curve.control_points) + body.times, _insert_knot, body, settings)


def _join_bezier_pieces(body: JoinBezierRequest, settings: Settings) -> JSON:
    pieces: list[Any] = [
        piece if isinstance(piece, list) else {"control_points": piece.control_points, "weights": piece.weights}
        for piece in body.pieces
    ]
    total = sum(len(p) if isinstance(p, list) else len(p["control_points"]) for p in pieces)
    check_count("pieces", "control points", total, settings.max_control_points)
    try:
        curve = join_bezier(pieces)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curve": curve.to_dict()})


@router.post(
    "/join-bezier", operation_id="joinBezier", response_model=CurveResponse, summary="One B-spline from Bezier pieces"
)
async def join_bezier_pieces(body: JoinBezierRequest, settings: SettingsDep) -> JSON:
    """Consecutive Bezier pieces of one degree joined with interior knots of multiplicity ``degree``."""
    return await kernel_call(len(body.pieces) * 8, _join_bezier_pieces, body, settings)


def _split_curve(body: SplitCurveRequest, settings: Settings) -> JSON:
    curve = curve_from(body.curve, "curve", settings)
    try:
        left, right = curve.split(body.t)
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curves": [curve_json(left), curve_json(right)]})


@router.post(
    "/split", operation_id="splitCurve", response_model=SplitCurveResponse, summary="Split a curve at a parameter"
)
async def split_curve(body: SplitCurveRequest, settings: SettingsDep) -> JSON:
    """Two curves on ``[start, t]`` and ``[t, end]`` that together are the curve (knot insertion to full
    multiplicity, The NURBS Book 5.3)."""
    return await kernel_call(len(body.curve.control_points), _split_curve, body, settings)


def _remove_knot(body: RemoveKnotRequest, settings: Settings) -> JSON:
    curve = curve_from(body.curve, "curve", settings)
    try:
        reduced = curve.remove_knot(body.t, body.times, body.tolerance)
    except KnotRemovalError as exc:
        raise field_error(exc, None, code="knot_not_removable") from None
    except GeometryError as exc:
        raise field_error(exc, None) from None
    return JSON({"curve": curve_json(reduced)})


@router.post(
    "/remove-knot",
    operation_id="removeKnot",
    response_model=CurveResponse,
    summary="Remove a knot (within a tolerance)",
)
async def remove_knot(body: RemoveKnotRequest, settings: SettingsDep) -> JSON:
    """Tiller's knot removal (The NURBS Book A5.8): the knot ``t`` removed ``times`` times if the curve then
    stays within ``tolerance``. A knot that cannot be removed (not a knot, ``times`` above its
    multiplicity, or the shape would move more than ``tolerance``) is a 422 with code ``knot_not_removable``."""
    return await kernel_call(len(body.curve.control_points) * body.times, _remove_knot, body, settings)


#: Kernel error fields of :meth:`BSplineCurve.length` and ``parameter_at_length`` -> request fields.
_LENGTH_FIELDS = {"start[0]": "start", "start[1]": "end", "start": "start", "tolerance": "tolerance"}


def lengths_json(
    curve: BSplineCurve, start: float | None, end: float | None, lengths: list[float] | None, tolerance: float
) -> dict[str, Any]:
    """``{length, start, end, parameters}`` of a curve's range (``parameters`` at ``lengths`` from start)."""
    a, b = curve.domain
    try:
        length = curve.length(start, end, tolerance)
        parameters = None if lengths is None else curve.parameter_at_length(np.asarray(lengths), start, tolerance)
    except GeometryError as exc:
        if exc.field == "s" and lengths is not None:
            raise _length_error(curve, start, lengths, tolerance) from None
        field = _LENGTH_FIELDS.get(exc.field or "", exc.field)
        message = exc.message.replace(exc.field or "", field or "", 1) if exc.field and field else exc.message
        raise APIError(422, "invalid_geometry", message, field) from None
    return {
        "length": length,
        "start": a if start is None else float(start),
        "end": b if end is None else float(end),
        "parameters": None if parameters is None else np.ascontiguousarray(parameters),
    }


def _length_error(curve: BSplineCurve, start: float | None, lengths: list[float], tolerance: float) -> APIError:
    """The first of ``lengths`` beyond the curve from ``start`` (the error path only: one more quadrature)."""
    total = curve.length(start, None, tolerance)
    slack = max(tolerance * total, 1e-300)
    values = np.asarray(lengths)
    index = int(np.flatnonzero((values < -slack) | (values > total + slack))[0])
    return APIError(
        422,
        "invalid_geometry",
        f"lengths[{index}]={lengths[index]!r} is outside [0, {total!r}], the length from start to the domain's end",
        f"lengths[{index}]",
    )


def _curve_length(body: CurveLengthRequest, settings: Settings) -> JSON:
    curve = curve_from(body.curve, "curve", settings)
    if body.lengths is not None:
        check_count("lengths", "lengths", len(body.lengths), settings.max_params)
    return JSON(lengths_json(curve, body.start, body.end, body.lengths, body.tolerance))


@router.post(
    "/length",
    operation_id="curveLength",
    response_model=CurveLengthResponse,
    summary="Arc length of a curve or a range, and parameters at given lengths",
)
async def curve_length(body: CurveLengthRequest, settings: SettingsDep) -> JSON:
    """``integral |C'(t)| dt`` over ``[start, end]`` by adaptive Gauss-Kronrod quadrature to ``tolerance``
    (relative); with ``lengths``, the parameters where the arc length from ``start`` reaches each
    (Newton's method safeguarded by bisection)."""
    work = len(body.curve.control_points) * 15 + len(body.lengths or ()) * 15
    return await kernel_call(work, _curve_length, body, settings)
