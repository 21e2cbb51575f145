"""``POST /v1/models`` and ``GET /v1/models/{id}``: the kernel model's report (service/reports.py).

Oracles: closed forms (torus, sphere, a box of patches), OpenCascade reading back the model's own
STEP export (made in a worker: adaptive BRepGProp), and the export reports' keys.
"""

from __future__ import annotations

import io
import math
import time

import numpy as np
import pytest
import trimesh
from api_helpers import unhandled_errors
from OCP.BRepGProp import BRepGProp
from OCP.GProp import GProp_GProps
from OCP.IFSelect import IFSelect_RetDone
from OCP.STEPControl import STEPControl_Reader

from geometry import primitives
from service.exchange.reports import REPORT_KEYS
from service.reports import BBOX_RTOL

#: What a kernel model's report holds besides the keys it shares with the export reports.
OWN_KEYS = {"control_points", "control_box", "closed"}


def post_model(client, body: dict) -> dict:
    response = client.post("/v1/models", json=body)
    assert response.status_code == 201, response.text
    return response.json()


def test_torus_model_reports_exact_properties_and_get_returns_them(client, tmp_path) -> None:
    major, minor = 5.0, 1.5
    torus = primitives.torus(major, minor, [1.0, 2.0, 3.0])
    model = post_model(client, {"geometry": torus.to_dict(), "name": "report torus"})
    report = model["report"]
    assert set(report) - OWN_KEYS <= set(REPORT_KEYS), "the report's keys are the export reports' where they overlap"
    assert (report["closed"], report["solids"], report["shells"], report["faces"]) == (True, 1, 0, 1)
    assert report["volume"] == pytest.approx(2 * math.pi**2 * major * minor**2, rel=1e-11)
    assert report["area"] == pytest.approx(4 * math.pi**2 * major * minor, rel=1e-11)
    np.testing.assert_allclose(report["centroid"], [1, 2, 3], atol=1e-11)
    tolerance = BBOX_RTOL * 2 * (major + minor) * 1.01
    np.testing.assert_allclose(report["bbox"]["min"], [1 - 6.5, 2 - 6.5, 3 - 1.5], rtol=0, atol=tolerance)
    np.testing.assert_allclose(report["bbox"]["max"], [1 + 6.5, 2 + 6.5, 3 + 1.5], rtol=0, atol=tolerance)
    assert report["warnings"] == []
    assert client.get(f"/v1/models/{model['id']}").json()["report"] == report
    # OpenCascade, reading the STEP file a worker wrote, integrates the same solid
    step = client.get(f"/v1/models/{model['id']}/export/step")
    assert step.status_code == 200
    path = tmp_path / "torus.step"
    path.write_bytes(step.content)
    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(reader.OneShape(), props, 1e-10, False)
    assert report["volume"] == pytest.approx(props.Mass(), rel=1e-9)


def test_the_box_is_the_surface_s_not_the_control_net_s(client) -> None:
    """A revolved profile bulging between its control points: the control box is larger than the exact one."""
    profile = primitives.join_bezier([[[0, 0, 0], [3, 0, 0.5], [3, 0, 2.5], [0, 0, 3]]])
    surface = primitives.revolve(profile, [0, 0, 0], [0, 0, 1])
    report = post_model(client, {"geometry": surface.to_dict()})["report"]
    # x(t) = 9 t (1 - t) peaks at 9 / 4 at t = 1/2
    assert report["bbox"]["max"][0] == pytest.approx(2.25, abs=1e-8)
    assert report["control_box"][1][0] == pytest.approx(3.0)
    assert report["closed"] is True
    # Pappus: V = int pi x^2 dz over the cubic
    t = np.polynomial.legendre.leggauss(20)
    s, w = 0.5 * (t[0] + 1), 0.5 * t[1]
    points = profile.derivatives(s, 1)
    volume = float(np.sum(w * math.pi * points[0][:, 0] ** 2 * points[1][:, 2]))
    assert report["volume"] == pytest.approx(volume, rel=1e-12)


def test_faces_and_curves_models_report_closedness(client) -> None:
    cube = []
    for axis in range(3):
        for side in (0.0, 1.0):
            corners = np.zeros((2, 2, 3))
            a, b = [k for k in range(3) if k != axis]
            for i in (0, 1):
                for j in (0, 1):
                    corners[i, j, axis], corners[i, j, a], corners[i, j, b] = side, i, j
            cube.append({"type": "bspline_surface", "degree_u": 1, "degree_v": 1, "knots_u": [0, 0, 1, 1],
                         "knots_v": [0, 0, 1, 1], "control_points": corners.tolist()})
    ring = primitives.circle([0.5, 0.5, 2.0], 1.0).to_dict()
    report = post_model(client, {"faces": cube, "curves": [ring], "name": "box and ring"})["report"]
    assert (report["faces"], report["curves"], report["closed"], report["solids"]) == (6, 1, True, 1)
    assert report["volume"] == pytest.approx(1.0, rel=1e-13)
    np.testing.assert_allclose(report["bbox"]["min"], [-0.5, -0.5, 0], atol=1e-8)
    np.testing.assert_allclose(report["bbox"]["max"], [1.5, 1.5, 2], atol=1e-8)
    opened = post_model(client, {"faces": cube[:5], "name": "open box"})["report"]
    assert (opened["closed"], opened["solids"], opened["shells"], opened["volume"]) == (False, 0, 1, None)
    assert opened["area"] == pytest.approx(5.0, rel=1e-13)


def test_a_curve_model_has_its_exact_box_and_no_properties(client) -> None:
    report = post_model(client, {"geometry": primitives.circle([0, 0, 0], 2.0).to_dict()})["report"]
    assert report["closed"] is None and report["volume"] is None and report["area"] is None
    np.testing.assert_allclose(report["bbox"]["min"], [-2, -2, 0], atol=1e-8)
    np.testing.assert_allclose(report["bbox"]["max"], [2, 2, 0], atol=1e-8)


def test_a_model_too_large_for_an_inline_report_gets_a_warning(client) -> None:
    count = 71  # 70 x 70 bilinear patches: above MAX_REPORT_PATCHES
    grid = np.linspace(0, 1, count)
    net = np.stack([*np.meshgrid(grid, grid, indexing="ij"), np.zeros((count, count))], axis=2)
    knots = [0.0, *np.linspace(0, 1, count).tolist(), 1.0]
    body = {"geometry": {"type": "bspline_surface", "degree_u": 1, "degree_v": 1, "knots_u": knots,
                         "knots_v": knots, "control_points": net.tolist()}}
    report = post_model(client, body)["report"]
    assert report["faces"] == 1 and report["control_points"] == count**2
    assert report["volume"] is None and report["bbox"] is None
    assert "more than the report computes inline" in report["warnings"][0]
    assert unhandled_errors(client) == 0


def test_an_imported_model_keeps_the_report_of_its_import(client) -> None:
    stl = io.BytesIO()
    trimesh.creation.box(extents=(1, 2, 3)).export(stl, file_type="stl")
    job = client.post("/v1/conversions", files={"file": ("box.stl", stl.getvalue())}, data={"target": "glb"})
    assert job.status_code == 202, job.text
    job_id = job.json()["job"]["id"]
    for _ in range(1200):
        state = client.get(f"/v1/jobs/{job_id}").json()
        if state["status"] in ("succeeded", "failed"):
            break
        time.sleep(0.05)
    assert state["status"] == "succeeded", state
    model = client.get(f"/v1/models/{state['result']['model_id']}").json()
    assert model["kind"] == "mesh"
    assert model["report"]["format"] == "stl" and model["report"]["volume"] == pytest.approx(6.0)
    assert "closed" not in model["report"] and "control_box" not in model["report"]


def test_a_document_reports_each_part_once_and_the_whole_with_its_placements(client) -> None:
    """A torus placed twice, once doubled and turned a quarter about z: V = V0 (1 + 8), A = A0 (1 + 4).

    Oracles: the torus's closed forms, the similarity's scaling laws (s^3 for volume, s^2 for area),
    the volume-weighted centroid of the placed centroids and the box of the placed tori.
    """
    major, minor = 5.0, 1.5
    torus = primitives.torus(major, minor, [0.0, 0.0, 0.0])
    quarter = [[0, -2, 0, 100], [2, 0, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]  # scale 2, 90 degrees about z
    document = {"type": "document", "version": 1, "name": "two tori", "root": "n0",
                "nodes": [{"id": "n0", "name": "two tori", "children": ["n1", "n2"]},
                          {"id": "n1", "name": "small", "part": "p0"},
                          {"id": "n2", "name": "large", "part": "p0",
                           "transform": [x for row in quarter for x in row]}],
                "parts": [{"id": "p0", "name": "torus", "faces": [torus.to_dict()]}]}
    report = post_model(client, {"geometry": document})["report"]
    volume = 2 * math.pi**2 * major * minor**2
    area = 4 * math.pi**2 * major * minor
    assert report["volume"] == pytest.approx(9 * volume, rel=1e-11)
    assert report["area"] == pytest.approx(5 * area, rel=1e-11)
    np.testing.assert_allclose(report["centroid"], [8 * 100 / 9, 0, 0], atol=1e-9)
    assert (report["closed"], report["solids"], report["faces"], report["nodes"], report["instances"]) == (
        True, 2, 2, 3, 2)
    tolerance = BBOX_RTOL * 2 * (major + minor) * 2.02
    np.testing.assert_allclose(report["bbox"]["min"], [-6.5, -13.0, -3.0], rtol=0, atol=tolerance)
    np.testing.assert_allclose(report["bbox"]["max"], [113.0, 13.0, 3.0], rtol=0, atol=tolerance)
    [part] = report["parts"]
    assert (part["id"], part["name"], part["instances"]) == ("p0", "torus", 2)
    assert part["volume"] == pytest.approx(volume, rel=1e-11)
