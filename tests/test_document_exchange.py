"""Documents through the exchange layer: each part meshed once, instances placed, reports with transforms applied.

Oracles: the exact volume and area of spheres (4/3 pi r^3, 4 pi r^2) scaled by s^3 and s^2 per instance,
OpenCascade's BRepGProp on the located shapes, and trimesh reading the exported files.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
import trimesh

from geometry import primitives
from service.budget import TriangleBudgetExceeded
from service.exchange import ExportOptions, export_model, import_model, mesh_model, mesh_parts
from service.model import Model, Node, Part, model_digest

R = 2.0
SPHERE_VOLUME = 4.0 / 3.0 * math.pi * R**3
SPHERE_AREA = 4.0 * math.pi * R**2


def placement(x: float, y: float = 0.0, z: float = 0.0, scale: float = 1.0, angle: float = 0.0) -> np.ndarray:
    """A rotation about z by ``angle``, a uniform ``scale``, then a translation."""
    matrix = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    matrix[:3, :3] = scale * np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    matrix[:3, 3] = (x, y, z)
    return matrix


def spheres() -> Model:
    """One sphere part placed three times: at 10 mm, rotated at -10 mm inside a moved sub-assembly, scaled 2x."""
    part = Part("p0", "ball", (0.8, 0.2, 0.1), faces=(primitives.sphere(R),))
    nodes = (
        Node("n0", "balls", children=("n1", "n2", "n4")),
        Node("n1", "ball_1", placement(10.0), part="p0"),
        Node("n2", "sub", placement(0.0, 20.0), children=("n3",)),
        Node("n3", "ball_2", placement(-10.0, angle=0.7), (0.0, 0.0, 1.0), part="p0"),
        Node("n4", "ball_big", placement(0.0, 0.0, 30.0, scale=2.0), part="p0"),
    )
    return Model("balls", (part,), nodes)


CENTRES = np.array([[10.0, 0.0, 0.0], [-10.0, 20.0, 0.0], [0.0, 0.0, 30.0]])
RADII = np.array([R, R, 2 * R])


def test_each_part_is_meshed_once_and_placed_per_instance():
    model = spheres()
    options = ExportOptions(tolerance=0.01)
    parts = mesh_parts(model, options)
    assert set(parts.meshes) == {"p0"}
    one = parts.meshes["p0"]
    mesh, source = mesh_model(model, options)
    assert mesh.triangles.shape[0] == 3 * one.triangles.shape[0]
    assert source["faces"] == 3 and source["solids"] == 3
    assert source["exact_volume"] == pytest.approx(SPHERE_VOLUME * (1 + 1 + 8), rel=1e-9)
    assert source["exact_area"] == pytest.approx(SPHERE_AREA * (1 + 1 + 4), rel=1e-9)
    # every placed vertex lies on its instance's sphere, within the promised tolerance
    count = one.vertices.shape[0]
    for k in range(3):
        points = mesh.vertices[k * count:(k + 1) * count]
        distance = np.abs(np.linalg.norm(points - CENTRES[k], axis=1) - RADII[k])
        assert distance.max() <= 0.01 + 1e-9
        # normals are rotated with the instance and still point outward
        normals = mesh.normals[k * count:(k + 1) * count]
        np.testing.assert_allclose(normals, (points - CENTRES[k]) / RADII[k], atol=0.05)
    assert mesh.deviation <= mesh.tolerance == pytest.approx(0.01)
    # the scaled instance was meshed within tolerance / 2, so it keeps the promise too
    assert parts.meshes["p0"].tolerance == pytest.approx(0.005)


def test_stl_of_a_document_holds_every_instance_where_it_sits():
    result = export_model(spheres(), "stl", ExportOptions(tolerance=0.01))
    scene = trimesh.load(io.BytesIO(result.data), file_type="stl", process=True)
    bodies = sorted(scene.split(only_watertight=False), key=lambda b: b.bounds[0][2] + b.bounds[0][1])
    assert len(bodies) == 3
    for body in bodies:
        k = int(np.argmin(np.linalg.norm(CENTRES - body.bounds.mean(axis=0), axis=1)))
        np.testing.assert_allclose(body.bounds, [CENTRES[k] - RADII[k], CENTRES[k] + RADII[k]], atol=0.02)
    report = result.report
    assert report["watertight"] is True
    # vertices on the spheres, every point of the mesh within the tolerance of them: inside each sphere,
    # outside the sphere shrunk by the tolerance
    shrunk = sum(4.0 / 3.0 * math.pi * (r - 0.01) ** 3 for r in RADII)
    assert shrunk <= report["volume"] <= SPHERE_VOLUME * 10
    assert report["exact_volume"] == pytest.approx(SPHERE_VOLUME * 10, rel=1e-9)


def test_step_export_report_applies_the_transforms():
    result = export_model(spheres(), "step")
    report = result.report
    assert report["valid"] is True and report["solids"] == 3 and report["faces"] == 3
    assert report["volume"] == pytest.approx(SPHERE_VOLUME * 10, rel=1e-9)
    assert report["area"] == pytest.approx(SPHERE_AREA * 6, rel=1e-9)
    expected = (CENTRES * (RADII**3)[:, None]).sum(axis=0) / (RADII**3).sum()
    np.testing.assert_allclose(report["centroid"], expected, atol=1e-9)
    box = report["bbox"]
    assert np.all(np.array(box["min"]) <= (CENTRES - RADII[:, None]).min(axis=0) + 1e-9)
    assert np.all(np.array(box["max"]) >= (CENTRES + RADII[:, None]).max(axis=0) - 1e-9)
    back = import_model(result.data, "step")
    assert back.report["volume"] == pytest.approx(SPHERE_VOLUME * 10, rel=1e-6)
    assert back.report["solids"] == 3


def test_the_triangle_budget_counts_every_instance():
    model = spheres()
    single = Model.single("ball", faces=(primitives.sphere(R),))
    one = mesh_model(single, ExportOptions(tolerance=0.01))[0].triangles.shape[0]
    # estimate over one sphere passes a budget that the three placed spheres (one scaled) exceed
    mesh_model(single, ExportOptions(tolerance=0.01), max_triangles=4 * one)
    with pytest.raises(TriangleBudgetExceeded):
        mesh_model(model, ExportOptions(tolerance=0.01), max_triangles=2 * one)


def test_json_export_is_the_document():
    model = spheres()
    result = export_model(model, "json")
    document = json.loads(result.data)
    assert document["type"] == "document" and [n["id"] for n in document["nodes"]] == ["n0", "n1", "n2", "n3", "n4"]
    back = import_model(result.data, "json")
    assert back.model == model and model_digest(back.model) == model_digest(model)
    assert result.report["faces"] == 3
    assert back.report["volume"] == pytest.approx(SPHERE_VOLUME * 10, rel=1e-9)


def test_a_one_part_document_exports_exactly_as_its_part():
    part = Part("p0", "ball", faces=(primitives.sphere(R),))
    moved = Model("ball", (part,), (Node("n0", "ball", placement(5.0), part="p0"),))
    flat = Model.single("ball", faces=(primitives.sphere(R),))
    options = ExportOptions(tolerance=0.01)
    a, b = mesh_model(moved, options)[0], mesh_model(flat, options)[0]
    np.testing.assert_allclose(a.vertices, b.vertices + [5.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_array_equal(a.triangles, b.triangles)
