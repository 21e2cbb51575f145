"""The report of a kernel model: closedness, volume, area, centroid and the exact box, from the kernel alone.

``POST /v1/models`` stores this report with every kernel model (an imported model keeps the report
of its import). Nothing here runs OpenCascade, so it is safe in the API server process, and it is
fast: for the usual model a few milliseconds.

Keys (named as in the exchange reports, :mod:`service.exchange`, where they overlap; lengths in
model units; absent values are null):

``faces``, ``curves``  how many
``closed``     every face belongs to a closed shell (see :func:`face_topology`)
``solids``     closed shells; ``shells``: open shells and free faces
``volume``     of the closed shells (null when none is closed): the divergence theorem on the
               faces turned outward, by the kernel's Gauss quadrature
               (:meth:`geometry.surface.BSplineSurface.mass_properties`, converged to 1e-13)
``area``       of all faces
``centroid``   of the volume when there is one, else of the area
``bbox``       ``{"min", "max"}``: the tight box of the faces and curves, not the control net's
               (see :func:`exact_bounding_box`)
``warnings``   list of strings (for instance: properties left out of a model too large)

Closedness without sewing
-------------------------
The faces are untrimmed patches, so a closed model is one whose patch boundaries pair up: every
boundary side of every face (its four isocurves at the domain's ends, poles left out) is the very
same curve as exactly one other side, of another face or of the same face (a seam). "The same
curve" is decided on the B-spline itself, not by sampling: both sides are clamped, their domains
mapped onto [0, 1], refined to a common knot vector (knot insertion changes no shape) and, one of
them possibly reversed, compared control point by control point and weight by weight (weights up
to a common factor) to ``SEAM_RTOL`` of the model's extent, the tolerance the kernel's tessellator
uses to share vertices along the same edges. The faces are then oriented consistently across
every paired side (breadth first; a closed shell that cannot be is not a solid) and each closed
shell outward (positive signed volume). Sides that meet only in part (a T-junction: one side
against two halves of another) or are parametrized differently along the same points are not
recognized, and the model is reported open where OpenCascade's sewing, which works to a distance
tolerance, might close it; that is the price of deciding in the server process without
OpenCascade, and the export reports (made in a worker with OpenCascade) say what the sewing made.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geometry import BSplineCurve, BSplineSurface
from geometry.brep_properties import surface_patches
from geometry.tolerances import SEAM_RTOL
from geometry.trimmed import bezier_form

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The box is tight to this times the model's extent: every side lies at most that far beyond the
#: geometry's extreme coordinate, and never inside it. Branch and bound on Bezier patches
#: converges quadratically (a control net's distance to its patch shrinks with the square of the
#: patch's size), so this costs about fifteen subdivisions near each extreme.
BBOX_RTOL = 1e-9

#: Models with more Bezier patches (faces' knot spans, u times v) than this get no properties in
#: the report (a warning says so): the quadrature takes about 0.1 ms per bicubic patch here (0.3 ms
#: at degree 25), so this keeps a report under about a second of one thread. Export the model
#: (the export reports are made in a worker) for its properties.
MAX_REPORT_PATCHES = 4096

#: Nor does a model whose faces' Bezier control points (patches times (degree_u + 1)(degree_v + 1))
#: exceed this: the exact box holds them all at once (32 bytes each: 32 MB).
MAX_REPORT_BEZIER_POINTS = 1_000_000

#: Patches kept at once by the box's branch and bound; past it the box is the (still enclosing)
#: bound reached so far and a warning says it may be loose. Only a pathological model (an extreme
#: attained along very many patches) comes near it.
MAX_BBOX_PATCHES = 200_000

#: Subdivision rounds of the box's branch and bound (each halves the patches kept near an extreme).
MAX_BBOX_ROUNDS = 64


# -- boundary sides --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Side:
    """One boundary side of a face: ``curve`` runs along it; ``forward`` says whether the face's
    boundary (counter-clockwise in ``(u, v)``, the right-hand rule about ``S_u x S_v``) runs the
    curve's way."""

    face: int
    index: int
    curve: BSplineCurve
    forward: bool


def boundary_sides(surface: BSplineSurface, face: int, tolerance: float) -> list[Side]:
    """The four sides of a patch (``v = v0``, ``u = u1``, ``v = v1``, ``u = u0``) less its poles.

    A side whose control points all lie within ``tolerance`` of its first is a pole (a sphere's,
    a cone's apex): it bounds nothing.
    """
    (u0, u1), (v0, v1) = surface.domain_u, surface.domain_v
    candidates = (
        (0, surface.isocurve("v", v0), True),
        (1, surface.isocurve("u", u1), True),
        (2, surface.isocurve("v", v1), False),
        (3, surface.isocurve("u", u0), False),
    )
    sides = []
    for index, curve, forward in candidates:
        points = curve.control_points
        if np.max(np.abs(points - points[0])) <= tolerance:
            continue
        sides.append(Side(face, index, curve, forward))
    return sides


def _unit_form(curve: BSplineCurve, reverse: bool) -> tuple[FloatArray, FloatArray]:
    """Knots on [0, 1] and homogeneous control points with the first weight 1, clamped, maybe reversed."""
    if reverse:
        curve = curve.reverse()
    curve = curve.clamp()
    a, b = curve.domain
    points = curve.homogeneous_points
    return (curve.knots - a) / (b - a), points / points[0, -1]


def _refined(knots: FloatArray, degree: int, points: FloatArray, target: FloatArray) -> FloatArray | None:
    """The control points on the knot vector ``target`` (a refinement of ``knots``), or None if it is not one."""
    missing = _missing_knots(knots, target)
    if missing is None:
        return None
    if missing.size == 0:
        return points
    curve = BSplineCurve.construct_fast_homogeneous(degree, knots, points, True)
    return curve.refine(missing).homogeneous_points


def _missing_knots(knots: FloatArray, target: FloatArray) -> FloatArray | None:
    """The knots of ``target`` that ``knots`` lacks (with multiplicity); None if ``knots`` has one ``target`` lacks."""
    i = j = 0
    missing = []
    while i < knots.size and j < target.size:
        if abs(knots[i] - target[j]) <= 1e-12:
            i += 1
            j += 1
        elif target[j] < knots[i]:
            missing.append(target[j])
            j += 1
        else:
            return None
    if i < knots.size:
        return None
    missing.extend(target[j:])
    return np.asarray(missing, dtype=np.float64)


def _union_knots(first: FloatArray, second: FloatArray) -> FloatArray:
    """The smallest knot vector both refine to (each value with the larger of its two multiplicities)."""
    values = np.concatenate((first, second))
    values.sort()
    distinct = values[np.concatenate(([True], np.diff(values) > 1e-12))]
    out = []
    for value in distinct:
        count = max(int(np.sum(np.abs(first - value) <= 1e-12)), int(np.sum(np.abs(second - value) <= 1e-12)))
        out.extend([value] * count)
    return np.asarray(out, dtype=np.float64)


def curve_relation(first: BSplineCurve, second: BSplineCurve, tolerance: float) -> bool | None:
    """``False`` if the curves are the same curve run the same way, ``True`` if reversed, ``None`` if not the same.

    Exact, on the B-splines (see the module docstring): same degree; after clamping, mapping the
    domains onto [0, 1] and refining both to the union of their knots, control points within
    ``tolerance`` (max norm) and weights, each curve's scaled so its first is 1, within ``SEAM_RTOL``.
    """
    if first.degree != second.degree or first.dim != second.dim:
        return None
    p = first.degree
    knots_a, points_a = _unit_form(first, False)
    for reverse in (False, True):
        knots_b, points_b = _unit_form(second, reverse)
        target = _union_knots(knots_a, knots_b)
        if target.size - p - 1 > 4 * max(points_a.shape[0], points_b.shape[0]):
            continue  # the two knot vectors have little in common: not the same curve (and not worth refining)
        refined_a = _refined(knots_a, p, points_a, target)
        refined_b = _refined(knots_b, p, points_b, target)
        if refined_a is None or refined_b is None:
            continue
        weights_a, weights_b = refined_a[:, -1:], refined_b[:, -1:]
        if np.max(np.abs(weights_a - weights_b) / np.maximum(np.abs(weights_a), np.abs(weights_b))) > SEAM_RTOL:
            continue
        if np.max(np.abs(refined_a[:, :-1] / weights_a - refined_b[:, :-1] / weights_b)) <= tolerance:
            return reverse
    return None


# -- topology --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Topology:
    """How untrimmed faces fit together.

    Attributes
    ----------
    shells : list of (k,) int64
        The faces of each connected set (faces are connected through the sides they share).
    closed : (n_shells,) bool
        Whether every side of the shell's faces pairs with exactly one other and the shell is orientable.
    flip : (n_faces,) bool
        Faces to reverse so every shell is consistently oriented, and each closed shell outward
        once :func:`kernel_report` has the signed volumes (here: consistently only).
    """

    shells: list[IntArray]
    closed: NDArray[np.bool_]
    flip: NDArray[np.bool_]


def model_extent(faces: Sequence[BSplineSurface], curves: Sequence[BSplineCurve] = ()) -> float:
    """The largest coordinate range of all control points (the scale of the model's tolerances)."""
    ranges = [float(np.max(np.ptp(f.control_points.reshape(-1, f.dim), axis=0))) for f in faces]
    ranges += [float(np.max(np.ptp(c.control_points, axis=0))) for c in curves]
    return max(ranges, default=0.0)


def face_topology(faces: Sequence[BSplineSurface], extent: float | None = None) -> Topology:
    """Pair the faces' boundary sides, group faces into shells, orient them (see the module docstring)."""
    n = len(faces)
    scale = model_extent(faces) if extent is None else extent
    tolerance = SEAM_RTOL * scale
    sides = [side for f, face in enumerate(faces) for side in boundary_sides(face, f, tolerance)]
    parent = np.arange(len(sides))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    relation: dict[tuple[int, int], bool] = {}
    if len(sides) > 1:
        # candidates: the midpoint and the two ends in a canonical order (a reversed curve has the same key)
        keys = []
        for side in sides:
            lo, hi = side.curve.domain
            ends = side.curve.evaluate(np.array([lo, 0.5 * (lo + hi), hi]))
            first, last = (ends[0], ends[2]) if tuple(ends[0]) <= tuple(ends[2]) else (ends[2], ends[0])
            keys.append(np.concatenate((ends[1], first, last)))
        # curves within the tolerance have their key points within it, coordinate by coordinate
        from scipy.spatial import cKDTree  # scipy loads where it is used: see geometry/__init__

        pairs = cKDTree(np.array(keys)).query_pairs(r=4 * tolerance + 1e-300, output_type="ndarray")
        for i, j in pairs:
            found = curve_relation(sides[int(i)].curve, sides[int(j)].curve, tolerance)
            if found is None:
                continue
            relation[(int(i), int(j))] = found
            parent[root(int(i))] = root(int(j))
    groups: dict[int, list[int]] = {}
    for k in range(len(sides)):
        groups.setdefault(root(k), []).append(k)
    # faces joined by shared sides; the parity of each join: do the two faces keep their orientations?
    adjacency: list[list[tuple[int, bool]]] = [[] for _ in range(n)]
    paired = np.zeros(len(sides), dtype=bool)
    for members in groups.values():
        if len(members) != 2:
            if len(members) > 2:  # non-manifold: the faces still hang together, with no orientation to keep
                for other in members[1:]:
                    adjacency[sides[members[0]].face].append((sides[other].face, True))
                    adjacency[sides[other].face].append((sides[members[0]].face, True))
            continue
        i, j = sorted(members)
        reverse = relation.get((i, j), relation.get((j, i)))
        if reverse is None:  # joined through a third side of the group: cannot happen for a group of two
            continue
        a, b = sides[i], sides[j]
        # boundaries agree when they run the shared curve in opposite directions
        same_way = a.forward == (b.forward != reverse)
        keep = not same_way
        adjacency[a.face].append((b.face, keep))
        adjacency[b.face].append((a.face, keep))
        paired[i] = paired[j] = True
    open_faces = np.zeros(n, dtype=bool)
    for k, side in enumerate(sides):
        if not paired[k]:
            open_faces[side.face] = True
    flip = np.zeros(n, dtype=bool)
    seen = np.zeros(n, dtype=bool)
    shells: list[IntArray] = []
    closed: list[bool] = []
    for start in range(n):
        if seen[start]:
            continue
        seen[start] = True
        members = [start]
        orientable = True
        queue = deque([start])
        while queue:
            f = queue.popleft()
            for g, keep in adjacency[f]:
                wanted = flip[f] if keep else not flip[f]
                if not seen[g]:
                    seen[g] = True
                    flip[g] = wanted
                    members.append(g)
                    queue.append(g)
                elif flip[g] != wanted:
                    orientable = False
        shell = np.array(sorted(members), dtype=np.int64)
        shells.append(shell)
        closed.append(orientable and not bool(np.any(open_faces[shell])))
    return Topology(shells, np.array(closed, dtype=bool), flip)


# -- the exact box ---------------------------------------------------------------------------------
def _halves(nets: FloatArray, axis: int) -> tuple[FloatArray, FloatArray]:
    """De Casteljau at the middle of parameter ``axis`` (1: u, 2: v) of Bezier nets ``(k, a, b, W)``."""
    work = nets if axis == 1 else nets.swapaxes(1, 2)
    n = work.shape[1]
    left = np.empty_like(work)
    right = np.empty_like(work)
    left[:, 0] = work[:, 0]
    right[:, n - 1] = work[:, n - 1]
    for r in range(1, n):
        work = 0.5 * (work[:, :-1] + work[:, 1:])
        left[:, r] = work[:, 0]
        right[:, n - 1 - r] = work[:, -1]
    if axis == 2:
        return left.swapaxes(1, 2), right.swapaxes(1, 2)
    return left, right


def _coordinates(nets: FloatArray, objective: IntArray) -> FloatArray:
    """``sign * x[coordinate]`` of each net's points, ``(k, a, b)``, for objective ``2 * coordinate + (sign < 0)``."""
    coordinate = objective // 2
    sign = 1.0 - 2.0 * (objective % 2)
    picked = np.take_along_axis(nets, coordinate[:, None, None, None], axis=3)[..., 0]
    return np.asarray(sign[:, None, None] * picked / nets[..., -1])


def _extremes(groups: list[FloatArray], tolerance: float) -> tuple[FloatArray, bool]:
    """Upper bounds of ``+x, -x, +y, -y, +z, -z`` over homogeneous Bezier nets, each within ``tolerance`` of the max.

    Branch and bound, the six objectives at once: a net's largest projected coordinate bounds its
    patch (convex hull, positive weights) and a patch's corners lie on it. A patch that cannot
    reach more than ``tolerance`` above the best corner of its objective is dropped; the rest are
    halved in the direction the coordinate bends most (a ridge, such as a torus's top circle, is
    then cut across only). Returns ``(bounds (6,), tight)``; ``tight`` is False when
    :data:`MAX_BBOX_PATCHES` or :data:`MAX_BBOX_ROUNDS` stopped it first (the bounds still enclose).
    """
    best = np.full(6, -np.inf)  # the largest value found on the geometry
    bound = np.full(6, -np.inf)  # the largest upper bound of a patch dropped
    active = [(nets, objective) for nets in groups for objective in [np.repeat(np.arange(6), nets.shape[0])]]
    active = [(np.tile(nets, (6, 1, 1, 1)), objective) for (nets, objective) in active]
    for _ in range(MAX_BBOX_ROUNDS):
        coordinates = [_coordinates(nets, objective) for nets, objective in active]
        uppers = [x.max(axis=(1, 2)) for x in coordinates]
        for (_, objective), x in zip(active, coordinates):
            np.maximum.at(best, objective, x[:, [0, -1]][:, :, [0, -1]].max(axis=(1, 2)))
        kept = []
        for (nets, objective), x, upper in zip(active, coordinates, uppers):
            done = upper <= best[objective] + tolerance
            np.maximum.at(bound, objective[done], upper[done])
            if not np.all(done):
                kept.append((nets[~done], objective[~done], x[~done]))
        if not kept:
            return np.maximum(bound, best), True
        if sum(nets.shape[0] for nets, _, _ in kept) > MAX_BBOX_PATCHES:
            break
        active = []
        for nets, objective, x in kept:
            if x.shape[2] == 1 or x.shape[1] == 1:
                along_u = np.full(x.shape[0], x.shape[2] == 1)
            else:
                bend_u = np.abs(np.diff(x, 2, axis=1)).max(axis=(1, 2)) if x.shape[1] > 2 else 0.0
                bend_v = np.abs(np.diff(x, 2, axis=2)).max(axis=(1, 2)) if x.shape[2] > 2 else 0.0
                # where neither direction bends (a bilinear net) cut across the larger spread
                spread_u = np.ptp(x, axis=1).max(axis=1)
                spread_v = np.ptp(x, axis=2).max(axis=1)
                along_u = np.asarray(bend_u + 1e-3 * spread_u >= bend_v + 1e-3 * spread_v)
            for axis, chosen in ((1, along_u), (2, ~along_u)):
                if np.any(chosen):
                    left, right = _halves(nets[chosen], axis)
                    active.append((np.concatenate((left, right)), np.tile(objective[chosen], 2)))
    for nets, objective in active:
        np.maximum.at(bound, objective, _coordinates(nets, objective).max(axis=(1, 2)))
    return np.maximum(bound, best), False


def _as_3d(points: FloatArray) -> FloatArray:
    """Homogeneous points ``(..., dim + 1)`` with ``dim <= 3`` padded to ``(..., 4)`` (zeros for missing axes)."""
    dim = points.shape[-1] - 1
    if dim == 3:
        return points
    pad = np.zeros(points.shape[:-1] + (3 - dim,))
    return np.concatenate((points[..., :dim], pad, points[..., dim:]), axis=-1)


def exact_bounding_box(
    faces: Sequence[BSplineSurface], curves: Sequence[BSplineCurve] = (), rtol: float = BBOX_RTOL
) -> tuple[dict[str, list[float]] | None, bool]:
    """The tight axis-aligned box of faces and curves (of up to 3 dimensions; fewer are padded with zeros).

    Each face and curve is cut into its Bezier patches (:func:`geometry.brep_properties.surface_patches`,
    :func:`geometry.trimmed.bezier_form`); each of the six extremes is then bounded by branch and
    bound (:func:`_extremes`) to ``rtol`` times the model's extent. The box encloses the geometry and
    each side is at most that far beyond it.

    Returns
    -------
    box : {"min": [x, y, z], "max": [x, y, z]} or None (no geometry)
    tight : bool
        False when a limit stopped the refinement (the box then encloses but may be loose).
    """
    groups: dict[tuple[int, ...], list[FloatArray]] = {}
    for face in faces:
        if face.dim == 3:
            _, _, patches = surface_patches(face)
        else:
            padded = BSplineSurface.construct_fast_homogeneous(
                face.degree_u, face.degree_v, face.knots_u, face.knots_v, _as_3d(face.homogeneous_points), True
            )
            _, _, patches = surface_patches(padded)
        groups.setdefault(patches.shape[1:], []).append(patches)
    for curve in curves:
        _, pieces = bezier_form(curve.knots, curve.degree, _as_3d(curve.homogeneous_points))
        nets = pieces[:, :, None, :]
        groups.setdefault(nets.shape[1:], []).append(nets)
    if not groups:
        return None, True
    stacked = [np.concatenate(parts) for parts in groups.values()]
    tolerance = rtol * model_extent(faces, curves)
    bounds, tight = _extremes(stacked, tolerance)
    return {"min": (-bounds[1::2]).tolist(), "max": bounds[0::2].tolist()}, tight


# -- the report ------------------------------------------------------------------------------------
def _bezier_size(face: BSplineSurface) -> tuple[int, int]:
    """Patches and Bezier control points of a face."""
    spans_u = np.unique(face.knots_u[face.degree_u : face.n_control_u + 1]).size - 1
    spans_v = np.unique(face.knots_v[face.degree_v : face.n_control_v + 1]).size - 1
    patches = spans_u * spans_v
    return patches, patches * (face.degree_u + 1) * (face.degree_v + 1)


def _curve_bezier_points(curve: BSplineCurve) -> int:
    spans = np.unique(curve.knots[curve.degree : curve.n_control + 1]).size - 1
    return spans * (curve.degree + 1)


def kernel_report(faces: Sequence[BSplineSurface], curves: Sequence[BSplineCurve] = ()) -> dict[str, Any]:
    """The report of a kernel model's faces and wire curves (keys in the module docstring).

    Parameters
    ----------
    faces : sequence of BSplineSurface
        Untrimmed patches, in 3D for the properties (faces of other dimensions are counted, and
        leave volume, area and centroid null; 2D ones still have a box, padded with z = 0).
    curves : sequence of BSplineCurve
        Wire curves: in the box only.
    """
    report: dict[str, Any] = {
        "faces": len(faces),
        "curves": len(curves),
        "closed": None,
        "solids": None,
        "shells": None,
        "volume": None,
        "area": None,
        "centroid": None,
        "bbox": None,
        "warnings": [],
    }
    warnings: list[str] = report["warnings"]
    sizes = [_bezier_size(face) for face in faces]
    patches = sum(s[0] for s in sizes)
    points = sum(s[1] for s in sizes) + sum(_curve_bezier_points(c) for c in curves)
    if patches > MAX_REPORT_PATCHES or points > MAX_REPORT_BEZIER_POINTS:
        warnings.append(
            f"the model has {patches} Bezier patches and {points} Bezier control points, more than the report "
            f"computes inline ({MAX_REPORT_PATCHES} and {MAX_REPORT_BEZIER_POINTS}): no closedness, properties "
            "or box here; the report of an export (for example STEP or BREP) has them"
        )
        return report
    if any(f.dim > 3 for f in faces) or any(c.dim > 3 for c in curves):
        warnings.append("geometry of more than 3 dimensions has no box, volume or area in space")
    else:
        box, tight = exact_bounding_box(faces, curves)
        report["bbox"] = box
        if not tight:
            warnings.append("the bounding box encloses the geometry but may be loose (its refinement was cut short)")
    solid_faces = [f for f in faces if f.dim == 3]
    if not faces:
        return report
    if len(solid_faces) != len(faces):
        warnings.append("faces that are not 3D have no volume or area")
        return report
    topology = face_topology(faces, model_extent(faces, curves))
    properties = [face.mass_properties() for face in faces]
    sign = np.where(topology.flip, -1.0, 1.0)
    volume = 0.0
    volume_moment = np.zeros(3)
    for shell, closed in zip(topology.shells, topology.closed):
        if not closed:
            continue
        signed = float(sum(sign[f] * properties[f]["signed_volume"] for f in shell))
        outward = 1.0 if signed >= 0 else -1.0
        sign[shell] *= outward
        volume += abs(signed)
        volume_moment += np.sum([sign[f] * properties[f]["volume_moment"] for f in shell], axis=0)
    area = float(sum(p["area"] for p in properties))
    solids = int(np.count_nonzero(topology.closed))
    report.update(
        closed=bool(np.all(topology.closed)),
        solids=solids,
        shells=len(topology.shells) - solids,
        area=area,
    )
    if solids:
        report["volume"] = volume
    if solids and volume > 0:
        report["centroid"] = (volume_moment / volume).tolist()
    elif area > 0:
        report["centroid"] = (np.sum([p["area_moment"] for p in properties], axis=0) / area).tolist()
    return report
