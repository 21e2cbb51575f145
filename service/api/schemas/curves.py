"""Requests and responses of ``/v1/curves/*``."""

from __future__ import annotations

from math import pi
from typing import Any, Literal

from pydantic import ConfigDict, Field

from .common import Float, Point, PositiveFloat, Response, Schema, Vector, Vector3
from .geometry import CIRCLE_EXAMPLE, CUBIC_EXAMPLE, CurveOut, CurveSchema

Parametrization = Literal["uniform", "chord", "centripetal"]

SIX_POINTS: list[Any] = [[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0], [4, 0, 0], [5, 1, 0]]


class ParamCount(Schema):
    """``count`` parameters evenly spaced over the curve's domain, both ends included."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"count": 100}]})

    count: int = Field(ge=1, description="How many parameters.")


class EvaluateCurveRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"curve": CUBIC_EXAMPLE, "params": [0, 0.25, 0.5, 1], "derivatives": 1},
                {"curve": CIRCLE_EXAMPLE, "params": {"count": 5}},
            ]
        }
    )

    curve: CurveSchema
    params: list[Float] | ParamCount = Field(
        description='Parameters inside the domain, or {"count": N} for N evenly spaced ones.'
    )
    derivatives: int = Field(
        default=0, ge=0, le=25, description="Also return derivatives up to this order (exact for NURBS)."
    )


class EvaluateCurveResponse(Response):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"params": [0.0, 1.0], "points": [[0, 0, 0], [5, -1, 2]], "derivatives": []}]}
    )

    params: list[float] = Field(description="The parameters evaluated.")
    points: list[list[float]] = Field(description="(n, dim): C(t) at each parameter.")
    derivatives: list[list[list[float]]] = Field(
        description="(k, n, dim): entry k - 1 holds the k-th derivative at each parameter; empty for k = 0."
    )


class InterpolateRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"points": SIX_POINTS, "degree": 3, "parametrization": "chord"},
                {"points": SIX_POINTS, "parameters": [0, 1, 2, 3, 4, 5], "end_condition": "natural"},
            ]
        }
    )

    points: list[Point] = Field(min_length=2, description="(m + 1, dim) points to pass through.")
    degree: int = Field(default=3, ge=1, le=25)
    parametrization: Parametrization = "chord"
    closed: bool = Field(default=False, description="A periodic curve through the points and back to the first.")
    start_derivative: list[Float] | None = Field(default=None, description="Tangent to match at the first point.")
    end_derivative: list[Float] | None = Field(default=None, description="Tangent to match at the last point.")
    parameters: list[Float] | None = Field(
        default=None,
        description="The parameter of each point, strictly increasing (scipy's x); default: from parametrization. "
        "The curve's domain runs from the first to the last.",
    )
    knots: list[Float] | None = Field(
        default=None,
        description="The full knot vector, n + degree + 2 values (scipy's t): its domain must hold the parameters "
        "and every basis function needs a parameter where it is non-zero (Schoenberg-Whitney); default: averaging.",
    )
    end_condition: Literal["natural", "not-a-knot"] | None = Field(
        default=None,
        description='Cubics, instead of end derivatives: "natural" (zero second derivative at both ends, '
        'scipy\'s bc_type="natural") or "not-a-knot" (one cubic across each pair of end spans).',
    )


class InterpolateResponse(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"curve": CUBIC_EXAMPLE, "parameters": [0.0, 0.5, 1.0]}]})

    curve: CurveOut
    parameters: list[float] = Field(description="Where the curve passes through each point.")


class ApproximateRequest(Schema):
    model_config = ConfigDict(json_schema_extra={"examples": [{"points": SIX_POINTS, "degree": 2, "n_control": 4}]})

    points: list[Point] = Field(min_length=2)
    degree: int = Field(default=3, ge=1, le=25)
    n_control: int = Field(ge=2, description="Control points of the fit: degree + 1 up to the number of points.")
    parametrization: Parametrization = "chord"
    weights: list[Float] | None = Field(
        default=None, description="Positive weight of each point in the least-squares sum."
    )


class ApproximateResponse(Response):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "curve": CUBIC_EXAMPLE,
                    "parameters": [0.0, 0.5, 1.0],
                    "max_error": 0.01,
                    "mean_error": 0.004,
                    "max_deviation": 0.05,
                    "condition": 12.5,
                }
            ]
        }
    )

    curve: CurveOut
    parameters: list[float]
    max_error: float = Field(description="Largest distance of a point from the curve at its parameter.")
    mean_error: float
    max_deviation: float = Field(
        description="A bound between the samples too: for t between two points' parameters the curve lies within "
        "this of the segment joining the points (from the Bezier control points of each piece; not sampled)."
    )
    condition: float | None = Field(
        description="Estimated condition number of the least-squares normal matrix (LAPACK's 1-norm estimate); "
        "fits above 1e10 are refused with 422 code ill_conditioned on n_control."
    )


class CircleRequest(Schema):
    model_config = ConfigDict(json_schema_extra={"examples": [{"center": [0, 0, 0], "radius": 5, "normal": [0, 0, 1]}]})

    center: Vector
    radius: PositiveFloat
    normal: Vector3 | None = Field(default=None, description="Plane normal (3D only; default +Z).")
    reference: Vector | None = Field(default=None, description="Direction of the start point from the center.")


class ArcRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"center": [0, 0, 0], "radius": 2, "start_angle": 0, "end_angle": pi / 2}]}
    )

    center: Vector
    radius: PositiveFloat
    normal: Vector3 | None = None
    start_angle: Float = Field(default=0.0, description="Radians from the reference direction.")
    end_angle: Float = Field(default=pi / 2, description="Radians; 0 < end_angle - start_angle <= 2 pi.")
    reference: Vector | None = None


class CurveResponse(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"curve": CIRCLE_EXAMPLE}]})

    curve: CurveOut


class InsertKnotRequest(Schema):
    model_config = ConfigDict(json_schema_extra={"examples": [{"curve": CUBIC_EXAMPLE, "t": 0.25, "times": 1}]})

    curve: CurveSchema
    t: Float = Field(description="Strictly inside the domain.")
    times: int = Field(
        default=1, ge=1, le=25, description="How many times; the multiplicity may not exceed the degree."
    )


class BezierPiece(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"control_points": [[2, 0], [3, -1], [4, 0]], "weights": [1, 0.5, 1]}]}
    )

    control_points: list[Point] = Field(min_length=2)
    weights: list[Float] | None = None


class JoinBezierRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"pieces": [[[0, 0], [1, 1], [2, 0]], [[2, 0], [3, -1], [4, 0]]]}]}
    )

    pieces: list[list[Point] | BezierPiece] = Field(
        min_length=1, description="Bezier control polygons of one degree; each starts where the previous ends."
    )


class SplitCurveRequest(Schema):
    model_config = ConfigDict(json_schema_extra={"examples": [{"curve": CUBIC_EXAMPLE, "t": 0.25}]})

    curve: CurveSchema
    t: Float = Field(description="Strictly inside the domain.")


class SplitCurveResponse(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"curves": [CUBIC_EXAMPLE, CUBIC_EXAMPLE]}]})

    curves: list[CurveOut] = Field(description="The pieces on [start, t] and [t, end], each clamped at t.")


class RemoveKnotRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"curve": CUBIC_EXAMPLE, "t": 0.5, "times": 1, "tolerance": 0.1}]}
    )

    curve: CurveSchema
    t: Float = Field(description="An interior knot of the curve.")
    times: int = Field(default=1, ge=1, le=25, description="How many times to remove it.")
    tolerance: PositiveFloat = Field(
        default=1e-9, description="Largest change of shape allowed (model units); more is refused (422)."
    )


class CurveLengthRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"curve": CUBIC_EXAMPLE},
                {"curve": CIRCLE_EXAMPLE, "start": 0.25, "lengths": [0, 1, 2]},
            ]
        }
    )

    curve: CurveSchema
    start: Float | None = Field(default=None, description="Where the range starts (default: the domain's start).")
    end: Float | None = Field(default=None, description="Where it ends (default: the domain's end).")
    lengths: list[Float] | None = Field(
        default=None,
        description="Arc lengths measured from start, each in [0, length from start to the domain's end]: the "
        "parameters where they are reached are returned (arc-length reparametrization).",
    )
    tolerance: PositiveFloat = Field(
        default=1e-10, description="Relative accuracy of the lengths (adaptive Gauss-Kronrod), in [1e-14, 1e-3]."
    )


class CurveLengthResponse(Response):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [{"length": 2 * pi, "start": 0.0, "end": 1.0, "parameters": [0.25, 0.4092, 0.5685]}]
        }
    )

    length: float = Field(description="Arc length from start to end.")
    start: float
    end: float
    parameters: list[float] | None = Field(description="Where each of lengths is reached; null without lengths.")
