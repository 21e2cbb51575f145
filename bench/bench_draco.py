"""GLB with and without Draco compression (``compression="draco"``): size, write time, decode time.

Each document (the CAx-IF ``as1`` assembly of the shared corpus and the generated 1,206-face
fillet plate, :func:`bench.parts.cached_step`) is read by OpenCascade's XCAF and meshed once per
part at the CLI's default tolerance (0.01 mm); the GLB writer
(:func:`service.exchange.gltf.write_file`) then writes it plain and compressed from the same part
meshes, alternating, and the median of the runs is printed (the machine is shared: compare the
two columns of one run, not runs). ``decode`` is DracoPy's decoder over every primitive of the
compressed file (what a viewer's Draco decoder does before drawing).
"""

from __future__ import annotations

import json
import os
import statistics
import struct
import time
from functools import partial
from pathlib import Path
from typing import Any

from bench.common import table

TOLERANCE = 0.01
RUNS = 5


def document(path: Path) -> Any:
    """The XCAF document of a STEP file as a Model (parts as exact B-reps)."""
    from service.model import Model, Node, Part
    from service.occ.bridge import brep_to_bytes
    from service.occ.xcaf import read_xcaf

    read = read_xcaf(path.read_bytes(), "step")
    parts = tuple(Part(f"p{k}", p.name or "part", p.color, p.face_colors, brep=brep_to_bytes(p.shape))
                  for k, p in enumerate(read.parts))
    nodes = tuple(Node(f"n{k}", n.name or "node", n.transform, n.color, n.layer, tuple(f"n{c}" for c in n.children),
                       None if n.part is None else f"p{n.part}", n.product) for k, n in enumerate(read.nodes))
    return Model(path.stem, parts, nodes, f"n{read.root}", read.unit)


def median_times(functions: list[Any]) -> list[float]:
    """The median seconds of each function over :data:`RUNS` rounds, the functions alternating within a round."""
    times: list[list[float]] = [[] for _ in functions]
    for _ in range(RUNS):
        for k, function in enumerate(functions):
            start = time.perf_counter()
            function()
            times[k].append(time.perf_counter() - start)
    return [statistics.median(t) for t in times]


def decode_all(data: bytes) -> None:
    import DracoPy

    length = struct.unpack_from("<I", data, 12)[0]
    gltf = json.loads(data[20:20 + length])
    start = 20 + length + 8
    for mesh in gltf["meshes"]:
        for primitive in mesh["primitives"]:
            view = gltf["bufferViews"][primitive["extensions"]["KHR_draco_mesh_compression"]["bufferView"]]
            DracoPy.decode(data[start + view["byteOffset"]:start + view["byteOffset"] + view["byteLength"]])


def main() -> None:
    from bench.parts import cached_step
    from service.exchange import ExportOptions, mesh_parts
    from service.exchange.exporting import place_meshes
    from service.exchange.gltf import write_file
    from service.exchange.scene import MeshScene

    corpus = Path(os.environ.get("KNOTWORK_CORPUS", Path(__file__).resolve().parents[2] / "shared" / "corpus"))
    plain_options = ExportOptions(tolerance=TOLERANCE)
    draco_options = ExportOptions(tolerance=TOLERANCE, compression="draco")
    rows: list[tuple[str, ...]] = []
    for path in (corpus / "cax-if_as1-oc-214.stp", cached_step()):
        model = document(path)
        parts = mesh_parts(model, plain_options)
        scene = MeshScene(model, parts.meshes, place_meshes(model, parts))
        plain, packed = write_file(scene, plain_options), write_file(scene, draco_options)
        plain_time, draco_time, decode_time = median_times(
            [partial(write_file, scene, plain_options), partial(write_file, scene, draco_options),
             partial(decode_all, packed.data)])
        stored = sum(mesh.triangles.shape[0] for mesh in scene.meshes.values())
        compression = packed.report["compression"]
        rows.append((path.stem[:28], str(stored), f"{len(plain.data) / 1e6:.3f}", f"{len(packed.data) / 1e6:.3f}",
                     f"{len(plain.data) / len(packed.data):.1f}x", f"{plain_time * 1e3:.1f}",
                     f"{draco_time * 1e3:.1f}", f"{decode_time * 1e3:.1f}",
                     "{}-{}".format(*compression["position_bits"]), f"{compression['position_error']:.2g}"))
    print(f"GLB at tolerance {TOLERANCE} mm, medians of {RUNS} alternating runs (ms):")
    table(rows, ("document", "triangles", "plain MB", "draco MB", "ratio", "write ms", "draco write ms",
                 "decode ms", "bits", "error mm"))


if __name__ == "__main__":
    main()
