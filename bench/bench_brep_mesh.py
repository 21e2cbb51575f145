"""Trimmed B-rep tessellation against OpenCascade's BRepMesh (issue 14's goals), side by side in one run.

For every file of the shared corpus and the 1,206-face plate, at 1e-2 and 1e-3 mm:

- ours: ``geometry.tessellate_body`` on the kernel body that ``service.occ.brep_bridge.body_from_shape``
  made of the file (the conversion is timed apart), run the way the exporter runs it in a job's sandbox
  child: the numba kernels serial (``geometry.parallel.serial``) and the edges and faces shared over
  ``usable_cores()`` forked processes by ``service.occ.forked_map`` (``--serial``: one process, as before
  the mapper); every solid watertight (edge-use counts), the volume
  within ``tolerance * area`` of OpenCascade's adaptive ``BRepGProp``, the measured deviation;
- BRepMesh: ``BRepMesh_IncrementalMesh(shape, d, False, angular, True)`` (parallel) with the deflection ``d``
  searched until its measured deviation matches ours (at most ours and at least 90 % of it): its triangles
  are measured the same way, by projection onto the same exact surfaces (the kernel's, which round-trip
  OpenCascade's to 1e-9) with the same compiled projection at the same seven samples per triangle; every
  sample the kernel's projection puts above half the target is measured again by OpenCascade's own
  ``GeomAPI_ProjectPointOnSurf`` on the face's surface within its UV bounds (a global search, no guess: a
  Newton projection started from a guess across a seam or near a pole can stop at a far local minimum,
  which made BRepMesh look 0.05-0.3 mm off where it was 0.003-0.005), and the smaller distance is kept;
- an independent check of ours: ``GeomAPI_ProjectPointOnSurf`` at the seven samples of up to
  ``CHECK_TRIANGLES`` random triangles per case (column "ours dev occ"), which must not exceed ours.

Prints per case: triangles and time of both, the ratios (goals: triangles <= 0.8x, time <= 1.0x) and the
deflection BRepMesh needed. ``python -m bench.bench_brep_mesh [--quick] [name ...]`` (quick: 1e-2 only;
names: only the cases whose name holds one of them; ``--serial``: ours on one core).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ANGULAR = 0.5
TOLERANCES = (1e-2, 1e-3)
GOAL_TRIANGLES = 0.8
GOAL_TIME = 1.0
#: Triangles of our mesh per case whose samples OpenCascade's projector measures again.
CHECK_TRIANGLES = 300


def _corpus() -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from shared_corpus import CORPUS

    return CORPUS


def _read(path: Path):  # type: ignore[no-untyped-def]
    from OCP.BRep import BRep_Builder
    from OCP.BRepTools import BRepTools
    from OCP.IGESControl import IGESControl_Reader
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopoDS import TopoDS_Shape

    if path.suffix.lower() == ".brep":
        shape = TopoDS_Shape()
        BRepTools.Read_s(shape, str(path), BRep_Builder())
        return shape
    reader = STEPControl_Reader() if path.suffix.lower() in (".step", ".stp") else IGESControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    return reader.OneShape()


def plate_path() -> Path:
    """The issue's plate (build123d: 200 x 200 x 5, 20 x 20 holes of radius 3, their circles filleted 0.5),
    built once and kept in the temporary directory."""
    path = Path(tempfile.gettempdir()) / "knotwork-bench" / "plate-1206.brep"
    if not path.exists():
        from build123d import Box, BuildPart, GeomType, GridLocations, Hole, export_brep, fillet

        with BuildPart() as plate:
            Box(200, 200, 5)
            with GridLocations(10, 10, 20, 20):
                Hole(3)
            fillet(plate.edges().filter_by(GeomType.CIRCLE), 0.5)
        path.parent.mkdir(parents=True, exist_ok=True)
        if plate.part is None:
            raise RuntimeError("build123d made no plate")
        export_brep(plate.part, str(path))
    return path


def _faces(shape):  # type: ignore[no-untyped-def]
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
    return [TopoDS.Face_s(faces.FindKey(i)) for i in range(1, faces.Size() + 1)]


def _volume_area(shape) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    volume, area = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, volume, 1e-10, False)
    BRepGProp.SurfaceProperties_s(shape, area, 1e-10, False)
    return volume.Mass(), area.Mass()


def _watertight(triangles: np.ndarray) -> bool:
    directed = np.concatenate((triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]))
    _, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    return bool(triangles.size and np.all(counts == 2) and np.unique(directed, axis=0).shape[0] == directed.shape[0])


def _occ_distances(face, points: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Distances of ``points`` ((n, 3)) from the face's surface by OpenCascade: ``GeomAPI_ProjectPointOnSurf``
    (Extrema over the whole surface: every local minimum is found, so seams and poles cannot mislead it), and
    where it finds no perpendicular foot (a point beyond a B-spline's edge), ``ShapeAnalysis_Surface``'s
    projection with boundaries (its ``Gap``)."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt
    from OCP.ShapeAnalysis import ShapeAnalysis_Surface

    surface = BRep_Tool.Surface_s(face)  # located: a copy in the shape's frame
    analysis = None
    out = np.empty(points.shape[0])
    for i, (x, y, z) in enumerate(points.tolist()):
        point = gp_Pnt(x, y, z)
        projection = GeomAPI_ProjectPointOnSurf(point, surface)
        if projection.NbPoints() > 0:
            out[i] = projection.LowerDistance()
            continue
        analysis = analysis or ShapeAnalysis_Surface(surface)
        analysis.ValueOfUV(point, 1e-9)
        out[i] = analysis.Gap()
    return out


def _ours_checked(shape, mesh, source_faces: np.ndarray, rng: np.random.Generator) -> float:  # type: ignore[no-untyped-def]
    """Largest deviation of up to :data:`CHECK_TRIANGLES` random triangles of our mesh by OpenCascade's projector."""
    from geometry.tessellate import SAMPLES

    m = mesh.mesh
    if m.triangles.shape[0] == 0:
        return 0.0
    chosen = rng.choice(m.triangles.shape[0], size=min(CHECK_TRIANGLES, m.triangles.shape[0]), replace=False)
    faces = _faces(shape)
    worst = 0.0
    for f in np.unique(m.face_index[chosen]):
        rows = chosen[m.face_index[chosen] == f]
        samples = np.einsum("sk,mkd->msd", SAMPLES, m.vertices[m.triangles[rows]]).reshape(-1, 3)
        worst = max(worst, float(_occ_distances(faces[int(source_faces[f])], samples).max()))
    return worst


def _occ_mesh(shape, deflection: float) -> float:  # type: ignore[no-untyped-def]
    """BRepMesh on the shape afresh (its old triangulations removed first); the time it took."""
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools

    BRepTools.Clean_s(shape)
    start = time.perf_counter()
    BRepMesh_IncrementalMesh(shape, deflection, False, ANGULAR, True)
    return time.perf_counter() - start


def _occ_deviation(  # type: ignore[no-untyped-def]
    shape, body, mesh, source_faces: np.ndarray, target: float
) -> tuple[int, float]:
    """Triangles of BRepMesh's mesh and their largest deviation, measured by our projection at our samples.

    Each BRepMesh node gets its parameters on the kernel face by projection from the nearest vertex of our
    mesh of that face; the samples' guesses are interpolated from those, as for our own triangles.
    """
    from OCP.BRep import BRep_Tool
    from OCP.TopLoc import TopLoc_Location
    from scipy.spatial import cKDTree

    from geometry.tessellate import SAMPLES
    from geometry.tessellate_brep import closest_points, triangle_deviations

    faces = _faces(shape)
    of_source = {int(s): f for f, s in enumerate(source_faces)}
    m = mesh.mesh
    total, worst = 0, 0.0
    for i, face in enumerate(faces):
        location = TopLoc_Location()
        triangulation = BRep_Tool.Triangulation_s(face, location)
        if triangulation is None or i not in of_source:
            continue
        f = of_source[i]
        transform = location.Transformation()
        located = (triangulation.Node(k).Transformed(transform) for k in range(1, triangulation.NbNodes() + 1))
        nodes = np.array([[p.X(), p.Y(), p.Z()] for p in located])
        tris = np.array([triangulation.Triangle(k).Get() for k in range(1, triangulation.NbTriangles() + 1)]) - 1
        total += tris.shape[0]
        rows = mesh.face_triangles(f)
        if rows.size == 0:
            continue
        ours = m.vertices[m.triangles[rows]].reshape(-1, 3)
        ours_uv = m.corner_uv[rows].reshape(-1, 2)
        tree = cKDTree(ours)
        surface = body.faces[f].surface
        node_uv, _ = closest_points(surface, nodes, ours_uv[tree.query(nodes)[1]])
        corner_uv = node_uv[tris]
        # a triangle across a closed surface's seam has corners a period apart in (u, v): bring them to one
        # side, so the guesses interpolated between them stay by the triangle (the projection clamps them)
        for axis, (lo, hi) in enumerate((surface.domain_u, surface.domain_v)):
            width = hi - lo
            values = corner_uv[:, :, axis]
            across = np.ptp(values, axis=1) > 0.5 * width
            values[across] = np.where(values[across] > lo + 0.5 * width, values[across] - width, values[across])
        deviation, _, _ = triangle_deviations(surface, nodes[tris], corner_uv)
        suspect = np.flatnonzero(deviation > 0.5 * target)
        if suspect.size:
            # near a pole a corner's parameters can be anywhere along its row, and a guess interpolated from
            # them lands far from the foot point: there, also try the parameters of our nearest vertices and
            # keep the smallest distance (each is an upper bound of the true one)
            samples = np.einsum("sk,mkd->msd", SAMPLES, nodes[tris[suspect]]).reshape(-1, 3)
            guess = np.einsum("sk,mkd->msd", SAMPLES, corner_uv[suspect]).reshape(-1, 2)
            _, best = closest_points(surface, samples, guess)
            # the three nearest of our vertices (one of them may be a pole, free along its row)
            for column in tree.query(samples, k=3)[1].T:
                _, other = closest_points(surface, samples, ours_uv[column])
                best = np.minimum(best, other)
            # and OpenCascade's own global projection of the samples still above half the target
            high = np.flatnonzero(best > 0.5 * target)
            if high.size:
                best[high] = np.minimum(best[high], _occ_distances(face, samples[high]))
            deviation[suspect] = best.reshape(suspect.size, -1).max(axis=1)
        worst = max(worst, float(deviation.max()))
    return total, worst


def _matched_brepmesh(  # type: ignore[no-untyped-def]
    shape, body, mesh, source_faces, target: float, tol: float, rounds: int
) -> tuple[float, int, float, float, bool]:
    """The deflection at which BRepMesh's measured deviation matches ``target`` (at most it, at least 90 % of
    it), its triangle count, measured deviation, time and whether it matched.

    The search scales the deflection by ``target / measured`` for at most ``rounds`` meshes, and stops early
    once BRepMesh is still above the target with 20 times our triangles: then the count it had is a lower
    bound of what it needs (reported as not matched).
    """
    deflection = tol
    tried = []
    for _ in range(rounds):
        seconds = _occ_mesh(shape, deflection)
        count, measured = _occ_deviation(shape, body, mesh, source_faces, target)
        tried.append((deflection, count, measured, seconds))
        if 0.9 * target <= measured <= target:
            break
        if measured > target and count > 20 * mesh.mesh.n_triangles:
            break
        ratio = target / max(measured, 1e-300)
        deflection *= min(max(ratio * (0.97 if ratio < 1 else 1.0), 0.25), 4.0)
    matched = [t for t in tried if t[2] <= target]
    if matched:
        return (*max(matched, key=lambda t: t[0]), True)
    return (*tried[-1], False)


def _ours(body, tol: float, repeat: int, serial: bool = False):  # type: ignore[no-untyped-def]
    """Our mesh and its best time of ``repeat``, as a sandbox child makes it (see the module docstring)."""
    from geometry import parallel
    from geometry.tessellate_brep import tessellate_body
    from service.occ.forked_map import forked_map

    best, mesh = float("inf"), None
    for _ in range(repeat):
        with parallel.serial():
            start = time.perf_counter()
            mesh = tessellate_body(body, tol, ANGULAR, mapper=None if serial else forked_map)
            best = min(best, time.perf_counter() - start)
    return mesh, best


def main() -> None:
    from bench.common import table
    from service.occ.brep_bridge import body_from_shape
    from service.occ.sandbox import usable_cores

    quick = "--quick" in sys.argv
    serial = "--serial" in sys.argv
    corpus = _corpus()
    if not corpus.is_dir():
        print(f"the shared corpus {corpus} is not present (set KNOTWORK_CORPUS): the plate only")
    cases = [(p.name, p) for p in sorted(corpus.glob("*")) if p.suffix.lower() in (".step", ".stp", ".igs", ".iges",
                                                                                    ".brep")]
    cases.append(("plate (1,206 faces)", plate_path()))
    # further arguments: only the cases whose name holds one of them
    wanted = [a for a in sys.argv[1:] if not a.startswith("-") and a != "brep_mesh"]
    if wanted:
        cases = [(n, p) for n, p in cases if any(w in n for w in wanted)]
    rows = []
    misses = {"triangles": 0, "time": 0, "watertight": 0, "deviation": 0, "volume": 0}
    for name, path in cases:
        shape = _read(path)
        start = time.perf_counter()
        converted = body_from_shape(shape)
        convert_seconds = time.perf_counter() - start
        body = converted.body
        exact_volume, exact_area = _volume_area(shape)
        for tol in TOLERANCES:
            if quick and tol < 1e-2:
                continue
            big = len(body.faces) > 500
            try:
                mesh, seconds = _ours(body, tol, 1 if big else 3, serial)
            except ValueError as exc:  # the kernel refuses the body (the service falls back to BRepMesh)
                misses["deviation"] += 1
                rows.append((name[:34], f"{tol:g}", f"refused: {exc}"[:60], *([""] * 13)))
                print("  ".join(rows[-1]), flush=True)
                continue
            ours_dev = mesh.mesh.max_deviation
            ours_occ = _ours_checked(shape, mesh, converted.source_faces, np.random.default_rng(0))
            tight = all(_watertight(mesh.solid_triangles(s)) for s in range(len(body.solids)))
            p = mesh.mesh.vertices[mesh.mesh.triangles]
            volume = float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)
            volume_ok = abs(volume - exact_volume) <= tol * exact_area
            deflection, occ_tris, occ_dev, occ_seconds, matched = _matched_brepmesh(
                shape, body, mesh, converted.source_faces, ours_dev, tol, 2 if big else 5
            )
            tri_ratio = mesh.mesh.n_triangles / max(occ_tris, 1)
            time_ratio = seconds / max(occ_seconds, 1e-9)
            misses["triangles"] += tri_ratio > GOAL_TRIANGLES
            misses["time"] += time_ratio > GOAL_TIME
            misses["watertight"] += not tight
            misses["deviation"] += ours_dev > tol or bool(mesh.failures) or ours_occ > tol
            misses["volume"] += not volume_ok
            rows.append((
                name[:34], f"{tol:g}", str(mesh.mesh.n_triangles), f"{ours_dev:.3g}", f"{ours_occ:.3g}",
                f"{seconds:.3f}",
                f"{deflection:.3g}", str(occ_tris) + ("" if matched else "+"), f"{occ_dev:.3g}", f"{occ_seconds:.3f}",
                f"{tri_ratio:.2f}", f"{time_ratio:.2f}", "yes" if tight else "NO", "yes" if volume_ok else "NO",
                f"{convert_seconds:.2f}",
            ))
            print("  ".join(rows[-1]), flush=True)
    print()
    table(rows, ("case", "tol", "ours tris", "ours dev", "ours dev occ", "ours s", "occ defl", "occ tris", "occ dev",
                 "occ s", "tris x", "time x", "watertight", "volume", "convert s"))
    print("\n+: BRepMesh still above our measured deviation at that deflection (its count is a lower bound)")
    cores = "one process" if serial else f"{usable_cores()} forked processes"
    print(f"ours: serial numba kernels, the edges and faces over {cores} (as in a job's sandbox child)")
    print(f"goals: triangles <= {GOAL_TRIANGLES}x BRepMesh at equal measured deviation, time <= {GOAL_TIME}x "
          "BRepMesh (parallel), every solid watertight, deviation <= tolerance, volume within tol * area")
    print("cases missing each goal:", ", ".join(f"{k} {v}/{len(rows)}" for k, v in misses.items()))


if __name__ == "__main__":
    main()
