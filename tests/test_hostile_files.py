"""Hostile files, part 2 (issue 10): headers, indices, strides and declared sizes never decide what memory is read.

Every case goes through :func:`service.exchange.import_model` (the public
reader, whatever implements a format) and must either be refused with an
``ExchangeError`` on ``"file"`` or give only values that are in the upload.
The GLB memory disclosure is also run as a conversion job on a real server
process.
"""

from __future__ import annotations

import copy
import json
import struct
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.exchange import ExchangeError, import_model

sys.path.insert(0, str(Path(__file__).parent / "api"))


def refused(data: bytes, fmt: str) -> ExchangeError:
    with pytest.raises(ExchangeError) as info:
        import_model(data, fmt)
    error = info.value
    assert error.field == "file"
    assert error.message and "\n" not in error.message
    return error


def float32_values(data: bytes) -> set[float]:
    """|x| of every float32 that can be decoded at any byte offset of ``data`` (what a reader may legitimately
    return from it: glTF rotates by a signed permutation, so only the sign may change)."""
    values: set[float] = set()
    for shift in range(4):
        usable = (len(data) - shift) // 4 * 4
        values.update(np.abs(np.frombuffer(data[shift:shift + usable], "<f4").astype(np.float64)).tolist())
    return values


# -- GLB ------------------------------------------------------------------------------------------------------------
#: A triangle and a second one sharing an edge: 4 positions, 6 unsigned-short indices.
POSITIONS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]], dtype="<f4")
INDICES = np.array([0, 1, 2, 1, 3, 2], dtype="<u2")


def glb(document: dict[str, Any], binary: bytes) -> bytes:
    """GLB bytes of a JSON document and a BIN chunk (each padded to 4 bytes)."""
    text = json.dumps(document, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\x00" * (-len(binary) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<II", len(text), 0x4E4F534A) + text
            + struct.pack("<II", len(binary), 0x004E4942) + binary)


def triangles_document(interleaved: bool = False) -> tuple[dict[str, Any], bytes]:
    """A valid two-triangle GLB document and its binary: positions tightly packed, or interleaved with a
    VEC3 normal (byteStride 24)."""
    if interleaved:
        normals = np.tile(np.array([0, 0, 1], "<f4"), (4, 1))
        vertex_bytes = np.concatenate((POSITIONS, normals), axis=1).tobytes()
    else:
        vertex_bytes = POSITIONS.tobytes()
    binary = vertex_bytes + INDICES.tobytes()
    position_view: dict[str, Any] = {"buffer": 0, "byteOffset": 0, "byteLength": len(vertex_bytes)}
    attributes = {"POSITION": 0}
    accessors: list[dict[str, Any]] = [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"}]
    if interleaved:
        position_view["byteStride"] = 24
        accessors.append({"bufferView": 0, "byteOffset": 12, "componentType": 5126, "count": 4, "type": "VEC3"})
        attributes["NORMAL"] = 1
    accessors.append({"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"})
    document = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": attributes, "indices": len(accessors) - 1}]}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [position_view, {"buffer": 0, "byteOffset": len(vertex_bytes), "byteLength": 12}],
        "accessors": accessors,
    }
    return document, binary


def forged(change: dict[str, Any], interleaved: bool = True) -> bytes:
    """The interleaved GLB with ``change`` applied: {"accessors.0.byteOffset": value, ...}; None deletes."""
    document, binary = triangles_document(interleaved)
    document = copy.deepcopy(document)
    for path, value in change.items():
        *parents, last = path.split(".")
        target: Any = document
        for part in parents:
            target = target[int(part)] if isinstance(target, list) else target[part]
        key: Any = int(last) if isinstance(target, list) else last
        if value is None:
            del target[key]
        else:
            target[key] = value
    return glb(document, binary)


def test_valid_glb_layouts_read_exactly():
    """Tightly packed and interleaved (byteStride 24) layouts give the written positions (the oracle: the arrays
    written), rotated back from Y-up: (x, y, z) -> (x, -z, y)."""
    expected = POSITIONS.astype(np.float64) @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]])
    for interleaved in (False, True):
        model = import_model(glb(*triangles_document(interleaved)), "glb").model
        assert model.parts[0].mesh is not None
        corners = np.asarray(model.parts[0].mesh.vertices)[np.asarray(model.parts[0].mesh.triangles)]
        np.testing.assert_array_equal(corners, expected[INDICES.reshape(-1, 3)])


GLB_FORGERIES = {
    # the reported disclosure: a negative stride walks backwards out of the buffer
    "negative stride": {"bufferViews.0.byteStride": -24},
    "negative stride, packed": {"bufferViews.0.byteStride": -12, "accessors.0.byteOffset": 84},
    "stride not a multiple of 4": {"bufferViews.0.byteStride": 26},
    "stride below 4": {"bufferViews.0.byteStride": 2},
    "stride above 252": {"bufferViews.0.byteStride": 256},
    "stride below the element": {"bufferViews.0.byteStride": 8},
    "stride a bool": {"bufferViews.0.byteStride": True},
    "stride a float": {"bufferViews.0.byteStride": 24.0},
    "stride on the index view": {"bufferViews.1.byteStride": 4},
    "accessor offset past the view": {"accessors.0.byteOffset": 96},
    "accessor offset negative": {"accessors.0.byteOffset": -12},
    "accessor offset misaligned": {"accessors.0.byteOffset": 2},
    "last element past the view": {"accessors.0.count": 5},
    "view past the buffer": {"bufferViews.1.byteLength": 400},
    "view offset negative": {"bufferViews.1.byteOffset": -12},
    "buffer past the BIN chunk": {"buffers.0.byteLength": 4000, "bufferViews.1.byteLength": 400},
    "huge count": {"accessors.0.count": 2**62},
    "count zero": {"accessors.0.count": 0},
    "count negative": {"accessors.0.count": -1},
    "count a float": {"accessors.0.count": 4.0},
    "count a string": {"accessors.0.count": "4"},
    "POSITION of type MAT4": {"accessors.0.type": "MAT4"},
    "POSITION of bytes": {"accessors.0.componentType": 5121},
    "POSITION unknown component": {"accessors.0.componentType": 5130},
    "indices of floats": {"accessors.2.componentType": 5126},
    "indices signed": {"accessors.2.componentType": 5122},
    "indices of VEC3": {"accessors.2.type": "VEC3", "accessors.2.count": 2},
    "accessor index negative": {"meshes.0.primitives.0.attributes.POSITION": -1},
    "accessor index past the end": {"meshes.0.primitives.0.indices": 7},
    "accessor index a float": {"meshes.0.primitives.0.indices": 2.0},
    "bufferView index past the end": {"accessors.0.bufferView": 9},
    "bufferView index negative": {"accessors.0.bufferView": -1},
    "no bufferView": {"accessors.0.bufferView": None},
    "node index negative": {"scenes.0.nodes": [-1]},
    "node index past the end": {"scenes.0.nodes": [3]},
    "mesh index past the end": {"nodes.0.mesh": 4},
    "scene index past the end": {"scene": 2},
    "scene index negative": {"scene": -1},
    "matrix of 15 numbers": {"nodes.0.matrix": [1.0] * 15},
    "matrix with NaN": {"nodes.0.matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, float("nan"), 0, 0, 1]},
    "translation of text": {"nodes.0.translation": ["a", 0, 0]},
    "scale overflowing": {"nodes.0.scale": [1e308, 1e308, 1e308]},
    "children not a list": {"nodes.0.children": 3},
    "primitives not a list": {"meshes.0.primitives": {"a": 1}},
}


@pytest.mark.parametrize("change", GLB_FORGERIES.values(), ids=GLB_FORGERIES.keys())
def test_forged_glb_layouts_are_refused(change):
    refused(forged(change), "glb")


@settings(max_examples=150)
@given(st.dictionaries(
    st.sampled_from(["bufferViews.0.byteStride", "bufferViews.0.byteOffset", "bufferViews.0.byteLength",
                     "bufferViews.1.byteOffset", "bufferViews.1.byteLength", "accessors.0.byteOffset",
                     "accessors.0.count", "accessors.1.byteOffset", "accessors.2.count", "accessors.2.byteOffset",
                     "buffers.0.byteLength"]),
    st.one_of(st.integers(-2**40, 2**40), st.integers(-300, 300), st.sampled_from([0, 4, 12, 24, 252, 2**32])),
    min_size=1, max_size=4))
def test_any_glb_layout_reads_only_the_upload(change):
    """Whatever the offsets, lengths, strides and counts say: refused, or every coordinate is a float of the file."""
    data = forged(change)
    try:
        model = import_model(data, "glb").model
    except ExchangeError as error:
        assert error.field == "file"
        return
    assert model.parts[0].mesh is not None
    assert set(np.abs(np.asarray(model.parts[0].mesh.vertices)).ravel().tolist()) <= float32_values(data)


#: Forgeries run as jobs on the real server, with a word their error message must hold.
SERVER_FORGERIES = [("negative stride", "byteStride"), ("negative stride, packed", "byteStride"),
                    ("view past the buffer", "runs past its buffer"), ("huge count", "count"),
                    ("POSITION of type MAT4", "MAT4")]


@pytest.mark.slow
def test_forged_glb_fails_its_job_on_a_real_server(tmp_path):
    """The reported attack, end to end: GLBs under 1 kB with a negative byteStride (and other forged layouts)
    converted to OBJ each fail their job with ``invalid_file`` on ``file`` (the code of a file the readers
    refuse, issue 10) and a message naming what is wrong; no result is produced."""
    import time

    import httpx
    from api_helpers import LiveServer

    with LiveServer(tmp_path / "var", tmp_path) as server:
        server.wait_ready()
        with httpx.Client(base_url=server.url, timeout=120) as client:
            for name, word in SERVER_FORGERIES:
                data = forged(GLB_FORGERIES[name])
                assert len(data) < 1000
                response = client.post("/v1/conversions", files={"file": ("evil.glb", data)},
                                       data={"target": "obj"})
                assert response.status_code == 202, response.text
                deadline = time.monotonic() + 120
                job = client.get(response.headers["location"]).json()
                while job["status"] not in ("succeeded", "failed") and time.monotonic() < deadline:
                    time.sleep(0.1)
                    job = client.get(response.headers["location"]).json()
                assert job["status"] == "failed", (name, job)
                assert job["error"]["code"] == "invalid_file" and job["error"]["field"] == "file", (name, job)
                assert word in job["error"]["message"], (name, job)
                assert job["result"] is None
            assert "knotwork_unhandled_errors_total 0" in client.get("/metrics").text
    assert "Traceback" not in server.log()


# -- 3MF: zip headers are not trusted -------------------------------------------------------------------------------
def zip_bomb(inflated: int, declared: int | None) -> bytes:
    """A 3MF whose model part deflates ``inflated`` bytes of XML whitespace to well under 1 %, its local and central
    headers rewritten to declare ``declared`` uncompressed bytes (None: the honest size)."""
    import io
    import zipfile

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as archive:
        with archive.open("3D/3dmodel.model", "w", force_zip64=False) as entry:
            entry.write(b"<model>")
            block = b" " * (1 << 20)
            for _ in range(inflated >> 20):
                entry.write(block)
            entry.write(b"</model>")
    data = bytearray(buffer.getvalue())
    if declared is not None:
        local = data.find(b"PK\x03\x04")
        central = data.find(b"PK\x01\x02")
        struct.pack_into("<I", data, local + 22, declared)
        struct.pack_into("<I", data, central + 24, declared)
    return bytes(data)


def peak_memory_growth(data: bytes, fmt: str, warm_up: bytes, tmp_path: Path) -> tuple[int, str]:
    """Bytes by which a fresh process tree's peak resident memory grows when it imports ``data``, and the
    error message. The import runs in a child process, the reader's sandbox in its child; ``ru_maxrss`` of
    both is read after importing ``warm_up`` (a valid file: imports loaded, one sandbox run) and after ``data``."""
    import subprocess

    paths = [tmp_path / f"warm-up.{fmt}", tmp_path / f"upload.{fmt}"]
    paths[0].write_bytes(warm_up)
    paths[1].write_bytes(data)
    script = (
        "import resource, sys\n"
        "from service.exchange import ExchangeError, import_model\n"
        "def peak():\n"
        "    return max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,\n"
        "               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
        "import_model(open(sys.argv[1], 'rb').read(), sys.argv[3])\n"
        "data = open(sys.argv[2], 'rb').read()\n"
        "before = peak()\n"
        "try:\n"
        "    import_model(data, sys.argv[3]); message = 'imported'\n"
        "except ExchangeError as error:\n"
        "    message = f'{error.field}: {error.message}'\n"
        "print(peak() - before); print(message)\n"
    )
    done = subprocess.run([sys.executable, "-c", script, *map(str, paths), fmt], capture_output=True, text=True,
                          timeout=600, cwd=Path(__file__).parents[1], check=True)
    growth, message = done.stdout.strip().splitlines()[-2:]
    return int(growth) * 1024, message  # ru_maxrss is in KiB on Linux


@pytest.mark.parametrize("declared", [1000, None], ids=["header lies", "header honest"])
def test_3mf_zip_bomb_is_stopped_before_memory_grows(tmp_path, declared):
    """A ~400 kB 3MF inflating to 400 MB, its headers saying 1,000 bytes (or the truth, under MAX_UNZIPPED_BYTES):
    refused as an invalid file while the process tree's peak memory grows by less than 200 MB."""
    data = zip_bomb(400 * 1024**2, declared)
    assert len(data) < 1024**2
    from geometry import primitives
    from service.exchange import export_model
    from service.model import Model

    warm_up = export_model(Model.single("ball", faces=(primitives.sphere(1.0),)), "3mf").data
    growth, message = peak_memory_growth(data, "3mf", warm_up, tmp_path)
    assert message.startswith("file: "), message
    # the liar is caught by zipfile's own check (it stops at the declared size; the CRC then differs)
    assert ("inflates to more than" if declared is None else "CRC") in message, message
    assert growth < 200 * 1024**2, f"peak memory grew by {growth / 1024**2:.0f} MB"


def package(model_xml: str, extra: dict[str, bytes] | None = None) -> bytes:
    """A 3MF zip with ``model_xml`` as its model part (and ``extra`` entries)."""
    import io
    import zipfile

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("3D/3dmodel.model", model_xml)
        for name, content in (extra or {}).items():
            archive.writestr(name, content)
    return buffer.getvalue()


CORE_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
TRIANGLE = ('<vertices><vertex x="0" y="0" z="0"/><vertex x="1" y="0" z="0"/><vertex x="0" y="1" z="0"/></vertices>'
            '<triangles><triangle v1="0" v2="1" v3="2"/></triangles>')


def model_xml(resources: str, build: str = '<item objectid="1"/>') -> str:
    return (f'<model unit="millimeter" xmlns="{CORE_NS}"><resources>{resources}</resources>'
            f"<build>{build}</build></model>")


def test_3mf_places_one_object_many_times_exactly():
    """Two build items and a component place the same object three times: each copy is the object moved by its
    transform (the oracle: the translations written)."""
    xml = model_xml(f'<object id="1"><mesh>{TRIANGLE}</mesh></object>'
                    '<object id="2"><components><component objectid="1" transform="1 0 0 0 1 0 0 0 1 0 0 7"/>'
                    '</components></object>',
                    '<item objectid="1"/><item objectid="1" transform="1 0 0 0 1 0 0 0 1 5 0 0"/>'
                    '<item objectid="2"/>')
    # The 3MF is read as its tree (issue 13): the object is one part, placed by three instances.
    model = import_model(package(xml), "3mf").model
    corners = []
    for instance in model.instances():
        mesh = instance.part.mesh
        assert mesh is not None
        placed = np.asarray(mesh.vertices) @ instance.transform[:3, :3].T + instance.transform[:3, 3]
        corners.extend(placed[np.asarray(mesh.triangles)])
    assert len({id(instance.part) for instance in model.instances()}) == 1
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    expected = [base, base + [5, 0, 0], base + [0, 0, 7]]
    assert sorted(map(lambda c: c.round(12).tolist(), corners)) == sorted(e.tolist() for e in expected)


def fan_out(levels: int, width: int) -> str:
    """Objects nested ``levels`` deep, each placing the one below ``width`` times: width ** levels triangles."""
    objects = [f'<object id="1"><mesh>{TRIANGLE}</mesh></object>']
    for level in range(2, levels + 2):
        parts = "".join(f'<component objectid="{level - 1}"/>' for _ in range(width))
        objects.append(f'<object id="{level}"><components>{parts}</components></object>')
    return model_xml("".join(objects), f'<item objectid="{levels + 1}"/>')


def one_object(old: str = "", new: str = "") -> str:
    """Object 1, the triangle, with ``old`` replaced by ``new`` in its mesh."""
    return '<object id="1"><mesh>' + TRIANGLE.replace(old, new) + "</mesh></object>"


THREEMF_FORGERIES = {
    "index beyond int64": (model_xml(one_object('v3="2"', 'v3="' + "9" * 30 + '"')), "index"),
    "negative index": (model_xml(one_object('v3="2"', 'v3="-1"')), "index"),
    "fractional index": (model_xml(one_object('v3="2"', 'v3="1.5"')), "index"),
    "index past the vertices": (model_xml(one_object('v3="2"', 'v3="3"')), "refers to vertex"),
    "no vertices": (model_xml('<object id="1"><mesh><triangles><triangle v1="0" v2="1" v3="2"/></triangles>'
                              '</mesh></object>'), "refers to vertex"),
    "vertex without y": (model_xml(one_object(' y="1"', "")), "not a number"),
    "coordinate of two numbers": (model_xml(one_object('x="1"', 'x="1 2"')), "not a number"),
    "empty coordinate": (model_xml(one_object('x="1"', 'x=""')), "not a number"),
    "index of two numbers": (model_xml(one_object('v3="2"', 'v3="2 1"')), "not a number"),
    "NaN transform": (model_xml(one_object(), '<item objectid="1" transform="nan 0 0 0 1 0 0 0 1 0 0 0"/>'), "finite"),
    "short transform": (model_xml(one_object(), '<item objectid="1" transform="1 0 0"/>'), "12"),
    "duplicate ids": (model_xml(one_object() + one_object()), "two objects"),
    "item without objectid": (model_xml(one_object(), "<item/>"), "missing object"),
    "cyclic components": (model_xml('<object id="1"><components><component objectid="1"/></components></object>'),
                          "nest too deeply"),
    # 100 ** 5 = 10^10 placements from a few kB: refused when the count passes the limit, not after the work
    "component fan-out": (fan_out(5, 100), "too often"),
}


@pytest.mark.parametrize("case", THREEMF_FORGERIES.values(), ids=THREEMF_FORGERIES.keys())
def test_forged_3mf_models_are_refused(case):
    xml, word = case
    assert word in refused(package(xml), "3mf").message


@settings(max_examples=100)
@given(st.lists(st.tuples(st.floats(-1e300, 1e300),  # ".3e" of the largest float would round to inf
                          st.sampled_from(["{!r}", " {!r} ", "{:.3e}", "{:+.17g}", "\t{!r}\n"])),
                min_size=9, max_size=9))
def test_3mf_coordinates_read_as_python_parses_them(written):
    """Coordinates in any decimal form (repr, exponent, a sign, whitespace around them) read as Python's float
    reads each attribute (the oracle), in millimetres, whatever the reader's way of parsing them."""
    texts = [form.format(value) for value, form in written]
    vertices = "".join(f'<vertex x="{texts[3 * k]}" y="{texts[3 * k + 1]}" z="{texts[3 * k + 2]}"/>' for k in range(3))
    xml = model_xml(f'<object id="1"><mesh><vertices>{vertices}</vertices><triangles>'
                    '<triangle v1="0" v2="1" v3="2"/></triangles></mesh></object>')
    from service.exchange.threemf import read

    got, triangles = read(package(xml))
    # XML normalizes a tab or newline in an attribute to a space
    expected = np.array([float(t.replace("\t", " ").replace("\n", " ")) for t in texts]).reshape(3, 3)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(triangles, [[0, 1, 2]])


def test_3mf_archive_entries_and_directory_are_bounded():
    from service.exchange.limits import MAX_ZIP_DIRECTORY_BYTES, MAX_ZIP_ENTRIES

    good = model_xml(f'<object id="1"><mesh>{TRIANGLE}</mesh></object>')
    many = package(good, {f"Metadata/{k}.txt": b"" for k in range(MAX_ZIP_ENTRIES + 1)})
    assert "entries" in refused(many, "3mf").message
    # an end record claiming a central directory larger than the limit: refused before zipfile parses it
    data = bytearray(package(good))
    end = data.rfind(b"PK\x05\x06")
    struct.pack_into("<I", data, end + 12, MAX_ZIP_DIRECTORY_BYTES + 1)
    assert "directory" in refused(bytes(data), "3mf").message


# -- PLY ------------------------------------------------------------------------------------------------------------
def ply_binary(faces: bytes, face_header: str = "property list uchar int vertex_indices", vertices: int = 4) -> bytes:
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], "<f4")[:vertices]
    return (b"ply\nformat binary_little_endian 1.0\n" + f"element vertex {vertices}\n".encode()
            + b"property float x\nproperty float y\nproperty float z\n"
            + f"element face {faces.count(b'F') or 1}\n{face_header}\nend_header\n".encode()
            + points.tobytes() + faces.replace(b"F", b""))


def test_ply_polygons_read_exactly():
    """A quad, and a quad with a triangle (the face-by-face path), in binary and ASCII: fans of the written corners."""
    quad = np.array([0, 1, 2, 3], "<i4").tobytes()
    triangle = np.array([0, 1, 3], "<i4").tobytes()
    mesh = import_model(ply_binary(b"F\x04" + quad), "ply").model.parts[0].mesh
    assert mesh is not None and len(mesh.triangles) == 2
    mixed = import_model(ply_binary(b"F\x04" + quad + b"F\x03" + triangle), "ply").model.parts[0].mesh
    assert mixed is not None and len(mixed.triangles) == 3
    ascii_ply = (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                 b"element face 1\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\n"
                 b"end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 2 0.5 0.5\n")
    ascii_mesh = import_model(ascii_ply, "ply").model.parts[0].mesh
    assert ascii_mesh is not None
    corners = np.asarray(ascii_mesh.vertices)[np.asarray(ascii_mesh.triangles)]
    np.testing.assert_array_equal(corners, np.array([[[0, 0, 0], [1, 0, 0], [1, 1, 0]],
                                                     [[0, 0, 0], [1, 1, 0], [0, 1, 0]]], dtype=float))


PLY_FORGERIES = {
    # a signed count of -1 would read "everything to the end" and step the offset backwards
    "negative binary list count": ply_binary(b"F\x03" + np.array([0, 1, 2], "<i4").tobytes() + b"F\xff",
                                             "property list char int vertex_indices"),
    "float list count": ply_binary(b"F" + np.array([3], "<f4").tobytes() + np.array([0, 1, 2], "<i4").tobytes(),
                                   "property list float int vertex_indices"),
    "float indices": ply_binary(b"F\x03" + np.array([0, 1, 2], "<f4").tobytes(),
                                "property list uchar float vertex_indices"),
    "list past the end": ply_binary(b"F\xff" + np.array([0, 1, 2], "<i4").tobytes()),
    "negative ASCII list count": (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                  b"property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                                  b"end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n-2 0 1\n"),
    "ASCII list past the end": (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                b"property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                b"end_header\n0 0 0\n1 0 0\n0 1 0\n9 0 1 2\n"),
    "list without its types": (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                               b"property float z\nelement face 1\nproperty list vertex_indices\n"
                               b"end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
}


@pytest.mark.parametrize("data", PLY_FORGERIES.values(), ids=PLY_FORGERIES.keys())
def test_forged_ply_files_are_refused(data):
    refused(data, "ply")


def test_ply_polygons_are_bounded_by_the_triangle_budget():
    """One 4 MB face of a million corners (a uint count) fans into a million triangles: they are counted against
    MAX_TRIANGLES (lowered here, in a child process) as they are made, and gathered as 8-byte integers."""
    import subprocess

    corners = 1_000_000
    face = b"F" + struct.pack("<I", corners) + np.zeros(corners, "<i4").tobytes()
    data = ply_binary(face, "property list uint int vertex_indices")
    script = ("import sys; from service import budget; budget.MAX_TRIANGLES = 100_000\n"
              "from service.exchange import ExchangeError, import_model\n"
              "try:\n    import_model(sys.stdin.buffer.read(), 'ply'); print('imported')\n"
              "except ExchangeError as error:\n    print(error.message)\n")
    done = subprocess.run([sys.executable, "-c", script], input=data, capture_output=True, timeout=300,
                          cwd=Path(__file__).parents[1], check=True)
    assert b"more than 100000 triangles" in done.stdout, done.stdout


# -- OBJ ------------------------------------------------------------------------------------------------------------
def test_obj_reads_every_line_ending_and_relative_indices():
    """LF, CR LF and CR line ends, a quad and negative (relative) indices give the same two triangles."""
    text = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -4 -3 -1\n"
    expected = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 3]])
    for ending in (b"\n", b"\r\n", b"\r"):
        mesh = import_model(text.replace(b"\n", ending), "obj").model.parts[0].mesh
        assert mesh is not None
        corners = np.asarray(mesh.vertices)[np.asarray(mesh.triangles)]
        square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
        np.testing.assert_array_equal(corners, square[expected])


@pytest.mark.parametrize("ending", [b"\n", b"\r\n", b"\r"], ids=["LF", "CR LF", "CR"])
def test_obj_read_in_pieces_is_exact(monkeypatch, ending):
    """OBJ split into lines a few bytes at a time (LINES_CHUNK of 7 here) reads the same vertices, triangles and
    objects as in one piece, and a bad line is reported with its own number."""
    from service.exchange import obj

    rng = np.random.default_rng(11)
    points = rng.normal(size=(30, 3))
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in points.tolist()]
    lines += ["o first", "f 1 2 3 4", "f -1 -2 -3", "o second", *(f"f {k} {k + 1} {k + 2}" for k in range(5, 28))]
    data = ending.join(line.encode() for line in lines) + ending
    whole = obj.read_scene(data)
    monkeypatch.setattr(obj, "LINES_CHUNK", 7)
    pieces = obj.read_scene(data)
    assert whole is not None and pieces is not None
    assert [p.name for p in pieces.parts] == [p.name for p in whole.parts] == ["first", "second"]
    for a, b in zip(pieces.parts, whole.parts, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.triangles, b.triangles)
    corners = np.concatenate([p.vertices[p.triangles] for p in pieces.parts])
    expected = [[0, 1, 2], [0, 2, 3], [29, 28, 27], *([k - 1, k, k + 1] for k in range(5, 28))]
    np.testing.assert_array_equal(corners, points[np.array(expected)])
    bad = ending.join([*(line.encode() for line in lines[:30]), b"f 1 2 99"]) + ending
    assert "OBJ line 31:" in refused(bad, "obj").message


OBJ_FORGERIES = {
    "index zero": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
    "relative index before the first vertex": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n",
    "index beyond int64": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 " + b"9" * 30 + b"\n",
    "index before its vertex": b"v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n",
    "infinite coordinate": b"v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n",
    # one line of 2 MB: memory per line is bounded before it is split
    "a 2 MB face line": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf" + b" 1 2 3" * 350_000 + b"\n",
}


@pytest.mark.parametrize("data", OBJ_FORGERIES.values(), ids=OBJ_FORGERIES.keys())
def test_forged_obj_files_are_refused(data):
    refused(data, "obj")


# -- STL ------------------------------------------------------------------------------------------------------------
def test_ascii_stl_read_in_pieces_is_exact(monkeypatch):
    """ASCII STL parsed in pieces (a piece size of 100 bytes here) gives the same coordinates as written."""
    from service.exchange import stl

    rng = np.random.default_rng(7)
    corners = rng.normal(size=(40, 3, 3))
    facets = "".join("facet normal 0 0 1\n outer loop\n" + "".join(f"  vertex {x!r} {y!r} {z!r}\n" for x, y, z in c)
                     + " endloop\nendfacet\n" for c in corners.tolist())
    data = f"solid pieces\n{facets}endsolid pieces\n".encode()
    monkeypatch.setattr(stl, "ASCII_CHUNK", 100)
    mesh = import_model(data, "stl").model.parts[0].mesh
    assert mesh is not None
    np.testing.assert_array_equal(np.asarray(mesh.vertices)[np.asarray(mesh.triangles)], corners)


def test_binary_stl_count_must_match_the_bytes():
    header = b"solid but binary".ljust(80, b" ")
    facet = np.zeros(1, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]).tobytes()
    for declared in (2, 2**32 - 1, 0):
        refused(header + struct.pack("<I", declared) + facet, "stl")


# -- names: sanitized once where they enter, escaped per format on the way out --------------------------------------
HOSTILE_NAMES = {
    "NUL": "part\x00one",
    "newline": "line\nbreak\r\nand\ttab",
    "apostrophe": "it's O'Brien's",
    "quote": 'say "hi"',
    "markup": "<b>&amp; </model>",
    "backslash": "C:\\X2\\00E9\\X0\\path",
    "delimiters": "a,b;c 3Hxyz);#1=",
    "emoji": "rocket \U0001F680 ok",
    "RTL marks": "\u202eabc\u200f \u05e9\u05dc\u05d5\u05dd",
    "non-ASCII": "Stra\u00dfe caf\u00e9 \u65e5\u672c",
    "combining": "cafe\u0301",
    "10,000 characters": "x" * 10_000,
    "nothing printable": "\x00\x01\u200f",
}


@settings(max_examples=200)
@given(st.text(max_size=300))
def test_sanitized_names_are_printable_bounded_and_stable(text):
    """Oracle: unicodedata's categories. No C* character and no whitespace but single inner spaces survive; the
    length is bounded; sanitizing twice changes nothing."""
    import unicodedata

    from service.model import MAX_NAME_LENGTH, sanitize_name

    name = sanitize_name(text)
    assert 0 < len(name) <= MAX_NAME_LENGTH
    assert all(not unicodedata.category(c).startswith("C") for c in name)
    assert all(c == " " or not c.isspace() for c in name) and "  " not in name and name == name.strip()
    assert unicodedata.is_normalized("NFC", name)
    assert sanitize_name(name) == name


def test_model_names_are_sanitized_wherever_a_model_is_made():
    from service.model import MAX_NAME_LENGTH, Node, Part

    assert sphere_named("a\x00b\nc").name == "ab c"
    assert sphere_named("\x00").name == "model"
    assert len(sphere_named("y" * 10_000).name) == MAX_NAME_LENGTH
    # the document's nodes, parts, products and layers go through the same rule
    assert Node("n0", "a\x00b\nc", part="p0").name == "ab c" and Node("n0", "\x00", part="p0").name == "node"
    part = Part("p0", "y" * 10_000, faces=sphere_named("x").parts[0].faces, layers=("l\x00\u202e1", "\x00"))
    assert len(part.name) == MAX_NAME_LENGTH and part.layers == ("l1",)
    assert Node("n1", "x", children=("n2",), product="p\x00\nq").product == "p q"
    from service.exchange import export_model

    document = json.loads(export_model(sphere_named("ball"), "json").data)
    document["name"] = "evil\x00\u202e name"
    assert import_model(json.dumps(document).encode(), "json").model.name == "evil name"


def sphere_named(name: str) -> Any:
    from geometry import primitives
    from service.model import Model

    return Model.single(name, faces=(primitives.sphere(1.0),))


@pytest.mark.parametrize("name", HOSTILE_NAMES.values(), ids=HOSTILE_NAMES.keys())
def test_hostile_names_survive_every_mesh_exporter(name):
    """Each mesh export is read back by an independent reader (lxml for 3MF XML, trimesh for OBJ, STL, PLY and
    GLB) and by Knotwork's own importer; the name comes back where the format carries it."""
    import io
    import zipfile

    import trimesh
    from lxml import etree

    from service.exchange import ExportOptions, export_model

    model = sphere_named(name)
    expected = model.name
    assert "\x00" not in expected and "\n" not in expected
    exports = {fmt: export_model(model, fmt.split("-")[0], ExportOptions(ascii=fmt.endswith("ascii"))).data
               for fmt in ("3mf", "obj", "stl", "stl-ascii", "ply", "ply-ascii", "glb")}

    with zipfile.ZipFile(io.BytesIO(exports["3mf"])) as archive:
        root = etree.fromstring(archive.read("3D/3dmodel.model"))  # well-formed XML, or this raises
    ns = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
    assert root.find("m:metadata[@name='Title']", ns).text == expected
    assert root.find(".//m:object", ns).get("name") == expected

    scene = trimesh.load(io.BytesIO(exports["obj"]), file_type="obj", force="scene", split_object=True,
                         group_material=False)
    assert list(scene.geometry) == [expected]
    assert b"\x00" not in exports["obj"]

    solid = trimesh.load(io.BytesIO(exports["stl-ascii"]), file_type="stl")
    assert solid.metadata["name"] == expected.replace(" ", "_").encode("ascii", "replace").decode()
    assert exports["stl-ascii"].isascii() and exports["stl"][:80].isascii()

    for fmt in ("ply", "ply-ascii"):
        head = exports[fmt][:exports[fmt].index(b"end_header")]
        ascii_name = expected.encode("ascii", "replace")
        assert head.isascii() and head.split(b"\n")[2] == b"comment Knotwork " + ascii_name + b", millimetres"
        assert len(trimesh.load(io.BytesIO(exports[fmt]), file_type="ply").faces) > 0

    glb = trimesh.load(io.BytesIO(exports["glb"]), file_type="glb", force="scene")
    assert list(glb.geometry) == [expected]

    for fmt, data in exports.items():
        assert import_model(data, fmt.split("-")[0]).model.name == "model"  # mesh formats: the caller names it


@pytest.mark.parametrize("name", HOSTILE_NAMES.values(), ids=HOSTILE_NAMES.keys())
def test_hostile_names_survive_step_and_iges(name):
    """STEP is ASCII with the name's other characters as ISO 10303-21 \\X2\\ / \\X4\\ directives and apostrophes
    doubled; IGES carries the name's UTF-8 in a Hollerith string. OpenCascade's XCAF readers give the name back."""
    from service.exchange import export_model

    model = sphere_named(name)
    step_data = export_model(model, "step").data
    assert step_data.isascii()
    assert import_model(step_data, "step").model.name == model.name
    iges_data = export_model(model, "iges").data
    assert import_model(iges_data, "iges").model.name == model.name
    assert Model_from_json(export_model(model, "json").data) == model.name


def Model_from_json(data: bytes) -> str:  # noqa: N802 (reads as the call it wraps)
    return import_model(data, "json").model.name


def test_upload_file_names_are_sanitized_where_they_enter(tmp_path):
    """A raw multipart upload whose filename holds a NUL, an escape sequence and a right-to-left override (httpx
    would percent-encode them; a hostile client does not): the conversion's 3MF is well-formed XML naming the
    sanitized name, its OBJ holds no control character."""
    import io
    import time
    import zipfile

    from api_helpers import make_client
    from lxml import etree

    from service.exchange import export_model

    stl = export_model(sphere_named("ball"), "stl").data
    boundary = b"hostile-boundary"

    def body(target: bytes) -> bytes:
        return (b"--" + boundary + b'\r\nContent-Disposition: form-data; name="file"; filename="evil\x00\x1b[31m'
                b'\xe2\x80\xae name.stl"\r\nContent-Type: application/octet-stream\r\n\r\n' + stl + b"\r\n--"
                + boundary + b'\r\nContent-Disposition: form-data; name="target"\r\n\r\n' + target + b"\r\n--"
                + boundary + b"--\r\n")

    results = {}
    with make_client(tmp_path / "var") as client:
        for target in (b"3mf", b"obj"):
            response = client.post("/v1/conversions", content=body(target),
                                   headers={"Content-Type": f"multipart/form-data; boundary={boundary.decode()}"})
            assert response.status_code == 202, response.text
            location = response.headers["location"]
            deadline = time.monotonic() + 180
            job = client.get(location).json()
            while job["status"] not in ("succeeded", "failed") and time.monotonic() < deadline:
                time.sleep(0.1)
                job = client.get(location).json()
            assert job["status"] == "succeeded", job
            results[target] = client.get(job["result"]["download_url"]).content
    with zipfile.ZipFile(io.BytesIO(results[b"3mf"])) as archive:
        root = etree.fromstring(archive.read("3D/3dmodel.model"))
    assert root.find(".//{*}object").get("name") == "evil[31m name"
    assert b"o evil[31m name\n" in results[b"obj"]
    assert not any(byte < 32 and byte not in b"\n" for byte in results[b"obj"])


def test_names_read_from_files_and_file_names_are_sanitized(tmp_path):
    """A STEP file whose product name decodes (ISO 10303-21 \\X2\\) to a NUL and a line break, imported by
    OpenCascade, gives a sanitized model name; so does a file name with a newline given to the CLI."""
    import subprocess

    from service.exchange import export_model

    step_data = export_model(sphere_named("plain"), "step").data
    forged_step = step_data.replace(b"'plain'", b"'bad\\X2\\0000000A\\X0\\name'")
    assert forged_step != step_data
    assert import_model(forged_step, "step").model.name == "bad name"

    source = tmp_path / "evil\nname\u200f.stl"
    source.write_bytes(export_model(sphere_named("ball"), "stl").data)
    done = subprocess.run([sys.executable, "-m", "service.cli", "convert", str(source), str(tmp_path / "out.3mf")],
                          cwd=Path(__file__).parents[1], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["name"] == "evil name"
