"""Requests and responses of ``/v1/models``, ``/v1/conversions`` and ``/v1/jobs``."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from service.exchange import FORMATS

from .common import ErrorDetail, PositiveFloat, Response, Schema
from .geometry import CIRCLE_EXAMPLE, Color, CurveSchema, ModelInput, SurfaceSchema

#: Formats that models export to (``service.exchange.FORMATS`` with ``can_export``).
EXPORT_FORMATS = tuple(name for name, info in FORMATS.items() if info.can_export)
#: Formats an upload may be in.
IMPORT_FORMATS = tuple(name for name, info in FORMATS.items() if info.can_import)
ExportFormat = Literal[EXPORT_FORMATS]  # type: ignore[valid-type]
ImportFormat = Literal[IMPORT_FORMATS]  # type: ignore[valid-type]
MeshFormat = Literal["json", "stl", "glb"]
StepSchema = Literal["AP203", "AP214", "AP242"]
Unit = Literal["mm", "cm", "m", "inch"]
IgesMode = Literal["faces", "brep"]
Mesher = Literal["knotwork", "occ"]
Compression = Literal["none", "draco"]

MODEL_ID = r"^[0-9a-f]{64}$"

JOB_EXAMPLE: dict[str, Any] = {
    "id": "0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10",
    "kind": "convert",
    "status": "running",
    "progress": {"phase": "mesh", "fraction": 0.45},
    "stage": "exporting stl",
    "created_at": "2026-12-13T12:00:00.000000+00:00",
    "started_at": "2026-12-13T12:00:00.010000+00:00",
    "finished_at": None,
    "error": None,
    "result": None,
    "source": "step",
    "target": "stl",
    "links": {
        "self": "/v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10",
        "result": "/v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result",
    },
}


class CreateModelRequest(Schema):
    """Either ``geometry`` (a curve, a surface, a flat model or a document) or ``faces`` and/or ``curves``."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"geometry": CIRCLE_EXAMPLE, "name": "ring", "color": "#c0c0c0"}]}
    )

    geometry: ModelInput | None = None
    faces: list[SurfaceSchema] | None = Field(
        default=None, description="NURBS faces (sewn into a shell or solid on export)."
    )
    curves: list[CurveSchema] | None = Field(default=None, description="Wire curves.")
    name: str | None = Field(default=None, min_length=1, max_length=200)
    color: Color | None = None


class ModelLinks(Response):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "self": "/v1/models/" + "9f" * 32,
                    "geometry": "/v1/models/" + "9f" * 32 + "/geometry",
                    "export": "/v1/models/" + "9f" * 32 + "/export/{format}",
                    "mesh": "/v1/models/" + "9f" * 32 + "/mesh",
                }
            ]
        }
    )

    self: str
    geometry: str
    export: str = Field(description="URL template: replace {format}.")
    mesh: str


class NodeView(Response):
    """One node of the document's tree (issue 13): an assembly (``children``) or an instance of a part (``part``)."""

    id: str
    name: str
    transform: list[float] = Field(
        min_length=16, max_length=16,
        description="The LOCAL placement relative to the parent: a 4x4 matrix, row-major (rigid or uniformly "
        "scaled; lengths in mm).")
    color: list[float] | None = Field(description="An instance colour (sRGB in [0, 1]) that overrides the part's.")
    layer: str | None
    product: str | None = Field(description="An assembly's product name (STEP's PRODUCT), when it has one.")
    children: list[str] | None = Field(default=None, description="An assembly's child node ids, in order.")
    part: str | None = Field(default=None, description="The part an instance places.")


class PartView(Response):
    """One part of the document: stored once, placed by every node that refers to it."""

    id: str
    name: str
    kind: Literal["geometry", "brep", "mesh"] = Field(description="Kernel NURBS, an exact B-rep, or triangles.")
    color: list[float] | None
    layers: list[str]
    instances: int = Field(description="How many nodes place this part.")
    report: dict[str, Any] | None = Field(
        description="The part's own report in its own coordinates (valid, volume, area, bbox, centroid, counts).")


class ModelResponse(Response):
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "id": "9f" * 32,
                    "name": "ring",
                    "kind": "geometry",
                    "faces": 0,
                    "curves": 1,
                    "color": [0.75, 0.75, 0.75],
                    "created_at": "2026-12-13T12:00:00+00:00",
                    "report": {
                        "faces": 0,
                        "curves": 1,
                        "control_points": 9,
                        "control_box": [[-1, -1, 0], [1, 1, 0]],
                        "closed": None,
                        "solids": None,
                        "shells": None,
                        "volume": None,
                        "area": None,
                        "centroid": None,
                        "bbox": {"min": [-1, -1, 0], "max": [1, 1, 0]},
                        "warnings": [],
                    },
                    "links": {
                        "self": "/v1/models/" + "9f" * 32,
                        "geometry": "/v1/models/" + "9f" * 32 + "/geometry",
                        "export": "/v1/models/" + "9f" * 32 + "/export/{format}",
                        "mesh": "/v1/models/" + "9f" * 32 + "/mesh",
                    },
                }
            ]
        },
    )

    id: str = Field(description="sha256 of the model's content: the same geometry always gets the same id.")
    name: str
    kind: Literal["geometry", "brep", "body", "mesh", "mixed"] = Field(
        description="Kernel NURBS geometry, an imported B-rep, a kernel B-rep body (trimmed faces), an imported "
        "mesh, or kernel and mesh parts mixed."
    )
    faces: int
    curves: int
    color: list[float] | None
    created_at: str
    report: dict[str, Any] = Field(
        description="A kernel model's: faces, curves, control_points, control_box (the control nets' box), closed "
        "(every face in a closed shell: boundary curves paired exactly), solids, shells, volume (of the closed "
        "shells; null when none), area, centroid (of the volume, else of the area), bbox ({min, max}: the exact "
        "box, tight to 1e-9 of the model's size), warnings; by the kernel's quadrature, no OpenCascade. An "
        "imported model's: the report of its import. Both are the whole document's, instance transforms applied "
        "(volume scales by s^3, area by s^2, centroids placed and weighted, the box of every instance placed), "
        "with nodes and instances counted and parts: each part's own report."
    )
    root: str | None = Field(default=None, description="The root node's id (null for a model stored before trees).")
    nodes: list[NodeView] | None = Field(default=None, description="The document's nodes, depth first from the root.")
    parts: list[PartView] | None = Field(default=None, description="The document's parts, in first-use order.")
    links: ModelLinks


class ExportQuery(BaseModel):
    """Exporter options; each format uses the ones that apply to it and ignores the rest (``compression`` aside)."""

    # Query values arrive as text, so they are parsed (lax), not strict.
    model_config = ConfigDict(extra="forbid", strict=False)

    schema_: StepSchema = Field(default="AP214", alias="schema", description="STEP application protocol.")
    unit: Unit = Field(default="mm", description="Length unit written to STEP / IGES.")
    iges_mode: IgesMode = Field(default="faces", description="IGES: trimmed faces (144) or B-rep solids (186).")
    tolerance: PositiveFloat = Field(default=0.01, description="Mesh formats: largest distance from the surface.")
    relative: bool = Field(
        default=False, description="Mesh formats: tolerance as a fraction of the model's bounding-box diagonal."
    )
    angular_tolerance: PositiveFloat = Field(
        default=0.5, description="Mesh formats: radians between neighbouring normals."
    )
    ascii: bool = Field(default=False, description="STL / PLY: text instead of binary.")
    mesher: Mesher = Field(
        default="knotwork",
        description="Mesh formats: Knotwork's tessellator (imported B-reps too: trimmed faces, watertight, a face "
        "it cannot mesh filled from BRepMesh and listed in the report's fallback_faces) or OpenCascade's BRepMesh.",
    )
    compression: Compression = Field(
        default="none",
        description="GLB only (422 for another format): draco writes Draco-compressed primitives "
        "(KHR_draco_mesh_compression, required by the file), positions quantized so each vertex moves by at most a "
        "tenth of the tolerance (the bound is added to the report's deviation; report.compression says how). "
        "Never by default: a viewer needs a Draco decoder.",
    )
    node: str | None = Field(
        default=None,
        pattern=r"^[A-Za-z0-9_.:-]{1,64}$",
        description="Export only this node's subtree (a sub-assembly or one part instance), placed where it sits "
        "in the whole document; 404 for a node the model does not have.",
    )
    timestamp: str | None = Field(
        default=None,
        max_length=40,
        description="STEP, IGES, 3MF: the time stamp written in the file (ISO 8601 local date-time such as "
        "2024-01-01T00:00:00) for byte-reproducible output; the export's own time by default.",
    )

    def options(self) -> dict[str, Any]:
        return {
            "schema": self.schema_,
            "unit": self.unit,
            "iges_mode": self.iges_mode,
            "tolerance": self.tolerance,
            "relative": self.relative,
            "angular_tolerance": self.angular_tolerance,
            "ascii": self.ascii,
            "mesher": self.mesher,
            "timestamp": self.timestamp,
            "compression": self.compression,
        }


class MeshQuery(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False)

    tolerance: PositiveFloat = Field(default=0.01, description="Largest distance of the mesh from the surface.")
    angular_tolerance: PositiveFloat = Field(0.5)
    format: MeshFormat = Field(default="json", description="JSON (vertices, triangles, normals, uv), STL or GLB.")


class JobResult(Response):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "model_id": "9f" * 32,
                    "model_url": "/v1/models/" + "9f" * 32,
                    "download_url": "/v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result",
                    "format": "stl",
                    "media_type": "model/stl",
                    "size": 684,
                    "report": {"import": {"solids": 1}, "export": {"triangles": 12}},
                }
            ]
        }
    )

    model_id: str = Field(description="The uploaded file as a model: export it again in other formats.")
    model_url: str = Field(description="The model: its document tree and reports (GET), the link to export it "
                           "whole or one node (?node=) in other formats.")
    download_url: str
    format: str
    media_type: str
    size: int = Field(description="Bytes of the converted file.")
    report: dict[str, Any]


class JobLinks(Response):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "self": "/v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10",
                    "result": "/v1/jobs/0b6f4f0e-8a1c-4c36-9d1e-1d3b5e7f9a10/result",
                }
            ]
        }
    )

    self: str
    result: str


class JobProgress(Response):
    """How far a job got: its phase and the job's fraction done."""

    model_config = ConfigDict(extra="forbid")

    phase: str = Field(
        description="The phase the job is in: queued, started, then its task's own in order (a conversion: read, "
        "mesh for a mesh format, write). A job that succeeded stays in its last phase with fraction 1; a job "
        "that failed stays in the phase it failed in.",
        examples=["mesh"],
    )
    fraction: float = Field(
        ge=0, le=1, description="The job's fraction done, over all its phases; it never goes back."
    )


class JobResponse(Response):
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [JOB_EXAMPLE]},
    )

    id: str
    kind: str
    status: Literal["queued", "running", "succeeded", "failed"]
    progress: JobProgress
    stage: str = Field(description="What the job is doing now, in words.")
    created_at: str
    started_at: str | None
    finished_at: str | None
    error: ErrorDetail | None
    result: JobResult | None
    source: str | None = None
    target: str | None = None
    links: JobLinks


class JobEnvelope(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"job": JOB_EXAMPLE}]})

    job: JobResponse


class JobList(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"jobs": [JOB_EXAMPLE]}]})

    jobs: list[JobResponse]


class HealthWorkers(Response):
    model_config = ConfigDict(json_schema_extra={"examples": [{"size": 2, "alive": 2, "busy": 1, "queued": 0}]})

    size: int
    alive: int
    busy: int
    queued: int


class HealthResponse(Response):
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "status": "ok",
                    "version": "0.1.0",
                    "opencascade": "7.9.3",
                    "ocp": "7.9.3.1.1",
                    "jobs": "embedded",
                    "workers": {"size": 2, "alive": 2, "busy": 0, "queued": 0},
                }
            ]
        },
    )

    status: Literal["ok", "degraded"] = Field(description='"degraded" while no worker process is up.')
    version: str
    opencascade: str | None = Field(description="OpenCascade (OCCT) version the workers run.")
    ocp: str | None = Field(description="Version of the OCP Python bindings.")
    jobs: str = Field(description='Job backend: "embedded" or "celery".')
    workers: HealthWorkers
