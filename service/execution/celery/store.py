"""Job records of the scale-out backend, kept in Redis so every API node sees every job.

The API node that accepts a job creates its record (``queued``); the Celery
worker that runs it moves it to ``running``, writes progress, stage and phase as it
goes, and ends it ``succeeded`` (with the result) or ``failed`` (with the
error). Every change is one Lua script, so a record never shows half an
update, and a finished job is never reopened: a redelivered message of a
job that already ended finds it finished and does nothing.

Keys (all under ``knotwork:``)::

    job:<id>            hash: kind, status, progress, stage, phase, created_at, started_at, finished_at,
                        params, result, error (JSON), request_id, attempts, worker, pid, ttl
    jobs:created        sorted set of job ids by creation time (for GET /v1/jobs)
    jobs:status:<s>     one sorted set per status, by creation time (lists by status, counts, the job limit)
    jobs:expiry         sorted set of job ids by the time their record expires (prunes the indexes)
    lock:<work key>     the job computing a result key (see :meth:`RedisJobStore.acquire`)
    workers             hash: worker node -> heartbeat JSON
    stats               hash: completed, failed, timeouts, redeliveries

Expiry policy: a record lives ``ttl`` seconds after its last change (the
``ttl`` field, set from ``KNOTWORK_JOB_TTL`` by the API node that accepted the
job): a finished job stays readable for ``ttl`` seconds after it finished, a
running job is refreshed by every progress report, and a job still queued
``ttl`` seconds after it was accepted is dropped (a worker that reaches its
message later skips it). Redis removes the hash itself (``PEXPIRE``), so no
record disappears before its time, provided Redis does not evict keys:
run it with ``maxmemory-policy noeviction`` (checked by :meth:`RedisJobStore.eviction_policy`).
"""

from __future__ import annotations

import json
import time
from typing import Any

import orjson
import redis

from ..contract import Job, JobError, JobStatus

PREFIX = "knotwork:"
STATUSES = tuple(str(s) for s in JobStatus)

#: Seconds between a worker node's heartbeats, and after which a silent node counts as gone.
HEARTBEAT_INTERVAL = 5.0
HEARTBEAT_STALE = 3 * HEARTBEAT_INTERVAL

#: Redis errors that mean "the backend is unreachable" (not a bug in a command).
REDIS_DOWN = (redis.ConnectionError, redis.TimeoutError, OSError)

# Shared by the scripts: drop from every index the ids whose record has expired (at most 200 per call).
_PRUNE = """
local function now_ms()
  local t = redis.call('TIME')
  return tonumber(t[1]) * 1000 + math.floor(tonumber(t[2]) / 1000)
end
local function prune(prefix)
  local gone = redis.call('ZRANGE', prefix .. 'jobs:expiry', '-inf', now_ms(), 'BYSCORE', 'LIMIT', 0, 200)
  for _, id in ipairs(gone) do
    if redis.call('EXISTS', prefix .. 'job:' .. id) == 0 then
      redis.call('ZREM', prefix .. 'jobs:expiry', id)
      redis.call('ZREM', prefix .. 'jobs:created', id)
      for _, s in ipairs({'queued', 'running', 'succeeded', 'failed'}) do
        redis.call('ZREM', prefix .. 'jobs:status:' .. s, id)
      end
    end
  end
end
local function touch(prefix, id, ttl_ms)
  redis.call('PEXPIRE', prefix .. 'job:' .. id, ttl_ms)
  redis.call('ZADD', prefix .. 'jobs:expiry', now_ms() + ttl_ms, id)
end
local function move(prefix, id, from, to)
  if from ~= to then
    local created = redis.call('ZSCORE', prefix .. 'jobs:created', id) or 0
    redis.call('ZREM', prefix .. 'jobs:status:' .. from, id)
    redis.call('ZADD', prefix .. 'jobs:status:' .. to, created, id)
  end
end
"""

# KEYS: none. ARGV: prefix, id, created score, ttl_ms, max_queued (0: none), field, value, ...
_CREATE = _PRUNE + """
local prefix, id, created, ttl_ms, max_queued = ARGV[1], ARGV[2], ARGV[3], tonumber(ARGV[4]), tonumber(ARGV[5])
prune(prefix)
if max_queued > 0 then
  if redis.call('ZCARD', prefix .. 'jobs:status:queued') >= max_queued then return 0 end
end
local key = prefix .. 'job:' .. id
redis.call('HSET', key, unpack(ARGV, 6))
redis.call('ZADD', prefix .. 'jobs:created', created, id)
redis.call('ZADD', prefix .. 'jobs:status:queued', created, id)
touch(prefix, id, ttl_ms)
return 1
"""

# A delivery starts. ARGV: prefix, id, worker, pid, started_at. Returns the attempt number, 0 when the job is
# finished or its record is gone (the message is then dropped).
_START = _PRUNE + """
local prefix, id = ARGV[1], ARGV[2]
local key = prefix .. 'job:' .. id
local status = redis.call('HGET', key, 'status')
if status ~= 'queued' and status ~= 'running' then return 0 end
local attempts = redis.call('HINCRBY', key, 'attempts', 1)
redis.call('HSET', key, 'status', 'running', 'worker', ARGV[3], 'pid', ARGV[4])
redis.call('HSETNX', key, 'started_at', ARGV[5])
if attempts > 1 then
  redis.call('HSET', key, 'stage', 'restarted (attempt ' .. attempts .. ')')
  redis.call('HINCRBY', prefix .. 'stats', 'redeliveries', 1)
else
  redis.call('HSET', key, 'stage', 'running', 'phase', 'started')
end
move(prefix, id, status, 'running')
touch(prefix, id, tonumber(redis.call('HGET', key, 'ttl')))
return attempts
"""

# ARGV: prefix, id, progress, stage, phase. Progress never goes back; the phase moves with it (a report behind
# the job's progress, as after a redelivery, changes only the stage).
_PROGRESS = _PRUNE + """
local prefix, id = ARGV[1], ARGV[2]
local key = prefix .. 'job:' .. id
if redis.call('HGET', key, 'status') ~= 'running' then return 0 end
local progress = tonumber(ARGV[3])
local before = tonumber(redis.call('HGET', key, 'progress') or '0')
if progress > before then redis.call('HSET', key, 'progress', ARGV[3]) end
if progress >= before and ARGV[5] ~= '' then redis.call('HSET', key, 'phase', ARGV[5]) end
redis.call('HSET', key, 'stage', ARGV[4])
touch(prefix, id, tonumber(redis.call('HGET', key, 'ttl')))
return 1
"""

# ARGV: prefix, id, status ('succeeded' | 'failed'), finished_at, result JSON or '', error JSON or '',
# stats field to count ('completed', 'failed', ...). Returns 1, or 0 when the job had already ended.
_FINISH = _PRUNE + """
local prefix, id, status = ARGV[1], ARGV[2], ARGV[3]
local key = prefix .. 'job:' .. id
local before = redis.call('HGET', key, 'status')
if before ~= 'queued' and before ~= 'running' then return 0 end
redis.call('HSET', key, 'status', status, 'finished_at', ARGV[4])
redis.call('HSETNX', key, 'started_at', ARGV[4])
if status == 'succeeded' then
  redis.call('HSET', key, 'progress', '1', 'stage', 'done', 'result', ARGV[5])
else
  redis.call('HSET', key, 'stage', 'failed', 'error', ARGV[6])
end
redis.call('HINCRBY', prefix .. 'stats', ARGV[7], 1)
move(prefix, id, before, status)
touch(prefix, id, tonumber(redis.call('HGET', key, 'ttl')))
return 1
"""

# ARGV: prefix, id. Removes a record whose message could not be sent.
_DISCARD = _PRUNE + """
local prefix, id = ARGV[1], ARGV[2]
redis.call('DEL', prefix .. 'job:' .. id)
redis.call('ZREM', prefix .. 'jobs:expiry', id)
redis.call('ZREM', prefix .. 'jobs:created', id)
for _, s in ipairs({'queued', 'running', 'succeeded', 'failed'}) do
  redis.call('ZREM', prefix .. 'jobs:status:' .. s, id)
end
return 1
"""

# ARGV: prefix. Returns the count of each status after pruning expired ids.
_COUNTS = _PRUNE + """
local prefix = ARGV[1]
prune(prefix)
local out = {}
for _, s in ipairs({'queued', 'running', 'succeeded', 'failed'}) do
  table.insert(out, redis.call('ZCARD', prefix .. 'jobs:status:' .. s))
end
return out
"""

# KEYS: lock. ARGV: owner, ttl_ms. Takes the lock when free, or when the owner already holds it (a redelivery of
# the job whose earlier delivery died holding it). Returns 1 when held, 0 when another job holds it.
_ACQUIRE = """
local holder = redis.call('GET', KEYS[1])
if holder == false or holder == ARGV[1] then
  redis.call('SET', KEYS[1], ARGV[1], 'PX', ARGV[2])
  return 1
end
return 0
"""

# KEYS: lock. ARGV: owner. Deletes the lock only when the owner holds it.
_RELEASE = """
if redis.call('GET', KEYS[1]) == ARGV[1] then return redis.call('DEL', KEYS[1]) end
return 0
"""


def _text(value: Any) -> str:
    """A Redis reply (bytes) as text."""
    return value.decode() if isinstance(value, bytes) else str(value)


def _json(value: Any) -> str:
    """JSON text of a task's result or params (numpy scalars and arrays allowed)."""
    return orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY).decode("utf-8")


def plain(value: Any) -> Any:
    """``value`` as plain JSON types (what Celery's JSON serializer and the records accept)."""
    return orjson.loads(orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY))


class RedisJobStore:
    """Job records, result-key locks, worker heartbeats and counters in one Redis database.

    Parameters
    ----------
    url : str
        ``redis://host:port/db`` (the Celery broker's).
    connect_timeout, timeout : float
        Socket timeouts (seconds): an unreachable Redis fails a request in about this long instead of hanging it.
    """

    def __init__(self, url: str, *, connect_timeout: float = 2.0, timeout: float = 10.0) -> None:
        self.url = url
        self.redis = redis.Redis.from_url(
            url, socket_connect_timeout=connect_timeout, socket_timeout=timeout, health_check_interval=30
        )
        self._create = self.redis.register_script(_CREATE)
        self._start = self.redis.register_script(_START)
        self._progress = self.redis.register_script(_PROGRESS)
        self._finish = self.redis.register_script(_FINISH)
        self._discard = self.redis.register_script(_DISCARD)
        self._counts = self.redis.register_script(_COUNTS)
        self._acquire = self.redis.register_script(_ACQUIRE)
        self._release = self.redis.register_script(_RELEASE)

    def close(self) -> None:
        self.redis.close()

    def ping(self) -> bool:
        return bool(self.redis.ping())

    def eviction_policy(self) -> str | None:
        """Redis's ``maxmemory-policy`` (None when the server does not say, e.g. a managed Redis)."""
        try:
            reply = self.redis.config_get("maxmemory-policy")
        except redis.ResponseError:
            return None
        values = {_text(k): v for k, v in dict(reply).items()}
        value = values.get("maxmemory-policy")
        return None if value is None else _text(value)

    # -- writes ------------------------------------------------------------------
    def create(
        self,
        job_id: str,
        kind: str,
        params: dict[str, Any],
        *,
        created_at: str,
        ttl: float,
        max_queued: int = 0,
        request_id: str | None = None,
    ) -> bool:
        """Record a new ``queued`` job; False when ``max_queued`` jobs are already waiting for a worker."""
        fields = {
            "id": job_id,
            "kind": kind,
            "status": "queued",
            "progress": "0",
            "stage": "queued",
            "phase": "queued",
            "created_at": created_at,
            "params": _json(params),
            "request_id": request_id or "",
            "attempts": "0",
            "ttl": str(max(1, int(ttl * 1000))),
        }
        flat = [item for pair in fields.items() for item in pair]
        ok = self._create(
            args=[PREFIX, job_id, f"{time.time():.6f}", fields["ttl"], max_queued, *flat]
        )
        return bool(ok)

    def discard(self, job_id: str) -> None:
        self._discard(args=[PREFIX, job_id])

    def start(self, job_id: str, worker: str, pid: int, started_at: str) -> int:
        """A delivery of the job begins: its attempt number, or 0 if the job already ended (or expired)."""
        return int(self._start(args=[PREFIX, job_id, worker, pid, started_at]))

    def progress(self, job_id: str, fraction: float, stage: str, phase: str = "") -> None:
        self._progress(args=[PREFIX, job_id, repr(float(fraction)), str(stage)[:200], str(phase)[:40]])

    def succeed(self, job_id: str, result: dict[str, Any], finished_at: str) -> bool:
        return bool(self._finish(args=[PREFIX, job_id, "succeeded", finished_at, _json(result), "", "completed"]))

    def fail(self, job_id: str, error: JobError, finished_at: str, counter: str = "failed") -> bool:
        """End the job ``failed``; False when it had already ended (the first ending wins)."""
        return bool(
            self._finish(args=[PREFIX, job_id, "failed", finished_at, "", json.dumps(error.to_dict()), counter])
        )

    def count(self, field: str, amount: int = 1) -> None:
        self.redis.hincrby(PREFIX + "stats", field, amount)

    # -- result-key locks -------------------------------------------------------
    def acquire(self, work_key: str, owner: str, ttl: float) -> bool:
        """Hold ``lock:<work_key>`` for ``ttl`` seconds unless another owner holds it."""
        return bool(self._acquire(keys=[PREFIX + "lock:" + work_key], args=[owner, max(1, int(ttl * 1000))]))

    def release(self, work_key: str, owner: str) -> None:
        self._release(keys=[PREFIX + "lock:" + work_key], args=[owner])

    def lock_holder(self, work_key: str) -> str | None:
        value = self.redis.get(PREFIX + "lock:" + work_key)
        return None if value is None else _text(value)

    # -- reads ------------------------------------------------------------------
    @staticmethod
    def _job(raw: Any) -> Job:
        row = {_text(k): _text(v) for k, v in dict(raw).items()}
        error = json.loads(row["error"]) if row.get("error") else None
        return Job(
            id=row["id"],
            kind=row["kind"],
            status=JobStatus(row["status"]),
            progress=float(row.get("progress") or 0.0),
            stage=row.get("stage", ""),
            phase=row.get("phase") or "queued",
            created_at=row["created_at"],
            started_at=row.get("started_at") or None,
            finished_at=row.get("finished_at") or None,
            params=json.loads(row.get("params") or "{}"),
            result=json.loads(row["result"]) if row.get("result") else None,
            error=None if error is None else JobError(error["code"], error["message"], error.get("field")),
        )

    def get(self, job_id: str) -> Job | None:
        raw = dict(self.redis.hgetall(PREFIX + "job:" + job_id))
        return self._job(raw) if raw else None

    def raw(self, job_id: str) -> dict[str, str]:
        """Every field of the record as text (attempts, worker, pid...: for operators and tests)."""
        return {_text(k): _text(v) for k, v in dict(self.redis.hgetall(PREFIX + "job:" + job_id)).items()}

    def ttl(self, job_id: str) -> float | None:
        """Seconds until the record expires (None when it does not exist)."""
        milliseconds = int(self.redis.pttl(PREFIX + "job:" + job_id))
        return None if milliseconds < 0 else milliseconds / 1000.0

    def recent(self, limit: int = 20, status: JobStatus | None = None) -> list[Job]:
        """The most recent jobs first (all, or those with ``status``)."""
        index = PREFIX + ("jobs:created" if status is None else f"jobs:status:{status}")
        ids = [_text(i) for i in self.redis.zrevrange(index, 0, max(limit, 1) * 2 - 1)]
        if not ids:
            return []
        pipe = self.redis.pipeline(transaction=False)
        for job_id in ids:
            pipe.hgetall(PREFIX + "job:" + job_id)
        jobs = []
        for raw in pipe.execute():
            if raw:
                job = self._job(raw)
                if status is None or job.status is status:
                    jobs.append(job)
        return jobs[:limit]

    def counts(self) -> dict[str, int]:
        values = self._counts(args=[PREFIX])
        return {status: int(n) for status, n in zip(STATUSES, values)}

    def stats(self) -> dict[str, int]:
        return {_text(k): int(v) for k, v in dict(self.redis.hgetall(PREFIX + "stats")).items()}

    # -- worker heartbeats --------------------------------------------------------
    def heartbeat(self, node: str, info: dict[str, Any]) -> None:
        self.redis.hset(PREFIX + "workers", node, json.dumps({**info, "node": node, "at": time.time()}))

    def forget_worker(self, node: str) -> None:
        self.redis.hdel(PREFIX + "workers", node)

    def workers(self) -> list[dict[str, Any]]:
        """Heartbeats of the worker nodes heard from in the last :data:`HEARTBEAT_STALE` seconds."""
        now = time.time()
        live = []
        for value in dict(self.redis.hgetall(PREFIX + "workers")).values():
            try:
                info = json.loads(value)
            except ValueError:
                continue
            if now - float(info.get("at", 0)) <= HEARTBEAT_STALE:
                live.append(info)
        return sorted(live, key=lambda info: str(info.get("node")))

    def queue_lengths(self, queues: tuple[str, ...]) -> int:
        pipe = self.redis.pipeline(transaction=False)
        for name in queues:
            pipe.llen(name)
        return int(sum(pipe.execute()))
