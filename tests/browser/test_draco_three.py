"""three.js reads Knotwork's Draco GLB (``compression="draco"``): GLTFLoader with DRACOLoader in Chromium.

Oracle: three.js (the version the playground serves) with Google's Draco decoder as three ships it
(``examples/jsm/libs/draco``, the JavaScript build: the playground's content security policy has no
``'wasm-unsafe-eval'``) loads the compressed file and the uncompressed one of the same export; both
give the same objects (names, parents, materials' colours), the same triangles per mesh and normals,
and world boxes of each mesh's triangles within the report's ``compression.position_error`` of each other.
"""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any

import DracoPy
import numpy as np
import pygltflib
from test_playground import ready
from test_playground_convert import CUBE, check_download, choose, fresh_copy, needs_corpus, open_convert, wait_state

from geometry import primitives
from service.exchange import ExportOptions, export_model
from service.model import Model, Node, Part

EXTENSION = "KHR_draco_mesh_compression"

READ = """async ([plain, packed]) => {
  const THREE = await import("three");
  const { GLTFLoader } = await import("three/addons/loaders/GLTFLoader.js");
  const { DRACOLoader } = await import("three/addons/loaders/DRACOLoader.js");
  const draco = new DRACOLoader();
  draco.setDecoderPath("/vendor/three/examples/jsm/libs/draco/");
  draco.setDecoderConfig({ type: "js" });
  const loader = new GLTFLoader();
  loader.setDRACOLoader(draco);
  const bytes = (text) => Uint8Array.from(atob(text), (c) => c.charCodeAt(0)).buffer;
  const summary = async (text) => {
    const gltf = await loader.parseAsync(bytes(text), "");
    gltf.scene.updateMatrixWorld(true);
    const objects = [];
    gltf.scene.traverse((o) => {
      const entry = { name: o.name, parent: o.parent ? o.parent.name : null, mesh: !!o.isMesh };
      if (o.isMesh) {
        const g = o.geometry;
        // The world box of the vertices the triangles use (an uncompressed primitive shares its
        // part's whole vertex list; a Draco one holds its own vertices only).
        const box = new THREE.Box3();
        const point = new THREE.Vector3();
        const position = g.attributes.position;
        const corners = g.index ? g.index.array : [...Array(position.count).keys()];
        for (const k of corners) box.expandByPoint(point.fromBufferAttribute(position, k).applyMatrix4(o.matrixWorld));
        Object.assign(entry, {
          triangles: g.index ? g.index.count / 3 : g.attributes.position.count / 3,
          normals: !!g.attributes.normal,
          color: o.material.color.toArray(),
          min: box.min.toArray(),
          max: box.max.toArray(),
        });
      }
      objects.push(entry);
    });
    return objects;
  };
  const out = { plain: await summary(plain), packed: await summary(packed) };
  draco.dispose();
  return out;
}"""


def document() -> Model:
    """Two kernel parts, one with face colours (two primitives on one grid), placed three times (one scaled)."""
    green, blue = (0.0, 0.5, 0.0), (0.0, 0.0, 1.0)
    spheres = (primitives.sphere(1.0), primitives.sphere(2.0, (5.0, 0.0, 0.0)))
    scaled = np.diag([2.0, 2.0, 2.0, 1.0])
    scaled[:3, 3] = (0.0, 30.0, 0.0)
    parts = (Part("p0", "spheres", None, face_colors=(green, None), faces=spheres),
             Part("p1", "torus", blue, faces=(primitives.torus(5.0, 1.5),)))
    nodes = (Node("n0", "top", children=("n1", "n2", "n3")), Node("n1", "spheres one", part="p0"),
             Node("n2", "spheres big", scaled, blue, part="p0"), Node("n3", "ring", part="p1"))
    return Model("draco in three", parts, nodes)


def test_three_reads_the_draco_glb(page: Any) -> None:
    model = document()
    options = ExportOptions(tolerance=0.01)
    plain = export_model(model, "glb", options).data
    packed = export_model(model, "glb", ExportOptions(tolerance=0.01, compression="draco"))
    bound = packed.report["compression"]["position_error"]
    ready(page, "/")
    read = page.evaluate(READ, [base64.b64encode(plain).decode(), base64.b64encode(packed.data).decode()])
    strip = ("min", "max")
    assert [{k: v for k, v in o.items() if k not in strip} for o in read["packed"]] == [
        {k: v for k, v in o.items() if k not in strip} for o in read["plain"]]
    meshes = [(a, b) for a, b in zip(read["plain"], read["packed"], strict=True) if a["mesh"]]
    # Four meshes: three instances, the spheres' two colour primitives each a mesh in three.js.
    assert len(meshes) >= 4 and all(b["normals"] and b["triangles"] > 0 for _, b in meshes)
    assert {tuple(b["color"]) for _, b in meshes} >= {(0.0, 0.0, 1.0)}
    for a, b in meshes:
        # float32 boxes on both sides: the bound plus their rounding.
        slack = bound + 1e-6 * max(1.0, np.abs(a["min"]).max(), np.abs(a["max"]).max())
        np.testing.assert_allclose(b["min"], a["min"], rtol=0, atol=slack)
        np.testing.assert_allclose(b["max"], a["max"], rtol=0, atol=slack)


@needs_corpus
def test_the_convert_tab_downloads_a_draco_glb(page: Any, tmp_path: Path) -> None:
    """The Convert tab's "GLB (Draco)" button: the model's export with compression=draco, beside the plain GLB."""
    open_convert(page)
    choose(page, fresh_copy(CUBE, tmp_path, "draco"))
    assert wait_state(page, "ready", "failed") == "ready", page.get_by_test_id("convert-drop-error").text_content()
    name, packed = check_download(page, "glb-draco", tmp_path / "draco")
    _, plain = check_download(page, "glb", tmp_path / "plain")
    assert name.endswith(".glb")
    packed_gltf = pygltflib.GLTF2.load_from_bytes(packed)
    assert packed_gltf.extensionsRequired == [EXTENSION]
    assert pygltflib.GLTF2.load_from_bytes(plain).extensionsUsed in (None, [])
    blob = packed_gltf.binary_blob()
    triangles = 0
    for mesh in packed_gltf.meshes:
        for primitive in mesh.primitives:
            view = packed_gltf.bufferViews[primitive.extensions[EXTENSION]["bufferView"]]
            triangles += len(DracoPy.decode(blob[view.byteOffset:view.byteOffset + view.byteLength]).faces)
    assert triangles == 12  # the 10 mm cube: two triangles a face
