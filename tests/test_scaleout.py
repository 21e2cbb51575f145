"""The scale-out backend for real: a ``redis-server`` started here, two ``knotwork worker`` processes (Celery
prefork, one process each) and a ``knotwork serve`` API process (uvicorn), sharing a storage directory.

* 20 conversions of corpus STEP files to STL, GLB and IGES through the API all succeed, on both workers, with
  the same bytes as the embedded backend (IGES files carry the export time in their global section: those two
  date fields are masked, nothing else is).
* Job records live in Redis: a job submitted by one node (this test process) is read through another (the API
  process), and expires after its ``job_ttl``, not before.
* Faults: a pool process SIGKILLed while converting, and a whole worker node SIGKILLed while holding a job; each
  job is redelivered, succeeds once, and leaves one result. Soft and hard time limits fail a job with a clear
  error and the pool recovers; a job that keeps killing its worker fails after ``job_max_deliveries``.
* Identical jobs compute their result once. Synchronous OpenCascade routes run on the workers (the API process
  never loads OpenCascade) and jump the queue of jobs. With Redis down, new jobs get 503 and kernel routes work.

The test tasks (``test_sleep``, ``test_crash``, ``test_echo``, and the Celery-only ``test_hang`` that ignores the
soft limit) exist only with ``KNOTWORK_TEST_TASKS=1``.
"""

from __future__ import annotations

import io
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import pytest
import trimesh

sys.path.insert(0, str(Path(__file__).parent / "api"))

from api_helpers import CORPUS, LiveServer, error_of, make_client  # noqa: E402

from geometry import primitives  # noqa: E402
from service.execution.celery.client import CeleryExecutor, create_runner  # noqa: E402
from service.execution.celery.store import RedisJobStore  # noqa: E402
from service.execution.contract import TaskInvalid, TaskTimeout, WorkerCrashed  # noqa: E402
from service.settings import Settings  # noqa: E402
from service.storage import LocalStorage  # noqa: E402

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]

#: 20 conversions: (corpus file, target).
CASES: list[tuple[str, str]] = [
    ("cube-10x10mm_Cube_10x10.stp", "stl"),
    ("cube-10x10mm_Cube_10x10.stp", "glb"),
    ("cube-10x10mm_Cube_10x10.stp", "iges"),
    ("cube-units_cube-mm.step", "stl"),
    ("cube-units_cube-mm.step", "glb"),
    ("cube-units_cube-mm.step", "iges"),
    ("cube-units_cube-in.step", "stl"),
    ("cube-units_cube-in.step", "glb"),
    ("cube-units_cube-m.step", "stl"),
    ("conical-surface_conical-surface.step", "stl"),
    ("conical-surface_conical-surface.step", "glb"),
    ("conical-surface_conical-surface.step", "iges"),
    ("rounded-cube_rounded-cube.step", "stl"),
    ("rounded-cube_rounded-cube.step", "glb"),
    ("rounded-cube_rounded-cube.step", "iges"),
    ("cax-if_sg1-c5-214.stp", "stl"),
    ("cax-if_sg1-c5-214.stp", "glb"),
    ("cax-if_sg1-c5-214.stp", "iges"),
    ("cax-if_io1-tu-203.stp", "stl"),
    ("cax-if_io1-tu-203.stp", "iges"),
]

#: The IGES global section's dates (file generation, last change) as written: ``15HYYYYMMDD.HHNNSS``.
IGES_DATE = re.compile(rb"15H\d{8}\.\d{6}")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class RedisServer:
    """``redis-server`` on a free loopback port, in memory only (no RDB, no AOF)."""

    def __init__(self, log_dir: Path) -> None:
        self.port = free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        self.log_path = log_dir / f"redis-{self.port}.log"
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> RedisServer:
        import redis

        executable = "redis-server"
        if subprocess.run(["sh", "-c", f"command -v {executable}"], capture_output=True).returncode != 0:
            pytest.fail("redis-server is not installed: run scripts/system-packages.sh (make test does)")
        self.process = subprocess.Popen(
            [executable, "--port", str(self.port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no",
             "--maxmemory-policy", "noeviction", "--logfile", str(self.log_path)],
            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
        )
        client = redis.Redis(port=self.port, socket_connect_timeout=1)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                if client.ping():
                    return self
            except redis.ConnectionError:
                time.sleep(0.05)
        raise RuntimeError("redis-server did not start")

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5)


class WorkerNode:
    """``knotwork worker --concurrency 1`` as a real process (its own session, so SIGKILL takes its pool too)."""

    def __init__(self, name: str, env: dict[str, str], log_dir: Path) -> None:
        self.name = name
        self.env = env
        self.log_path = log_dir / f"worker-{name.split('@')[0]}.log"
        self.process: subprocess.Popen[bytes] | None = None
        self._log: Any = None

    def start(self) -> WorkerNode:
        self._log = open(self.log_path, "ab")  # noqa: SIM115 (closed in stop)
        self.process = subprocess.Popen(
            [sys.executable, "-m", "service.cli", "worker", "--concurrency", "1", "--hostname", self.name],
            cwd=ROOT, env=self.env, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True,
        )
        return self

    def wait_ready(self, store: RedisJobStore, timeout: float = 120.0) -> None:
        assert self.process is not None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"worker {self.name} exited:\n{self.log()[-3000:]}")
            if any(w["node"] == self.name and w["pid"] == self.process.pid for w in store.workers()):
                return
            time.sleep(0.1)
        raise RuntimeError(f"worker {self.name} did not become ready:\n{self.log()[-3000:]}")

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def kill(self) -> None:
        """SIGKILL the whole node: main process and pool processes at once (a machine that vanished)."""
        assert self.process is not None
        os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(10)

    def stop(self) -> None:
        if self.process is None:
            return
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)  # Celery's warm shutdown
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.process.pid, signal.SIGKILL)  # any pool process left behind
        except ProcessLookupError:
            pass
        self.process.wait(10)
        if self._log is not None:
            self._log.close()


class Cluster:
    def __init__(self, redis_server: RedisServer, root: Path) -> None:
        self.redis = redis_server
        self.root = root
        self.storage_dir = root / "storage"
        self.env = {
            **os.environ,
            "KNOTWORK_BROKER_URL": redis_server.url,
            "KNOTWORK_STORAGE_URL": f"file://{self.storage_dir}",
            "KNOTWORK_TEST_TASKS": "1",
            "KNOTWORK_LOG_LEVEL": "info",
            "KNOTWORK_JOB_TIME_LIMIT": "12",
            # The visibility timeout is derived: job time limit + margin = 15 s, so a node that vanished hands
            # its job over within the test.
            "KNOTWORK_BROKER_VISIBILITY_MARGIN": "3",
            "KNOTWORK_MAX_QUEUED_JOBS": "64",
            "KNOTWORK_TASK_TIME_LIMIT": "30",
        }
        self.store = RedisJobStore(redis_server.url)
        self.workers = [WorkerNode(f"w{i}@scaleout", self.env, root) for i in (1, 2)]
        self.api = LiveServer(root / "api", root, env=self.env)

    def worker(self, name: str) -> WorkerNode:
        return next(w for w in self.workers if w.name == name)

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.api.url, timeout=120)

    def runner(self, **overrides: Any) -> Any:
        """A second API node in this test process (its own settings, the same Redis)."""
        options: dict[str, Any] = {"max_queued_jobs": 64, **overrides}
        settings = Settings(
            broker_url=self.redis.url, storage_url=f"file://{self.storage_dir}", data_dir=self.root / "node2",
            test_tasks=True, **options,
        )
        runner = create_runner(settings, LocalStorage(self.storage_dir))
        runner.start()
        return runner


@pytest.fixture(scope="module")
def redis_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RedisServer]:
    server = RedisServer(tmp_path_factory.mktemp("redis")).start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def cluster(redis_server: RedisServer, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    if not CORPUS.is_dir():
        pytest.skip(f"the shared CAD corpus is not at {CORPUS}")
    nodes = Cluster(redis_server, tmp_path_factory.mktemp("cluster"))
    try:
        for worker in nodes.workers:
            worker.start()
        for worker in nodes.workers:
            worker.wait_ready(nodes.store)
        nodes.api.__enter__()
        health = nodes.api.wait_ready()
        assert health["jobs"] == "celery" and health["workers"]["alive"] == 2, health
        yield nodes
    finally:
        code = nodes.api.stop()
        nodes.api._log.close()
        for worker in nodes.workers:
            worker.stop()
        nodes.store.close()
    assert code == 0, nodes.api.log()[-3000:]
    assert "Traceback" not in nodes.api.log()


# -- helpers ---------------------------------------------------------------------------------
def upload(client: Any, name: str, target: str, **fields: Any) -> dict[str, Any]:
    data = (CORPUS / name).read_bytes()
    response = client.post("/v1/conversions", files={"file": (name, data)},
                           data={"target": target, **{k: str(v) for k, v in fields.items()}})
    assert response.status_code == 202, response.text
    return dict(response.json()["job"])


def wait_for(client: Any, job_id: str, timeout: float = 180.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        response = client.get(f"/v1/jobs/{job_id}")
        assert response.status_code == 200, response.text
        job = response.json()
        if job["status"] in ("succeeded", "failed"):
            return dict(job)
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish: {job}")


def wait_record(store: RedisJobStore, job_id: str, timeout: float = 120.0, **want: str) -> dict[str, str]:
    """The job's record once every field in ``want`` has the given value."""
    deadline = time.monotonic() + timeout
    record: dict[str, str] = {}
    while time.monotonic() < deadline:
        record = store.raw(job_id)
        if all(record.get(k) == v for k, v in want.items()):
            return record
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} never had {want}: {record}")


def convert_all(client: Any, cases: list[tuple[str, str]]) -> dict[tuple[str, str], bytes]:
    jobs = {case: upload(client, case[0], case[1], tolerance=0.05)["id"] for case in cases}
    files = {}
    for case, job_id in jobs.items():
        done = wait_for(client, job_id)
        assert done["status"] == "succeeded", (case, done)
        response = client.get(done["result"]["download_url"])
        assert response.status_code == 200
        files[case] = response.content
    return files


def comparable(target: str, data: bytes) -> Any:
    """What must match between backends: all the bytes, but the two export dates of an IGES file.

    An IGES file of several parts is compared up to the order of its entities: OpenCascade's
    IGESCAFControl_Writer numbers the name entities (406) of an assembly in the order of the shapes'
    addresses, which differs from process to process (a one-part document is written byte for byte the
    same: test_iges). Then what must match is every line's length, the count of each entity type in the
    directory, and the names the 406 entities carry.
    """
    if target != "iges":
        return data
    masked, count = IGES_DATE.subn(b"15H<export date>", data)
    assert count == 2, "an IGES global section has a generation date and a last-change date"
    lines = masked.splitlines()
    directory = [line for line in lines if line[72:73] == b"D"]
    types = sorted(directory[k][:8].strip() for k in range(0, len(directory), 2))
    names = sorted(re.findall(rb"406,\d+,(\d+H[^,;]*)", masked))
    return len(lines), sorted({len(line) for line in lines}), types, names


def storage_exports(storage_dir: Path, model_id: str) -> list[str]:
    directory = storage_dir / "models" / model_id / "exports"
    return sorted(p.name for p in directory.iterdir() if not p.name.startswith(".")) if directory.is_dir() else []


# -- tests -----------------------------------------------------------------------------------
def test_twenty_conversions_match_the_embedded_backend(cluster: Cluster, tmp_path: Path) -> None:
    with cluster.client() as client:
        scaled = convert_all(client, CASES)
        jobs = client.get("/v1/jobs", params={"limit": 100}).json()["jobs"]
    assert len(scaled) == 20
    records = [cluster.store.raw(job["id"]) for job in jobs if job["kind"] == "convert"]
    assert {r["worker"] for r in records} == {w.name for w in cluster.workers}, "both workers took jobs"
    assert all(r["attempts"] == "1" for r in records)

    with make_client(tmp_path / "embedded", workers=2, max_queued_jobs=64) as embedded:
        assert embedded.app.state.services.backend == "embedded"
        reference = convert_all(embedded, CASES)
    for case in CASES:
        assert comparable(case[1], scaled[case]) == comparable(case[1], reference[case]), case
    # And the files are what they claim to be (read back by an independent reader).
    cube = trimesh.load(io.BytesIO(scaled[("cube-10x10mm_Cube_10x10.stp", "stl")]), file_type="stl")
    assert cube.is_watertight and cube.volume == pytest.approx(1000.0, rel=1e-6)
    glb = trimesh.load(io.BytesIO(scaled[("cube-10x10mm_Cube_10x10.stp", "glb")]), file_type="glb", force="mesh")
    assert glb.volume == pytest.approx(1000.0, rel=1e-5)
    assert scaled[("cube-units_cube-mm.step", "iges")][72:73] == b"S"

    # The API node converted nothing itself: OpenCascade was never loaded into its process.
    maps = Path(f"/proc/{cluster.api.process.pid}/maps").read_text()
    assert "libTKernel" not in maps


def test_job_records_are_shared_and_expire_after_their_ttl(cluster: Cluster) -> None:
    # A second API node with short-lived records. (A record also expires while its job is still queued, so
    # this runs while the pools are idle and warm.)
    runner = cluster.runner(job_ttl=5)
    try:
        job = runner.submit("test_echo", {"value": "expires"})
        with cluster.client() as client:
            done = wait_for(client, job.id)  # read through the other node
            assert done["status"] == "succeeded" and done["kind"] == "test_echo"
            remaining = cluster.store.ttl(job.id)
            assert remaining is not None and 2.0 < remaining <= 5.0
            # Never gone before its time: while Redis still counts down, the record is served.
            while True:
                remaining = cluster.store.ttl(job.id)
                if remaining is None:
                    break
                response = client.get(f"/v1/jobs/{job.id}")
                if cluster.store.ttl(job.id) is None:
                    break  # expired between the two reads
                assert response.status_code == 200, (remaining, response.text)
                time.sleep(0.1)
            gone = client.get(f"/v1/jobs/{job.id}")
            assert gone.status_code == 404 and error_of(gone)["code"] == "not_found"
            listed = client.get("/v1/jobs", params={"limit": 100}).json()["jobs"]
            assert job.id not in {j["id"] for j in listed}
        assert job.id not in [j.id for j in runner.list(100)]
    finally:
        runner.stop()


def test_synchronous_routes_run_on_the_workers_and_jump_the_job_queue(cluster: Cluster) -> None:
    worker_pids = {w.process.pid for w in cluster.workers if w.process}
    with cluster.client() as client:
        echo = client.post("/v1/_test/tasks/test_echo", json={"value": [1, "two"]})
        assert echo.status_code == 200, echo.text
        assert echo.json()["value"] == [1, "two"]
        assert echo.json()["pid"] not in worker_pids | {cluster.api.process.pid}  # a pool process ran it
        # A model made through the API, exported by a worker (the export is cached in the shared storage).
        cube = upload(client, "cube-10x10mm_Cube_10x10.stp", "brep")
        model_id = wait_for(client, cube["id"])["result"]["model_id"]
        step = client.get(f"/v1/models/{model_id}/export/step")
        assert step.status_code == 200 and step.headers["x-knotwork-cache"] == "miss"
        assert step.content.startswith(b"ISO-10303-21;")
        again = client.get(f"/v1/models/{model_id}/export/step")
        assert again.headers["x-knotwork-cache"] == "hit" and again.content == step.content
        mesh = client.get(f"/v1/models/{model_id}/mesh", params={"tolerance": "0.1"})
        assert mesh.status_code == 200 and mesh.json()["triangle_count"] >= 12
        missing = client.get("/v1/models/" + "0" * 64 + "/export/stl")
        assert missing.status_code == 404
        # A kernel model meshed by the kernel's parallel tessellator in a pool process (a process forked from
        # one that had run a parallel region would be killed by libgomp here). OBJ: a kernel model's GLB and
        # STL are made in the API process (service/api/kernel_meshes.py), other mesh formats in a worker.
        torus = client.post("/v1/models", json={"name": "torus", "faces": [primitives.torus(5.0, 1.5).to_dict()]})
        assert torus.status_code == 201, torus.text
        obj = client.get(f"/v1/models/{torus.json()['id']}/export/obj", params={"tolerance": "0.01"})
        assert obj.status_code == 200, obj.text
        ring = trimesh.load(io.BytesIO(obj.content), file_type="obj", force="mesh")
        # A mesh within 0.01 of the surface has a volume within 0.01 x area of the exact 2 pi^2 R r^2.
        assert ring.is_watertight
        assert abs(ring.volume - 2 * math.pi**2 * 5.0 * 1.5**2) <= 0.01 * 4 * math.pi**2 * 5.0 * 1.5

        # Both workers busy, four jobs waiting, three synchronous tasks sent: as processes free up, they take
        # all three before any waiting job (round robin between the queues would run a job after each).
        busy = [client.post("/v1/_test/jobs", json={"kind": "test_sleep", "params": {"seconds": 2.5}}).json()
                ["job"]["id"] for _ in range(6)]
        for job_id in busy[:2]:
            wait_record(cluster.store, job_id, status="running")

        def echo_value(value: int) -> int:
            with cluster.client() as other:
                response = other.post("/v1/_test/tasks/test_echo", json={"value": value})
                assert response.status_code == 200, response.text
                return int(response.json()["value"])

        with ThreadPoolExecutor(3) as threads:
            assert list(threads.map(echo_value, range(3))) == [0, 1, 2]
        waiting = [job_id for job_id in busy[2:] if cluster.store.raw(job_id)["status"] == "queued"]
        assert len(waiting) >= 2, "synchronous tasks waited behind queued jobs"
        for job_id in busy:
            assert wait_for(client, job_id)["status"] == "succeeded"


def test_executor_maps_worker_failures_to_task_errors(cluster: Cluster, tmp_path: Path) -> None:
    settings = Settings(broker_url=cluster.redis.url, data_dir=tmp_path, task_time_limit=20, test_tasks=True)
    executor = CeleryExecutor(settings, LocalStorage(cluster.storage_dir))
    executor.start()
    try:
        assert executor.run("test_echo", {"value": 3})["value"] == 3
        with pytest.raises(TaskInvalid) as invalid:
            executor.run("export", {"model_id": "0" * 64, "format": "stl"})
        assert invalid.value.field == "model_id" and "models/" not in invalid.value.message  # no storage key
        with pytest.raises(TaskTimeout, match="time limit of 2 s$"):  # the soft limit stops it cleanly
            executor.run("test_sleep", {"seconds": 30, "steps": 300}, time_limit=2)
        with pytest.raises(TaskTimeout, match="time limit of 2 s; its worker process was killed"):
            executor.run("test_hang", {"seconds": 30}, time_limit=2)
        # Celery notices a dead pool process within about 5 s (its pool maintenance interval), so this
        # one has a limit well above that.
        with pytest.raises(WorkerCrashed, match="died"):
            executor.run("test_crash", {"signal_number": int(signal.SIGKILL)})
        assert executor.run("test_echo", {"value": 4})["value"] == 4  # the pool recovered
    finally:
        executor.stop()


def test_identical_jobs_compute_their_result_once(cluster: Cluster) -> None:
    with cluster.client() as client:
        first = upload(client, "cax-if_dm1-id-214.stp", "stl", tolerance=0.037)
        second = upload(client, "cax-if_dm1-id-214.stp", "stl", tolerance=0.037)
        done = [wait_for(client, job["id"]) for job in (first, second)]
        assert [d["status"] for d in done] == ["succeeded", "succeeded"]
        files = [client.get(d["result"]["download_url"]).content for d in done]
    assert files[0] == files[1]
    results = [cluster.store.get(job["id"]).result for job in (first, second)]
    assert sorted(r["export"]["cached"] for r in results) == [False, True], "exactly one job exported"
    model_id = results[0]["model_id"]
    assert results[1]["model_id"] == model_id
    assert len([n for n in storage_exports(cluster.storage_dir, model_id) if n.endswith(".stl")]) == 1


#: The phases of a job in the order it goes through them.
PHASE_ORDER = ("queued", "started", "read", "mesh", "write")


def test_job_phases_travel_through_the_redis_record_in_order(cluster: Cluster) -> None:
    with cluster.client() as client:
        job = client.post("/v1/_test/jobs", json={"kind": "test_phases", "params": {"steps": 3, "pause": 0.1}})
        assert job.status_code == 202, job.text
        first = job.json()["job"]
        assert first["progress"] == {"phase": "queued", "fraction": 0.0}
        seen: list[tuple[str, str, float]] = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            answer = client.get(f"/v1/jobs/{first['id']}").json()
            state = (answer["status"], answer["progress"]["phase"], answer["progress"]["fraction"])
            if not seen or seen[-1] != state:
                seen.append(state)
            if answer["status"] in ("succeeded", "failed"):
                break
            time.sleep(0.01)
        # A conversion to a mesh format shows the same on Celery: in order, ending in write with fraction 1.
        # (A file no other test here converts: the cluster's storage is shared, and an import found there is reused.)
        converted = upload(client, "cax-if_as1-tu-203.stp", "glb", tolerance=0.05)
        done = wait_for(client, converted["id"])
    assert seen[-1] == ("succeeded", "write", 1.0), seen
    order = [PHASE_ORDER.index(phase) for _, phase, _ in seen]
    fractions = [fraction for _, _, fraction in seen]
    assert order == sorted(order) and fractions == sorted(fractions), seen  # the late read report changed nothing
    assert {"read", "mesh", "write"} <= {phase for status, phase, _ in seen if status == "running"}, seen
    assert done["status"] == "succeeded", done
    assert done["progress"] == {"phase": "write", "fraction": 1.0}
    assert cluster.store.raw(converted["id"])["phase"] == "write"


def test_a_job_whose_pool_process_is_killed_is_redelivered_and_done_once(cluster: Cluster, tmp_path: Path) -> None:
    with cluster.client() as client:
        job = upload(client, "cax-if_as1-oc-214.stp", "stl", tolerance=0.05)
        # Kill the process while it imports (18 solids: about a second of OpenCascade work).
        record = wait_record(cluster.store, job["id"], stage="importing step")
        os.kill(int(record["pid"]), signal.SIGKILL)
        done = wait_for(client, job["id"])
        assert done["status"] == "succeeded", done
        record = cluster.store.raw(job["id"])
        assert record["attempts"] == "2" and int(record["pid"]) != 0
        stl = client.get(done["result"]["download_url"]).content
        listed = [j for j in client.get("/v1/jobs", params={"limit": 100}).json()["jobs"] if j["id"] == job["id"]]
        assert len(listed) == 1 and listed[0]["status"] == "succeeded"
    model_id = done["result"]["model_id"]
    assert len([n for n in storage_exports(cluster.storage_dir, model_id) if n.endswith(".stl")]) == 1
    with make_client(tmp_path / "embedded", workers=1) as embedded:
        reference = convert_all(embedded, [("cax-if_as1-oc-214.stp", "stl")])
    assert stl == reference[("cax-if_as1-oc-214.stp", "stl")]
    mesh = trimesh.load(io.BytesIO(stl), file_type="stl")
    assert mesh.volume == pytest.approx(done["result"]["report"]["import"]["volume"], rel=5e-3)


def test_a_job_of_a_vanished_worker_node_goes_to_the_other_node(cluster: Cluster) -> None:
    # The visibility timeout is not set: it is derived from the job time limit (12 s) and the margin (3 s).
    # Before issue 10 it defaulted to one hour whatever the job time limit.
    settings = Settings(broker_url=cluster.redis.url, job_time_limit=12, broker_visibility_margin=3)
    assert settings.broker_visibility_timeout is None and settings.visibility_timeout == 15
    sweep = max(1, min(60, int(settings.visibility_timeout / 20)))  # how often a worker looks (execution.celery.app)
    with cluster.client() as client:
        job = client.post("/v1/_test/jobs", json={"kind": "test_sleep", "params": {"seconds": 3}}).json()["job"]
        record = wait_record(cluster.store, job["id"], status="running")
        delivered = time.monotonic()  # within the 20 ms of wait_record's polling after the worker took it
        holder = cluster.worker(record["worker"])
        other = next(w for w in cluster.workers if w is not holder)
        holder.kill()  # the whole node: main process and pool, at once
        # Redis keeps the message unacknowledged until the visibility timeout, then the other node's sweep
        # puts it back on the queue: the job starts again within job_time_limit + margin (+ one sweep).
        wait_record(cluster.store, job["id"], timeout=120, attempts="2")
        redelivered = time.monotonic() - delivered
        assert redelivered <= settings.visibility_timeout + sweep + 10, redelivered  # 10 s for a loaded machine
        done = wait_for(client, job["id"], timeout=120)
        assert done["status"] == "succeeded", done
        record = cluster.store.raw(job["id"])
        assert record["worker"] == other.name and record["attempts"] == "2"
    holder.start().wait_ready(cluster.store)


def test_time_limits_fail_the_job_clearly_and_the_pool_recovers(cluster: Cluster) -> None:
    runner = cluster.runner(job_time_limit=3)
    try:
        soft = runner.submit("test_sleep", {"seconds": 30, "steps": 300})
        hard = runner.submit("test_hang", {"seconds": 30})
        with cluster.client() as client:
            soft_done, hard_done = wait_for(client, soft.id), wait_for(client, hard.id)
            assert soft_done["status"] == "failed" and soft_done["error"]["code"] == "timeout"
            assert "soft time limit of 2.7 s" in soft_done["error"]["message"]
            assert hard_done["status"] == "failed" and hard_done["error"] == {
                "code": "timeout",
                "message": "the job did not finish within its time limit of 3 s; its worker process was killed "
                "and replaced",
                "field": None,
            }
            assert cluster.store.raw(hard.id)["attempts"] == "1"  # a timeout is not redelivered
            # Both pools work again.
            echoes = [runner.submit("test_echo", {"value": i}) for i in range(4)]
            assert all(wait_for(client, e.id)["status"] == "succeeded" for e in echoes)
            health = client.get("/healthz").json()
            assert health["status"] == "ok" and health["workers"]["alive"] == 2
            assert 'knotwork_worker_restarts_total{reason="timeout"}' in client.get("/metrics").text
    finally:
        runner.stop()


def test_a_job_that_keeps_killing_its_worker_fails_after_its_deliveries(cluster: Cluster) -> None:
    with cluster.client() as client:
        response = client.post("/v1/_test/jobs", json={"kind": "test_crash",
                                                        "params": {"signal_number": int(signal.SIGKILL)}})
        done = wait_for(client, response.json()["job"]["id"])
        assert done["status"] == "failed" and done["error"]["code"] == "worker_crashed"
        assert "died 3 times" in done["error"]["message"]
        record = cluster.store.raw(done["id"])
        assert record["attempts"] == "4"  # three runs, and the delivery that gave up
        assert client.post("/v1/_test/tasks/test_echo", json={"value": 1}).status_code == 200


def test_failed_conversion_keeps_its_error_message(cluster: Cluster) -> None:
    with cluster.client() as client:
        response = client.post("/v1/conversions", files={"file": ("broken.step", b"ISO-10303-21;\nHEADER;\n")},
                               data={"target": "stl"})
        assert response.status_code == 202
        done = wait_for(client, response.json()["job"]["id"])
        assert done["status"] == "failed" and done["error"]["code"] == "invalid_file"
        assert done["error"]["message"] and done["error"]["field"] == "file"
        result = client.get(f"/v1/jobs/{done['id']}/result")
        assert result.status_code == 409 and done["error"]["message"] in error_of(result)["message"]


def _store_upload(cluster: Cluster, data: bytes) -> str:
    import hashlib

    key = f"uploads/{hashlib.sha256(data).hexdigest()}"
    LocalStorage(cluster.storage_dir).put_bytes(key, data)
    return key


def _convert_params(upload_key: str, job_id: str, tolerance: float, max_triangles: int) -> dict[str, Any]:
    from service import exchange, tasks

    return {"upload_key": upload_key, "source": "json", "target": "stl",
            "options": exchange.normalize_options("stl", {"tolerance": tolerance}), "name": "torus",
            "result_key": tasks.job_result_key(job_id, "stl"), "max_triangles": max_triangles}


def test_the_triangle_budget_and_the_result_key_travel_with_the_job(cluster: Cluster) -> None:
    # What the API node puts in a job's parameters is what the Celery worker enforces and writes.
    import json
    import uuid

    torus = json.dumps({"type": "model", "name": "torus", "faces": [primitives.torus(5.0, 1.5).to_dict()]})
    upload = _store_upload(cluster, torus.encode())
    runner = cluster.runner()
    try:
        refused_id = str(uuid.uuid4())
        refused = runner.submit("convert", _convert_params(upload, refused_id, 1e-5, 500), job_id=refused_id)
        fine_id = str(uuid.uuid4())
        fine = runner.submit("convert", _convert_params(upload, fine_id, 0.01, 2_000_000), job_id=fine_id)
        with cluster.client() as client:
            failed = wait_for(client, refused.id)
            assert failed["status"] == "failed" and failed["error"]["code"] == "limit_exceeded", failed
            assert "above the budget of 500" in failed["error"]["message"]
            done = wait_for(client, fine.id)
            assert done["status"] == "succeeded", done
            assert cluster.store.get(fine.id).result["export"]["key"] == f"jobs/{fine_id}/result.stl"
            first = client.get(done["result"]["download_url"])
            # The shared model goes; the job's own copy stays (in the storage every node shares).
            assert client.delete(f"/v1/models/{done['result']['model_id']}").status_code == 204
            again = client.get(done["result"]["download_url"])
            assert again.status_code == 200 and again.content == first.content
    finally:
        runner.stop()
    ring = trimesh.load(io.BytesIO(first.content), file_type="stl")
    assert abs(ring.volume - 2 * math.pi**2 * 5.0 * 1.5**2) <= 0.01 * 4 * math.pi**2 * 5.0 * 1.5


def test_the_queue_depth_is_counted_over_the_cluster(cluster: Cluster) -> None:
    from service.execution.contract import JobLimitReached

    runner = cluster.runner(max_queued_jobs=2)
    try:
        sleepers = [runner.submit("test_sleep", {"seconds": 3}) for _ in range(2)]
        for sleeper in sleepers:  # both worker nodes busy
            wait_record(cluster.store, sleeper.id, status="running")
        waiting = [runner.submit("test_echo", {"value": i}) for i in range(2)]
        with pytest.raises(JobLimitReached, match="2 jobs are already waiting for a worker"):
            runner.submit("test_echo", {"value": 3})
        with cluster.client() as client:
            assert all(wait_for(client, j.id)["status"] == "succeeded" for j in sleepers + waiting)
        assert runner.submit("test_echo", {"value": 4})  # the queue drained: taken again
    finally:
        runner.stop()


def test_redis_down_gives_503_for_jobs_and_kernel_routes_keep_serving(tmp_path: Path) -> None:
    redis_server = RedisServer(tmp_path).start()
    env = {"KNOTWORK_BROKER_URL": redis_server.url, "KNOTWORK_STORAGE_URL": f"file://{tmp_path / 'storage'}"}
    try:
        with LiveServer(tmp_path / "api", tmp_path, env=env) as server:
            with httpx.Client(base_url=server.url, timeout=60) as client:
                assert client.get("/healthz").json()["jobs"] == "celery"
                redis_server.stop()
                # any STEP file will do: the request is refused before it is read
                data = b"ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n"
                response = client.post("/v1/conversions", files={"file": ("cube.stp", data)},
                                       data={"target": "stl"})
                assert response.status_code == 503, response.text
                error = error_of(response)
                assert error["code"] == "broker_unavailable"
                assert f"Redis at 127.0.0.1:{redis_server.port}/0" in error["message"]
                assert response.headers["retry-after"] == "5"
                lookup = client.get("/v1/jobs/00000000-0000-4000-8000-000000000000")
                assert lookup.status_code == 503 and error_of(lookup)["code"] == "broker_unavailable"
                assert client.get("/v1/jobs").status_code == 503
                # Kernel routes run in the API process and do not need Redis.
                curve = client.post("/v1/curves/circle", json={"center": [0, 0, 0], "radius": 2.0})
                assert curve.status_code == 200, curve.text
                health = client.get("/healthz")
                assert health.status_code == 200 and health.json()["status"] == "degraded"
                metrics = client.get("/metrics")
                assert metrics.status_code == 200 and "knotwork_job_backend_up 0" in metrics.text
                assert "knotwork_unhandled_errors_total 0" in metrics.text
            assert server.stop() == 0
            assert "Traceback" not in server.log()
    finally:
        redis_server.stop()


def test_worker_command_refuses_without_a_broker(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("KNOTWORK_")}
    result = subprocess.run([sys.executable, "-m", "service.cli", "worker"], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip() == "knotwork: error: KNOTWORK_BROKER_URL must be set (redis://host:port/db) " \
        "to run a worker"
    bad = subprocess.run([sys.executable, "-m", "service.cli", "worker", "--queues", "celery"], cwd=tmp_path,
                         env={**env, "KNOTWORK_BROKER_URL": "redis://127.0.0.1:1/0"}, capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and "--queues must name some of knotwork.sync, knotwork.jobs" in bad.stderr


def test_settings_refuse_a_visibility_timeout_below_the_job_time_limit() -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="broker_visibility_timeout .* must exceed job_time_limit"):
        Settings(broker_url="redis://127.0.0.1:6379/0", job_time_limit=600, broker_visibility_timeout=300)
    with pytest.raises(ValidationError, match="broker_url must be a Redis URL"):
        Settings(broker_url="amqp://guest@localhost//")
    # The embedded backend does not care.
    assert Settings(job_time_limit=600, broker_visibility_timeout=300).broker_url is None
    # Unset, it follows the job time limit: a vanished node's job comes back two minutes after its limit.
    assert Settings(broker_url="redis://127.0.0.1:6379/0", job_time_limit=600).visibility_timeout == 720
    assert Settings(broker_url="redis://127.0.0.1:6379/0", job_time_limit=30).visibility_timeout == 150
    assert Settings(broker_url="redis://127.0.0.1:6379/0", broker_visibility_timeout=4000).visibility_timeout == 4000
