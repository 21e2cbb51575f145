"""Settings of the REST service, read from ``KNOTWORK_*`` environment variables.

Every limit has a safe default, so ``knotwork serve`` on a fresh machine is a
working, bounded service: files and the SQLite job table under ``./var``, no
external server. ``Settings()`` reads the environment; tests and the command
line pass overrides as keyword arguments (``Settings(data_dir=tmp_path)``).
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

MiB = 1024 * 1024


class Settings(BaseSettings):
    """Configuration of one Knotwork service process.

    Limits are enforced before any work starts: a body over a size limit gets
    413, a request over a count limit (points, parameters, control points,
    triangles) gets 422 naming the field, a full queue gets 503 (synchronous
    OpenCascade routes) or 429 (jobs).
    """

    model_config = SettingsConfigDict(env_prefix="KNOTWORK_", extra="ignore", frozen=True)

    # -- where and how to serve ------------------------------------------
    host: str = Field(default="127.0.0.1", description="Interface `knotwork serve` binds.")
    port: int = Field(default=8000, ge=0, le=65535, description="TCP port `knotwork serve` binds (0 picks a free one).")
    data_dir: Path = Field(
        default=Path("var"), description="Uploads, models, exports and the job table (SQLite) live here."
    )
    api_key: SecretStr | None = Field(
        default=None,
        description="When set, every API route but /healthz requires this value in the `X-API-Key` header "
        "(the playground's page and static files stay open; the page asks for the key).",
    )
    log_level: str = Field(default="info", description="Python logging level of the JSON logs.")

    # -- OpenCascade worker processes ------------------------------------
    workers: int = Field(default=2, ge=1, le=64, description="Persistent worker processes for OpenCascade work.")
    prestart_workers: bool = Field(
        default=True,
        description="Start the worker processes (and load the kernel's compiled code) with the server; false "
        "starts them on the first OpenCascade task.",
    )
    queue_size: int = Field(
        default=32, ge=1, description="Tasks waiting for a worker beyond which new synchronous work gets 503."
    )
    task_time_limit: float = Field(
        default=60.0,
        gt=0,
        description="Seconds a synchronous task (export, verify, mesh) may run before its worker is killed.",
    )
    job_time_limit: float = Field(
        default=600.0,
        gt=0,
        description="Seconds a conversion job may run before its worker is killed and the job fails.",
    )
    worker_memory_limit_mib: int = Field(
        default=4096, ge=0, description="Address-space limit of each worker (RLIMIT_AS) in MiB; 0 leaves it unlimited."
    )
    max_concurrent_jobs: int = Field(default=8, ge=1, description="Jobs queued or running at once; more get 429.")

    # -- request limits ---------------------------------------------------
    max_upload_bytes: int = Field(
        default=256 * MiB, ge=1, description="Largest upload to /v1/conversions (bytes), 413 above."
    )
    max_body_bytes: int = Field(default=32 * MiB, ge=1, description="Largest JSON request body (bytes), 413 above.")
    max_points: int = Field(default=100_000, ge=1, description="Data points per fit request.")
    max_params: int = Field(
        default=1_000_000, ge=1, description="Parameters per evaluation request (counting derivatives)."
    )
    max_control_points: int = Field(default=250_000, ge=1, description="Control points per curve or surface.")
    max_triangles: int = Field(default=2_000_000, ge=1, description="Triangle budget of one tessellation or mesh.")
    max_verify_samples: int = Field(default=10_000, ge=1, description="Samples per /v1/verify request.")

    # -- scale-out backend (issue 6) ---------------------------------------
    broker_url: str | None = Field(
        default=None,
        description="Celery broker (redis://...) of the scale-out job backend; unset runs jobs in the embedded pool.",
    )
    storage_url: str | None = Field(
        default=None,
        description="Object storage of the scale-out backend (fsspec URL, e.g. s3://bucket/prefix); "
        "unset stores under data_dir/storage.",
    )
    job_ttl: float = Field(
        default=7 * 24 * 3600.0,
        gt=0,
        description="Scale-out backend: seconds a job record (status, progress, result, error) is kept in Redis "
        "after its last change (for a finished job: after it finished); then GET /v1/jobs/{id} answers 404.",
    )
    job_max_deliveries: int = Field(
        default=3,
        ge=1,
        le=100,
        description="Scale-out backend: times a job may be started; a job whose worker process died this many "
        "times fails (worker_crashed) instead of being redelivered again.",
    )
    broker_visibility_timeout: float = Field(
        default=3600.0,
        gt=0,
        description="Scale-out backend: seconds after which Redis hands a job whose worker node vanished "
        "(SIGKILL, power loss) to another worker; must exceed job_time_limit.",
    )
    soft_time_limit: float = Field(
        default=0.9,
        gt=0,
        le=1,
        description="Scale-out backend: fraction of a task's time limit after which Celery asks it to stop "
        "(a clean timeout failure) before the hard limit kills its process; 1 disables the soft limit.",
    )
    sync_queue_timeout: float = Field(
        default=30.0,
        gt=0,
        description="Scale-out backend: seconds a synchronous OpenCascade task may wait for a Celery worker "
        "before the request gets 503.",
    )
    worker_max_tasks_per_child: int = Field(
        default=200,
        ge=0,
        description="Scale-out backend: tasks after which a worker process is replaced (against OpenCascade "
        "leaks); 0 never.",
    )
    worker_max_memory_per_child_mib: int = Field(
        default=2048,
        ge=0,
        description="Scale-out backend: resident memory (MiB) after which a worker process is replaced once "
        "its task ends; 0 never.",
    )

    # -- tests only --------------------------------------------------------
    test_tasks: bool = Field(
        default=False,
        description="TESTS ONLY. Registers tasks that crash or hang their worker and the hidden /v1/_test routes "
        "that submit them. Never enable in production.",
    )

    @field_validator("log_level")
    @classmethod
    def _level(cls, value: str) -> str:
        level = value.upper()
        if level not in ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"):
            raise ValueError(f"log_level must be debug, info, warning, error or critical, got {value!r}")
        return level

    @field_validator("broker_url")
    @classmethod
    def _broker(cls, value: str | None) -> str | None:
        if value is not None and not value.startswith(("redis://", "rediss://", "unix://")):
            raise ValueError(f"broker_url must be a Redis URL (redis://host:port/db), got {value!r}")
        return value or None

    @model_validator(mode="after")
    def _visibility(self) -> Settings:
        # Redis redelivers an unacknowledged job after the visibility timeout even when its worker is still
        # running it; a job must therefore always end (hard limit) before the timeout.
        if self.broker_url and self.broker_visibility_timeout <= self.job_time_limit:
            raise ValueError(
                f"broker_visibility_timeout ({self.broker_visibility_timeout:g} s) must exceed job_time_limit "
                f"({self.job_time_limit:g} s), or a running job would be handed to a second worker"
            )
        return self

    @property
    def storage_dir(self) -> Path:
        """Local object storage root (the embedded backend's)."""
        return self.data_dir / "storage"

    @property
    def jobs_db(self) -> Path:
        """The embedded job table."""
        return self.data_dir / "jobs.sqlite3"

    @property
    def tmp_dir(self) -> Path:
        """Uploads in flight (same file system as the storage, so a finished upload is renamed, not copied)."""
        return self.data_dir / "tmp"

    @property
    def api_key_value(self) -> str | None:
        return None if self.api_key is None else self.api_key.get_secret_value()


def knotwork_version() -> str:
    """The package version (``service.__version__``; the installed metadata when ``service`` is a namespace)."""
    try:
        from service import __version__

        return str(__version__)
    except ImportError:
        try:
            return importlib.metadata.version("knotwork")
        except importlib.metadata.PackageNotFoundError:
            return "0+unknown"
