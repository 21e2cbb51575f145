"""No real file fails (issue 13): the ``Geom_BSplineSurface::Segment`` failure reproduced and fixed, one bad
face left out with a warning instead of failing the file.

The constructed faces are tests/test_brep_bridge.py's: a periodic cubic B-spline tube (period 8) with a band
face at or beyond its knot range, its p-curves widened past one period as a file's tolerance-widened edges
are. Oracles: OpenCascade's own evaluation of the periodic surface (``Geom_BSplineSurface.Value``) at the
parameters the face uses, and the face counts of the B-rep. The sweep of every face of every corpus file
through the bridge is tests/test_corpus.py's ``test_converts_to_one_nurbs_face_per_brep_face``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from OCP.BRep import BRep_Builder
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
from OCP.BRepTools import BRepTools
from OCP.Geom import Geom_Plane
from OCP.gp import gp_Pln
from OCP.Standard import Standard_DomainError
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS_Compound, TopoDS_Face
from test_brep_bridge import band_face, periodic_surface

from geometry.brep import BRepBody
from geometry.surface import BSplineSurface
from service.exchange import ExportOptions, export_model
from service.model import Model
from service.occ import bridge

CASES = [(0.0, 0.0), (4.0, 0.0), (12.0, 0.0), (-6.0, 0.0), (0.0, 1e-6), (4.0, 1e-6), (4.0, 1e-3)]


@pytest.mark.parametrize("start, widen", CASES)
def test_a_periodic_face_at_or_beyond_its_knot_range_converts(start, widen):
    surface = periodic_surface()
    face = band_face(surface, start, widen)
    low, high = BRepTools.UVBounds_s(face)[:2]
    if widen:  # the failure of issue 13: segmenting to the face's bounds
        with pytest.raises(Standard_DomainError, match="Geom_BSplineSurface::Segment"):
            surface.Copy().Segment(*BRepTools.UVBounds_s(face))
    kernel = bridge.face_to_surface(face)
    u0, u1 = kernel.domain_u
    assert u0 == pytest.approx(low, abs=1e-9) and u1 - u0 == pytest.approx(min(high - low, 8.0), abs=1e-9)
    u = np.linspace(u0, u1, 33)
    for v in (0.0, 0.37, 1.0):
        expected = np.array([surface.Value(float(x), v).Coord() for x in u])
        np.testing.assert_allclose(kernel.evaluate(u, np.full_like(u, v)), expected, rtol=0, atol=1e-9)


def compound(*faces_or_shapes):
    builder = BRep_Builder()
    out = TopoDS_Compound()
    builder.MakeCompound(out)
    for item in faces_or_shapes:
        builder.Add(out, item)
    return out


def test_the_json_and_mesh_exports_of_a_widened_periodic_face_work():
    shape = compound(band_face(periodic_surface(), 4.0, 1e-6))
    model = Model.single("tube", brep=bridge.brep_to_bytes(shape))
    # The untrimmed conversion (one patch per face, Segment to the face's bounds) is where the error was.
    [face], _, dropped = bridge.brep_geometry_with_warnings(bridge.brep_to_bytes(shape))
    assert dropped == []
    kernel = BSplineSurface.from_dict(face)
    u = np.linspace(*kernel.domain_u, 9)
    expected = np.array([periodic_surface().Value(float(x), 0.5).Coord() for x in u])
    np.testing.assert_allclose(kernel.evaluate(u, np.full_like(u, 0.5)), expected, rtol=0, atol=1e-9)
    # The JSON export carries the trimmed body (issue 14): its one face on the same surface.
    written = export_model(model, "json")
    assert written.report["warnings"] == []
    [body_face] = BRepBody.from_dict(json.loads(written.data)["parts"][0]["body"]).faces
    surface = body_face.surface
    u = np.linspace(*surface.domain_u, 9)
    expected = np.array([periodic_surface().Value(float(x), 0.5).Coord() for x in u])
    np.testing.assert_allclose(surface.evaluate(u, np.full_like(u, 0.5)), expected, rtol=0, atol=1e-9)
    for fmt in ("stl", "glb"):
        mesh = export_model(model, fmt, ExportOptions(tolerance=0.01))
        assert mesh.report["triangles"] > 0


def test_a_face_that_cannot_be_converted_is_left_out_with_a_warning():
    bare = TopoDS_Face()  # a plane without a boundary: GeomConvert refuses the infinite surface
    BRep_Builder().MakeFace(bare, Geom_Plane(gp_Pln()), TopLoc_Location(), 1e-7)
    with pytest.raises(bridge.BridgeError, match="infinite surface"):
        bridge.face_to_surface(bare)
    box = BRepPrimAPI_MakeBox(1.0, 2.0, 3.0).Shape()
    shape = compound(box, bare)
    faces = bridge.iter_faces(shape)
    assert len(faces) == 7
    bad = next(k for k, face in enumerate(faces) if face.IsSame(bare))
    colors = [(0.0, 0.0, 1.0) if k != bad else (1.0, 0.0, 0.0) for k in range(7)]
    model = Model.single("box and plane", brep=bridge.brep_to_bytes(shape), face_colors=tuple(colors))
    written = export_model(model, "json")
    document = json.loads(written.data)
    part = document["parts"][0]
    assert len(part["faces"]) == 6
    # the colours of the faces kept stay theirs: the bad face's red went with it
    assert all(c == [0.0, 0.0, 1.0] for c in part["face_colors"]) and len(part["face_colors"]) == 6
    # Two warnings: the part falls back from a trimmed body to untrimmed patches, and the bad face is left out.
    trims, dropped = written.report["warnings"]
    assert "untrimmed NURBS patches" in trims and f"face {bad}" in trims
    assert f"face {bad} could not be converted" in dropped and "infinite surface" in dropped
    areas = sorted(BSplineSurface.from_dict(f).area() for f in part["faces"])
    np.testing.assert_allclose(areas, [2, 2, 3, 3, 6, 6], rtol=1e-12)
