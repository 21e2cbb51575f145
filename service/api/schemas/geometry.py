"""Kernel geometry on the wire: curves, surfaces, models.

These mirror the kernel's ``to_dict`` formats but are separate types: they
check the JSON's shape and types; the kernel's constructors then check the
geometry itself (knot order, multiplicities, weights) and name the field.
"""

from __future__ import annotations

from math import sqrt
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, ConfigDict, Field, WithJsonSchema, model_validator

from geometry.tolerances import MAX_COORDINATE, MAX_WEIGHT, MIN_WEIGHT

from .common import Float, Point, Response, Schema

_S2 = sqrt(0.5)

CIRCLE_EXAMPLE: dict[str, Any] = {
    "type": "bspline_curve",
    "degree": 2,
    "knots": [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1],
    "control_points": [
        [1, 0, 0],
        [1, 1, 0],
        [0, 1, 0],
        [-1, 1, 0],
        [-1, 0, 0],
        [-1, -1, 0],
        [0, -1, 0],
        [1, -1, 0],
        [1, 0, 0],
    ],
    "weights": [1, _S2, 1, _S2, 1, _S2, 1, _S2, 1],
}

CUBIC_EXAMPLE: dict[str, Any] = {
    "type": "bspline_curve",
    "degree": 3,
    "knots": [0, 0, 0, 0, 0.5, 1, 1, 1, 1],
    "control_points": [[0, 0, 0], [1, 2, 0], [3, 2, 0], [4, 0, 1], [5, -1, 2]],
    "weights": None,
}

#: The quarter circle of radius 1 as homogeneous points: (1, 0, 1), (w, w, w), (0, 1, 1) with w = sqrt(1/2).
HOMOGENEOUS_EXAMPLE: dict[str, Any] = {
    "type": "bspline_curve",
    "degree": 2,
    "knots": [0, 0, 0, 1, 1, 1],
    "homogeneous_points": [[1, 0, 1], [_S2, _S2, _S2], [0, 1, 1]],
}

PATCH_EXAMPLE: dict[str, Any] = {
    "type": "bspline_surface",
    "degree_u": 1,
    "degree_v": 1,
    "knots_u": [0, 0, 1, 1],
    "knots_v": [0, 0, 1, 1],
    "control_points": [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 1]]],
    "weights": None,
}


def _weight_last(row: list[float]) -> list[float]:
    """A homogeneous point's weight (its last number) in the kernel's range, and the point it stands for finite."""
    weight = row[-1]
    if not MIN_WEIGHT <= weight <= MAX_WEIGHT:
        raise ValueError(f"the weight (the last number) must lie in [{MIN_WEIGHT:g}, {MAX_WEIGHT:g}], got {weight!r}")
    if max(abs(x) for x in row[:-1]) / weight > MAX_COORDINATE:
        raise ValueError(f"the point (the numbers divided by the weight) exceeds {MAX_COORDINATE:g} in magnitude")
    return row


#: ``(w x, w y[, w z], w)``: a control point times its weight, then the weight (geomdl's ``ctrlptsw``).
HomogeneousPoint = Annotated[
    list[Float],
    Field(min_length=2, description="(w x, w y[, w z], w): a control point times its weight, then the weight."),
    AfterValidator(_weight_last),
]


def from_homogeneous(rows: Any, ndim: int) -> tuple[list[Any], list[Any]]:
    """``(control_points, weights)`` as lists from homogeneous rows (validated numbers), ``ndim`` = 2 (curve) or
    3 (surface net); ragged rows are refused with the index of the first that differs."""
    try:
        array = np.asarray(rows, dtype=np.float64)
    except ValueError:
        array = None
    if array is None or array.ndim != ndim:
        flat = rows if ndim == 2 else [row for line in rows for row in line]
        if not flat or (ndim == 3 and not all(rows)):
            raise ValueError("homogeneous_points must hold at least one point in every row")
        width = len(flat[0])
        if ndim == 3:
            count = len(rows[0])
            for i, line in enumerate(rows):
                if len(line) != count:
                    raise ValueError(f"homogeneous_points[{i}] has {len(line)} points, homogeneous_points[0] {count}")
        for k, row in enumerate(flat):
            if len(row) != width:
                where = f"[{k}]" if ndim == 2 else f"[{k // len(rows[0])}][{k % len(rows[0])}]"
                raise ValueError(f"homogeneous_points{where} has {len(row)} numbers, the first point {width}")
        raise ValueError("homogeneous_points must be a rectangular array")  # pragma: no cover (shapes checked above)
    weights = array[..., -1]
    return (array[..., :-1] / weights[..., None]).tolist(), weights.tolist()


def one_form(schema: Any, ndim: int) -> Any:
    """Check that ``schema`` gives ``control_points`` (with optional weights) or ``homogeneous_points``, not
    both, and turn the homogeneous form into the other (``ndim`` as :func:`from_homogeneous` takes it)."""
    if schema.homogeneous_points is None:
        if schema.control_points is None:
            raise ValueError("control_points (with optional weights) or homogeneous_points is required")
        return schema
    if schema.control_points is not None or schema.weights is not None:
        given = "control_points" if schema.control_points is not None else "weights"
        raise ValueError(f"give control_points (and weights) or homogeneous_points, not both (got {given} too)")
    schema.control_points, schema.weights = from_homogeneous(schema.homogeneous_points, ndim)
    schema.homogeneous_points = None
    return schema


_ONE_FORM = (
    "The control points come in one of two forms: control_points (with optional weights), or "
    "homogeneous_points, each (w x, w y[, w z], w): exactly one of the two."
)


class CurveSchema(Schema):
    """A B-spline or NURBS curve: ``degree``, the full knot vector with repeats, control points, optional weights.

    The curve lives on ``[knots[degree], knots[n + 1]]`` for ``n + 1`` control points.
    """

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [CUBIC_EXAMPLE, CIRCLE_EXAMPLE, HOMOGENEOUS_EXAMPLE],
            "oneOf": [{"required": ["control_points"]}, {"required": ["homogeneous_points"]}],
        }
    )

    type: Literal["bspline_curve"] = "bspline_curve"
    degree: int = Field(ge=1, le=25, description="Polynomial degree, 1..25 (OpenCascade's limit).")
    knots: list[Float] = Field(min_length=4, description="Non-decreasing, n + degree + 2 values.")
    # Never None once validated: _one_form fills it from homogeneous_points when that form was sent.
    control_points: list[Point] = Field(
        default=None, min_length=2, description="(n + 1, dim) points. " + _ONE_FORM  # type: ignore[arg-type]
    )
    weights: list[Float] | None = Field(
        default=None, description="n + 1 positive weights for NURBS (with control_points); null otherwise."
    )
    homogeneous_points: list[HomogeneousPoint] | None = Field(
        default=None,
        min_length=2,
        exclude=True,
        description="(n + 1, dim + 1): the control points times their weights, the weights last (geomdl's ctrlptsw, "
        "splipy's and verb's rational form), instead of control_points and weights.",
    )

    @model_validator(mode="after")
    def _one_form(self) -> CurveSchema:
        return one_form(self, 2)


class SurfaceSchema(Schema):
    """A tensor-product B-spline or NURBS surface; ``control_points[i][j]`` goes with u-index i, v-index j."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [PATCH_EXAMPLE],
            "oneOf": [{"required": ["control_points"]}, {"required": ["homogeneous_points"]}],
        }
    )

    type: Literal["bspline_surface"] = "bspline_surface"
    degree_u: int = Field(ge=1, le=25)
    degree_v: int = Field(ge=1, le=25)
    knots_u: list[Float] = Field(min_length=4)
    knots_v: list[Float] = Field(min_length=4)
    # Never None once validated (see CurveSchema).
    control_points: list[list[Point]] = Field(
        default=None, min_length=2, description="(nu, nv, dim) grid. " + _ONE_FORM  # type: ignore[arg-type]
    )
    weights: list[list[Float]] | None = Field(
        default=None, description="(nu, nv) positive weights (with control_points), or null."
    )
    homogeneous_points: list[list[HomogeneousPoint]] | None = Field(
        default=None,
        min_length=2,
        exclude=True,
        description="(nu, nv, dim + 1): the net times its weights, the weights last, instead of control_points "
        "and weights.",
    )

    @model_validator(mode="after")
    def _one_form(self) -> SurfaceSchema:
        return one_form(self, 3)


#: ``[r, g, b]`` in [0, 1] or ``"#rrggbb"``.
Color = Annotated[
    list[Annotated[float, Field(ge=0, le=1)]] | Annotated[str, Field(pattern=r"^#[0-9a-fA-F]{6}$")],
    Field(description='[r, g, b] with components in [0, 1], or "#rrggbb".'),
]


class ModelGeometrySchema(Schema):
    """A model: NURBS faces (sewn into a shell or solid on export), wire curves, colors."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "model",
                    "name": "ring",
                    "faces": [],
                    "curves": [CIRCLE_EXAMPLE],
                    "color": "#c0c0c0",
                    "face_colors": [],
                }
            ]
        }
    )

    type: Literal["model"]
    name: str = Field(default="model", max_length=200)
    faces: list[SurfaceSchema] = Field(default_factory=list)
    curves: list[CurveSchema] = Field(default_factory=list)
    color: Color | None = None
    face_colors: list[Color | None] = Field(default_factory=list)


#: An id of a node or a part in a document.
DocumentId = Annotated[str, Field(pattern=r"^[A-Za-z0-9_.:-]{1,64}$")]


class MeshInSchema(Schema):
    """Imported triangles: vertices and counter-clockwise vertex-index triples (millimetres)."""

    vertices: list[Annotated[list[Float], Field(min_length=3, max_length=3)]] = Field(min_length=1)
    triangles: list[Annotated[list[int], Field(min_length=3, max_length=3)]] = Field(min_length=1)


class NodeSchema(Schema):
    """A node of a document: an assembly (``children``) or an instance of one part (``part``)."""

    id: DocumentId
    name: str = Field(default="node", max_length=200)
    transform: list[Float] | None = Field(
        default=None, min_length=16, max_length=16,
        description="The local placement relative to the parent, a 4 x 4 matrix row-major: rigid or uniformly "
        "scaled (scale > 0), last row [0, 0, 0, 1]. Absent or null: the identity.")
    color: Color | None = Field(default=None, description="An instance colour: overrides the part's.")
    layer: str | None = Field(default=None, max_length=200)
    product: str | None = Field(default=None, max_length=200, description="An assembly's product name.")
    children: list[DocumentId] | None = Field(default=None, description="An assembly's child node ids, in order.")
    part: DocumentId | None = Field(default=None, description="The id of the part an instance places.")


class PartSchema(Schema):
    """A part of a document: geometry stored once, placed by every node that refers to it."""

    id: DocumentId
    name: str = Field(default="part", max_length=200)
    color: Color | None = None
    face_colors: list[Color | None] = Field(default_factory=list, description="Empty, or one per face.")
    layers: list[str] = Field(default_factory=list)
    faces: list[SurfaceSchema] = Field(default_factory=list)
    curves: list[CurveSchema] = Field(default_factory=list)
    mesh: MeshInSchema | None = None
    body: Annotated[dict[str, Any], WithJsonSchema({"$ref": "#/components/schemas/BRepBody"})] | None = Field(
        default=None,
        description="A kernel B-rep body: trimmed NURBS faces sharing edges, shells and solids (the wire format "
        "of geometry.brep, BRepBody); validated in full when the document is read. face_colors are then per "
        "body face.",
    )


class DocumentSchema(Schema):
    """A CAD document, version 1: a tree of nodes (assemblies and instances) over parts (see the README).

    Every node but the root has exactly one parent; a part used N times is stored once and referenced by
    N instance nodes. Lengths are millimetres; ``unit`` records the source file's unit.
    """

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "document",
                    "version": 1,
                    "name": "pair",
                    "unit": "mm",
                    "root": "n0",
                    "nodes": [
                        {"id": "n0", "name": "pair", "children": ["n1", "n2"]},
                        {"id": "n1", "name": "ring_1", "part": "p0"},
                        {"id": "n2", "name": "ring_2", "part": "p0", "color": "#ff0000",
                         "transform": [1, 0, 0, 5, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]},
                    ],
                    "parts": [{"id": "p0", "name": "ring", "curves": [CIRCLE_EXAMPLE]}],
                }
            ]
        }
    )

    type: Literal["document"]
    version: Literal[1] = 1
    name: str = Field(default="model", max_length=200)
    unit: Literal["mm", "cm", "m", "um", "km", "inch", "ft"] | None = "mm"
    root: DocumentId = "n0"
    nodes: list[NodeSchema] = Field(min_length=1)
    parts: list[PartSchema] = Field(min_length=1)


#: Any geometry the kernel understands, told apart by ``type``.
AnyGeometry = Annotated[
    CurveSchema | SurfaceSchema | ModelGeometrySchema,
    Field(discriminator="type"),
]

#: What a model can be made from: any geometry, or a whole document.
ModelInput = Annotated[
    CurveSchema | SurfaceSchema | ModelGeometrySchema | DocumentSchema,
    Field(discriminator="type"),
]


class CurveOut(Response):
    """A curve in the kernel's wire format."""

    model_config = ConfigDict(json_schema_extra={"examples": [CUBIC_EXAMPLE]})

    type: Literal["bspline_curve"]
    degree: int
    knots: list[float]
    control_points: list[list[float]]
    weights: list[float] | None


class SurfaceOut(Response):
    """A surface in the kernel's wire format."""

    model_config = ConfigDict(json_schema_extra={"examples": [PATCH_EXAMPLE]})

    type: Literal["bspline_surface"]
    degree_u: int
    degree_v: int
    knots_u: list[float]
    knots_v: list[float]
    control_points: list[list[list[float]]]
    weights: list[list[float]] | None
