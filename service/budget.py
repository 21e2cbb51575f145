"""The triangle budget (``Settings.max_triangles``): one place decides whether a mesh may be made.

Every path that meshes goes through these checks, in the API server and in
the workers alike:

* Kernel faces (NURBS from JSON, a kernel model): :func:`check_kernel_faces`
  (and :func:`check_placed_faces` for a document's instances) estimates the
  mesh from the control nets (:func:`estimate_triangles`, no
  meshing) and refuses before any tessellation starts. The server runs it
  before dispatching work (``POST /v1/tessellate``, the JSON mesh of a
  model, a mesh export, a conversion job of a kernel-JSON upload at
  submission); the workers run it again inside the task (an export, a mesh,
  a conversion job), where the model is at hand, via
  :func:`service.exchange.exporting.mesh_parts`.
* Imported B-reps: their trimmed faces have no estimate worth trusting, so
  BRepMesh's output is counted face by face, before the mesh arrays are
  built or anything is written (:func:`check_triangle_count` in
  ``service.occ.meshing.mesh_shape``).

The budget travels with the work: the API node that accepts a request or a
job puts its ``max_triangles`` in the task's parameters, and the worker
(embedded pool or Celery) enforces that value. A refusal is a
:class:`TriangleBudgetExceeded` (an ``ExchangeError`` with ``field`` and
``code = "limit_exceeded"``), which the routes answer with 422 and a job
records as its error.

Pure NumPy: the server imports this without OpenCascade.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from service.errors import ExchangeError

#: Most triangles any mesh may have, whatever the settings say (the budget of the command line, which
#: has no settings): the same cap as the OpenCascade meshing's.
MAX_TRIANGLES = 5_000_000


class TriangleBudgetExceeded(ExchangeError):
    """A mesh would have (or has) more triangles than the budget; ``field`` is the option to change.

    An :class:`~service.errors.ExchangeError` (a bad option), as every refusal of an export is;
    ``code`` is what the API answers with.
    """

    code = "limit_exceeded"

    def __init__(self, message: str, field: str | None = "tolerance") -> None:
        super().__init__(message, field)


def budget_of(max_triangles: int | None) -> int:
    """The budget to enforce: ``max_triangles`` (the settings'), never above :data:`MAX_TRIANGLES`."""
    if max_triangles is None:
        return MAX_TRIANGLES
    return max(1, min(int(max_triangles), MAX_TRIANGLES))


def estimate_triangles(surface: Any, tolerance: float) -> int:
    """Rough count of triangles a mesh within ``tolerance`` needs, from the control net alone.

    Parameters
    ----------
    surface : BSplineSurface
        Its ``control_points`` are a ``(nu, nv, dim)`` array.
    tolerance : float
        Largest distance of the mesh from the surface.

    Returns
    -------
    int
        The estimate (at most ``2**62``).

    Notes
    -----
    A span whose control polygon has second difference ``D`` deviates from its
    chord by about ``D / 8``; cutting it into ``k`` pieces divides that by
    ``k**2``, so each direction needs about ``sqrt(D / (8 tolerance))`` pieces
    per control span (and ``sqrt(D_uv / (4 tolerance))`` for the twist of
    bilinear cells). On circles this errs high by about 1.5x; it exists to
    refuse requests that would need billions of triangles before any work
    starts, not to predict the mesh.
    """
    net = np.asarray(surface.control_points, dtype=np.float64)
    nu, nv = net.shape[:2]

    def largest(diff: np.ndarray) -> float:
        return float(np.max(np.linalg.norm(diff, axis=-1))) if diff.size else 0.0

    d_uu = largest(net[2:] - 2 * net[1:-1] + net[:-2]) if nu > 2 else 0.0
    d_vv = largest(net[:, 2:] - 2 * net[:, 1:-1] + net[:, :-2]) if nv > 2 else 0.0
    d_uv = largest(net[1:, 1:] - net[1:, :-1] - net[:-1, 1:] + net[:-1, :-1])
    twist = np.sqrt(d_uv / (4 * tolerance))
    per_u = max(1.0, float(np.sqrt(d_uu / (8 * tolerance))), float(twist))
    per_v = max(1.0, float(np.sqrt(d_vv / (8 * tolerance))), float(twist))
    return int(min(2.0 * (nu - 1) * per_u * (nv - 1) * per_v, 2.0**62))


def absolute_tolerance(faces: Sequence[Any], tolerance: float, relative: bool) -> float:
    """``tolerance`` in model units: a relative one is scaled by the diagonal of the control nets' box.

    The control nets hold the faces (convex hull property), so this box is at least the model's and
    the estimate made with it is never above the one made with the exact box.
    """
    if not relative or not faces:
        return float(tolerance)
    nets = np.vstack([np.asarray(f.control_points, dtype=np.float64).reshape(-1, f.dim) for f in faces])
    return float(tolerance) * (float(np.linalg.norm(np.ptp(nets, axis=0))) or 1.0)


def check_kernel_faces(faces: Sequence[Any], tolerance: float, budget: int, field: str = "tolerance") -> int:
    """Refuse (:class:`TriangleBudgetExceeded`) kernel faces whose mesh within ``tolerance`` would exceed ``budget``.

    ``tolerance`` is absolute (see :func:`absolute_tolerance`). Returns the estimate.
    """
    estimate = sum(estimate_triangles(face, tolerance) for face in faces)
    if estimate > budget:
        raise TriangleBudgetExceeded(
            f"{field}: a mesh within {tolerance:g} would need about {estimate} triangles, above the budget of "
            f"{budget}; use a coarser tolerance",
            field,
        )
    return estimate


def check_placed_faces(
    placed: Sequence[tuple[Sequence[Any], Any]], tolerance: float, relative: bool, budget: int,
    field: str = "tolerance",
) -> int:
    """Refuse kernel faces placed in a document whose mesh within ``tolerance`` would exceed ``budget``.

    Parameters
    ----------
    placed : sequence of (faces, transform)
        One entry per instance: its part's kernel faces and its world placement, a (4, 4) matrix
        ``[[s R, t], [0, 0, 0, 1]]`` (a part is meshed once, within ``tolerance / s``, and every
        instance's triangles count).
    tolerance : float
        Relative to the diagonal of the placed control nets' box when ``relative`` (as
        :func:`absolute_tolerance`), else absolute.

    Returns the estimate. One instance at the identity gives :func:`check_kernel_faces`'s.
    """
    if relative and placed:
        nets = []
        for faces, matrix in placed:
            m = np.asarray(matrix, dtype=np.float64)
            for face in faces:
                net = np.asarray(face.control_points, dtype=np.float64).reshape(-1, face.dim)
                if net.shape[1] == 3:
                    net = net @ m[:3, :3].T + m[:3, 3]
                nets.append(net)
        if nets and len({n.shape[1] for n in nets}) == 1:
            tolerance = float(tolerance) * (float(np.linalg.norm(np.ptp(np.vstack(nets), axis=0))) or 1.0)
    estimates: dict[tuple[int, float], int] = {}
    estimate = 0
    for faces, matrix in placed:
        scale = float(np.cbrt(np.linalg.det(np.asarray(matrix, dtype=np.float64)[:3, :3])))
        key = (id(faces), scale)
        if key not in estimates:
            estimates[key] = sum(estimate_triangles(face, tolerance / scale) for face in faces)
        estimate += estimates[key]
    if estimate > budget:
        raise TriangleBudgetExceeded(
            f"{field}: a mesh within {tolerance:g} would need about {estimate} triangles, above the budget of "
            f"{budget}; use a coarser tolerance",
            field,
        )
    return estimate


def check_triangle_count(count: int, budget: int, field: str = "tolerance") -> None:
    """Refuse a mesh that has ``count`` triangles when that is above ``budget``."""
    if count > budget:
        raise TriangleBudgetExceeded(
            f"{field}: the mesh has {count} triangles, above the budget of {budget}; use a coarser tolerance",
            field,
        )
