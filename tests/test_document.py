"""service.model as a CAD document: parts, nodes, the tree's validation, instances, subtrees, JSON, the digest."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geometry import primitives
from service import model as model_module
from service.model import (
    IDENTITY,
    MAX_DEPTH,
    Model,
    ModelError,
    Node,
    Part,
    common_color,
    model_digest,
    model_from_json,
    model_from_record,
    model_record,
    similarity,
)
from tests.strategies import documents, rotation_matrix

SPHERE = primitives.sphere(1.0)
RED, GREEN, BLUE = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def translation(x: float, y: float = 0.0, z: float = 0.0, scale: float = 1.0) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] *= scale
    matrix[:3, 3] = (x, y, z)
    return matrix


def pair() -> Model:
    """Two instances of one part under an assembly: the second moved, red, on a layer."""
    part = Part("p0", "ball", GREEN, faces=(SPHERE,), layers=("solids",))
    nodes = (
        Node("n0", "pair", children=("n1", "n2"), product="pair product"),
        Node("n1", "ball_1", part="p0"),
        Node("n2", "ball_2", translation(5.0), RED, "top", part="p0"),
    )
    return Model("pair", (part,), nodes, "n0", "inch")


# -- the one-part document ------------------------------------------------------------------------------
def test_single_is_one_node_placing_one_part_named_like_the_model():
    model = Model.single("ring", faces=(SPHERE,), color=RED)
    assert model.root == "n0" and [n.id for n in model.nodes] == ["n0"] and [p.id for p in model.parts] == ["p0"]
    node, part = model.nodes[0], model.parts[0]
    assert node.name == part.name == model.name == "ring" and node.part == "p0" and part.color == RED
    assert model.is_single and part.kind == "geometry" and model.unit == "mm"
    [instance] = model.instances()
    assert instance.path == ("n0",) and instance.part is part and instance.transform is IDENTITY
    assert instance.color == RED and common_color(model) == RED


def test_part_kinds_are_exclusive():
    mesh = model_module.make_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    assert Part("p", brep=b"CASCADE").kind == "brep" and Part("p", mesh=mesh).kind == "mesh"
    with pytest.raises(ModelError) as info:
        Part("p", faces=(SPHERE,), mesh=mesh)
    assert info.value.field == "mesh"
    with pytest.raises(ModelError) as info:
        Part("p", faces=(SPHERE,), brep=b"x")
    assert info.value.field == "brep"
    with pytest.raises(ModelError) as info:
        Part("p")
    assert info.value.field == "faces"
    with pytest.raises(ModelError) as info:
        Part("p", mesh=mesh, face_colors=(RED,))
    assert info.value.field == "face_colors"


# -- validation -----------------------------------------------------------------------------------------
def shear() -> np.ndarray:
    matrix = np.eye(4)
    matrix[0, 1] = 0.1
    return matrix


@pytest.mark.parametrize(
    "matrix,words",
    [
        (np.diag([1.0, 1.0, -1.0, 1.0]), "mirror"),
        (np.diag([1.0, 2.0, 1.0, 1.0]), "non-uniform"),
        (shear(), "shear"),
        (np.diag([0.0, 0.0, 0.0, 1.0]), "degenerate"),
        (np.array([[1, 0, 0, np.nan], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float), "non-finite"),
        (np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], dtype=float), "last row"),
        (np.eye(3), "4 x 4"),
    ],
)
def test_transforms_that_are_not_placements_are_refused(matrix, words):
    with pytest.raises(ModelError) as info:
        Node("n0", transform=matrix, part="p0")
    assert words in info.value.message and info.value.field == "transform"


def test_rigid_and_uniformly_scaled_transforms_are_placements():
    rotation = rotation_matrix(np.array([0.3, -0.2, 0.9, 0.1]))
    matrix = np.eye(4)
    matrix[:3, :3] = 2.5 * rotation
    matrix[:3, 3] = (1.0, 2.0, 3.0)
    scale, found, shift = similarity(matrix)
    assert scale == pytest.approx(2.5, rel=1e-14)
    np.testing.assert_allclose(found, rotation, atol=1e-14)
    np.testing.assert_array_equal(shift, [1.0, 2.0, 3.0])
    node = Node("n1", transform=matrix, part="p0")
    assert not node.transform.flags.writeable and node.transform is not matrix
    matrix[0, 3] = 99.0  # the node keeps its own copy
    assert node.transform[0, 3] == 1.0
    assert Node("n2", transform=np.eye(4), part="p0").transform is IDENTITY  # one shared identity


def doc(nodes, parts=None, root="n0"):
    """A document JSON of node and part dicts (one sphere part by default)."""
    if parts is None:
        parts = [{"id": "p0", "faces": [SPHERE.to_dict()]}]
    return {"type": "document", "version": 1, "name": "d", "root": root, "nodes": nodes, "parts": parts}


LEAF = {"id": "n1", "part": "p0"}


@pytest.mark.parametrize(
    "data,field",
    [
        (doc([{"id": "n0", "children": ["n1"]}, LEAF, {"id": "n1", "part": "p0"}]), "nodes[2].id"),
        (doc([{"id": "n0", "children": ["n1", "n9"]}, LEAF]), "nodes[0].children[1]"),
        (doc([{"id": "n0", "children": ["n1"]}, {"id": "n1", "part": "p7"}]), "nodes[1].part"),
        (doc([{"id": "n0", "children": ["n1", "n1"]}, LEAF]), "nodes[0].children[1]"),
        (doc([{"id": "n0", "children": ["n1"]}, {"id": "n1", "children": ["n0"]}]), "nodes[1].children[0]"),
        (doc([{"id": "n0", "children": ["n1"]}, LEAF, {"id": "n2", "children": ["n3"]},
              {"id": "n3", "children": ["n2"]}]),
         "nodes[2]"),
        (doc([{"id": "n0", "children": ["n1"]}, LEAF, {"id": "n2", "part": "p0"}]), "nodes[2]"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0", "faces": [SPHERE.to_dict()]},
                                            {"id": "p1", "faces": [SPHERE.to_dict()]}]), "parts[1]"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0", "faces": [SPHERE.to_dict()]},
                                            {"id": "p0", "faces": [SPHERE.to_dict()]}]), "parts[1].id"),
        (doc([{"id": "n0", "part": "p0"}], root="n5"), "root"),
        (doc([{"id": "n0", "part": "p0", "children": ["n1"]}, LEAF]), "nodes[0].part"),
        (doc([{"id": "n0", "part": "p0", "transform": [1, 0, 0]}]), "nodes[0].transform"),
        (doc([{"id": "n0", "part": "p0", "transform": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1]}]),
         "nodes[0].transform"),
        (doc([{"id": "n0", "part": "p0", "transform": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, "1"]}]),
         "nodes[0].transform[15]"),
        (doc([{"id": "n0", "part": "p0", "color": [1, 2, 0]}]), "nodes[0].color[1]"),
        (doc([{"id": "n0", "part": "p0", "colour": [1, 0, 0]}]), "nodes[0].colour"),
        (doc([{"id": "n 0", "part": "p0"}]), "nodes[0].id"),
        (doc([{"id": "n0", "part": "p0", "name": 7}]), "nodes[0].name"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0", "faces": [{"type": "bspline_surface", "degree_u": 2}]}]),
         "parts[0].faces[0].degree_v"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0"}]), "parts[0].faces"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0", "faces": [SPHERE.to_dict()], "face_colors": [None, None]}]),
         "parts[0].face_colors"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0", "faces": [SPHERE.to_dict()], "brep": "abc"}]),
         "parts[0].brep"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0", "faces": [SPHERE.to_dict()], "layers": [1]}]),
         "parts[0].layers"),
        (doc([{"id": "n0", "part": "p0"}], [{"id": "p0", "mesh": {"vertices": [[0, 0, 0]], "triangles": [[0, 0, 1]]}}]),
         "parts[0].mesh.triangles"),
        ({**doc([{"id": "n0", "part": "p0"}]), "version": 2}, "version"),
        ({**doc([{"id": "n0", "part": "p0"}]), "unit": "furlong"}, "unit"),
        ({**doc([{"id": "n0", "part": "p0"}]), "nodes": []}, "nodes"),
        ({**doc([{"id": "n0", "part": "p0"}]), "extra": 1}, "extra"),
        ({"type": "model", "name": "x", "faces": [SPHERE.to_dict()], "mesh": {"vertices": [[0, 0, 0], [1, 0, 0],
          [0, 1, 0]], "triangles": [[0, 1, 2]]}}, "mesh"),
    ],
)
def test_invalid_documents_name_the_field(data, field):
    with pytest.raises(ModelError) as info:
        model_from_json(data)
    assert info.value.field == field, info.value.message
    assert isinstance(info.value, ValueError)


def chain(depth: int) -> dict:
    nodes = [{"id": f"n{k}", "children": [f"n{k + 1}"]} for k in range(depth)]
    return doc([*nodes, {"id": f"n{depth}", "part": "p0"}])


def test_depth_is_bounded():
    assert len(model_from_json(chain(MAX_DEPTH)).nodes) == MAX_DEPTH + 1
    with pytest.raises(ModelError) as info:
        model_from_json(chain(MAX_DEPTH + 1))
    assert "levels deep" in info.value.message and info.value.field == f"nodes[{MAX_DEPTH + 1}]"


def test_node_and_part_counts_are_bounded_before_anything_is_built(monkeypatch):
    monkeypatch.setattr(model_module, "MAX_NODES", 3)
    leaves = [{"id": f"n{k}", "part": "p0"} for k in range(1, 4)]
    with pytest.raises(ModelError) as info:
        model_from_json(doc([{"id": "n0", "children": ["n1", "n2", "n3"]}, *leaves]))
    assert info.value.field == "nodes" and "at most 3" in info.value.message
    monkeypatch.setattr(model_module, "MAX_PARTS", 1)
    parts = [{"id": "p0", "faces": [SPHERE.to_dict()]}, {"id": "p1", "faces": [SPHERE.to_dict()]}]
    with pytest.raises(ModelError) as info:
        model_from_json(doc([{"id": "n0", "part": "p0"}], parts))
    assert info.value.field == "parts"


# -- JSON ---------------------------------------------------------------------------------------------------
def test_document_json_round_trip_keeps_everything():
    model = pair()
    record = model_record(model)
    text = json.dumps(record, allow_nan=False)
    assert record["type"] == "document" and record["version"] == 1 and record["unit"] == "inch"
    assert record["nodes"][0] == {"id": "n0", "name": "pair", "color": None, "layer": None, "product": "pair product",
                                  "children": ["n1", "n2"]}
    assert "transform" not in record["nodes"][1]  # the identity is left out
    assert record["nodes"][2]["transform"] == [1.0, 0, 0, 5.0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]
    back = model_from_json(json.loads(text))
    assert back == model and model_digest(back) == model_digest(model)
    assert back.parts[0].layers == ("solids",) and back.node("n2").layer == "top"


def test_hex_colors_and_defaults_in_documents():
    model = model_from_json(doc([{"id": "n0", "children": ["n1"], "color": "#0000ff"}, {"id": "n1", "part": "p0"}]))
    assert model.node("n0").color == BLUE and model.name == "d" and model.unit == "mm"
    assert model.node("n1").name == "node" and model.parts[0].name == "part"
    assert [i.color for i in model.instances()] == [BLUE]  # inherited: the part has no colour of its own


def test_flat_model_curve_and_surface_read_as_one_part_documents():
    flat = {"type": "model", "name": "x", "faces": [SPHERE.to_dict()], "color": "#ff0000"}
    model = model_from_json(flat)
    assert model == Model.single("x", faces=(SPHERE,), color=RED)
    assert model_from_json(model_record(model)) == model
    assert model_from_json(SPHERE.to_dict()) == Model.single("surface", faces=(SPHERE,))
    circle = primitives.circle((0, 0, 0), 1.0)
    assert model_from_json(circle.to_dict()) == Model.single("curve", curves=(circle,))


def test_a_b_rep_part_is_stored_by_the_digest_of_its_text():
    brep = b"CASCADE Topology V1, (c) Matra-Datavision\n..."
    model = Model("two", (Part("p0", "box", brep=brep), Part("p1", "ball", faces=(SPHERE,))),
                  (Node("n0", "two", children=("n1", "n2")), Node("n1", part="p0"), Node("n2", part="p1")))
    record = model_record(model)
    digest = record["parts"][0]["brep"]
    assert len(digest) == 64 and record["parts"][0]["faces"] == [] and "brep" not in record["parts"][1]
    assert "brep" not in model_record(model, "omit")["parts"][0]
    assert model_from_record(record, {digest: brep}) == model
    with pytest.raises(ModelError) as info:
        model_from_record(record, {})
    assert info.value.field == "parts[0].brep"
    with pytest.raises(ModelError) as info:  # the public JSON never names a stored B-rep
        model_from_json(record)
    assert info.value.field == "parts[0].brep"


# -- instances and subtrees -----------------------------------------------------------------------------
def test_instances_of_a_pair():
    model = pair()
    first, second = model.instances()
    assert first.path == ("n0", "n1") and second.path == ("n0", "n2")
    assert first.part is second.part  # one part, placed twice
    assert first.color == GREEN and second.color == RED  # the part's colour; the instance's own wins
    np.testing.assert_array_equal(second.transform, translation(5.0))
    assert common_color(model) is None and not model.is_single


def test_the_part_colour_wins_over_an_inherited_one_and_the_node_colour_over_both():
    parts = (Part("p0", "plain", faces=(SPHERE,)), Part("p1", "green", GREEN, faces=(SPHERE,)))
    nodes = (Node("n0", children=("n1",), color=BLUE), Node("n1", children=("n2", "n3", "n4")),
             Node("n2", part="p0"), Node("n3", part="p1"), Node("n4", part="p1", color=RED))
    model = Model("colours", parts, nodes)
    assert [i.color for i in model.instances()] == [BLUE, GREEN, RED]
    for node_id in ("n1", "n2", "n3", "n4"):  # each subtree shows the colours it showed in place
        expected = {i.path[-1]: i.color for i in model.instances() if node_id in i.path}
        assert {i.path[-1]: i.color for i in model.subtree(node_id).instances()} == expected


def world_by_points(model: Model, path: tuple[str, ...], points: np.ndarray) -> np.ndarray:
    """The oracle: apply each local transform to the points, from the leaf up to the root."""
    for node_id in reversed(path):
        matrix = model.node(node_id).transform
        points = points @ matrix[:3, :3].T + matrix[:3, 3]
    return points


@settings(max_examples=60, deadline=None)
@given(documents(), st.randoms(use_true_random=False))
def test_world_transforms_are_the_products_of_the_local_ones(model: Model, rng: random.Random):
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, -0.7, 2.0]])
    instances = list(model.instances())
    leaves = [n.id for n in model.nodes if n.part is not None]
    assert [i.path[-1] for i in instances] == leaves  # depth first, once per leaf
    for instance in instances:
        assert instance.path == model.path(instance.path[-1])
        expected = world_by_points(model, instance.path, points)
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(points @ instance.transform[:3, :3].T + instance.transform[:3, 3], expected,
                                   rtol=0, atol=1e-12 * scale)
        np.testing.assert_array_equal(model.world_transform(instance.path[-1]), instance.transform)
        similarity(instance.transform)  # still a placement
    node = rng.choice(model.nodes)
    assert model.world_transform(node.id).shape == (4, 4)


@settings(max_examples=60, deadline=None)
@given(documents(), st.randoms(use_true_random=False))
def test_a_subtree_keeps_world_placements_and_colours(model: Model, rng: random.Random):
    node = rng.choice(model.nodes)
    sub = model.subtree(node.id)
    assert sub.root == node.id and sub.name == (model.name if node.id == model.root else node.name)
    ours = {i.path[-1]: i for i in model.instances() if node.id in i.path}
    theirs = {i.path[-1]: i for i in sub.instances()}
    assert set(ours) == set(theirs)
    for leaf, instance in theirs.items():
        np.testing.assert_allclose(instance.transform, ours[leaf].transform, rtol=0, atol=1e-9)
        assert instance.color == ours[leaf].color and instance.part == ours[leaf].part
        assert instance.path == ours[leaf].path[ours[leaf].path.index(node.id):]
    assert {p.id for p in sub.parts} == {i.part.id for i in theirs.values()}
    assert model_from_json(model_record(sub)) == sub


@settings(max_examples=40, deadline=None)
@given(documents(), st.randoms(use_true_random=False))
def test_the_digest_and_json_do_not_depend_on_the_order_nodes_and_parts_are_given_in(model: Model, rng):
    nodes, parts = list(model.nodes), list(model.parts)
    rng.shuffle(nodes)
    rng.shuffle(parts)
    again = Model(model.name, tuple(parts), tuple(nodes), model.root, model.unit)
    assert again == model and model_digest(again) == model_digest(model)
    assert json.dumps(model_record(again)) == json.dumps(model_record(model))
    assert model_from_json(json.loads(json.dumps(model_record(model)))) == model


def test_the_digest_sees_every_change_of_the_tree():
    base = model_digest(pair())
    part = Part("p0", "ball", GREEN, faces=(SPHERE,), layers=("solids",))

    def variant(**changes) -> str:
        fields = {"n1": Node("n1", "ball_1", part="p0"), "n2": Node("n2", "ball_2", translation(5.0), RED, "top",
                                                                    part="p0")}
        fields.update(changes.pop("nodes", {}))
        root = Node("n0", "pair", children=changes.pop("children", ("n1", "n2")), product="pair product")
        return model_digest(Model("pair", (part,), (root, *fields.values()), "n0", changes.pop("unit", "inch")))

    assert variant() == base
    assert variant(children=("n2", "n1")) != base  # children order is part of the tree
    assert variant(unit="mm") != base
    assert variant(nodes={"n2": Node("n2", "ball_2", translation(5.0 + 1e-9), RED, "top", part="p0")}) != base
    assert variant(nodes={"n2": Node("n2", "ball_2", translation(5.0), BLUE, "top", part="p0")}) != base
    assert variant(nodes={"n1": Node("n1", "ball_one", part="p0")}) != base


def test_subtree_of_an_unknown_node_names_the_field():
    with pytest.raises(ModelError) as info:
        pair().subtree("n99")
    assert info.value.field == "node"
    assert pair().subtree("n0") == pair()


def test_a_scaled_instance_scales_its_world_placement():
    part = Part("p0", faces=(SPHERE,))
    nodes = (Node("n0", children=("n1",), transform=translation(0, 0, 0, scale=2.0)),
             Node("n1", transform=translation(1.0, 0, 0, scale=25.4), part="p0"))
    [instance] = Model("scaled", (part,), nodes).instances()
    assert model_module.scale_of(instance.transform) == pytest.approx(50.8, rel=1e-14)
    np.testing.assert_allclose(instance.transform[:3, 3], [2.0, 0, 0])


def test_renamed_renames_the_document_and_its_root():
    model = pair().renamed("other\x00 name")
    assert model.name == model.node("n0").name == "other name" and model.parts[0].name == "ball"


@settings(max_examples=40, deadline=None)
@given(documents())
def test_a_pickled_document_keeps_its_id_and_its_shared_identity(model: Model):
    # A sandbox child hands its model back pickled; the record (and so the id) leaves identity placements
    # out by ``is IDENTITY``, so the unpickled nodes must hold the shared identity again.
    import pickle

    back = pickle.loads(pickle.dumps(model))
    assert model_digest(back) == model_digest(model)
    assert model_record(back) == model_record(model)
    for ours, theirs in zip(model.nodes, back.nodes):
        assert (ours.transform is IDENTITY) == (theirs.transform is IDENTITY)
        assert np.array_equal(ours.transform, theirs.transform) and not theirs.transform.flags.writeable


def test_an_identity_node_unpickled_is_the_shared_identity():
    import pickle

    node = pickle.loads(pickle.dumps(Node("n1", "a", np.eye(4), part="p0")))
    assert node.transform is IDENTITY
