"""Tolerances of the service's OpenCascade work, documented in one place.

The kernel's own tolerances live in :mod:`geometry.tolerances`; these are the
ones that only make sense next to OpenCascade (sewing, integration, meshing).
The weld tolerance of meshes is :data:`service.mesh.WELD_RTOL`, the triangle
budget :mod:`service.budget`, and the limits that keep one hostile file from
exhausting a worker :mod:`service.exchange.limits`.
"""

from __future__ import annotations

#: Edges of kernel faces closer than ``SEWING_RTOL`` times the model's
#: bounding-box diagonal are sewn together. Faces that share a boundary share
#: its control points exactly, so their edges agree to rounding; 1e-7 leaves
#: ample room for that and is far below any feature of a model.
SEWING_RTOL = 1e-7

#: Floor of the sewing tolerance in millimetres (OpenCascade's
#: ``Precision::Confusion()``), for tiny models.
SEWING_MIN = 1e-7

#: A face boundary shorter than this (mm) is a degenerate edge (a pole of a
#: sphere or a cone's apex); OpenCascade's ``Precision::Confusion()``.
DEGENERATE_TOLERANCE = 1e-7

#: Relative error asked of OpenCascade's adaptive Gauss integration
#: (``BRepGProp.VolumeProperties_s(shape, props, eps, False)``). NOTES.md:
#: the non-adaptive default was 0.44 % off on a rational torus, the adaptive
#: form with 1e-10 was 2e-10 off. ``eps`` is a goal, not a bound: measured
#: (``python -m bench report``) on rational B-spline solids (a torus and a
#: sphere converted from analytic ones), 1e-10 gives 1.5e-8, 1e-9 and 1e-8 give
#: 2e-7, 1e-7 gives 3e-6 (visible in the six digits ``knotwork info`` prints);
#: on the corpus's spline part dm1 1e-8 gives 1.5e-8 against 1e-9 at 1e-10. What
#: a looser eps saves is small: 8-12 % of the plate's 1.5 s per decade (planes,
#: cylinders and tori converge at once; the time is the faces' setup). So the
#: report keeps 1e-10.
PROPERTIES_EPS = 1e-10

#: Finest linear deflection given to BRepMesh, relative to the model's
#: bounding-box diagonal. BRepMesh has no triangle budget of its own; at
#: 1e-6 of the model a curved face already needs millions of triangles, and
#: finer requests would exhaust memory before ``MAX_TRIANGLES`` is checked.
MIN_BREPMESH_RTOL = 1e-6
