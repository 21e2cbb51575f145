"""Hostile input: every importer refuses empty, truncated, garbage and malicious files with ExchangeError.

Each case also checks the process survives: the OpenCascade readers run in a
forked sandbox, and cases that crash OpenCascade outright (measured: a STEP
entity nested 100,000 parentheses deep, a face that is its own surface)
must come back as an error, after which a normal import still works.
"""

from __future__ import annotations

import io
import struct
import zipfile

import numpy as np
import pytest
from shared_corpus import CORPUS  # noqa: E402

from geometry import primitives
from service.exchange import ExchangeError, export_model, import_model
from service.model import Model

HEADER = (b"ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('x'),'2;1');\n"
          b"FILE_NAME('a','2024-01-01T00:00:00',('c'),('d'),'e','f','g');\n"
          b"FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;\nDATA;\n")
END = b"ENDSEC;\nEND-ISO-10303-21;\n"


@pytest.fixture(scope="module")
def good_step() -> bytes:
    return export_model(Model.single("ball", faces=(primitives.sphere(1.0),)), "step").data


@pytest.fixture(scope="module")
def good_iges() -> bytes:
    return export_model(Model.single("ball", faces=(primitives.sphere(1.0),)), "iges").data


def refused(data: bytes, fmt: str) -> ExchangeError:
    with pytest.raises(ExchangeError) as info:
        import_model(data, fmt)
    error = info.value
    assert isinstance(error, ValueError)
    assert error.field == "file"
    assert error.message and "\n" not in error.message
    return error


def still_works(good_step: bytes) -> None:
    assert import_model(good_step, "step").report["volume"] == pytest.approx(4 / 3 * np.pi, rel=1e-9)


GARBAGE = np.random.default_rng(99).integers(0, 256, 20_000, dtype=np.uint8).tobytes()


@pytest.mark.parametrize("fmt", ["step", "iges", "brep", "stl", "obj", "ply", "glb", "3mf", "json"])
def test_empty_and_blank_files(fmt):
    for data in (b"", b"   \n\t  ", b"\x00"):
        refused(data, fmt)


@pytest.mark.parametrize("fmt", ["step", "iges", "brep", "stl", "obj", "ply", "glb", "3mf", "json"])
def test_binary_garbage(fmt, good_step):
    refused(GARBAGE, fmt)
    still_works(good_step)


def test_truncated_step(good_step):
    for cut in (20, len(good_step) // 3, len(good_step) // 2, len(good_step) - 40):
        refused(good_step[:cut], "step")
    still_works(good_step)


def test_truncated_iges(good_iges, good_step):
    for cut in (100, len(good_iges) // 2, len(good_iges) - 200):
        refused(good_iges[:cut], "iges")
    still_works(good_step)


def test_step_claiming_a_million_entities(good_step):
    # Header claims (the description says a million entities, ids near 2**31) over almost no data.
    claim = HEADER.replace(b"('x')", b"('1000000 entities')") + b"#2147483646 = CARTESIAN_POINT('',(0.,0.,0.));\n" \
        + b"#1 = VERTEX_POINT('',#2147483646);\n#999999999999 = DIRECTION('',(0.,0.,1.));\n" + END
    error = refused(claim, "step")
    # OpenCascade 7.9.3 dereferences the dangling reference and crashes: the sandbox turns that into an error
    assert any(word in error.message for word in ("no shape", "not a readable", "crashed"))
    # and a million real entities of nothing useful, all in a few seconds
    body = b"".join(b"#%d=CARTESIAN_POINT('',(0.,0.,0.));\n" % i for i in range(1, 1_000_001))
    refused(HEADER + body + END, "step")
    still_works(good_step)


def test_step_that_crashes_opencascade_is_contained(good_step):
    deep = HEADER + b"#1 = CARTESIAN_POINT(''," + b"(" * 100_000 + b"0." + b")" * 100_000 + b");\n" + END
    error = refused(deep, "step")
    assert "crashed" in error.message or "not a readable" in error.message
    cyclic = HEADER + b"""#1 = EDGE_LOOP('',(#2));
#2 = ORIENTED_EDGE('',*,*,#2,.T.);
#3 = FACE_BOUND('',#1,.T.);
#4 = ADVANCED_FACE('',(#3),#4,.T.);
#5 = CLOSED_SHELL('',(#4));
#6 = MANIFOLD_SOLID_BREP('',#5);
#7 = ADVANCED_BREP_SHAPE_REPRESENTATION('',(#6),#8);
#8 = GEOMETRIC_REPRESENTATION_CONTEXT(3);
""" + END
    refused(cyclic, "step")
    still_works(good_step)


def test_wrong_extension(good_step, good_iges):
    stl = export_model(Model.single("ball", faces=(primitives.sphere(1.0),)), "stl").data
    refused(stl, "step")
    refused(good_step, "stl")
    refused(good_step, "iges")
    refused(good_iges, "step")
    refused(good_step, "glb")
    refused(good_step, "3mf")
    refused(good_step, "brep")


def test_corrupt_brep(good_step):
    text = (CORPUS / "cax-if-brep_as1_pe_203.brep").read_bytes() if CORPUS.is_dir() else None
    refused(b"CASCADE Topology V1, (c) Matra-Datavision\nLocations 99999999999\n", "brep")
    if text is not None:
        # OpenCascade's reader does not stop on these (it reads past the end for good): the structure check must
        for cut in (len(text) // 5, len(text) // 2, len(text) - 200):
            refused(text[:cut], "brep")
        refused(text.replace(b"Curves", b"Curvez", 1), "brep")
        refused(text.replace(b"TShapes 412", b"TShapes 4120"), "brep")
    still_works(good_step)


def test_stl_declaring_more_triangles_than_it_holds():
    header = b"x" * 80
    refused(header + struct.pack("<I", 2**32 - 1) + b"\x00" * 100, "stl")
    refused(header + struct.pack("<I", 10) + b"\x00" * 50 * 9, "stl")
    refused(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n", "stl")
    refused(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
            b"endsolid x\n", "stl")


def test_ply_with_hostile_header():
    refused(b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
            b"property float y\nproperty float z\nend_header\n" + b"\x00" * 12, "ply")
    refused(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
            + np.zeros(9, "<f4").tobytes() + b"\x03" + np.array([0, 1, 7], "<i4").tobytes(), "ply")
    refused(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1 2", "ply")


def test_obj_with_bad_indices():
    refused(b"v 0 0 0\nv 1 0 0\nf 1 2 3\n", "obj")
    refused(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "obj")
    refused(b"v 0 0\n", "obj")


def test_glb_lies_about_its_buffers():
    good = export_model(Model.single("ball", faces=(primitives.sphere(1.0),)), "glb").data
    refused(good[: len(good) // 2], "glb")
    length, = struct.unpack_from("<I", good, 12)
    bad_json = good[:20] + b"{" + b" " * (length - 1) + good[20 + length:]
    refused(bad_json, "glb")
    # an accessor pointing far beyond the binary chunk
    text = good[20:20 + length].decode().replace('"count":', '"count":99999999', 1).encode()
    text = text + b" " * ((4 - len(text) % 4) % 4)
    forged = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + len(good) - 20 - length) \
        + struct.pack("<II", len(text), 0x4E4F534A) + text + good[20 + length:]
    refused(forged, "glb")


def test_3mf_zip_bomb_and_xml_entities(monkeypatch):
    from service.exchange import threemf

    monkeypatch.setattr(threemf, "MAX_UNZIPPED_BYTES", 1_000_000)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("3D/3dmodel.model", b"<model>" + b" " * 5_000_000 + b"</model>")
    error = refused(buffer.getvalue(), "3mf")
    assert "inflates" in error.message
    laughs = (b'<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">'
              b'<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;">]><model xmlns="http://schemas.microsoft.com/3dmanufacturing/'
              b'core/2015/02"><resources><object id="1"><mesh><vertices><vertex x="&lol3;" y="0" z="0"/></vertices>'
              b"<triangles/></mesh></object></resources><build><item objectid=\"1\"/></build></model>")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("3D/3dmodel.model", laughs)
    refused(buffer.getvalue(), "3mf")


def test_json_hostile():
    refused(b"[" * 100_000 + b"]" * 100_000, "json")
    with pytest.raises(ExchangeError) as info:
        import_model(b'{"type": "model", "name": "x", "faces": [{"type": "bspline_surface", "degree_u": 99}]}', "json")
    assert info.value.field.startswith("file.faces[0]")
    with pytest.raises(ExchangeError) as info:
        import_model(b'{"type": "bspline_curve", "degree": 1, "knots": [0, 0, 1, 1], '
                     b'"control_points": [[0, 0], [1e999, 0]]}', "json")
    assert info.value.field == "file.curve.control_points[1][0]"


def test_oversized_input_is_refused_before_parsing(monkeypatch):
    from service.exchange import limits

    monkeypatch.setattr(limits, "MAX_IMPORT_BYTES", 1000)
    error = refused(b"ISO-10303-21;" + b" " * 2000, "step")
    assert "larger" in error.message


# -- the sandbox itself --------------------------------------------------------------------------
def _segfault() -> None:
    import ctypes

    ctypes.string_at(0)


def _sleep() -> None:
    import time

    time.sleep(60)


def _allocate() -> bytes:
    return bytes(64 * 1024**3)


def _refuse() -> None:
    raise ExchangeError("refused in the child", "schema")


def test_sandbox_contains_crashes_hangs_and_memory():
    from service.occ.sandbox import SandboxError, isolated

    assert isolated(sum, [1, 2, 3]) == 6
    with pytest.raises(SandboxError, match="SIGSEGV"):
        isolated(_segfault)
    with pytest.raises(SandboxError, match="did not finish within 1 s"):
        isolated(_sleep, time_limit=1.0)
    with pytest.raises(SandboxError, match="memory"):
        isolated(_allocate, memory_headroom=1024**3)
    with pytest.raises(ExchangeError) as info:
        isolated(_refuse)
    assert info.value.field == "schema" and info.value.message == "refused in the child"


def test_sandbox_after_parallel_kernels_in_the_parent(good_step):
    """numba's OpenMP layer kills a forked child that runs parallel regions after the parent did (SIGTERM)."""
    from service.exchange import mesh_model

    surface = primitives.torus(5.0, 1.5)
    t = np.linspace(0.0, 1.0, 60_000)
    surface.evaluate(t, t[::-1])  # large enough for the parallel kernel in this (parent) process
    model = import_model(good_step, "step").model
    mesh, _ = mesh_model(model)
    assert mesh.mesher == "knotwork" and mesh.triangles.shape[0] > 100
