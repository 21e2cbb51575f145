"""``GET /v1/models/{id}/mesh?format=glb`` of a revolved 20-point profile against the kernel's tessellation.

A real ``knotwork serve`` (uvicorn, one worker process) serves; one client asks for the GLB at
tolerances 0.05, 1e-2 and 1e-3, a fresh cache key each time (the tolerance moved by 1e-9 of
itself), so every request tessellates. Beside it, in this process, the kernel tessellates the same
surface (read from its JSON each time, as the route reads the stored model) at the same
tolerances: the ratio is what the service adds (issue 12's goal: at most 1.5x).

For reference the same mesh as OBJ (``/export/obj``), which still goes to the worker process:
OpenCascade sews the faces and the export report integrates them before the kernel tessellates,
which is what the GLB route did before it was served in the API process
(:mod:`service.api.kernel_meshes`).

Medians (and least times) of 15 requests after 3 warm-ups; the client shares the two cores with the server, so the
figures are indicative.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

from bench.bench_api import Server
from bench.common import table
from geometry import interpolate
from geometry.primitives import revolve
from geometry.surface import BSplineSurface
from geometry.tessellate import tessellate_surfaces

TOLERANCES = (0.05, 1e-2, 1e-3)
REPEAT = 25
WARM = 3


def profile_surface() -> BSplineSurface:
    """A vase: 20 points from the axis out and back, interpolated (cubic) and revolved about z."""
    t = np.linspace(0, np.pi, 20)
    points = np.column_stack((np.sin(t) * (2 + 0.5 * np.cos(3 * t)), np.zeros(20), -3 * np.cos(t)))
    points[[0, -1], 0] = 0.0
    return revolve(interpolate(points, 3), [0, 0, 0], [0, 0, 1])


def _median_ms(times: list[float]) -> float:
    return float(np.median(times[WARM:]) * 1000)


def _min_ms(times: list[float]) -> float:
    return float(np.min(times[WARM:]) * 1000)


def _server_ms(log: Path) -> dict[str, float]:
    """Request id -> the duration the server logged for it (ms): the service's time without the client's."""
    durations = {}
    for line in log.read_text(errors="replace").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and "duration_ms" in record and "request_id" in record:
            durations[str(record["request_id"])] = float(record["duration_ms"])
    return durations


def main() -> None:
    surface = profile_surface()
    data = surface.to_dict()
    rows: list[tuple[str, ...]] = []
    with tempfile.TemporaryDirectory(prefix="knotwork-bench-mesh-") as tmp, Server(1, Path(tmp)) as server:
        ids: dict[float, list[str]] = {}
        with httpx.Client(base_url=server.url, timeout=120) as client:
            model_id = client.post("/v1/models", json={"geometry": data, "name": "vase"}).json()["id"]
            for tolerance in TOLERANCES:
                kernel, route, obj, triangles = [], [], [], 0
                for i in range(REPEAT + WARM):
                    value = tolerance * (1 + (i + 1) * 1e-9)
                    fresh = BSplineSurface.from_dict(data)
                    t0 = time.perf_counter()
                    mesh = tessellate_surfaces([fresh], value, 0.5)
                    kernel.append(time.perf_counter() - t0)
                    triangles = int(mesh.triangles.shape[0])
                    query = {"tolerance": repr(value), "angular_tolerance": "0.5"}
                    t0 = time.perf_counter()
                    response = client.get(f"/v1/models/{model_id}/mesh", params={"format": "glb", **query})
                    route.append(time.perf_counter() - t0)
                    assert response.status_code == 200 and response.headers["x-knotwork-cache"] == "miss"
                    if i >= WARM:
                        ids.setdefault(tolerance, []).append(response.headers["x-request-id"])
                    t0 = time.perf_counter()
                    response = client.get(f"/v1/models/{model_id}/export/obj", params=query)
                    obj.append(time.perf_counter() - t0)
                    assert response.status_code == 200, response.text
                k, r, o = _median_ms(kernel), _median_ms(route), _median_ms(obj)
                verdict = f"{r / k:.2f}x ({'met' if r / k <= 1.5 else 'MISSED'}: goal <= 1.5x)"
                rows.append((f"{tolerance:g}", str(triangles), f"{k:.1f} ({_min_ms(kernel):.1f})",
                             f"{r:.1f} ({_min_ms(route):.1f})", "", verdict, f"{o:.1f} ({_min_ms(obj):.1f})"))
        time.sleep(0.5)  # the log lines of the last requests
        logged = _server_ms(Path(tmp) / "server-1.log")
        for row, tolerance in zip(rows, TOLERANCES):
            server_side = [logged[i] for i in ids.get(tolerance, []) if i in logged]
            if server_side:
                rows[rows.index(row)] = (*row[:4], f"{np.median(server_side):.1f} ({min(server_side):.1f})", *row[5:])
    print("\nGET /v1/models/{id}/mesh?format=glb of a revolved 20-point profile, one client: median (and least) of "
          f"{REPEAT}, a cache miss each; the ratio of the medians")
    table(rows, ("tolerance", "triangles", "kernel ms", "route ms", "of which server ms", "route / kernel",
                 "export/obj (worker) ms"))
    print("(server ms: the duration the server logged for the request, without the client's share)")


if __name__ == "__main__":
    main()
