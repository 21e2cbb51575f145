"""``compression=draco`` through the REST API (issue 13): asked for explicitly, cached apart, 422 otherwise.

Oracles: DracoPy decodes every primitive of the served file; pygltflib reads its JSON
(``extensionsRequired``); the uncompressed export of the same model is a different file under its
own cache key; the error envelope for a bad value or a format that cannot be compressed.
"""

from __future__ import annotations

import io
import json
import struct

import DracoPy
import pytest
import trimesh
from api_helpers import error_of

from geometry import primitives

EXTENSION = "KHR_draco_mesh_compression"


@pytest.fixture(scope="module")
def torus_id(client) -> str:
    response = client.post("/v1/models", json={"geometry": primitives.torus(5.0, 1.5).to_dict(), "name": "draco"})
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


def glb_json(data: bytes) -> dict:
    length, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A
    return json.loads(data[20:20 + length])


def decoded_triangles(data: bytes) -> int:
    """Triangles of every Draco primitive of a GLB, decoded by DracoPy."""
    document = glb_json(data)
    start = 20 + struct.unpack_from("<I", data, 12)[0] + 8
    total = 0
    for mesh in document["meshes"]:
        for primitive in mesh["primitives"]:
            view = document["bufferViews"][primitive["extensions"][EXTENSION]["bufferView"]]
            offset = start + view.get("byteOffset", 0)
            total += len(DracoPy.decode(data[offset:offset + view["byteLength"]]).faces)
    return total


@pytest.mark.parametrize("mesher", ["knotwork", "occ"])  # made in the API process, or by a worker
def test_draco_glb_is_its_own_export(client, torus_id, mesher) -> None:
    params = {"tolerance": "0.02", "mesher": mesher}
    plain = client.get(f"/v1/models/{torus_id}/export/glb", params=params)
    packed = client.get(f"/v1/models/{torus_id}/export/glb", params={**params, "compression": "draco"})
    assert plain.status_code == packed.status_code == 200, packed.text
    assert packed.headers["content-type"] == "model/gltf-binary"
    assert packed.headers["x-knotwork-cache"] == "miss"  # not the uncompressed file's cache entry
    document = glb_json(packed.content)
    assert document["extensionsRequired"] == [EXTENSION] == document["extensionsUsed"]
    assert "extensionsUsed" not in glb_json(plain.content)
    uncompressed = trimesh.load(io.BytesIO(plain.content), file_type="glb", force="mesh")
    assert decoded_triangles(packed.content) == len(uncompressed.faces)
    assert len(packed.content) < len(plain.content)
    again = client.get(f"/v1/models/{torus_id}/export/glb", params={**params, "compression": "draco"})
    assert again.headers["x-knotwork-cache"] == "hit" and again.content == packed.content


def test_compression_none_is_the_plain_export(client, torus_id) -> None:
    plain = client.get(f"/v1/models/{torus_id}/export/glb", params={"tolerance": "0.03"})
    none = client.get(f"/v1/models/{torus_id}/export/glb", params={"tolerance": "0.03", "compression": "none"})
    assert none.status_code == 200 and none.headers["x-knotwork-cache"] == "hit"
    assert none.content == plain.content


@pytest.mark.parametrize("fmt", ["stl", "3mf", "step"])
def test_a_format_that_cannot_be_compressed_is_422(client, torus_id, fmt) -> None:
    response = client.get(f"/v1/models/{torus_id}/export/{fmt}", params={"compression": "draco"})
    assert response.status_code == 422
    error = error_of(response)
    assert error["field"] == "compression" and "cannot be compressed" in error["message"]


def test_an_unknown_compression_is_422(client, torus_id) -> None:
    response = client.get(f"/v1/models/{torus_id}/export/glb", params={"compression": "zip"})
    assert response.status_code == 422
    assert "compression" in json.dumps(error_of(response))


def test_conversion_refuses_compression_for_stl_before_any_job(client) -> None:
    data = json.dumps(primitives.torus(5.0, 1.5).to_dict()).encode()
    response = client.post("/v1/conversions", files={"file": ("torus.json", data, "application/json")},
                           data={"target": "stl", "compression": "draco"})
    assert response.status_code == 422
    assert error_of(response)["field"] == "compression"


def test_conversion_job_to_draco_glb(client) -> None:
    from test_api_conversions import wait_for

    data = json.dumps(primitives.torus(5.0, 1.5).to_dict()).encode()
    response = client.post("/v1/conversions", files={"file": ("torus.json", data, "application/json")},
                           data={"target": "glb", "compression": "draco", "tolerance": "0.05"})
    assert response.status_code == 202, response.text
    done = wait_for(client, response.json()["job"]["id"])
    assert done["status"] == "succeeded", done
    assert done["result"]["report"]["export"]["compression"]["method"] == "draco"
    glb = client.get(done["result"]["download_url"])
    assert glb_json(glb.content)["extensionsRequired"] == [EXTENSION]
    assert decoded_triangles(glb.content) == done["result"]["report"]["export"]["triangles"]
