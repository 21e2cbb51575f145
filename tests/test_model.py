"""service.model: the model type, its JSON, colors and the content digest."""

from __future__ import annotations

import json

import numpy as np
import pytest
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
from OCP.TopAbs import TopAbs_FACE

import geometry
from geometry import primitives
from service.exchange.kernel_json import model_to_json
from service.model import Model, ModelError, model_digest, model_from_json, parse_color
from service.occ import bridge


def torus_model(**kwargs):
    return Model.single("ring", faces=(primitives.torus(5.0, 1.5),), **kwargs)


def test_bare_surface_and_curve_dicts():
    surface = primitives.sphere(2.0)
    model = model_from_json(surface.to_dict())
    assert model.name == "surface" and model.parts[0].faces == (surface,) and model.parts[0].curves == ()
    curve = primitives.circle((0, 0, 0), 1.0)
    model = model_from_json(curve.to_dict())
    assert model.name == "curve" and model.parts[0].curves == (curve,)


def test_model_json_round_trip():
    model = Model.single(
        "parts",
        faces=(primitives.torus(5.0, 1.5), primitives.sphere(1.0)),
        curves=(primitives.circle((0, 0, 0), 3.0),),
        color=(0.2, 0.4, 0.6),
        face_colors=((1.0, 0.0, 0.0), None),
    )
    document = model_to_json(model)
    # issue 13: the JSON is the versioned document (it was the flat model's keys)
    assert set(document) == {"type", "version", "name", "unit", "root", "nodes", "parts"}
    assert set(document["parts"][0]) == {"id", "name", "color", "face_colors", "layers", "faces", "curves"}
    text = json.dumps(document)  # plain JSON
    back = model_from_json(json.loads(text))
    assert back == model
    assert model_digest(back) == model_digest(model)


def test_hex_colors():
    assert parse_color("#ff8000") == (1.0, 128 / 255, 0.0)
    model = model_from_json({"type": "model", "name": "x", "faces": [primitives.sphere(1.0).to_dict()],
                             "color": "#00FF00", "face_colors": ["#0000ff"]})
    assert model.parts[0].color == (0.0, 1.0, 0.0)
    assert model.parts[0].face_colors == ((0.0, 0.0, 1.0),)


@pytest.mark.parametrize(
    "document,field",
    [
        ([], None),
        ({"type": "mesh"}, "type"),
        ({"type": "model", "name": "x", "faces": [{"type": "bspline_surface", "degree_u": 2}]}, "faces[0].degree_v"),
        ({"type": "model", "name": "x", "faces": "nope"}, "faces"),
        ({"type": "model", "name": "", "faces": []}, "name"),
        ({"type": "model", "name": "x", "faces": []}, "faces"),
        ({"type": "model", "name": "x", "faces": [], "colour": [1, 0, 0]}, "colour"),
        ({"type": "model", "name": "x", "curves": [{"type": "bspline_curve", "degree": 2, "knots": [0, 0, 0, 1, 1, 1],
                                                   "control_points": [[0, 0], [1, 1], [2, float("nan")]]}]},
         "curves[0].control_points[2][1]"),
        ({"type": "model", "name": "x", "faces": [], "curves": [], "mesh": {"vertices": [[0, 0, 0]],
                                                                             "triangles": [[0, 0, 1]]}},
         "mesh.triangles"),
    ],
)
def test_bad_json_names_the_field(document, field):
    with pytest.raises(ModelError) as info:
        model_from_json(document)
    assert info.value.field == field
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("color,field", [("#12345", "color"), ([1, 2, 0], "color[1]"), ([0.1, "a", 0], "color[1]"),
                                         ({"r": 1}, "color"), ([0.5, 0.5], "color")])
def test_bad_colors(color, field):
    with pytest.raises(ModelError) as info:
        parse_color(color)
    assert info.value.field == field


def test_face_colors_must_match_faces():
    with pytest.raises(ModelError) as info:
        model_from_json({"type": "model", "name": "x", "faces": [primitives.sphere(1.0).to_dict()],
                         "face_colors": [None, None]})
    assert info.value.field == "face_colors"


def test_digest_is_content_addressed():
    a = torus_model()
    b = torus_model()
    assert model_digest(a) == model_digest(b)
    assert len(model_digest(a)) == 64 and int(model_digest(a), 16) >= 0
    assert model_digest(torus_model(color=(1.0, 0.0, 0.0))) != model_digest(a)
    moved = Model.single("ring", faces=(primitives.torus(5.0, 1.5, center=(0.0, 0.0, 1e-9)),))
    assert model_digest(moved) != model_digest(a)
    assert model_digest(Model.single("other", faces=a.parts[0].faces)) != model_digest(a)
    with_brep = Model.single("ring", brep=b"CASCADE Topology V1")
    assert model_digest(with_brep) != model_digest(Model.single("ring", brep=b"CASCADE Topology V2"))


def test_mesh_model_json_round_trip():
    vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    triangles = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    model = model_from_json({"type": "model", "name": "tet", "mesh": {"vertices": vertices, "triangles": triangles}})
    assert model.parts[0].mesh is not None and np.isnan(model.parts[0].mesh.tolerance)
    document = model_to_json(model)
    assert document["parts"][0]["mesh"] == {"vertices": [[float(c) for c in v] for v in vertices],
                                            "triangles": triangles}
    again = model_from_json(document)
    assert model_digest(again) == model_digest(model)


def test_imported_brep_becomes_its_trimmed_kernel_body():
    """Issue 14 changed this: the JSON of an imported B-rep carries its trimmed body (it held one untrimmed
    patch per face, the caps' squares covering their discs); the caps' areas are now the discs'."""
    from geometry.brep import BRepBody

    shape = BRepPrimAPI_MakeCylinder(2.0, 5.0).Shape()
    model = Model.single("cyl", brep=bridge.brep_to_bytes(shape))
    document = model_to_json(model)
    assert document["parts"][0]["faces"] == []
    body = BRepBody.from_dict(document["parts"][0]["body"])
    assert body.n_faces == bridge.count(shape, TopAbs_FACE) == 3
    areas = np.sort(body.mass_properties().face_areas)
    np.testing.assert_allclose(areas, [np.pi * 4.0, np.pi * 4.0, 2 * np.pi * 2.0 * 5.0], rtol=1e-9)
    assert body.mass_properties().volume == pytest.approx(np.pi * 4.0 * 5.0, rel=1e-9)
    box = Model.single("box", brep=bridge.brep_to_bytes(BRepPrimAPI_MakeBox(1.0, 2.0, 3.0).Shape()))
    box_body = BRepBody.from_dict(model_to_json(box)["parts"][0]["body"])
    np.testing.assert_allclose(np.sort(box_body.mass_properties().face_areas), [2, 2, 3, 3, 6, 6], rtol=1e-12)


def test_model_rejects_bad_face_colors_directly():
    with pytest.raises(ModelError):
        Model.single("x", faces=(primitives.sphere(1.0),), face_colors=((1.0, 0.0, 0.0), None))


def test_curve_json_keeps_wire_geometry():
    curve = geometry.interpolate(np.random.default_rng(1).uniform(-1, 1, (8, 3)), 3)
    model = Model.single("wire", curves=(curve,))
    assert model_from_json(model_to_json(model)) == model
