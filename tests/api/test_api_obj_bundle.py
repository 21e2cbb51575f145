"""An OBJ with colours is downloaded with its materials: a ZIP of ``model.obj`` and ``model.mtl`` (issue 13).

Oracles: zipfile and trimesh reading the extracted pair (the materials' colours are the document's), and the
OBJ of an uncoloured model, which stays one plain file.
"""

from __future__ import annotations

import io
import zipfile

import numpy as np
import trimesh
from test_api_document_tree import document

from geometry import primitives


def test_a_coloured_obj_downloads_as_a_zip_of_the_obj_and_its_mtl(client, tmp_path) -> None:
    created = client.post("/v1/models", json={"geometry": document()})
    assert created.status_code == 201, created.text
    response = client.get(f"/v1/models/{created.json()['id']}/export/obj", params={"tolerance": 0.05})
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/zip"
    assert 'filename="tori.obj.zip"' in response.headers["content-disposition"]
    archive = zipfile.ZipFile(io.BytesIO(response.content))
    assert sorted(archive.namelist()) == ["model.mtl", "model.obj"]
    archive.extractall(tmp_path)
    obj = (tmp_path / "model.obj").read_text()
    assert "mtllib model.mtl" in obj.splitlines()[:5]
    scene = trimesh.load(tmp_path / "model.obj", force="scene")
    colours = set()
    for mesh in scene.geometry.values():
        material = mesh.visual.material
        colours.add(tuple(np.round(np.asarray(material.main_color[:3]) / 255.0, 2)))
    assert colours == {(1.0, 0.0, 0.0), (0.0, 0.0, 1.0)}  # the red instance and the blue part
    again = client.get(f"/v1/models/{created.json()['id']}/export/obj", params={"tolerance": 0.05})
    assert again.content == response.content and again.headers["content-type"] == "application/zip"  # cached


def test_an_uncoloured_obj_stays_one_file(client) -> None:
    torus = primitives.torus(5.0, 1.5, [0.0, 0.0, 0.0])
    created = client.post("/v1/models", json={"geometry": torus.to_dict(), "name": "plain"})
    assert created.status_code == 201, created.text
    response = client.get(f"/v1/models/{created.json()['id']}/export/obj", params={"tolerance": 0.05})
    assert response.status_code == 200, response.text
    assert not response.content.startswith(b"PK") and b"mtllib" not in response.content
    assert 'filename="plain.obj"' in response.headers["content-disposition"]
