"""Our hostile files (tests/test_hostile_files.py) through trimesh's readers: is its parsing bounded and validated?

Issue 13 keeps a hand-written reader only where the library is more than 1.5x
slower or misses a feature we need; bounded, validated parsing of an upload is
such a feature. Every forged file that our readers refuse (the dictionaries of
``tests/test_hostile_files.py``: forged GLB layouts, forged 3MF models, forged
PLY and OBJ files, binary STL counts; the 3MF zip bombs and the PLY face of a
million corners; plus headers declaring two billion elements) is given to
``trimesh.load`` in a child process, and the outcome classified:

``refused``
    trimesh raised an exception (its message is not ours, but the job fails cleanly).
``valid``
    trimesh returned geometry whose indices lie in range, whose coordinates and
    transforms are finite and (GLB) whose coordinates are float32 values present in the
    upload: a lenient reader, harmless.
``WRONG: ...``
    trimesh returned geometry that is not the file: an index out of range or wrapped
    around (a negative index read from the end), a coordinate not in the upload (read
    from memory the file does not own), a non-finite value.
``CRASH`` / ``TIMEOUT`` / ``MEMORY``
    the child died, ran past the time limit, or hit the address-space limit (allocating
    by a declared size).

For the large cases the child's peak resident memory growth is printed too
(after a valid warm-up file of the same format), as the tests measure ours.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import table

#: Seconds a child may read one file.
TIMEOUT = 300
#: Address space a child may add over what it holds after importing trimesh (bytes).
MEMORY_LIMIT = 3 * 1024**3

_CHILD = r"""
import io, json, resource, sys
import numpy as np
import trimesh

def peak():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

def values(data):
    found = set()
    for shift in range(4):
        usable = (len(data) - shift) // 4 * 4
        found.update(np.abs(np.frombuffer(data[shift:shift + usable], "<f4").astype(np.float64)).tolist())
    return found

def check(loaded, data, fmt):
    meshes = list(loaded.geometry.values()) if hasattr(loaded, "geometry") else [loaded]
    problems = []
    triangles = 0
    for mesh in meshes:
        vertices = np.asarray(getattr(mesh, "vertices", np.empty((0, 3))))
        faces = np.asarray(getattr(mesh, "faces", np.empty((0, 3), int)))
        triangles += len(faces)
        if not np.all(np.isfinite(vertices)):
            problems.append("non-finite coordinates")
        if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
            problems.append(f"index out of range ({faces.min()}..{faces.max()} of {len(vertices)})")
        if fmt == "glb" and vertices.size and not set(np.abs(vertices).ravel().tolist()) <= values(data):
            problems.append("coordinates not in the upload")
    if hasattr(loaded, "graph"):
        for node in loaded.graph.nodes_geometry:
            if not np.all(np.isfinite(loaded.graph[node][0])):
                problems.append("non-finite transform")
                break
    return triangles, problems

def read(data, fmt):
    force = "scene" if fmt in ("glb", "3mf", "obj") else "mesh"
    return trimesh.load(io.BytesIO(data), file_type=fmt, force=force, process=False)

cases = json.loads(sys.stdin.readline())
warm = cases.pop(0)
read(open(warm["path"], "rb").read(), warm["fmt"])
soft, hard = resource.getrlimit(resource.RLIMIT_AS)
with open("/proc/self/statm") as statm:
    size = int(statm.read().split()[0]) * resource.getpagesize()
resource.setrlimit(resource.RLIMIT_AS, (size + int(sys.argv[1]), hard))
for case in cases:
    data = open(case["path"], "rb").read()
    before = peak()
    try:
        loaded = read(data, case["fmt"])
    except MemoryError:
        out = {"outcome": "MEMORY"}
    except Exception as error:
        out = {"outcome": "refused", "error": f"{type(error).__name__}: {str(error)[:70]}"}
    else:
        triangles, problems = check(loaded, data, case["fmt"])
        out = {"outcome": "WRONG: " + "; ".join(sorted(set(problems))) if problems else "valid",
               "error": f"{triangles} triangles"}
    out["growth"] = peak() - before
    print(json.dumps(out), flush=True)
"""


def forged_files() -> tuple[list[tuple[str, str, bytes]], list[tuple[str, str, bytes]]]:
    """``(small, large)`` lists of ``(name, format, bytes)``: the hostile tests' files, and our extra ones."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    import struct

    import test_hostile_files as hostile

    small: list[tuple[str, str, bytes]] = []
    small += [(f"glb {k}", "glb", hostile.forged(v)) for k, v in hostile.GLB_FORGERIES.items()]
    # seeded random layouts from the property test's space
    rng = np.random.default_rng(13)
    keys = ["bufferViews.0.byteStride", "bufferViews.0.byteOffset", "bufferViews.0.byteLength",
            "bufferViews.1.byteOffset", "bufferViews.1.byteLength", "accessors.0.byteOffset", "accessors.0.count",
            "accessors.1.byteOffset", "accessors.2.count", "accessors.2.byteOffset", "buffers.0.byteLength"]
    specials = [0, 4, 12, 24, 252, 2**32]
    for k in range(200):
        chosen = rng.choice(keys, size=int(rng.integers(1, 5)), replace=False)
        change = {str(key): int(rng.choice(specials)) if rng.random() < 0.3 else int(rng.integers(-300, 301))
                  for key in chosen}
        small.append((f"glb random layout {k}", "glb", hostile.forged(change)))
    small += [(f"3mf {k}", "3mf", hostile.package(xml)) for k, (xml, _) in hostile.THREEMF_FORGERIES.items()
              if k != "component fan-out"]
    small += [(f"ply {k}", "ply", v) for k, v in hostile.PLY_FORGERIES.items()]
    small += [(f"obj {k}", "obj", v) for k, v in hostile.OBJ_FORGERIES.items()]
    header = b"solid but binary".ljust(80, b" ")
    facet = np.zeros(1, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]).tobytes()
    small += [(f"stl binary declaring {n} facets, holding 1", "stl", header + struct.pack("<I", n) + facet)
              for n in (2, 2**32 - 1, 0)]
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes()
    billions = (b"ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty float x\n"
                b"property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                b"end_header\n" + points + b"\x03" + np.array([0, 1, 2], "<i4").tobytes())
    face = b"F" + struct.pack("<I", 1_000_000) + np.zeros(1_000_000, "<i4").tobytes()
    large = [
        ("3mf zip bomb, header lies", "3mf", hostile.zip_bomb(400 * 1024**2, 1000)),
        ("3mf zip bomb, header honest", "3mf", hostile.zip_bomb(400 * 1024**2, None)),
        ("3mf component fan-out 100^5", "3mf", hostile.package(hostile.fan_out(5, 100))),
        ("ply a face of 1,000,000 corners", "ply", hostile.ply_binary(face, "property list uint int vertex_indices")),
        ("ply binary declaring 2e9 vertices", "ply", billions),
        ("ply ascii declaring 2e9 vertices", "ply", billions.replace(b"binary_little_endian", b"ascii")
         .split(b"end_header\n")[0] + b"end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
    ]
    return small, large


def warm_up(fmt: str) -> bytes:
    from geometry import primitives
    from service.exchange import export_model
    from service.model import Model

    return export_model(Model.single("ball", faces=(primitives.sphere(1.0),)), fmt).data


def run(cases: list[tuple[str, str, bytes]], directory: Path) -> list[dict[str, Any]]:
    """Each case's outcome, the cases read one after the other by one child (after a warm-up file of the first
    case's format); a child that dies marks the rest of its cases with how it died."""
    listed = []
    for k, (_, fmt, data) in enumerate([("warm-up", cases[0][1], warm_up(cases[0][1])), *cases]):
        path = directory / f"{k}.{fmt}"
        path.write_bytes(data)
        listed.append({"path": str(path), "fmt": fmt})
    try:
        done = subprocess.run([sys.executable, "-c", _CHILD, str(MEMORY_LIMIT)], input=json.dumps(listed) + "\n",
                              capture_output=True, text=True, timeout=TIMEOUT)
        lines, died = done.stdout.splitlines(), ("CRASH" if done.returncode < 0 else
                                                 f"child failed: {done.stderr.strip().splitlines()[-1:]}")
    except subprocess.TimeoutExpired as expired:
        lines, died = (expired.stdout or b"").decode().splitlines(), "TIMEOUT"
    outcomes = [json.loads(line) for line in lines]
    return outcomes + [{"outcome": died}] * (len(cases) - len(outcomes))


def main() -> None:
    import trimesh

    small, large = forged_files()
    rows: list[tuple[str, str, str]] = []
    summary: Counter[tuple[str, str]] = Counter()
    random: Counter[str] = Counter()
    with tempfile.TemporaryDirectory() as name:
        directory = Path(name)
        for fmt in ("glb", "3mf", "ply", "obj", "stl"):
            cases = [c for c in small if c[1] == fmt]
            for (case, _, _), out in zip(cases, run(cases, directory)):
                kind = out["outcome"].split(":")[0]
                summary[(fmt, kind)] += 1
                if case.startswith("glb random"):
                    random[kind] += 1
                else:
                    rows.append((case, out["outcome"], out.get("error", "")))
            if fmt == "glb":
                rows.append(("glb: 200 seeded random layouts", ", ".join(f"{n} {k}" for k, n in random.items()), ""))
        for big in large:
            out = run([big], directory)[0]
            rows.append((big[0], out["outcome"], f"{out.get('error', '')}, peak memory +"
                         f"{out.get('growth', 0) / 1024**2:.0f} MB"))
    print(f"trimesh {trimesh.__version__} reading the files our readers refuse")
    table(rows, ("file", "trimesh", "detail"))
    print("\nby format:", ", ".join(f"{f} {k}: {n}" for (f, k), n in sorted(summary.items())))


if __name__ == "__main__":
    main()
