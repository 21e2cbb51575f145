"""Exchange speed: STEP, IGES and STL export and import against build123d and OpenCascade, same shapes.

Two models: a revolved solid (a closed cubic spline profile turned 360
degrees: one rational B-spline face with poles-free seam) and a 50-face model
(50 exact NURBS spheres, 50 solids). Ours is ``service.exchange``
(``export_model`` / ``import_model``, reports included: validity, volume,
area and centroid, measured mesh deviation). The peers get the very same
OpenCascade shape (built once by our bridge): build123d's ``export_step`` /
``export_stl`` / ``import_step`` / ``import_stl``, and OpenCascade's
``IGESControl_Writer`` / ``IGESControl_Reader`` for IGES (build123d has no
IGES functions). STL: build123d meshes with a *relative* deflection
(``BRepMesh_IncrementalMesh(shape, tol, True, angular)``), so its mesh is not
the same as ours at the same nominal tolerance; the triangle counts are
printed. Times are the best of a few runs in this process; ratio = peer time
/ our time (above 1: we are faster). Imports of ours run in a forked sandbox
(a crash-proof reader), which costs a few milliseconds per file.
"""

from __future__ import annotations

import math
import os
import struct
import tempfile

import numpy as np

from bench.common import best_time, table

TOLERANCE = 0.01
ANGULAR = 0.5


def revolved_solid():  # type: ignore[no-untyped-def]
    import geometry
    from geometry import primitives
    from service.model import Model

    t = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
    profile_points = np.column_stack((6.0 + 2.0 * np.cos(t) + 0.4 * np.cos(3 * t), np.zeros(t.size),
                                      3.0 * np.sin(t)))
    profile = geometry.interpolate(profile_points, 3, closed=True)
    return Model.single("revolved", faces=(primitives.revolve(profile, (0, 0, 0), (0, 0, 1), 2 * math.pi),))


def fifty_faces():  # type: ignore[no-untyped-def]
    from geometry import primitives
    from service.model import Model

    centres = [(3.0 * (i % 10), 3.0 * (i // 10), 0.0) for i in range(50)]
    return Model.single("fifty", faces=tuple(primitives.sphere(1.0, c) for c in centres))


def _timed(ours, peer) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    ours()  # warm (numba cache, OpenCascade statics)
    peer()
    return best_time(ours, repeat=5, budget=30.0), best_time(peer, repeat=5, budget=30.0)


def _bench_model(model, directory: str) -> list[tuple[str, ...]]:  # type: ignore[no-untyped-def]
    import build123d as bd
    from OCP.BRepTools import BRepTools
    from OCP.IGESControl import IGESControl_Reader, IGESControl_Writer

    from service.exchange import ExportOptions, export_model, import_model
    from service.occ.bridge import shape_from_model

    shape = bd.Shape.cast(shape_from_model(model).shape)
    step_path = os.path.join(directory, f"{model.name}.step")
    iges_path = os.path.join(directory, f"{model.name}.igs")
    stl_path = os.path.join(directory, f"{model.name}.stl")
    options = ExportOptions(tolerance=TOLERANCE, angular_tolerance=ANGULAR)
    occ_mesher = ExportOptions(tolerance=TOLERANCE, angular_tolerance=ANGULAR, mesher="occ")

    def occ_iges_export() -> None:
        writer = IGESControl_Writer()
        writer.AddShape(shape.wrapped)
        writer.ComputeModel()
        writer.Write(iges_path)

    def peer_stl() -> None:
        # build123d keeps a shape's triangulation and would not mesh again: clean it, so every run meshes
        BRepTools.Clean_s(shape.wrapped)
        bd.export_stl(shape, stl_path, TOLERANCE, ANGULAR)

    rows = []
    cases = [
        ("STEP export", lambda: export_model(model, "step", options), lambda: bd.export_step(shape, step_path),
         "build123d export_step"),
        ("IGES export", lambda: export_model(model, "iges", options), occ_iges_export, "OCC IGESControl_Writer"),
        ("STL export", lambda: export_model(model, "stl", options), peer_stl, "build123d export_stl"),
        ("STL export (mesher=occ)", lambda: export_model(model, "stl", occ_mesher), peer_stl, "build123d export_stl"),
    ]
    for name, ours, peer, peer_name in cases:
        t_ours, t_peer = _timed(ours, peer)
        rows.append((model.name, name, f"{t_ours * 1e3:.1f}", peer_name, f"{t_peer * 1e3:.1f}",
                     f"{t_peer / t_ours:.2f}"))
    ours_stl = export_model(model, "stl", options)
    peer_stl()
    with open(stl_path, "rb") as handle:
        peer_triangles = struct.unpack("<I", handle.read(84)[80:84])[0]
    print(f"{model.name}: STL triangles ours {ours_stl.report['triangles']} (deviation measured "
          f"{ours_stl.report['deviation']:.4g}, promised {TOLERANCE}); build123d {peer_triangles} (relative "
          "deflection, not measured)")

    step_bytes = export_model(model, "step", options).data
    iges_bytes = export_model(model, "iges", options).data
    stl_bytes = ours_stl.data
    for path, data in ((step_path, step_bytes), (iges_path, iges_bytes), (stl_path, stl_bytes)):
        with open(path, "wb") as handle:
            handle.write(data)

    def occ_iges_import() -> None:
        reader = IGESControl_Reader()
        reader.ReadFile(iges_path)
        reader.TransferRoots()
        reader.OneShape()

    imports = [
        ("STEP import", lambda: import_model(step_bytes, "step"), lambda: bd.import_step(step_path),
         "build123d import_step"),
        ("IGES import", lambda: import_model(iges_bytes, "iges"), occ_iges_import, "OCC IGESControl_Reader"),
        ("STL import", lambda: import_model(stl_bytes, "stl"), lambda: bd.import_stl(stl_path), "build123d import_stl"),
    ]
    for name, ours, peer, peer_name in imports:
        t_ours, t_peer = _timed(ours, peer)
        rows.append((model.name, name, f"{t_ours * 1e3:.1f}", peer_name, f"{t_peer * 1e3:.1f}",
                     f"{t_peer / t_ours:.2f}"))
    return rows


def _report_share(model) -> str:  # type: ignore[no-untyped-def]
    from service.exchange.reports import model_report
    from service.occ.bridge import shape_from_model
    from service.occ.properties import shape_report

    built = shape_from_model(model)
    t_build = best_time(lambda: shape_from_model(model), repeat=3)
    t_report = best_time(lambda: model_report(model, built), repeat=3)
    t_occ = best_time(lambda: shape_report(built.shape), repeat=3)
    return (
        f"  of which for {model.name}: sewing into solids {t_build * 1e3:.1f} ms, report {t_report * 1e3:.1f} ms"
        f" (kernel quadrature; OpenCascade's adaptive integration of the same shape: {t_occ * 1e3:.1f} ms)"
    )


def main() -> None:
    directory = tempfile.mkdtemp(prefix="knotwork-bench-")
    models = (revolved_solid(), fifty_faces())
    rows = [row for model in models for row in _bench_model(model, directory)]
    table(rows, ("model", "operation", "ours ms", "peer", "peer ms", "ratio peer/ours"))
    print("ours includes the report: BRepCheck, volume/area/centroid (kernel models: the kernel's quadrature,"
          " converged to 1e-13; imported B-reps: OpenCascade's adaptive integration at 1e-10), measured mesh"
          " deviation; imports also run the reader in a forked sandbox")
    for model in models:
        print(_report_share(model))


if __name__ == "__main__":
    main()
