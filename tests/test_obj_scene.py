"""OBJ files of several objects import as a tree (issue 13): one part and node per ``o`` object (else per ``g``).

Oracles: the objects written by hand (names, triangle counts, each part's vertices those its faces use), and our
own OBJ writer's file of a document of placed instances read back (each part's box against the instance's box
placed by hand).
"""

from __future__ import annotations

import numpy as np
import pytest

from service.errors import ExchangeError
from service.exchange import ExportOptions, export_model, import_model
from service.model import Model, Node, Part, make_mesh

SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"


def test_objects_become_parts_named_like_them() -> None:
    data = (f"{SQUARE}o left\nf 1 2 3\nf 1 3 4\n"
            "v 5 0 0\nv 6 0 0\nv 6 1 0\no right side\nf 5 6 7\n").encode()
    model = import_model(data, "obj").model
    assert [part.name for part in model.parts] == ["left", "right side"]
    assert len(model.nodes) == 3 and model.node(model.root).children == ("n1", "n2")
    left, right = (part.mesh for part in model.parts)
    assert left is not None and right is not None
    assert np.asarray(left.triangles).shape == (2, 3) and np.asarray(right.triangles).shape == (1, 3)
    np.testing.assert_array_equal(np.sort(np.asarray(right.vertices)[:, 0]), [5, 6, 6])  # only what it uses
    assert [instance.part.name for instance in model.instances()] == ["left", "right side"]


def test_groups_name_the_parts_of_a_file_without_objects() -> None:
    data = f"{SQUARE}g a\nf 1 2 3\ng b\nf 1 3 4\n".encode()
    assert [part.name for part in import_model(data, "obj").model.parts] == ["a", "b"]


def test_one_object_reads_flat_and_bad_indices_still_fail() -> None:
    model = import_model(f"{SQUARE}o only\nf 1 2 3\nf 1 3 4\n".encode(), "obj").model
    assert len(model.parts) == 1 and model.is_single
    with pytest.raises(ExchangeError, match="out of range"):
        import_model(f"{SQUARE}o a\nf 1 2 3\no b\nf 1 2 9\n".encode(), "obj")


def test_our_obj_of_placed_instances_reads_back_one_part_per_instance() -> None:
    box = make_mesh(np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0], [0, 0, 4]], dtype=float),
                    np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    moves = {"n1": [10.0, 0.0, 0.0], "n2": [0.0, -7.0, 1.5], "n3": [0.0, 0.0, 0.0]}
    nodes = [Node("n0", "pair", children=tuple(moves))]
    for node_id, move in moves.items():
        transform = np.eye(4)
        transform[:3, 3] = move
        nodes.append(Node(node_id, f"copy {node_id}", transform, part="p0"))
    model = Model("pair", (Part("p0", "tet", mesh=box),), tuple(nodes), "n0")
    back = import_model(export_model(model, "obj", ExportOptions()).data, "obj").model
    assert [part.name for part in back.parts] == [f"copy {k}" for k in moves]
    for part, move in zip(back.parts, moves.values(), strict=True):
        assert part.mesh is not None
        vertices = np.asarray(part.mesh.vertices)
        np.testing.assert_allclose(vertices.min(axis=0), move, atol=1e-9)
        np.testing.assert_allclose(vertices.max(axis=0), np.add(move, [2, 3, 4]), atol=1e-9)
