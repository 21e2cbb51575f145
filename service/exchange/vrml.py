"""VRML 2.0 (``.wrl``) through cadquery's exporter (which writes with OpenCascade's ``VrmlAPI``).

cadquery's VRML export meshes a shape only if it has no triangulation within
the tolerance, then writes the shape's triangulations. We give it a face
that carries our mesh as its ``Poly_Triangulation`` (deflection set to the
measured deviation), so the file holds the same triangles as every other
mesh format. OpenCascade's VRML writer prints coordinates with 6
significant digits; the exporter reads the written coordinates back and
adds the rounding to the reported deviation.
"""

from __future__ import annotations

import os
import re
import tempfile
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from OCP.BRep import BRep_Builder
from OCP.gp import gp_Pnt
from OCP.Poly import Poly_Triangle, Poly_Triangulation
from OCP.TopoDS import TopoDS_Face

from service.errors import ExchangeError
from service.mesh import MeshData

from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions
    from .scene import MeshScene

_POINTS = re.compile(rb"point\s*\[([^\]]*)\]")


def write(mesh: MeshData, tolerance: float, angular_tolerance: float) -> bytes:
    """VRML bytes of ``mesh``."""
    try:
        import cadquery as cq
        from cadquery.occ_impl.exporters import export
    except ImportError as exc:  # cadquery is a declared dependency; say so if it is missing
        raise ExchangeError(f"the VRML format is not available (cadquery is not installed: {exc})", "format") from None
    triangulation = Poly_Triangulation(mesh.vertices.shape[0], mesh.triangles.shape[0], False, False)
    for i, (x, y, z) in enumerate(mesh.vertices.tolist(), start=1):
        triangulation.SetNode(i, gp_Pnt(x, y, z))
    for i, (a, b, c) in enumerate((mesh.triangles + 1).tolist(), start=1):
        triangulation.SetTriangle(i, Poly_Triangle(a, b, c))
    triangulation.Deflection(min(mesh.deviation or 0.0, tolerance))
    face = TopoDS_Face()
    BRep_Builder().MakeFace(face, triangulation)
    with tempfile.TemporaryDirectory(prefix="knotwork-wrl-") as directory:
        path = os.path.join(directory, "model.wrl")
        export(cq.Shape.cast(face), path, exportType="VRML", tolerance=tolerance, angularTolerance=angular_tolerance)
        with open(path, "rb") as handle:
            return handle.read()


def read_points(data: bytes) -> NDArray[np.float64]:
    """The coordinates of every ``point [...]`` block of VRML text (to measure the rounding)."""
    blocks = _POINTS.findall(data)
    if not blocks:
        return np.empty((0, 3))
    numbers = np.array(b" ".join(blocks).replace(b",", b" ").split(), dtype=np.float64)
    return numbers.reshape(-1, 3)


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    """:func:`write` at the mesh's tolerance; the rounding of the text is measured on the points written back."""
    mesh = scene.flat
    tolerance = mesh.tolerance if mesh.tolerance else options.tolerance
    data = write(mesh, tolerance, options.angular_tolerance)
    written = read_points(data)
    if written.shape == mesh.vertices.shape:
        return Written(data, rounding=float(np.max(np.linalg.norm(written - mesh.vertices, axis=1))))
    return Written(data, warnings=("the VRML writer changed the vertex list; its rounding was not measured",),
                   rounding=float("nan"))


HANDLERS = {"wrl": Handler("mesh", write=write_file)}
