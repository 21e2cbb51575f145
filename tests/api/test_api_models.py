"""``/v1/models`` and its exports: content-addressed ids, files read back by real readers (OpenCascade's
STEP/IGES readers with adaptive BRepGProp, trimesh, numpy-stl, pygltflib), and the export cache."""

from __future__ import annotations

import io
from math import pi

import numpy as np
import pytest
import trimesh
from api_helpers import counter, error_of, make_client
from OCP.BRepGProp import BRepGProp
from OCP.GProp import GProp_GProps
from OCP.IFSelect import IFSelect_RetDone
from OCP.IGESControl import IGESControl_Reader
from OCP.STEPControl import STEPControl_Reader

R, r = 5.0, 1.5
TORUS_VOLUME = 2 * pi**2 * R * r**2


def read_step(path) -> object:
    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    return reader.OneShape()


def read_iges(path) -> object:
    reader = IGESControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    return reader.OneShape()


def volume_of(shape) -> float:
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, 1e-10, False)  # adaptive (see NOTES.md)
    return float(props.Mass())


@pytest.fixture(scope="module")
def torus_model(client) -> dict:
    profile = client.post("/v1/curves/circle", json={"center": [R, 0, 0], "radius": r, "normal": [0, 1, 0]}).json()
    surface = client.post("/v1/surfaces/revolve", json={"profile": profile["curve"], "axis_origin": [0, 0, 0],
                                                        "axis_direction": [0, 0, 1]}).json()["surface"]
    response = client.post("/v1/models", json={"geometry": surface, "name": "torus", "color": "#3366cc"})
    assert response.status_code == 201, response.text
    return response.json()


@pytest.fixture(scope="module")
def ring_model(client) -> dict:
    curve = client.post("/v1/curves/circle", json={"center": [0, 0, 0], "radius": 2}).json()["curve"]
    response = client.post("/v1/models", json={"geometry": curve, "name": "ring"})
    assert response.status_code == 201, response.text
    return response.json()


def test_create_model_is_content_addressed(client, ring_model) -> None:
    model_id = ring_model["id"]
    assert len(model_id) == 64 and ring_model["kind"] == "geometry"
    assert (ring_model["faces"], ring_model["curves"]) == (0, 1)
    assert ring_model["links"]["self"] == f"/v1/models/{model_id}"
    curve = client.post("/v1/curves/circle", json={"center": [0, 0, 0], "radius": 2}).json()["curve"]
    again = client.post("/v1/models", json={"geometry": curve, "name": "ring"})
    assert again.status_code == 201 and again.json()["id"] == model_id
    assert again.headers["location"] == f"/v1/models/{model_id}"
    other = client.post("/v1/models", json={"geometry": curve, "name": "another ring"}).json()
    assert other["id"] != model_id
    assert client.get(f"/v1/models/{model_id}").json() == ring_model
    report = ring_model["report"]
    assert report["control_points"] == 9
    np.testing.assert_allclose(report["control_box"], [[-2, -2, 0], [2, 2, 0]])


def test_model_geometry_round_trips(client, torus_model) -> None:
    response = client.get(torus_model["links"]["geometry"])
    assert response.status_code == 200 and response.headers["content-type"].startswith("application/json")
    body = response.json()
    assert body["type"] == "document" and body["name"] == "torus" and len(body["parts"][0]["faces"]) == 1
    np.testing.assert_allclose(body["parts"][0]["color"], [0x33 / 255, 0x66 / 255, 0xCC / 255])
    # The geometry posted again is the same model.
    assert client.post("/v1/models", json={"geometry": body}).json()["id"] == torus_model["id"]


def test_create_model_from_faces_and_curves(client, torus_model) -> None:
    surface = client.get(torus_model["links"]["geometry"]).json()["parts"][0]["faces"][0]
    curve = client.post("/v1/curves/circle", json={"center": [0, 0, 3], "radius": 1}).json()["curve"]
    response = client.post("/v1/models", json={"faces": [surface], "curves": [curve], "name": "both"})
    assert response.status_code == 201, response.text
    assert (response.json()["faces"], response.json()["curves"]) == (1, 1)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({}, "geometry"),
        ({"faces": [], "curves": []}, "geometry"),
        ({"geometry": {"type": "bspline_curve", "degree": 2, "knots": [0, 0, 0, 1, 1, 0.5],
                       "control_points": [[0, 0], [1, 1], [2, 0]]}}, "geometry.knots[5]"),
        ({"curves": [{"type": "bspline_curve", "degree": 1, "knots": [0, 0, 1, 1],
                      "control_points": [[0, 0], [1, "a"]]}]}, "curves[0].control_points[1][1]"),
        ({"geometry": {"type": "model", "curves": [{"type": "bspline_curve", "degree": 1, "knots": [0, 0, 2, 1],
                                                    "control_points": [[0, 0], [1, 1]]}]}},
         "geometry.curves[0].knots[3]"),
        ({"geometry": {"type": "model", "faces": []}}, "geometry.faces"),
        ({"geometry": {"type": "bspline_curve", "degree": 1, "knots": [0, 0, 1, 1],
                       "control_points": [[0, 0], [1, 1]]}, "color": "#12345"}, "color"),
        ({"geometry": {"type": "bspline_curve", "degree": 1, "knots": [0, 0, 1, 1],
                       "control_points": [[0, 0], [1, 1]]}, "color": [1, 2, 0]}, "color"),
    ],
)
def test_create_model_errors(client, body, field) -> None:
    response = client.post("/v1/models", json=body)
    assert response.status_code == 422, response.text
    assert error_of(response)["field"].startswith(field), error_of(response)


def test_unknown_and_malformed_ids(client) -> None:
    error = error_of(client.get("/v1/models/" + "0" * 64))
    assert error["code"] == "not_found"
    assert client.get("/v1/models/not-a-digest").status_code == 422
    assert client.get("/v1/models/..%2F..%2Fetc").status_code in (404, 422)
    assert client.get("/v1/models/" + "0" * 64 + "/export/step").status_code == 404
    assert client.delete("/v1/models/" + "0" * 64).status_code == 404


# -- exports --------------------------------------------------------------------------------
def test_torus_step_reads_back_with_the_exact_volume(client, torus_model, tmp_path) -> None:
    response = client.get(f"/v1/models/{torus_model['id']}/export/step")
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "model/step"
    assert response.headers["content-disposition"] == 'attachment; filename="torus.step"'
    assert response.content.startswith(b"ISO-10303-21;")
    path = tmp_path / "torus.step"
    path.write_bytes(response.content)
    assert volume_of(read_step(path)) == pytest.approx(TORUS_VOLUME, rel=1e-6)


def test_export_is_cached(client, torus_model) -> None:
    url = f"/v1/models/{torus_model['id']}/export/step?schema=AP242"
    hits, misses = counter(client, "export_cache_hits"), counter(client, "export_cache_misses")
    first = client.get(url)
    assert first.status_code == 200 and first.headers["x-knotwork-cache"] == "miss"
    assert counter(client, "export_cache_misses") == misses + 1
    second = client.get(url)
    assert second.headers["x-knotwork-cache"] == "hit"
    assert counter(client, "export_cache_hits") == hits + 1
    assert counter(client, "export_cache_misses") == misses + 1  # the exporter did not run again
    assert second.content == first.content
    assert b"AP242" in first.content or b"ap242" in first.content.lower()
    # Options a format does not use do not split its cache.
    third = client.get(url + "&tolerance=0.5&ascii=true")
    assert third.headers["x-knotwork-cache"] == "hit" and third.content == first.content
    assert "knotwork_export_cache_hits_total" in client.get("/metrics").text


def test_torus_iges_brep_mode(client, torus_model, tmp_path) -> None:
    response = client.get(f"/v1/models/{torus_model['id']}/export/iges?iges_mode=brep&unit=mm")
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "model/iges"
    path = tmp_path / "torus.igs"
    path.write_bytes(response.content)
    assert volume_of(read_iges(path)) == pytest.approx(TORUS_VOLUME, rel=1e-6)


@pytest.mark.parametrize("fmt", ["stl", "glb", "obj", "ply"])
def test_torus_mesh_formats_read_back_with_trimesh(client, torus_model, fmt) -> None:
    tolerance = 0.01
    response = client.get(f"/v1/models/{torus_model['id']}/export/{fmt}?tolerance={tolerance}")
    assert response.status_code == 200, response.text
    content = response.content
    if fmt == "obj" and response.headers["content-type"] == "application/zip":  # coloured: the OBJ with its MTL
        import zipfile

        content = zipfile.ZipFile(io.BytesIO(content)).read("model.obj")
    mesh = trimesh.load(io.BytesIO(content), file_type=fmt, force="mesh")
    assert mesh.is_watertight
    # The mesh is inside the chord tolerance of the surface: its volume is close to the exact one.
    assert abs(mesh.volume - TORUS_VOLUME) <= tolerance * 4 * pi**2 * R * r


def test_stl_read_back_with_numpy_stl(client, torus_model) -> None:
    from stl import mesh as stl_mesh

    content = client.get(f"/v1/models/{torus_model['id']}/export/stl?tolerance=0.05").content
    parsed = stl_mesh.Mesh.from_file("torus.stl", fh=io.BytesIO(content))
    volume, _, _ = parsed.get_mass_properties()
    assert abs(volume - TORUS_VOLUME) <= 0.05 * 4 * pi**2 * R * r


def test_glb_is_y_up(client, torus_model) -> None:
    import pygltflib

    content = client.get(f"/v1/models/{torus_model['id']}/mesh?format=glb&tolerance=0.05").content
    gltf = pygltflib.GLTF2.load_from_bytes(content)
    accessor = gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION]
    # The torus axis is CAD +Z; in glTF it becomes +Y: the y extent is the tube's diameter.
    assert accessor.max[1] - accessor.min[1] == pytest.approx(2 * r, abs=0.05)
    assert accessor.max[0] - accessor.min[0] == pytest.approx(2 * (R + r), abs=0.05)


def test_mesh_json(client, torus_model, small_client) -> None:
    response = client.get(f"/v1/models/{torus_model['id']}/mesh?tolerance=0.02")
    assert response.status_code == 200, response.text
    mesh = response.json()
    vertices = np.array(mesh["vertices"])
    rho = np.hypot(vertices[:, 0], vertices[:, 1])
    np.testing.assert_allclose(np.hypot(rho - R, vertices[:, 2]), r, atol=1e-12)
    assert mesh["max_deviation"] <= 0.02 and mesh["triangle_count"] == len(mesh["triangles"])
    assert client.get(f"/v1/models/{torus_model['id']}/mesh?tolerance=0.02").json() == mesh


def test_mesh_of_curves_only_is_refused(client, ring_model) -> None:
    error = error_of(client.get(f"/v1/models/{ring_model['id']}/mesh"))
    assert error["code"] == "invalid_geometry"
    response = client.get(f"/v1/models/{ring_model['id']}/export/stl")
    assert response.status_code == 422


def test_ring_step_has_a_curve(client, ring_model) -> None:
    response = client.get(f"/v1/models/{ring_model['id']}/export/step")
    assert response.status_code == 200, response.text
    assert b"B_SPLINE_CURVE" in response.content


@pytest.mark.parametrize(
    ("query", "field"),
    [("schema=AP999", "schema"), ("unit=furlong", "unit"), ("tolerance=-1", "tolerance"),
     ("tolerance=nan", "tolerance"), ("ascii=maybe", "ascii"), ("iges_mode=wire", "iges_mode"),
     ("timestamp=yesterday", "timestamp"), ("timestamp=1970-01-01T00:00:00", "timestamp")],
)
def test_export_option_errors(client, ring_model, query, field) -> None:
    response = client.get(f"/v1/models/{ring_model['id']}/export/step?{query}")
    assert response.status_code == 422, response.text
    assert error_of(response)["field"] == field


def test_a_fixed_timestamp_gives_reproducible_step_and_iges(client) -> None:
    stamp = "2024-05-06T07:08:09"
    curve = client.post("/v1/curves/circle", json={"center": [3, 1, 4], "radius": 1.5}).json()["curve"]
    files = {}
    for attempt in range(2):
        model = client.post("/v1/models", json={"geometry": curve, "name": "stamped"}).json()
        for fmt in ("step", "iges"):
            response = client.get(f"/v1/models/{model['id']}/export/{fmt}?timestamp={stamp}")
            assert response.status_code == 200, response.text
            files[attempt, fmt] = response.content
        # deleting the model drops its cached exports: the second round really exports again
        assert client.delete(f"/v1/models/{model['id']}").status_code == 204
    assert files[0, "step"] == files[1, "step"] and files[0, "iges"] == files[1, "iges"]
    assert b"'2024-05-06T07:08:09'" in files[0, "step"]
    model = client.post("/v1/models", json={"geometry": curve, "name": "stamped"}).json()
    other = client.get(f"/v1/models/{model['id']}/export/step?timestamp=2025-01-01T00:00:00").content
    assert b"'2025-01-01T00:00:00'" in other and other != files[0, "step"]


def test_unknown_format(client, ring_model) -> None:
    response = client.get(f"/v1/models/{ring_model['id']}/export/dwg")
    assert response.status_code == 422
    assert error_of(response)["field"] == "format"


@pytest.fixture(scope="module")
def budget_client(tmp_path_factory):
    with make_client(tmp_path_factory.mktemp("budget"), prestart_workers=False, max_triangles=500) as test_client:
        yield test_client


def test_mesh_export_over_the_triangle_budget(budget_client) -> None:
    small_client = budget_client
    profile = small_client.post("/v1/curves/circle", json={"center": [R, 0, 0], "radius": r,
                                                            "normal": [0, 1, 0]}).json()["curve"]
    surface = small_client.post("/v1/surfaces/revolve", json={"profile": profile, "axis_origin": [0, 0, 0],
                                                              "axis_direction": [0, 0, 1]}).json()["surface"]
    model = small_client.post("/v1/models", json={"geometry": surface}).json()
    error = error_of(small_client.get(f"/v1/models/{model['id']}/export/stl?tolerance=0.001"))
    assert (error["code"], error["field"]) == ("limit_exceeded", "tolerance")
    error = error_of(small_client.get(f"/v1/models/{model['id']}/mesh?tolerance=0.001"))
    assert error["code"] == "limit_exceeded"


def test_delete_model(client) -> None:
    curve = client.post("/v1/curves/circle", json={"center": [9, 9, 9], "radius": 1}).json()["curve"]
    model = client.post("/v1/models", json={"geometry": curve, "name": "doomed"}).json()
    assert client.get(f"/v1/models/{model['id']}/export/step").status_code == 200
    response = client.delete(f"/v1/models/{model['id']}")
    assert response.status_code == 204 and response.content == b""
    assert client.get(f"/v1/models/{model['id']}").status_code == 404
    assert client.get(f"/v1/models/{model['id']}/export/step").status_code == 404


DEGENERATE = {"type": "bspline_surface", "degree_u": 1, "degree_v": 1, "knots_u": [0, 0, 1, 1],
              "knots_v": [0, 0, 1, 1], "control_points": [[[0, 0, 0], [0, 0, 0]], [[0, 0, 0], [0, 0, 0]]]}


def test_a_surface_collapsed_to_a_point_is_refused_at_the_door(client) -> None:
    response = client.post("/v1/models", json={"geometry": DEGENERATE})
    assert response.status_code == 422, response.text
    error = response.json()["error"]
    assert error["field"] == "geometry.control_points"
    assert "no area" in error["message"]
