"""``GET /v1/models/{id}`` gives the document's tree; ``/export/{format}?node=ID`` exports one subtree.

Oracles: the posted document itself (ids, names, local transforms, colours, layers, part references),
the torus's closed forms with the similarity's scaling laws for the part and document reports, and
OpenCascade reading the STEP file of one node back (``STEPControl_Reader``, ``Bnd_Box``) against the
box of that instance placed by hand; for as1 (shared corpus), OpenCascade's own XCAF read of the file
(``service.occ.xcaf.read_xcaf``) and ``BRepGProp`` of each part.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from api_helpers import error_of
from OCP.Bnd import Bnd_Box
from OCP.BRepBndLib import BRepBndLib
from OCP.BRepGProp import BRepGProp
from OCP.GProp import GProp_GProps
from OCP.IFSelect import IFSelect_RetDone
from OCP.STEPControl import STEPControl_Reader

from geometry import primitives

MAJOR, MINOR = 5.0, 1.5
#: Scale 2, a quarter turn about z, moved 100 mm along x.
QUARTER = [[0, -2, 0, 100], [2, 0, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]
SHIFT = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 40], [0, 0, 0, 1]]


def document() -> dict:
    torus = primitives.torus(MAJOR, MINOR, [0.0, 0.0, 0.0])
    return {
        "type": "document", "version": 1, "name": "tori", "root": "n0",
        "nodes": [
            {"id": "n0", "name": "tori", "children": ["n1", "n2"]},
            {"id": "n1", "name": "small", "part": "p0", "color": "#ff0000", "layer": "top"},
            {"id": "n2", "name": "pair", "children": ["n3"], "transform": [x for row in SHIFT for x in row]},
            {"id": "n3", "name": "large", "part": "p0", "transform": [x for row in QUARTER for x in row]},
        ],
        "parts": [{"id": "p0", "name": "torus", "color": [0.0, 0.0, 1.0], "faces": [torus.to_dict()]}],
    }


def post(client) -> dict:
    response = client.post("/v1/models", json={"geometry": document()})
    assert response.status_code == 201, response.text
    return response.json()


def test_get_gives_the_tree_and_the_reports(client) -> None:
    created = post(client)
    model = client.get(f"/v1/models/{created['id']}").json()
    assert model == created
    sent = {node["id"]: node for node in document()["nodes"]}
    assert model["root"] == "n0"
    assert [node["id"] for node in model["nodes"]] == ["n0", "n1", "n2", "n3"]  # depth first
    for node in model["nodes"]:
        given = sent[node["id"]]
        assert node["name"] == given["name"]
        assert node.get("children") == given.get("children") and node.get("part") == given.get("part")
        np.testing.assert_array_equal(node["transform"], given.get("transform", np.eye(4).ravel()))
        assert node["layer"] == given.get("layer")
    assert model["nodes"][1]["color"] == [1.0, 0.0, 0.0] and model["nodes"][0]["color"] is None
    [part] = model["parts"]
    assert (part["id"], part["name"], part["kind"], part["color"], part["instances"]) == (
        "p0", "torus", "geometry", [0.0, 0.0, 1.0], 2)
    volume = 2 * math.pi**2 * MAJOR * MINOR**2
    assert part["report"]["volume"] == pytest.approx(volume, rel=1e-11)
    assert model["report"]["volume"] == pytest.approx(9 * volume, rel=1e-11)
    assert model["report"]["area"] == pytest.approx(5 * 4 * math.pi**2 * MAJOR * MINOR, rel=1e-11)
    np.testing.assert_allclose(model["report"]["centroid"], [800 / 9, 0, 8 * 40 / 9], atol=1e-9)
    assert (model["report"]["nodes"], model["report"]["instances"]) == (4, 2)


def step_box(tmp_path, data: bytes) -> tuple[np.ndarray, np.ndarray, float]:
    path = tmp_path / "node.step"
    path.write_bytes(data)
    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    shape = reader.OneShape()
    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, box, False, False)
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, 1e-10, False)
    x0, y0, z0, x1, y1, z1 = box.Get()
    return np.array([x0, y0, z0]), np.array([x1, y1, z1]), props.Mass()


def test_a_node_exports_alone_where_it_sits(client, tmp_path) -> None:
    model_id = post(client)["id"]
    whole = client.get(f"/v1/models/{model_id}/export/step")
    alone = client.get(f"/v1/models/{model_id}/export/step?node=n2")
    assert whole.status_code == alone.status_code == 200, alone.text
    assert 'filename="pair.step"' in alone.headers["content-disposition"]
    assert alone.content != whole.content
    low, high, volume = step_box(tmp_path, alone.content)
    # The large torus: radius 2 (5 + 1.5) = 13 about (100, 0, 40), half height 3.
    np.testing.assert_allclose(low, [87, -13, 37], atol=1e-6)
    np.testing.assert_allclose(high, [113, 13, 43], atol=1e-6)
    assert volume == pytest.approx(8 * 2 * math.pi**2 * MAJOR * MINOR**2, rel=1e-8)
    # Each node's export is cached apart, the whole's too.
    again = client.get(f"/v1/models/{model_id}/export/step?node=n2")
    assert again.headers["x-knotwork-cache"] == "hit" and again.content == alone.content
    leaf = client.get(f"/v1/models/{model_id}/export/step?node=n1")
    assert leaf.headers["x-knotwork-cache"] == "miss"
    low, high, _ = step_box(tmp_path, leaf.content)
    np.testing.assert_allclose(low, [-6.5, -6.5, -1.5], atol=1e-6)


def test_an_unknown_node_is_404(client) -> None:
    model_id = post(client)["id"]
    response = client.get(f"/v1/models/{model_id}/export/step?node=n9")
    assert response.status_code == 404
    assert error_of(response)["field"] == "node"
    assert client.get(f"/v1/models/{model_id}/export/step?node=bad%20id").status_code == 422


def wait_for(client, job_id: str, timeout: float = 240.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed"):
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} did not finish in {timeout} s")


def test_as1_tree_is_what_xcaf_reads(client, corpus) -> None:
    from service.occ.xcaf import read_xcaf

    data = (corpus / "cax-if_as1-oc-214.stp").read_bytes()
    response = client.post("/v1/conversions", files={"file": ("as1.stp", data, "application/octet-stream")},
                           data={"target": "step"})
    assert response.status_code == 202, response.text
    job = wait_for(client, response.json()["job"]["id"])
    assert job["status"] == "succeeded", job
    assert job["result"]["model_url"] == f"/v1/models/{job['result']['model_id']}"
    model = client.get(job["result"]["model_url"]).json()
    xcaf = read_xcaf(data, "step")
    assert len(model["nodes"]) == len(xcaf.nodes) == 28
    assert len(model["parts"]) == len(xcaf.parts)
    for node, xnode in zip(model["nodes"], xcaf.nodes, strict=True):
        if xnode.name:
            assert node["name"] == xnode.name
        np.testing.assert_allclose(np.reshape(node["transform"], (4, 4)), xnode.transform, atol=1e-12)
    for part, xpart in zip(model["parts"], xcaf.parts, strict=True):
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(xpart.shape, props, 1e-10, True)  # the adaptive form the report uses
        assert part["report"]["volume"] == pytest.approx(props.Mass(), rel=1e-9)
    # GET never reads a B-rep: with every part's BREP file gone from storage it still answers with the tree.
    from service import repository

    storage = client.app.state.services.storage

    hashes = {p["brep"] for p in repository.load_record(storage, model["id"])["parts"]}
    assert len(hashes) == len(model["parts"])  # one BREP per part
    saved = {h: storage.get_bytes(repository.brep_part_key(model["id"], h)) for h in hashes}
    for h in hashes:
        storage.delete(repository.brep_part_key(model["id"], h))
    try:
        assert client.get(job["result"]["model_url"]).json()["nodes"] == model["nodes"]
    finally:
        for h, data in saved.items():
            storage.put_bytes(repository.brep_part_key(model["id"], h), data)
    # A leaf exports alone: its STEP file holds one part.
    leaf = next(n for n in model["nodes"] if n.get("part") and n["name"] == "nut_1")
    alone = client.get(f"/v1/models/{model['id']}/export/step?node={leaf['id']}")
    assert alone.status_code == 200 and alone.content.count(b"PRODUCT(") >= 1
    assert alone.content.count(b"NEXT_ASSEMBLY_USAGE_OCCURRENCE") <= 1
