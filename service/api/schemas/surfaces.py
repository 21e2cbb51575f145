"""Requests and responses of ``/v1/surfaces/*``, ``/v1/tessellate`` and ``/v1/verify``."""

from __future__ import annotations

from math import pi
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field

from .common import Float, PositiveFloat, Response, Schema, Vector3
from .geometry import CUBIC_EXAMPLE, PATCH_EXAMPLE, AnyGeometry, CurveOut, CurveSchema, SurfaceOut, SurfaceSchema

TORUS_PROFILE: dict[str, Any] = {
    "type": "bspline_curve",
    "degree": 2,
    "knots": [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1],
    "control_points": [
        [6.5, 0, 0],
        [6.5, 0, 1.5],
        [5, 0, 1.5],
        [3.5, 0, 1.5],
        [3.5, 0, 0],
        [3.5, 0, -1.5],
        [5, 0, -1.5],
        [6.5, 0, -1.5],
        [6.5, 0, 0],
    ],
    "weights": [1, 0.7071067811865476, 1, 0.7071067811865476, 1, 0.7071067811865476, 1, 0.7071067811865476, 1],
}


class RevolveRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"profile": TORUS_PROFILE, "axis_origin": [0, 0, 0], "axis_direction": [0, 0, 1], "angle": 2 * pi}
            ]
        }
    )

    profile: CurveSchema = Field(description="A 3D curve to sweep about the axis.")
    axis_origin: Vector3
    axis_direction: Vector3
    angle: Float = Field(default=2 * pi, description="Sweep in radians, (0, 2 pi].")


class SurfaceResponse(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"surface": PATCH_EXAMPLE}]})

    surface: SurfaceOut


Direction = Annotated[
    Literal["u", "v"], Field(description='"u" or "v": the parameter direction the operation works along.')
]


class SurfaceKnotRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"surface": PATCH_EXAMPLE, "direction": "u", "t": 0.5, "times": 1}]}
    )

    surface: SurfaceSchema
    direction: Direction
    t: Float = Field(description="Strictly inside that direction's domain.")
    times: int = Field(
        default=1, ge=1, le=25, description="How many times; the multiplicity may not exceed the degree."
    )


class RemoveSurfaceKnotRequest(SurfaceKnotRequest):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [{"surface": PATCH_EXAMPLE, "direction": "u", "t": 0.5, "times": 1, "tolerance": 1e-9}]
        }
    )

    t: Float = Field(description="An interior knot of that direction.")
    times: int = Field(default=1, ge=1, le=25, description="How many times to remove it.")
    tolerance: PositiveFloat = Field(
        default=1e-9,
        description="Largest change of shape allowed (model units), on every row of the net; more is refused (422).",
    )


class SplitSurfaceRequest(Schema):
    model_config = ConfigDict(json_schema_extra={"examples": [{"surface": PATCH_EXAMPLE, "direction": "v", "t": 0.3}]})

    surface: SurfaceSchema
    direction: Direction
    t: Float = Field(description="Strictly inside that direction's domain.")


class SplitSurfaceResponse(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"surfaces": [PATCH_EXAMPLE, PATCH_EXAMPLE]}]})

    surfaces: list[SurfaceOut] = Field(description="The pieces on [start, t] and [t, end] of direction.")


class IsocurveRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [{"surface": PATCH_EXAMPLE, "direction": "u", "t": 0.5, "lengths": [0.5]}]
        }
    )

    surface: SurfaceSchema
    direction: Direction = Field(
        description='The direction held fixed: "u" gives v -> S(t, v) (OpenCascade\'s UIso), "v" gives u -> S(u, t).'
    )
    t: Float = Field(description="Where it is held, inside that direction's domain.")
    start: Float | None = Field(default=None, description="Range of the curve to measure (default: its domain).")
    end: Float | None = None
    lengths: list[Float] | None = Field(
        default=None, description="Arc lengths from start: the curve parameters where they are reached."
    )
    tolerance: PositiveFloat = Field(default=1e-10, description="Relative accuracy of the lengths, in [1e-14, 1e-3].")


class IsocurveResponse(Response):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"curve": CUBIC_EXAMPLE, "length": 1.2, "start": 0.0, "end": 1.0, "parameters": [0.41]}
            ]
        }
    )

    curve: CurveOut = Field(description="The isocurve (exact), on the other direction's knots.")
    length: float = Field(description="Its arc length from start to end.")
    start: float
    end: float
    parameters: list[float] | None = Field(description="Where each of lengths is reached; null without lengths.")


class ParamGrid(Schema):
    """A ``nu`` by ``nv`` grid of evenly spaced parameters over the domain."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"grid": [20, 10]}]})

    grid: list[int] = Field(min_length=2, max_length=2, description="[nu, nv], each at least 1.")


class EvaluateSurfaceRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"surface": PATCH_EXAMPLE, "params": [[0, 0], [0.5, 0.5], [1, 1]], "derivatives": 1},
                {"surface": PATCH_EXAMPLE, "params": {"grid": [3, 2]}},
            ]
        }
    )

    surface: SurfaceSchema
    params: list[list[Float]] | ParamGrid = Field(description='[[u, v], ...] inside the domain, or {"grid": [nu, nv]}.')
    derivatives: int = Field(
        default=0, ge=0, le=4, description="Also return partial derivatives up to this total order."
    )


class EvaluateSurfaceResponse(Response):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"params": [[0.0, 0.0], [1.0, 1.0]], "points": [[0, 0, 0], [1, 1, 1]], "derivatives": {}, "grid": None}
            ]
        }
    )

    params: list[list[float]] = Field(description="(n, 2): the (u, v) evaluated; a grid is listed u-major.")
    points: list[list[float]] = Field(description="(n, dim): S(u, v).")
    derivatives: dict[str, list[list[float]]] = Field(
        description='Partial derivatives by name "u{i}v{j}" (i times in u, j in v), each (n, dim).'
    )
    grid: list[int] | None = Field(default=None, description="[nu, nv] when params was a grid.")


class TessellateRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"geometry": PATCH_EXAMPLE, "tolerance": 0.01, "angular_tolerance": 0.5}]}
    )

    geometry: AnyGeometry = Field(description="A surface, or a model whose faces to triangulate.")
    tolerance: PositiveFloat = Field(
        default=0.01, description="Largest distance of the mesh from the surface, model units."
    )
    angular_tolerance: PositiveFloat = Field(
        default=0.5, description="Largest angle between neighbouring normals, radians."
    )


class MeshResponse(Response):
    """A triangle mesh: vertices, triangles (vertex indices, counter-clockwise seen from outside), normals, uv."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                    "triangles": [[0, 1, 2]],
                    "normals": [[0, 0, 1], [0, 0, 1], [0, 0, 1]],
                    "uv": [[0, 0], [1, 0], [0, 1]],
                    "face_index": [0],
                    "max_deviation": 0.0,
                    "tolerance": 0.01,
                    "vertex_count": 3,
                    "triangle_count": 1,
                }
            ]
        },
    )

    vertices: list[list[float]] = Field(description="(nv, 3)")
    triangles: list[list[int]] = Field(description="(nt, 3) indices into vertices.")
    normals: list[list[float]] | None = Field(description="(nv, 3) unit normals at the vertices.")
    uv: list[list[float]] | None = Field(description="(nv, 2) surface parameters of the vertices.")
    face_index: list[int] | None = Field(description="(nt,) which face each triangle belongs to.")
    max_deviation: float | None = Field(description="Largest distance of the mesh from the surface found.")
    tolerance: float | None
    vertex_count: int
    triangle_count: int


class CircleConstruction(Schema):
    """A circle built by Knotwork and by OpenCascade (``Edge.make_circle``)."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"type": "circle", "center": [0, 0, 0], "radius": 2}]})

    type: Literal["circle"]
    center: Vector3 | None = None
    radius: PositiveFloat
    normal: Vector3 | None = None
    reference: Vector3 | None = None


class ArcConstruction(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [{"type": "arc", "center": [0, 0, 0], "radius": 2, "start_angle": 0, "end_angle": 1.5}]
        }
    )

    type: Literal["arc"]
    center: Vector3 | None = None
    radius: PositiveFloat
    normal: Vector3 | None = None
    start_angle: Float = 0.0
    end_angle: Float = pi / 2
    reference: Vector3 | None = None


class RevolveConstruction(Schema):
    """A surface of revolution built by both (``Face.revolve``; a closed profile also as a solid)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "revolve",
                    "profile": TORUS_PROFILE,
                    "axis_origin": [0, 0, 0],
                    "axis_direction": [0, 0, 1],
                    "angle": 6.283185307179586,
                }
            ]
        }
    )

    type: Literal["revolve"]
    profile: CurveSchema
    axis_origin: Vector3 | None = None
    axis_direction: Vector3 | None = None
    angle: Float = 2 * pi


class ExtrudeConstruction(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"type": "extrude", "curve": TORUS_PROFILE, "vector": [0, 3, 0]}]}
    )

    type: Literal["extrude"]
    curve: CurveSchema
    vector: Vector3


class SphereConstruction(Schema):
    model_config = ConfigDict(json_schema_extra={"examples": [{"type": "sphere", "radius": 2, "center": [0, 0, 0]}]})

    type: Literal["sphere"]
    radius: PositiveFloat = 1.0
    center: Vector3 | None = None
    axis: Vector3 | None = None


class TorusConstruction(Schema):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"type": "torus", "major_radius": 5, "minor_radius": 1.5}]}
    )

    type: Literal["torus"]
    major_radius: PositiveFloat = 2.0
    minor_radius: PositiveFloat = 1.0
    center: Vector3 | None = None
    axis: Vector3 | None = None


#: What ``/v1/verify`` checks: NURBS data as it is, or a named construction built both ways.
VerifyGeometry = Annotated[
    CurveSchema
    | SurfaceSchema
    | CircleConstruction
    | ArcConstruction
    | RevolveConstruction
    | ExtrudeConstruction
    | SphereConstruction
    | TorusConstruction,
    Field(discriminator="type"),
]


class VerifyRequest(Schema):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"geometry": PATCH_EXAMPLE, "samples": 100},
                {"geometry": {"type": "torus", "major_radius": 5, "minor_radius": 1.5}, "samples": 64},
            ]
        }
    )

    geometry: VerifyGeometry = Field(
        description="A curve or surface (compared point by point with OpenCascade's evaluation of the same "
        "NURBS), or a construction (circle, arc, revolve, extrude, sphere, torus) also built by OpenCascade."
    )
    samples: int = Field(default=256, ge=2, description="Parameters evaluated (about as many on a surface grid).")


class VerifyResponse(Response):
    """The OpenCascade cross-check report (``service.verify.verify``)."""

    model_config = ConfigDict(
        extra="allow",
        json_schema_extra={
            "examples": [
                {
                    "type": "torus",
                    "samples": 64,
                    "tolerance": 1e-09,
                    "points_max_deviation": 1e-15,
                    "derivatives_max_deviation": 1e-13,
                    "derivatives_max_relative": 1e-15,
                    "construction": None,
                    "warnings": [],
                    "passed": True,
                }
            ]
        },
    )
