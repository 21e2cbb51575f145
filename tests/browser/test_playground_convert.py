"""The playground's Convert tab (issue 13): a real CAD file uploaded, converted, shown and downloaded.

Driven as a user does (the file input, a dropped file, taps on a phone) against a real server. The oracles are
the API's own answers (the job's stages and reports, the model's report, the document's nodes), independent
readers of the downloaded bytes (trimesh, pygltflib, zipfile, the formats' own headers) and pixels read back
from the WebGL canvas: the selection colour (viewer.js HIGHLIGHT, magenta, used by no file here) is counted.

The tests of the assembly tree (``TestDocumentTree``) read it from ``GET /v1/models/{id}`` (the document's
``nodes``); the view finds each node's meshes through the GLB's own node graph (``as1_scene`` checks that the
GLB export carries one glTF node per document node).
"""

from __future__ import annotations

import base64
import io
import json
import re
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from playground_server import Server
from shared_corpus import CORPUS
from test_playground import SLOW_MS, count, ready, screenshot
from test_playground_friction import PHONE, TOUCH, Requests

pytestmark = pytest.mark.slow

AS1 = CORPUS / "cax-if_as1-oc-214.stp"
CUBE = CORPUS / "cube-10x10mm_Cube_10x10.stp"
needs_corpus = pytest.mark.skipif(not AS1.is_file() or not CUBE.is_file(),
                                  reason=f"the shared corpus of CAD files is not at {CORPUS} (set KNOTWORK_CORPUS)")
#: The names OpenCascade's XCAF reads from as1 (shared/NOTES.md: RWGltf_CafWriter writes 28 named nodes).
AS1_NODES = 28
AS1_NAMES = {"rod-assembly_1", "l-bracket-assembly_1", "nut-bolt-assembly_1", "nut_1", "bolt_1"}
#: How far a mesh file's box may lie from the exact B-rep's box (mm): the mesh tolerance (0.01) and the rounding
#: of the formats, with room.
BOX_MM = 0.05
#: What the 3D view counts as "the selection colour" (viewer.js HIGHLIGHT = #d81b9c, shaded): red and blue both
#: well above green. as1's colours (orange, yellow-green), the default blue and grey ghosts all fail it.
JS_PIXELS = """() => {
    const canvas = document.querySelector("[data-testid='convert-canvas']");
    const copy = document.createElement('canvas');
    copy.width = canvas.width; copy.height = canvas.height;
    const context = copy.getContext('2d');
    context.drawImage(canvas, 0, 0);
    const data = context.getImageData(0, 0, copy.width, copy.height).data;
    const [w, h] = [copy.width, copy.height];
    const lit = new Uint8Array(w * h);
    let model = 0, highlight = 0;
    for (let p = 0; p < w * h; p++) {
        const [r, g, b] = [data[4 * p], data[4 * p + 1], data[4 * p + 2]];
        if (Math.abs(r - 0xee) + Math.abs(g - 0xf1) + Math.abs(b - 0xf5) > 30) model++;
        if (r - g > 60 && b - g > 60) { highlight++; lit[p] = 1; }
    }
    // A highlighted pixel well inside the highlight (its neighbours 4 px away on every side are highlighted too):
    // the middle one of them in scan order, as fractions of the canvas.
    const inside = [];
    for (let y = 4; y < h - 4; y++) for (let x = 4; x < w - 4; x++) {
        const p = y * w + x;
        if (lit[p] && lit[p - 4] && lit[p + 4] && lit[p - 4 * w] && lit[p + 4 * w]) inside.push(p);
    }
    const middle = inside.length ? inside[Math.floor(inside.length / 2)] : null;
    return {model: model / (w * h), highlight: highlight / (w * h),
            inside: middle === null ? null : [(middle % w + 0.5) / w, (Math.floor(middle / w) + 0.5) / h]};
}"""


def pixels(page: Any) -> dict[str, Any]:
    """Shares of the canvas's pixels that show the model and the selection colour, and a point inside the latter."""
    return dict(page.evaluate(JS_PIXELS))


def state(page: Any) -> str:
    return str(page.get_by_test_id("panel-convert").get_attribute("data-state"))


def wait_state(page: Any, *states: str, timeout: float = SLOW_MS) -> str:
    page.wait_for_function("(states) => states.includes(document.getElementById('panel-convert').dataset.state)",
                           arg=list(states), timeout=timeout)
    return state(page)


def open_convert(page: Any) -> None:
    ready(page, "/#convert")
    assert page.get_by_test_id("panel-convert").is_visible()


def choose(page: Any, path: Path) -> None:
    page.get_by_test_id("convert-file").set_input_files(str(path))


def fresh_copy(source: Path, tmp_path: Path, tag: str) -> Path:
    """``source`` with a tag appended after its last line: new bytes (the server imports them again instead of
    answering from its cache of uploads, so the job runs), the same CAD content and file name."""
    target = tmp_path / tag / source.name
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(source.read_bytes() + f"\n/* {tag} {time.time_ns()} */\n".encode())
    return target


def log_phase_texts(page: Any) -> None:
    """Record every text the Convert phase shows (window.__convertTexts), from now on."""
    page.evaluate("""() => {
        window.__convertTexts = [];
        const target = document.querySelector("[data-testid='convert-phase-convert-text']");
        new MutationObserver(() => window.__convertTexts.push(target.textContent))
            .observe(target, {childList: true, characterData: true, subtree: true});
    }""")


def job_answers(responses: list[Any]) -> list[dict[str, Any]]:
    """The JSON of the job answers the page received (POST /v1/conversions and GET /v1/jobs/{id}), in order."""
    answers = []
    for response in responses:
        if response.request.method == "POST" and response.url.endswith("/v1/conversions"):
            answers.append(response.json()["job"])
        elif re.search(r"/v1/jobs/[0-9a-f-]{36}$", response.url):
            answers.append(response.json())
    return answers


def number(text: str) -> float:
    return float(text.split()[0])


def tree_names(page: Any) -> list[str]:
    return list(page.evaluate(
        "() => [...document.querySelectorAll(\"[data-testid='convert-tree'] [role=treeitem]\")]"
        ".map((li) => li.querySelector(':scope > .tree-row .tree-name').textContent)"
    ))


def click_node(page: Any, node_id: str) -> None:
    page.locator(f"[data-testid='convert-node-{node_id}'] > .tree-row").click()
    page.wait_for_function("(id) => document.querySelector(\"[data-testid='convert-canvas']\").dataset.selected === id",
                           arg=node_id)


def check_download(page: Any, fmt: str, tmp_path: Path) -> tuple[str, bytes]:
    button = page.get_by_test_id(f"convert-download-{fmt}")
    assert button.is_enabled(), fmt
    with page.expect_download(timeout=SLOW_MS) as download:
        button.click()
    name = download.value.suggested_filename
    path = tmp_path / "downloads" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    download.value.save_as(path)
    page.wait_for_function("() => document.querySelector(\"[data-testid='convert-download-status']\")"
                           ".textContent.startsWith('Saved')", timeout=SLOW_MS)
    return name, path.read_bytes()


def mesh_box(data: bytes, file_type: str) -> np.ndarray:
    import trimesh

    loaded = trimesh.load_scene(io.BytesIO(data), file_type=file_type)
    assert len(loaded.geometry) > 0, f"the {file_type} file has no mesh"
    return np.asarray(loaded.bounds)


def assert_format(fmt: str, name: str, data: bytes, box: np.ndarray) -> None:
    """``data`` is a ``fmt`` file (read by an independent reader where there is one); a mesh's box is ``box``."""
    endings = {"step": (".step", ".stp"), "iges": (".iges", ".igs"), "wrl": (".wrl", ".vrml")}.get(fmt, (f".{fmt}",))
    assert name.lower().endswith(endings + (".zip",)), (fmt, name)
    if fmt == "step":
        assert data.startswith(b"ISO-10303-21;") and b"END-ISO-10303-21;" in data[-200:]
    elif fmt == "iges":
        lines = data.splitlines()
        assert len(lines[0]) == 80 and lines[0][72:73] in (b"S", b"F"), lines[0]
        assert lines[-1][72:73] == b"T", lines[-1]
    elif fmt == "brep":
        assert b"CASCADE Topology V" in data[:200]
    elif fmt in ("stl", "ply"):
        assert data.startswith(b"ply") if fmt == "ply" else len(data) > 84
        np.testing.assert_allclose(mesh_box(data, fmt), box, atol=BOX_MM)
    elif fmt == "obj":
        if data.startswith(b"PK"):  # the OBJ with its .mtl, bundled
            names = zipfile.ZipFile(io.BytesIO(data)).namelist()
            assert any(n.endswith(".obj") for n in names), names
        else:
            np.testing.assert_allclose(mesh_box(data, "obj"), box, atol=BOX_MM)
    elif fmt == "glb":
        import pygltflib

        assert data[:4] == b"glTF"
        gltf = pygltflib.GLTF2.load_from_bytes(data)
        assert gltf.meshes and gltf.accessors and gltf.nodes
    elif fmt == "3mf":
        assert "3D/3dmodel.model" in zipfile.ZipFile(io.BytesIO(data)).namelist()
    elif fmt == "amf":
        if data.startswith(b"PK"):  # AMF may be zipped
            archive = zipfile.ZipFile(io.BytesIO(data))
            data = archive.read(archive.namelist()[0])
        assert b"<amf" in data[:400]
    elif fmt == "wrl":
        assert data.startswith(b"#VRML V2.0")
    elif fmt == "json":
        assert json.loads(data)["type"] in ("model", "document")
    else:
        pytest.fail(f"no check for {fmt}")


EXPORTS = ["step", "iges", "brep", "stl", "obj", "ply", "glb", "3mf", "amf", "wrl", "json"]


def api_model(server: Server, model_id: str) -> dict[str, Any]:
    response = httpx.get(f"{server.url}/v1/models/{model_id}", timeout=60)
    assert response.status_code == 200
    return dict(response.json())


# -- today's API: the whole path ---------------------------------------------------------------------------
@needs_corpus
def test_as1_progress_view_report_and_every_download(page: Any, server: Server, tmp_path: Path) -> None:
    responses: list[Any] = []
    page.on("response", lambda r: responses.append(r) if "/v1/" in r.url else None)
    open_convert(page)
    assert page.get_by_test_id("convert-downloads").locator("button:enabled").count() == 0
    log_phase_texts(page)
    upload = fresh_copy(AS1, tmp_path, "progress")
    choose(page, upload)
    assert wait_state(page, "ready", "failed") == "ready", page.get_by_test_id("convert-drop-error").text_content()

    # Progress: every job answer the page got was shown, phase by phase, with its stage and fraction.
    answers = job_answers(responses)
    assert answers[0]["status"] == "queued" and answers[-1]["status"] == "succeeded"
    texts = page.evaluate("() => window.__convertTexts")
    assert any(t.startswith("queued: waiting for a worker · 0 %") for t in texts), texts
    for answer in answers:
        if answer["status"] == "running":
            progress = answer["progress"]
            shown = f"{progress['phase']}: {answer['stage']} · {round(progress['fraction'] * 100)} %"
            assert any(t.startswith(shown) for t in texts), (shown, texts)
    for phase in ("upload", "convert", "view"):
        assert page.get_by_test_id(f"convert-phase-{phase}").get_attribute("data-state") == "done", phase
    size_kb = int(upload.stat().st_size / 1024 + 0.5)
    assert page.get_by_test_id("convert-phase-upload-text").text_content() == f"{size_kb} kB sent"

    # The view: a non-blank render of the job's GLB, nothing highlighted, the triangles of the job's report.
    job = answers[-1]
    assert page.get_by_test_id("convert-overlay").is_hidden()
    seen = pixels(page)
    assert seen["model"] > 0.05, f"the WebGL canvas is (nearly) empty: {seen}"
    assert seen["highlight"] < 1e-4, "something is highlighted before anything was selected"
    triangles = job["result"]["report"]["export"]["triangles"]
    assert int(page.get_by_test_id("convert-canvas").get_attribute("data-triangles")) == triangles
    screenshot(page, tmp_path, "convert-as1")

    # The tree: today the GLB's own node graph (names as an independent glTF reader sees them), or the API's.
    model = api_model(server, job["result"]["model_id"])
    tree = page.get_by_test_id("convert-tree")
    if tree.get_attribute("data-source") == "glb":
        import pygltflib

        glb = httpx.get(f"{server.url}{job['result']['download_url']}", timeout=60).content
        gltf = pygltflib.GLTF2.load_from_bytes(glb)
        assert sorted(tree_names(page)) == sorted(n.name for n in gltf.nodes)
    else:
        assert sorted(tree_names(page)) == sorted(n["name"] for n in model["nodes"])

    # The report of the whole file is the model's.
    report = model["report"]
    assert page.get_by_test_id("convert-report-title").text_content().endswith("(the whole file)")
    assert number(page.get_by_test_id("convert-report-volume").text_content()) == pytest.approx(report["volume"],
                                                                                               rel=1e-5)
    assert number(page.get_by_test_id("convert-report-area").text_content()) == pytest.approx(report["area"], rel=1e-5)
    assert f"{report['solids']} solids" in page.get_by_test_id("convert-report-counts").text_content()

    # Selecting the top node highlights every mesh; Escape shows the file's colours again.
    root = page.locator("[data-testid='convert-tree'] > [role=treeitem]").get_attribute("data-node-id")
    click_node(page, root)
    selected = pixels(page)
    assert selected["highlight"] > 0.9 * seen["model"], (selected, seen)
    assert "highlighted" in page.get_by_test_id("convert-report-highlighted").text_content()
    page.keyboard.press("Escape")
    page.wait_for_function("() => !('selected' in document.querySelector(\"[data-testid='convert-canvas']\").dataset)")
    assert pixels(page)["highlight"] < 1e-4
    # The keyboard selects too: the focused row and Enter.
    assert page.evaluate("() => document.activeElement.dataset.nodeId") == root
    page.keyboard.press("Enter")
    assert page.get_by_test_id("convert-canvas").get_attribute("data-selected") == root
    page.keyboard.press("Escape")

    # A click on the model in the view selects the node showing it; a click on the background selects nothing.
    canvas = page.get_by_test_id("convert-canvas")
    box = canvas.bounding_box()
    page.mouse.click(box["x"] + selected["inside"][0] * box["width"], box["y"] + selected["inside"][1] * box["height"])
    page.wait_for_function("() => 'selected' in document.querySelector(\"[data-testid='convert-canvas']\").dataset")
    assert pixels(page)["highlight"] > 0
    page.mouse.click(box["x"] + 3, box["y"] + 3)
    page.wait_for_function("() => !('selected' in document.querySelector(\"[data-testid='convert-canvas']\").dataset)")

    # Every format downloads (through fetch), as a file of that format.
    box_mm = np.array([report["bbox"]["min"], report["bbox"]["max"]])
    for fmt in EXPORTS:
        name, data = check_download(page, fmt, tmp_path)
        assert_format(fmt, name, data, box_mm)
    assert page.get_by_test_id("convert-download-error").is_hidden()


@needs_corpus
def test_a_bad_file_is_refused_at_the_drop_zone(page: Any, tmp_path: Path) -> None:
    requests = Requests(page)
    responses: list[Any] = []
    page.on("response", lambda r: responses.append(r) if "/v1/" in r.url else None)
    open_convert(page)
    error = page.get_by_test_id("convert-drop-error")
    # A name no importer takes, and an empty file: refused in the page, nothing sent.
    notes = tmp_path / "notes.txt"
    notes.write_text("not CAD")
    choose(page, notes)
    assert wait_state(page, "failed") == "failed"
    assert "notes.txt" in error.text_content() and "STEP (.step, .stp)" in error.text_content()
    empty = tmp_path / "empty.step"
    empty.write_bytes(b"")
    choose(page, empty)
    error.wait_for(state="visible")
    page.wait_for_function("() => document.querySelector(\"[data-testid='convert-drop-error']\")"
                           ".textContent.includes('empty')")
    assert "conversions" not in requests.paths()

    # A STEP file that is not one: the job fails, and its reason is said at the drop zone.
    broken = tmp_path / "broken.step"
    broken.write_bytes(b"ISO-10303-21;\nHEADER;\nthis is not a STEP file\n")
    choose(page, broken)
    assert wait_state(page, "ready", "failed") == "failed"
    failed = job_answers(responses)[-1]
    assert failed["status"] == "failed"
    assert error.text_content() == f"This file cannot be read: {failed['error']['message'].rstrip('.')}."
    assert error.get_attribute("data-field") == "file"
    assert page.get_by_test_id("convert-phase-convert").get_attribute("data-state") == "failed"
    assert page.get_by_test_id("convert-viewer").get_attribute("data-state") == "empty"
    assert count(page, "convert-node") == 0
    assert page.get_by_test_id("convert-downloads").locator("button:enabled").count() == 0

    # A good file afterwards converts, and the old message is gone.
    choose(page, CUBE)
    assert wait_state(page, "ready", "failed") == "ready"
    assert error.is_hidden()
    assert count(page, "convert-node") == 1


@needs_corpus
def test_a_dropped_file_converts_and_two_are_refused(page: Any) -> None:
    open_convert(page)
    payload = base64.b64encode(CUBE.read_bytes()).decode()
    files = page.evaluate_handle("""([payload, name, copies]) => {
        const bytes = Uint8Array.from(atob(payload), (c) => c.charCodeAt(0));
        const transfer = new DataTransfer();
        for (let i = 0; i < copies; i++) transfer.items.add(new File([bytes], name));
        return transfer;
    }""", [payload, CUBE.name, 2])
    page.get_by_test_id("convert-drop").dispatch_event("drop", {"dataTransfer": files})
    error = page.get_by_test_id("convert-drop-error")
    error.wait_for(state="visible")
    assert "one file at a time" in error.text_content()
    one = page.evaluate_handle("""([payload, name]) => {
        const transfer = new DataTransfer();
        transfer.items.add(new File([Uint8Array.from(atob(payload), (c) => c.charCodeAt(0))], name));
        return transfer;
    }""", [payload, CUBE.name])
    # Dropped beside the drop zone (on the view): the panel takes it too.
    page.get_by_test_id("convert-viewer").dispatch_event("drop", {"dataTransfer": one})
    assert wait_state(page, "ready", "failed") == "ready"
    assert error.is_hidden()
    assert page.get_by_test_id("convert-file-info").text_content().startswith(CUBE.name)
    assert pixels(page)["model"] > 0.05


@needs_corpus
def test_cancel_stops_the_work_and_clear_empties_the_tab(page: Any, page_errors: Any, server: Server,
                                                          tmp_path: Path) -> None:
    page_errors.allow_aborted()
    requests = Requests(page)
    open_convert(page)
    choose(page, fresh_copy(AS1, tmp_path, "cancel"))
    wait_state(page, "working", "ready")
    if state(page) == "ready":
        pytest.fail("the conversion ended before Cancel could be pressed")
    page.get_by_test_id("convert-cancel").click()
    assert state(page) == "cancelled"
    cancelled = page.locator("[data-testid='convert-phases'] > li[data-state=cancelled]")
    assert cancelled.count() == 1 and cancelled.text_content().endswith("· cancelled")
    info = page.get_by_test_id("convert-file-info").text_content()
    assert info.startswith("Cancelled"), info
    assert page.get_by_test_id("convert-cancel").is_hidden() and page.get_by_test_id("convert-clear").is_visible()
    # Whatever the server still does for the job, the page does not come back to it.
    deadline = time.monotonic() + SLOW_MS / 1000
    def pending() -> bool:
        jobs = httpx.get(f"{server.url}/v1/jobs", timeout=30).json()["jobs"]
        return any(j["status"] in ("queued", "running") for j in jobs)

    while pending():
        assert time.monotonic() < deadline, "the server's job never ended"
        time.sleep(0.25)
    seen = len(requests.paths())
    page.wait_for_timeout(1500)  # a poll scheduled before Cancel would have been sent by now
    assert len(requests.paths()) == seen and not any(p.endswith("/result") for p in requests.paths())
    assert state(page) == "cancelled" and page.get_by_test_id("convert-viewer").get_attribute("data-state") == "empty"
    assert count(page, "convert-node") == 0
    page.get_by_test_id("convert-clear").click()
    assert state(page) == "idle" and page.get_by_test_id("convert-phases").is_hidden()
    assert page.get_by_test_id("convert-file-info").text_content() == ""


@needs_corpus
@pytest.mark.parametrize("viewport", [PHONE])
@pytest.mark.parametrize("context_options", [TOUCH])
def test_convert_on_a_phone(page: Any, tmp_path: Path) -> None:
    open_convert(page)
    assert page.evaluate("() => document.body.dataset.input") == "touch"
    assert page.get_by_text("Tap to choose a file").is_visible()
    # The five tabs fit on the screen (they wrap), and the page does not scroll sideways.
    for tab in ("nurbs", "interpolation", "approximation", "revolve", "convert"):
        box = page.get_by_test_id(f"tab-{tab}").bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= PHONE["width"], tab
    with page.expect_file_chooser() as chooser:
        page.get_by_test_id("convert-drop").tap()
    chooser.value.set_files(str(CUBE))
    assert wait_state(page, "ready", "failed") == "ready"
    assert page.evaluate("() => document.documentElement.scrollWidth") <= PHONE["width"]
    view = page.get_by_test_id("convert-canvas").bounding_box()
    assert view["width"] >= 300 and view["x"] >= 0 and view["x"] + view["width"] <= PHONE["width"]
    before = pixels(page)
    assert before["model"] > 0.05
    node = page.locator("[data-testid='convert-tree'] [role=treeitem]").first
    node.locator(":scope > .tree-row").tap()
    assert node.get_attribute("aria-selected") == "true"
    assert pixels(page)["highlight"] > 0.9 * before["model"]
    for fmt in EXPORTS:
        button = page.get_by_test_id(f"convert-download-{fmt}").bounding_box()
        assert button["x"] >= 0 and button["x"] + button["width"] <= PHONE["width"], fmt
    screenshot(page, tmp_path, "convert-phone")


def test_the_page_reads_the_document_form(page: Any) -> None:
    """document.js against a document in issue 13's wire form and a GLB node graph that wraps and reorders it:
    the tree, the node that shows each glTF node, colours and placements in words (hand-made oracles)."""
    ready(page, "/#convert")
    result = page.evaluate("""async () => {
        const d = await import('/playground/js/document.js');
        const rotZ90 = [0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1];
        const model = {name: 'as', root: 'n0', report: {volume: 3},
            nodes: [
                {id: 'n0', name: 'as', children: ['n1', 'n2']},
                {id: 'n1', name: 'sub', children: ['n3', 'n4'], color: '#ff8000', transform: rotZ90},
                {id: 'n2', name: 'nut_1', part: 'p0', color: null},
                {id: 'n3', name: 'nut_1', part: 'p0'},
                {id: 'n4', name: 'bolt_1', part: 'p1', layer: 'L1'},
                {id: 'n9', name: 'loose', children: ['n0']},
            ],
            parts: [{id: 'p0', name: 'nut', color: [0, 0, 1], report: {volume: 1}},
                    {id: 'p1', name: 'bolt', report: {volume: 2}}]};
        const doc = d.documentFromApi(model);
        // glTF: a Y-up wrapper (0) over the root (1); the root's children in the other order.
        const gltf = {scene: 0, scenes: [{nodes: [0]}], nodes: [
            {name: 'Y-up', children: [1]}, {name: 'as', children: [2, 3]},
            {name: 'nut_1', mesh: 0}, {name: 'sub', children: [4, 5]},
            {name: 'bolt_1', mesh: 1}, {name: 'nut_1', mesh: 0}], meshes: [{}, {}]};
        const align = d.alignToGltf(doc, gltf);
        // A writer that leaves the root out: the scene's top nodes are the root's children.
        const wrapped = d.documentFromApi({root: 'r', nodes: [{id: 'r', name: 'file', children: ['a']},
                                                             {id: 'a', name: 'as', part: 'p'}]});
        const unwrapped = d.alignToGltf(wrapped, {scenes: [{nodes: [0]}], nodes: [{name: 'as', mesh: 0}]});
        const renamed = d.alignToGltf(wrapped, {scenes: [{nodes: [0]}], nodes: [{name: 'x', children: [1]},
                                                                                 {name: 'y', mesh: 0}]});
        const fromGlb = d.documentFromGltf({scene: 0, scenes: [{nodes: [0, 1]}],
            nodes: [{name: 'a', mesh: 0}, {name: 'b', children: [2]}, {mesh: 0}], meshes: [{name: 'm'}]},
            {name: 'file'});
        return {
            ids: [...doc.nodes.keys()], align: Object.fromEntries(align),
            unwrapped: Object.fromEntries(unwrapped), renamed: Object.fromEntries(renamed),
            path: doc.path('n4').map((n) => n.name), below: doc.instancesBelow('n0'),
            uses: Object.fromEntries(doc.uses),
            colors: ['n1', 'n2', 'n3', 'n4'].map((id) => {
                const c = d.effectiveColor(doc, id);
                return c && d.hexColor(c);
            }),
            layer: doc.nodes.get('n4').layer,
            placement: d.describePlacement(rotZ90),
            half: d.describePlacement([-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]),
            scaled: d.describePlacement([2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1]),
            identity: d.describePlacement([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]),
            glb: {root: fromGlb.rootId, names: [...fromGlb.nodes.values()].map((n) => n.name),
                  children: fromGlb.nodes.get('scene').children, report: fromGlb.report},
            none: d.documentFromApi({name: 'flat', report: {}}),
        };
    }""")
    assert result["ids"] == ["n0", "n1", "n3", "n4", "n2"]  # the unreachable n9 is not part of the tree
    assert result["align"] == {"n0": 1, "n1": 3, "n3": 5, "n4": 4, "n2": 2}
    assert result["unwrapped"] == {"r": -1, "a": 0}
    assert result["renamed"] == {"r": 0, "a": 1}  # no names in common: by position
    assert result["path"] == ["as", "sub", "bolt_1"]
    assert result["below"] == 3 and result["uses"] == {"p0": 2, "p1": 1}
    assert result["colors"] == ["#ff8000", "#0000ff", "#0000ff", None]
    assert result["layer"] == "L1"
    assert result["placement"] == "moved (1, 2, 3) mm, rotated 90° about (0, 0, 1)"
    assert result["half"] == "rotated 180° about (0, 0, 1)"
    assert result["scaled"] == "scaled 2"
    assert result["identity"] == "at its parent's origin, not rotated"
    assert result["glb"] == {"root": "scene", "names": ["file", "a", "b", "node 2"], "children": ["g0", "g1"],
                             "report": None}
    assert result["none"] is None


# -- the API's document (issue 13): skipped until GET /v1/models/{id} gives the tree --------------------------
def convert_with_api(server: Server, path: Path) -> dict[str, Any]:
    with path.open("rb") as handle:
        response = httpx.post(f"{server.url}/v1/conversions", files={"file": (path.name, handle)},
                              data={"target": "glb"}, timeout=60)
    assert response.status_code == 202, response.text
    job = response.json()["job"]
    deadline = time.monotonic() + SLOW_MS / 1000
    while job["status"] in ("queued", "running"):
        assert time.monotonic() < deadline, "the conversion did not end"
        time.sleep(0.25)
        job = httpx.get(f"{server.url}{job['links']['self']}", timeout=30).json()
    assert job["status"] == "succeeded", job["error"]
    return dict(job)


@pytest.fixture(scope="module")
def as1_document(server: Server) -> Iterator[dict[str, Any]]:
    if not AS1.is_file():
        pytest.skip(f"the shared corpus of CAD files is not at {CORPUS} (set KNOTWORK_CORPUS)")
    job = convert_with_api(server, AS1)
    model = api_model(server, job["result"]["model_id"])
    assert model.get("nodes"), "GET /v1/models/{id} gives the document's nodes"
    yield model


@pytest.fixture(scope="module")
def as1_scene(server: Server, as1_document: dict[str, Any]) -> None:
    """The GLB carries the document's node tree (one glTF node per document node), which the view needs.

    The page draws the GLB and finds each node's meshes through the GLB's own node graph
    (``document.js``: ``alignToGltf``): a GLB of one flat mesh would leave no node meshes of its own.
    """
    import pygltflib

    response = httpx.get(f"{server.url}/v1/models/{as1_document['id']}/export/glb", timeout=SLOW_MS / 1000)
    assert response.status_code == 200, response.text
    gltf = pygltflib.GLTF2().load_from_bytes(response.content)
    assert len(gltf.nodes) >= len(as1_document["nodes"]), (
        f"the GLB export has {len(gltf.nodes)} node(s) for the document's {len(as1_document['nodes'])}")


class TestDocumentTree:
    """The as1 assembly's tree from the API: 28 named nodes; a node clicked is highlighted and reported."""

    def open_as1(self, page: Any, model: dict[str, Any]) -> dict[str, dict[str, Any]]:
        open_convert(page)
        choose(page, AS1)
        assert wait_state(page, "ready", "failed") == "ready"
        assert page.get_by_test_id("convert-tree").get_attribute("data-source") == "api"
        return {node["id"]: node for node in model["nodes"]}

    def test_the_tree_has_the_28_named_nodes(self, page: Any, as1_document: dict[str, Any], as1_scene: None) -> None:
        nodes = self.open_as1(page, as1_document)
        assert len(nodes) == AS1_NODES and count(page, "convert-node") == AS1_NODES
        names = tree_names(page)
        assert sorted(names) == sorted(n["name"] for n in nodes.values())
        assert all(names) and AS1_NAMES <= set(names), names
        for node_id, node in nodes.items():
            item = page.get_by_test_id(f"convert-node-{node_id}")
            assert item.locator(":scope > .tree-row .tree-name").text_content() == node["name"]
            assert (item.get_attribute("aria-expanded") is not None) == bool(node.get("children"))
            # Every node is drawn by some mesh of the view.
            assert item.get_attribute("data-unseen") is None, node["name"]

    def test_a_clicked_node_is_highlighted_and_reported(self, page: Any, as1_document: dict[str, Any],
                                                       as1_scene: None, tmp_path: Path) -> None:
        nodes = self.open_as1(page, as1_document)
        parts = {part["id"]: part for part in as1_document["parts"]}
        everything = pixels(page)["model"]
        parent = {child: node_id for node_id, node in nodes.items() for child in node.get("children", [])}
        leaf_id = next(i for i, n in nodes.items() if n["name"] == "nut_1" and n.get("part"))
        sub_id = parent[leaf_id]
        shares = {}
        for node_id in (leaf_id, sub_id, as1_document["root"]):
            click_node(page, node_id)
            shares[node_id] = pixels(page)["highlight"]
            assert page.get_by_test_id(f"convert-node-{node_id}").get_attribute("aria-selected") == "true"
            assert page.get_by_test_id("convert-report-title").text_content().startswith(nodes[node_id]["name"])
        screenshot(page, tmp_path, "convert-as1-root-selected")
        # A leaf is a part of the picture; its assembly holds it, the root holds everything.
        assert 0 < shares[leaf_id] < shares[as1_document["root"]]
        assert shares[sub_id] >= shares[leaf_id] - 1e-3
        assert shares[as1_document["root"]] > 0.9 * everything
        # The leaf's report is its part's.
        click_node(page, leaf_id)
        part = parts[nodes[leaf_id]["part"]]
        volume = number(page.get_by_test_id("convert-report-volume").text_content())
        assert volume == pytest.approx(part["report"]["volume"], rel=1e-5)
        assert part["name"] in page.get_by_test_id("convert-report-kind").text_content()

    def test_the_keyboard_walks_the_tree(self, page: Any, as1_document: dict[str, Any]) -> None:
        nodes = self.open_as1(page, as1_document)
        root = as1_document["root"]
        first_child = nodes[root]["children"][0]
        page.get_by_test_id(f"convert-node-{root}").focus()
        page.keyboard.press("ArrowDown")
        selected = page.get_by_test_id("convert-canvas").get_attribute("data-selected")
        assert selected == first_child == page.evaluate("() => document.activeElement.dataset.nodeId")
        page.keyboard.press("ArrowLeft")
        if nodes[first_child].get("children"):  # an open assembly closes first, then Left goes up
            assert page.get_by_test_id(f"convert-node-{first_child}").get_attribute("aria-expanded") == "false"
            page.keyboard.press("ArrowLeft")
        assert page.get_by_test_id("convert-canvas").get_attribute("data-selected") == root
        page.keyboard.press("Escape")
        assert page.get_by_test_id("convert-canvas").get_attribute("data-selected") is None

    def test_the_selected_node_downloads_alone(self, page: Any, as1_document: dict[str, Any],
                                              tmp_path: Path) -> None:
        requests = Requests(page)
        nodes = self.open_as1(page, as1_document)
        _, whole = check_download(page, "step", tmp_path / "whole")
        leaf_id = next(i for i, n in nodes.items() if n["name"] == "nut_1" and n.get("part"))
        click_node(page, leaf_id)
        page.get_by_test_id("convert-scope-node").check()
        requests.clear()
        with page.expect_request(lambda r: "/export/step" in r.url) as sent:
            _, alone = check_download(page, "step", tmp_path / "alone")
        assert f"node={leaf_id}" in sent.value.url
        assert alone.startswith(b"ISO-10303-21;") and len(alone) < len(whole)
