"""``/v1/conversions`` (upload a CAD file, get a job) and ``/v1/jobs`` (watch it, download the result).

The upload is parsed as it streams in (``python-multipart``'s push parser fed
from ``request.stream()``): the file part goes straight to a temporary file
in the data dir while its sha256 is computed, and the body is refused with
413 as soon as it passes the limit (``Content-Length`` is checked before
reading anything). The finished upload is renamed to ``uploads/<sha256>``,
so the same file uploaded twice is stored once, and the conversion job runs
on the job runner (embedded pool or, with a broker, Celery).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import uuid
from pathlib import Path
from typing import Annotated, Any, Literal
from urllib.parse import quote

import orjson
from fastapi import APIRouter, Query, Request, Response
from fastapi import Path as PathParam
from fastapi.responses import FileResponse
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.concurrency import run_in_threadpool

from service import repository, tasks
from service.api.deps import RequestIdDep, RunnerDep, ServicesDep
from service.api.errors import (
    JSON,
    APIError,
    BodyTooLarge,
    CollectorPause,
    StrictJSONRoute,
    execution_error,
    field_error,
    loc_to_field,
)
from service.api.inputs import check_document_budget
from service.api.schemas.common import error_responses
from service.api.schemas.models import (
    ExportFormat,
    ExportQuery,
    ImportFormat,
    JobEnvelope,
    JobList,
    JobResponse,
)
from service.exchange import BUNDLE_MEDIA_TYPE, FORMATS, ExchangeError, format_from_filename, normalize_options
from service.execution.contract import EXECUTION_ERRORS, Job, JobStatus
from service.model import sanitize_name
from service.storage import NotFound

router = APIRouter(tags=["conversions"], route_class=StrictJSONRoute, responses=error_responses(404, 422))

JOB_ID = r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$"

#: Largest text field of the upload form (bytes) and most parts.
MAX_FIELD_BYTES = 4096
MAX_PARTS = 32


class ConversionForm(ExportQuery):
    """The text fields of the upload form (``file`` is the binary part): the target and the export options."""

    target: ExportFormat = Field(description="Format to convert to.")
    source: ImportFormat | None = Field(default=None, description="Format of the upload (default: from the file name).")
    name: str | None = Field(
        default=None, min_length=1, max_length=200, description="Model name (default: the file's)."
    )


def _form_schema() -> dict[str, Any]:
    schema = ConversionForm.model_json_schema(by_alias=True)
    for name, prop in schema["properties"].items():
        # A form field is either sent or not: an optional field has no null variant in multipart.
        variants = [v for v in prop.get("anyOf", ()) if v.get("type") != "null"]
        if "anyOf" in prop and len(variants) == 1:
            schema["properties"][name] = {
                **{k: v for k, v in prop.items() if k not in ("anyOf", "default")},
                **variants[0],
            }
    # the file and what to make of it first, then the export options
    first = {name: schema["properties"].pop(name) for name in ("target", "source", "name")}
    schema["properties"] = {
        "file": {"type": "string", "format": "binary", "description": "The CAD file."},
        **first,
        **schema["properties"],
    }
    schema["required"] = ["file", *schema.get("required", [])]
    schema.pop("title", None)
    schema.pop("description", None)
    schema["description"] = "The file and the conversion's options."
    return schema


class _UploadParser:
    """Callbacks of the multipart push parser: the file to a temp file (hashed, counted), fields to memory."""

    def __init__(self, tmp_dir: Path, limit: int) -> None:
        self.tmp_dir = tmp_dir
        self.limit = limit
        self.fields: dict[str, str] = {}
        self.file_path: Path | None = None
        self.filename: str | None = None
        self.size = 0
        self.sha256 = hashlib.sha256()
        self._parts = 0
        self._header_field = b""
        self._header_value = b""
        self._headers: dict[bytes, bytes] = {}
        self._name: str | None = None
        self._is_file = False
        self._handle: Any = None
        self._buffer = bytearray()

    def callbacks(self) -> dict[str, Any]:
        return {
            "on_part_begin": self._part_begin,
            "on_header_field": lambda data, start, end: self._add("_header_field", data[start:end]),
            "on_header_value": lambda data, start, end: self._add("_header_value", data[start:end]),
            "on_header_end": self._header_end,
            "on_headers_finished": self._headers_finished,
            "on_part_data": self._part_data,
            "on_part_end": self._part_end,
        }

    def _add(self, attribute: str, data: bytes) -> None:
        value = getattr(self, attribute) + data
        if len(value) > MAX_FIELD_BYTES:
            raise APIError(422, "invalid_upload", "a multipart header is too long", "body")
        setattr(self, attribute, value)

    def _part_begin(self) -> None:
        self._parts += 1
        if self._parts > MAX_PARTS:
            raise APIError(422, "invalid_upload", f"the form has more than {MAX_PARTS} parts", "body")
        self._headers = {}
        self._name = None
        self._is_file = False
        self._buffer = bytearray()

    def _header_end(self) -> None:
        self._headers[self._header_field.lower()] = self._header_value
        self._header_field = self._header_value = b""

    def _headers_finished(self) -> None:
        disposition, params = parse_options_header(self._headers.get(b"content-disposition", b""))
        if disposition != b"form-data" or b"name" not in params:
            raise APIError(
                422, "invalid_upload", "every form part needs Content-Disposition: form-data; name=...", "body"
            )
        self._name = params[b"name"].decode("utf-8", "replace")
        if self._name == "file":
            if self.file_path is not None:
                raise APIError(422, "invalid_upload", "send one file per conversion", "file")
            self._is_file = True
            raw = params.get(b"filename", b"")
            self.filename = os.path.basename(raw.decode("utf-8", "replace").replace("\\", "/")) or None
            self.tmp_dir.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(dir=self.tmp_dir, prefix="upload-")
            self.file_path = Path(name)
            self._handle = os.fdopen(fd, "wb")

    def _part_data(self, data: bytes, start: int, end: int) -> None:
        chunk = data[start:end]
        if self._is_file:
            self.size += len(chunk)
            if self.size > self.limit:
                raise BodyTooLarge(self.limit)
            self.sha256.update(chunk)
            self._handle.write(chunk)
        else:
            self._buffer += chunk
            if len(self._buffer) > MAX_FIELD_BYTES:
                raise APIError(
                    422,
                    "invalid_upload",
                    f"form field {self._name!r} is longer than {MAX_FIELD_BYTES} bytes",
                    self._name,
                )

    def _part_end(self) -> None:
        if self._is_file:
            self._handle.close()
            self._handle = None
        elif self._name is not None:
            if self._name in self.fields:
                raise APIError(422, "invalid_upload", f"form field {self._name!r} is repeated", self._name)
            try:
                self.fields[self._name] = self._buffer.decode("utf-8")
            except UnicodeDecodeError:
                raise APIError(422, "invalid_upload", f"form field {self._name!r} is not UTF-8", self._name) from None

    def discard(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None
        if self.file_path is not None:
            with contextlib.suppress(FileNotFoundError):
                self.file_path.unlink()


async def _receive_upload(request: Request, tmp_dir: Path, limit: int) -> _UploadParser:
    content_type, params = parse_options_header(request.headers.get("content-type", ""))
    if content_type != b"multipart/form-data" or not params.get(b"boundary"):
        raise APIError(415, "unsupported_media_type", "send the file as multipart/form-data", "body")
    upload = _UploadParser(tmp_dir, limit)
    try:
        parser = MultipartParser(params[b"boundary"], upload.callbacks())  # type: ignore[arg-type]
    except Exception:
        raise APIError(422, "invalid_upload", "the multipart boundary is invalid", "body") from None
    try:
        async for chunk in request.stream():
            if chunk:
                parser.write(chunk)
        parser.finalize()
    except APIError:
        upload.discard()
        raise
    except Exception as exc:  # python-multipart's parse errors: the body is not valid multipart
        upload.discard()
        raise APIError(
            422, "invalid_upload", f"the multipart body is malformed ({type(exc).__name__})", "body"
        ) from None
    if upload._handle is not None:  # the body ended inside the file part
        upload.discard()
        raise APIError(422, "invalid_upload", "the multipart body ended before the file did", "file")
    return upload


def _check_upload_budget(path: Path, options: dict[str, Any], budget: int) -> None:
    """422 now for a kernel-JSON upload whose faces would mesh over the triangle budget (:mod:`service.budget`).

    Its faces are at hand and estimating them is cheap, so the upload is refused at submission instead
    of failing as a job. A file that does not parse as a model is left to the job, which reports what
    is wrong with it; the job checks the budget again, for uploads too large to read here.
    """
    from service.model import model_from_json

    try:
        with CollectorPause():
            model = model_from_json(orjson.loads(path.read_bytes()))
    except (ValueError, RecursionError):  # not JSON, not a model (ModelError, GeometryError): the job says why
        return
    check_document_budget(model, float(options.get("tolerance", 0.01)), bool(options.get("relative")), budget)


def job_view(job: Job) -> dict[str, Any]:
    links = {"self": f"/v1/jobs/{job.id}", "result": f"/v1/jobs/{job.id}/result"}
    result = None
    if job.status is JobStatus.SUCCEEDED and job.result and "export" in job.result:
        exported = job.result["export"]
        result = {
            "model_id": job.result["model_id"],
            "model_url": f"/v1/models/{job.result['model_id']}",
            "download_url": links["result"],
            "format": exported["format"],
            "media_type": exported["media_type"],
            "size": exported["size"],
            "report": job.result.get("report", {}),
        }
    return {
        "id": job.id,
        "kind": job.kind,
        "status": str(job.status),
        "progress": {"phase": job.phase, "fraction": round(job.progress, 4)},
        "stage": job.stage,
        "created_at": job.created_at,
        "started_at": job.started_at,
        "finished_at": job.finished_at,
        "error": None if job.error is None else job.error.to_dict(),
        "result": result,
        "source": job.params.get("source"),
        "target": job.params.get("target"),
        "links": links,
    }


def submit_job(
    services: Any, kind: str, params: dict[str, Any], request_id: str | None, job_id: str | None = None
) -> JSON:
    try:
        job = services.runner.submit(kind, params, request_id, job_id)
    except EXECUTION_ERRORS as exc:  # too many jobs (429), the backend unable to take one (503)
        raise execution_error(exc, request_id=request_id) from None
    return JSON({"job": job_view(job)}, status_code=202, headers={"Location": f"/v1/jobs/{job.id}"})


@router.post(
    "/v1/conversions",
    operation_id="createConversion",
    status_code=202,
    response_model=JobEnvelope,
    summary="Upload a CAD file and convert it (asynchronous)",
    responses=error_responses(413, 415, 429, 503),
    openapi_extra={"requestBody": {"required": True, "content": {"multipart/form-data": {"schema": _form_schema()}}}},
)
async def create_conversion(request: Request, services: ServicesDep, request_id: RequestIdDep) -> JSON:
    """Stream the file in, store it under its sha256, start a job; poll ``Location`` for progress.

    The upload also becomes a model (the job's ``result.model_id``), to export again in other formats.
    """
    settings = services.settings
    upload = await _receive_upload(request, settings.tmp_dir, settings.max_upload_bytes)
    try:
        if upload.file_path is None:
            raise APIError(422, "validation_error", "file: the form needs a file part named 'file'", "file")
        if upload.size == 0:
            raise APIError(422, "validation_error", "file: the file is empty", "file")
        try:
            form = ConversionForm.model_validate(upload.fields)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = loc_to_field(first.get("loc", ()))
            raise APIError(422, "validation_error", f"{where}: {first.get('msg')}", where) from None
        source = form.source
        if source is None:
            try:
                source = format_from_filename(upload.filename or "")
            except ExchangeError:
                raise APIError(
                    422,
                    "validation_error",
                    f"file: cannot tell the format from the file name {upload.filename!r}; send a 'source' field",
                    "source",
                ) from None
            if not FORMATS[source].can_import:
                raise APIError(422, "validation_error", f"source: {source} files cannot be imported", "source")
        try:
            normalized = normalize_options(form.target, form.options())
        except ExchangeError as exc:
            raise field_error(exc, None, code="invalid_option") from None
        if source == "json" and FORMATS[form.target].mesh and upload.size <= settings.body_limit:
            assert upload.file_path is not None
            # Parsed like a large JSON body: in a thread, with the other large bodies' turn-taking.
            async with request.app.state.json_limits.semaphore():
                await run_in_threadpool(_check_upload_budget, upload.file_path, normalized, settings.max_triangles)
        key = repository.upload_key(upload.sha256.hexdigest())
        storage = services.storage
        if storage.exists(key):
            upload.discard()
        else:
            assert upload.file_path is not None
            storage.put_file(key, upload.file_path)
    except BaseException:
        upload.discard()
        raise
    # Names enter here (the form field, else the upload's file name): made printable and bounded once.
    raw_name = form.name or (Path(upload.filename).stem if upload.filename else "")
    name = sanitize_name(raw_name, fallback="") or None
    job_id = str(uuid.uuid4())
    params = {
        "upload_key": key,
        "source": source,
        "target": form.target,
        "options": normalized,
        "name": name,
        "result_key": tasks.job_result_key(job_id, form.target),
        "max_triangles": settings.max_triangles,  # the budget travels with the job to whichever worker runs it
    }
    return submit_job(services, "convert", params, request_id, job_id)


JobIdPath = Annotated[str, PathParam(pattern=JOB_ID, description="The job's UUID.")]


@router.get("/v1/jobs/{job_id}", operation_id="getJob", response_model=JobResponse, summary="A job's status")
def get_job(job_id: JobIdPath, runner: RunnerDep) -> JSON:
    """Status, progress (phase and fraction 0..1) and stage while it runs; the result or the error once it ended."""
    job = runner.get(job_id)
    if job is None:
        raise APIError(404, "not_found", f"no job {job_id}", "job_id")
    return JSON(job_view(job))


@router.get(
    "/v1/jobs/{job_id}/result",
    operation_id="getJobResult",
    response_class=Response,
    summary="Download a finished conversion",
    responses={
        200: {
            "content": {
                **{info.media_type: {"schema": {"type": "string", "format": "binary"}}
                   for info in FORMATS.values() if info.can_export},
                BUNDLE_MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}},
            },
            "description": "The converted file; an OBJ with colours comes as a ZIP of model.obj and model.mtl.",
        },
        **error_responses(409, 410),
    },
)
def get_job_result(job_id: JobIdPath, services: ServicesDep) -> Response:
    """409 while the job has not succeeded (``not_ready`` or ``job_failed``)."""
    job = services.runner.get(job_id)
    if job is None:
        raise APIError(404, "not_found", f"no job {job_id}", "job_id")
    if not job.status.finished:
        raise APIError(
            409, "not_ready", f"the job is {job.status}; poll /v1/jobs/{job_id}", "job_id", {"Retry-After": "1"}
        )
    if job.status is JobStatus.FAILED or not job.result or "export" not in job.result:
        message = job.error.message if job.error else "the job has no file"
        raise APIError(409, "job_failed", f"the job failed: {message}", "job_id")
    exported = job.result["export"]
    stem = job.params.get("name") or "converted"
    filename = "".join(c if c.isalnum() or c in "._-" else "_" for c in stem)[:100] + exported["extension"]
    storage = services.storage
    try:
        path = storage.local_path(exported["key"])
        if path is not None:
            return FileResponse(path, media_type=exported["media_type"], filename=filename)
        data = storage.get_bytes(exported["key"])
    except NotFound:
        # Only an operator pruning the storage removes a job's own copy (tasks.convert); say so, without the key.
        raise APIError(
            410, "result_gone", "the job's file is no longer stored; convert the file again", "job_id"
        ) from None
    # As FileResponse writes it: a header is latin-1, so a name that needs quoting goes percent-encoded (RFC 6266).
    quoted = quote(filename)
    disposition = (f'attachment; filename="{filename}"' if quoted == filename
                   else f"attachment; filename*=utf-8''{quoted}")
    return Response(
        data,
        media_type=exported["media_type"],
        headers={"Content-Disposition": disposition},
    )


@router.get("/v1/jobs", operation_id="listJobs", response_model=JobList, summary="Recent jobs")
def list_jobs(
    runner: RunnerDep,
    limit: Annotated[int, Query(ge=1, le=100, description="How many, newest first.")] = 20,
    status: Annotated[Literal["queued", "running", "succeeded", "failed"] | None, Query()] = None,
) -> JSON:
    jobs = runner.list(limit, None if status is None else JobStatus(status))
    return JSON({"jobs": [job_view(job) for job in jobs]})


# -- tests only: registered by create_app when KNOTWORK_TEST_TASKS=1 --------------
class TestJobRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: str
    params: dict[str, Any] = Field(default_factory=dict)


test_router = APIRouter(prefix="/v1/_test", tags=["tests"], route_class=StrictJSONRoute, include_in_schema=False)


@test_router.post("/jobs", status_code=202)
def submit_test_job(body: TestJobRequest, services: ServicesDep, request_id: RequestIdDep) -> JSON:
    """Submit a test task (``test_crash``, ``test_sleep``...) as a job."""
    from service.tasks import TEST_TASKS

    if body.kind not in TEST_TASKS:
        raise APIError(422, "validation_error", f"kind must be one of {', '.join(sorted(TEST_TASKS))}", "kind")
    return submit_job(services, body.kind, body.params, request_id)


@test_router.post("/tasks/{name}")
async def run_test_task(name: str, body: dict[str, Any], services: ServicesDep, request_id: RequestIdDep) -> JSON:
    """Run a test task synchronously, as the synchronous OpenCascade routes do."""
    from service.tasks import TEST_TASKS

    if name not in TEST_TASKS:
        raise APIError(404, "not_found", f"no test task {name}", "name")
    return JSON(await services.run_task(name, body, request_id=request_id))
