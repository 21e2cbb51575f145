"""Tessellation against OpenCascade's BRepMesh_IncrementalMesh (issue 3's goals).

The same exact NURBS (a rational torus R = 5, r = 1.5, and a revolved cubic
spline solid with a pole at each end) is meshed by knotwork and by
``BRepMesh_IncrementalMesh(face, deflection, False, angular)`` (absolute
deflection, see NOTES.md) on a ``Geom_BSplineSurface`` face of it. Both
meshes' real deviation is measured by one function: for every triangle, the
flat triangle against the exact surface at the same (u, v) (each triangle's
own corner parameters: OpenCascade's UV nodes, knotwork's ``corner_uv``) at
the centroid, the three edge midpoints and the points (2/3, 1/6, 1/6).
"For the same measured deviation" reruns knotwork with its tolerance set to
the deviation measured on OpenCascade's mesh. OpenCascade's analytic torus
(``BRepPrimAPI_MakeTorus``, measured through its own surface) is shown for
reference. Times: the best of a few runs, meshing only.
"""

from __future__ import annotations

import time

import numpy as np

import geometry
from bench.common import table
from geometry.tessellate import SAMPLES
from service.occ.bridge import face_from_surface

ANGULAR = 0.5  # OpenCascade's angular deflection (radians); knotwork gets the same as angular_tolerance


def _occ_mesh(make_face, deflection: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, object]:  # type: ignore[no-untyped-def]
    """Mesh a fresh face (BRepMesh caches on the shape) ``repeat`` times; nodes, UVs, triangles, best time."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopLoc import TopLoc_Location

    best = float("inf")
    face = None
    for _ in range(3):
        face = make_face()
        start = time.perf_counter()
        BRepMesh_IncrementalMesh(face, deflection, False, ANGULAR, False)
        best = min(best, time.perf_counter() - start)
        if best > 5.0:
            break
    location = TopLoc_Location()
    mesh = BRep_Tool.Triangulation_s(face, location)
    count = mesh.NbNodes()
    nodes = np.array([[mesh.Node(i).X(), mesh.Node(i).Y(), mesh.Node(i).Z()] for i in range(1, count + 1)])
    uv = np.array([[mesh.UVNode(i).X(), mesh.UVNode(i).Y()] for i in range(1, count + 1)])
    triangles = np.array([mesh.Triangle(i).Get() for i in range(1, mesh.NbTriangles() + 1)], dtype=np.int64) - 1
    return nodes, uv, triangles, best, BRep_Tool.Surface_s(face)


def _deviation(evaluate, corners: np.ndarray, corner_uv: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    """The one measure for both meshes: flat vs exact at the same (u, v), 7 samples per triangle."""
    uv = np.matmul(SAMPLES, corner_uv).reshape(-1, 2)
    flat = np.matmul(SAMPLES, corners).reshape(-1, 3)
    return float(np.max(np.linalg.norm(evaluate(uv) - flat, axis=1)))


def _ours_evaluator(surface: geometry.BSplineSurface):  # type: ignore[no-untyped-def]
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    return lambda uv: surface.evaluate(np.clip(uv[:, 0], a, b), np.clip(uv[:, 1], c, d))


def _occ_evaluator(occ_surface):  # type: ignore[no-untyped-def]
    def evaluate(uv: np.ndarray) -> np.ndarray:
        points = (occ_surface.Value(float(x), float(y)) for x, y in uv)
        return np.array([[p.X(), p.Y(), p.Z()] for p in points])

    return evaluate


def _ours(surface: geometry.BSplineSurface, tolerance: float, angular: float | None) -> tuple[geometry.Mesh, float]:
    best = float("inf")
    mesh = None
    for _ in range(3):
        start = time.perf_counter()
        mesh = geometry.tessellate_surface(surface, tolerance, angular)
        best = min(best, time.perf_counter() - start)
    assert mesh is not None
    return mesh, best


def _revolved_solid() -> geometry.BSplineSurface:
    profile = geometry.BSplineCurve(
        3,
        [0, 0, 0, 0, 0.3, 0.6, 1, 1, 1, 1],
        [[0, 0, 0], [1.5, 0, 0.2], [0.4, 0, 1.0], [2.0, 0, 1.8], [1.0, 0, 2.8], [0, 0, 3.0]],
    )
    return geometry.revolve(profile)


def main() -> None:
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeTorus

    cases = {"rational torus R=5 r=1.5": geometry.torus(5.0, 1.5), "revolved spline solid": _revolved_solid()}
    geometry.tessellate_surface(cases["rational torus R=5 r=1.5"], 0.1)  # kernels loaded
    rows = []
    verdicts = []
    for name, surface in cases.items():
        evaluate = _ours_evaluator(surface)
        for tolerance in (1e-2, 1e-3):
            nodes, uv, triangles, occ_time, _ = _occ_mesh(lambda s=surface: face_from_surface(s), tolerance)
            occ_dev = _deviation(evaluate, nodes[triangles], uv[triangles])
            mesh, ours_time = _ours(surface, tolerance, ANGULAR)
            ours_dev = _deviation(evaluate, mesh.vertices[mesh.triangles], mesh.corner_uv)
            assert ours_dev <= tolerance
            plain, plain_time = _ours(surface, tolerance, None)
            same, same_time = _ours(surface, occ_dev, ANGULAR)
            same_dev = _deviation(evaluate, same.vertices[same.triangles], same.corner_uv)
            rows += [
                (
                    name,
                    f"{tolerance:g}",
                    "OpenCascade BRepMesh",
                    f"{len(triangles)}",
                    f"{occ_dev:.3g}",
                    f"{occ_time * 1e3:.0f}",
                ),
                (
                    name,
                    f"{tolerance:g}",
                    f"knotwork (angular {ANGULAR})",
                    f"{mesh.n_triangles}",
                    f"{ours_dev:.3g}",
                    f"{ours_time * 1e3:.0f}",
                ),
                (
                    name,
                    f"{tolerance:g}",
                    "knotwork (no angular)",
                    f"{plain.n_triangles}",
                    f"{plain.max_deviation:.3g}",
                    f"{plain_time * 1e3:.0f}",
                ),
                (
                    name,
                    f"{tolerance:g}",
                    "knotwork at OCC's measured deviation",
                    f"{same.n_triangles}",
                    f"{same_dev:.3g}",
                    f"{same_time * 1e3:.0f}",
                ),
            ]
            fewer = "met" if same.n_triangles <= len(triangles) else "MISSED"
            faster = "met" if same_time <= occ_time else "MISSED"
            verdicts.append(
                f"{name} @ {tolerance:g}: same measured deviation ({occ_dev:.3g}): triangles knotwork/OCC "
                f"{same.n_triangles / len(triangles):.2f} ({fewer}), time {same_time / occ_time:.2f} ({faster}); "
                f"at the requested tolerance: triangles {mesh.n_triangles / len(triangles):.2f}, "
                f"time {ours_time / occ_time:.2f} (OCC's own deviation {occ_dev / tolerance:.2f}x the deflection)"
            )
    # reference: OpenCascade's analytic torus (a different, angle-uniform parametrization)
    for tolerance in (1e-2, 1e-3):
        nodes, uv, triangles, occ_time, occ_surface = _occ_mesh(
            lambda: BRepPrimAPI_MakeTorus(5.0, 1.5).Face(), tolerance
        )
        occ_dev = _deviation(_occ_evaluator(occ_surface), nodes[triangles], uv[triangles])
        rows.append(
            (
                "OCC analytic torus (reference)",
                f"{tolerance:g}",
                "OpenCascade BRepMesh",
                f"{len(triangles)}",
                f"{occ_dev:.3g}",
                f"{occ_time * 1e3:.0f}",
            )
        )
    print("Tessellation: triangles, deviation measured by one method on both meshes, time (ms)")
    table(rows, ("surface", "tolerance", "mesher", "triangles", "measured deviation", "ms"))
    print("goal: for the same measured deviation, no more triangles than BRepMesh and no more time")
    for line in verdicts:
        print(" ", line)


if __name__ == "__main__":
    main()
