"""``knotwork convert``, ``knotwork info`` and ``knotwork verify``.

Exit status: 0 on success; 2 on bad input (a malformed, truncated, empty or
hostile file, an unknown extension, an invalid option), after one line
``knotwork: error: ...`` on standard error and no traceback; 1 when
``verify`` runs but the cross-check fails, or on an internal error. Reports
go to standard output as JSON. ``convert`` writes to a temporary file in the
output's directory and renames it at the end, so a failed conversion leaves
no partial file behind. On a terminal, ``convert`` draws a progress bar by
phase (read, mesh, write) on standard error (:mod:`.progress_bar`); when
standard error is not a terminal it prints nothing extra.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from geometry.errors import GeometryError
from service.progress import PHASE_MESH, PHASE_READ, PHASE_WRITE

from .progress_bar import ProgressBar

#: Exit status for bad input.
EXIT_BAD_INPUT = 2
#: Exit status for a failed verification or an internal error.
EXIT_FAILED = 1


def register(subparsers: Any) -> None:
    """Add ``convert``, ``info`` and ``verify`` to the ``knotwork`` parser."""
    convert = subparsers.add_parser(
        "convert",
        help="convert kernel JSON or a CAD/mesh file; OUTPUT's extension picks the format",
        description="Convert INPUT (kernel JSON: a curve, a surface or a model; or STEP, IGES, BREP, STL, OBJ, "
        "PLY, GLB, 3MF) to OUTPUT (.step/.stp, .iges/.igs, .brep, .stl, .obj, .ply, .glb, .3mf, .amf, .wrl, "
        ".json). Prints the export report as JSON.",
    )
    convert.add_argument("input", type=Path, help="input file")
    convert.add_argument("output", type=Path, help="output file (its extension picks the format)")
    convert.add_argument("--schema", default="AP214", help="STEP schema: AP203, AP214 (default) or AP242")
    convert.add_argument("--unit", default="mm", help="STEP/IGES length unit: mm (default), cm, m or inch")
    convert.add_argument("--iges-mode", default="faces", help="IGES: faces (trimmed surfaces, default) or brep")
    convert.add_argument("--tolerance", default="0.01", help="mesh deviation bound (mm, or relative; default 0.01)")
    convert.add_argument("--relative", action="store_true", help="tolerance is relative to the bounding-box diagonal")
    convert.add_argument("--angular-tolerance", default="0.5", help="mesh angular deflection in radians (default 0.5)")
    convert.add_argument("--ascii", action="store_true", help="STL/PLY as text")
    convert.add_argument("--mesher", default="knotwork", help="knotwork (default) or occ (OpenCascade BRepMesh)")
    convert.add_argument("--timestamp", default=None, help="fixed ISO 8601 time stamp for reproducible output")
    convert.add_argument("--compression", default="none",
                         help="GLB mesh compression: none (default) or draco (KHR_draco_mesh_compression)")
    convert.set_defaults(handler=convert_command)

    info = subparsers.add_parser(
        "info", help="print a file's report (validity, volume, area, box, ...; its document tree under \"tree\") "
        "as JSON"
    )
    info.add_argument("file", type=Path, help="kernel JSON or any importable file")
    info.add_argument("--tree", action="store_true",
                      help="print the document's tree for people instead: one line per node, with each part's report")
    info.set_defaults(handler=info_command)

    verify = subparsers.add_parser(
        "verify", help="cross-check kernel geometry against OpenCascade; prints the report as JSON"
    )
    verify.add_argument("input", type=Path, help="kernel JSON: a curve, a surface or a construction")
    verify.add_argument("--samples", default="256", help="parameters to evaluate (default 256)")
    verify.set_defaults(handler=verify_command)


class _BadInput(Exception):
    """Bad input already described in one line."""


def _fail(message: str) -> int:
    text = " ".join(str(message).split())
    sys.stderr.write(f"knotwork: error: {text}\n")
    return EXIT_BAD_INPUT


def _describe(exc: BaseException) -> str:
    message = getattr(exc, "message", None) or str(exc)
    field = getattr(exc, "field", None)
    if field and field not in ("file",) and field not in message:
        return f"{message} ({field})"
    return message


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise _BadInput(f"{path}: no such file") from None
    except IsADirectoryError:
        raise _BadInput(f"{path}: is a directory") from None
    except OSError as exc:
        raise _BadInput(f"{path}: cannot read ({exc.strerror or exc})") from None


def _file_name(path: Path) -> str | None:
    """The model name a file's name gives (:func:`service.model.sanitize_name` of its stem), None if nothing is left."""
    from service.model import sanitize_name

    return sanitize_name(path.stem, fallback="") or None


def _number(text: str, name: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise _BadInput(f"{name} must be a number, got {text!r}") from None


def _print_json(report: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(report, indent=2, sort_keys=False, allow_nan=False) + "\n")
    sys.stdout.flush()


def _run(work: Any, bar: ProgressBar | None = None) -> int:
    """``work()``'s exit status; a failure as one line on standard error (after ending ``bar``'s line)."""
    from service.exchange import ExchangeError
    from service.model import ModelError

    try:
        try:
            return int(work())
        finally:
            if bar is not None:
                bar.close()
    except _BadInput as exc:
        return _fail(str(exc))
    except (ExchangeError, ModelError, GeometryError) as exc:
        return _fail(_describe(exc))
    except MemoryError:
        return _fail("out of memory")
    except ValueError as exc:  # any other refusal of the input by a library we call
        return _fail(_describe(exc))
    except Exception as exc:  # an internal error: still one line, no traceback
        sys.stderr.write(f"knotwork: internal error: {type(exc).__name__}: {' '.join(str(exc).split())}\n")
        return EXIT_FAILED


def convert_command(args: argparse.Namespace) -> int:
    bar = ProgressBar(sys.stderr)

    def work() -> int:
        from service.exchange import (
            FORMATS,
            ExportOptions,
            check_compression,
            export_model,
            format_from_filename,
            import_model,
        )
        from service.tasks.functions import KERNEL_JSON, conversion_time_limit, convert_bytes

        source = format_from_filename(str(args.input))
        target = format_from_filename(str(args.output))
        options = ExportOptions(
            schema=args.schema, unit=args.unit, iges_mode=args.iges_mode,
            tolerance=_number(args.tolerance, "--tolerance"), relative=bool(args.relative),
            angular_tolerance=_number(args.angular_tolerance, "--angular-tolerance"), ascii=bool(args.ascii),
            mesher=args.mesher, timestamp=args.timestamp, compression=args.compression,
        )
        check_compression(target, options.compression)
        directory = args.output.resolve().parent
        if not directory.is_dir():
            raise _BadInput(f"{args.output}: the directory {directory} does not exist")
        bar(0.0, f"reading {args.input.name}", PHASE_READ)
        data = _read(args.input)
        if source == KERNEL_JSON:  # read here (validated data); the export forks where it needs to
            imported = import_model(data, source)
            bar(0.45, f"exporting {target}", PHASE_MESH if FORMATS[target].mesh else PHASE_WRITE)
            result = export_model(imported.model, target, options)
        else:  # read, mesh and write in one sandbox child, which reports its phases to the bar
            # No warm-up here (service.exchange.exporting.prepare_for_fork): it pays off where one process forks
            # a child per job; this process forks one child, which loads just what its conversion needs.
            from service.occ.sandbox import isolated

            result = isolated(
                convert_bytes, data, source, _file_name(args.input), target, options, None,
                what=f"the {source.upper()} to {target.upper()} conversion",
                time_limit=conversion_time_limit(len(data)), progress=bar,
            )
        bar(0.95, f"writing {args.output.name}", PHASE_WRITE)
        data = result.data
        if "mtl" in result.companions:  # an OBJ's materials: a.mtl beside a.obj, named by its mtllib line
            from service.exchange.obj import with_material_library

            library = args.output.with_suffix(".mtl")
            _write_atomically(library, result.companions["mtl"])
            data = with_material_library(data, library.name)
        _write_atomically(args.output, data)
        bar(1.0, f"wrote {args.output.name}", PHASE_WRITE)
        bar.close()
        _print_json({**result.report, "bytes": len(data)})
        return 0

    return _run(work, bar)


def _write_atomically(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file next to ``path``, then rename it onto ``path``."""
    directory = path.resolve().parent
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=directory)
    renamed = False
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
        renamed = True
    except OSError as exc:
        raise _BadInput(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        if not renamed:
            try:
                os.unlink(temporary)
            except OSError:
                pass


def info_command(args: argparse.Namespace) -> int:
    def work() -> int:
        from service.exchange import format_from_filename, import_model
        from service.repository import tree_view

        fmt = format_from_filename(str(args.file))
        data = _read(args.file)
        result = import_model(data, fmt, name=_file_name(args.file) if fmt != "json" else None)
        tree = tree_view(result.model, result.report)
        if args.tree:
            sys.stdout.write(format_tree(result.model.name, tree, result.report))
            sys.stdout.flush()
        else:
            _print_json({**result.report, "tree": tree})
        return 0

    return _run(work)


def _measures(report: dict[str, Any] | None) -> str:
    """``volume 1000 mm3, area 600 mm2`` of a report (what it has of them)."""
    if not report:
        return ""
    shown = []
    if report.get("volume") is not None:
        shown.append(f"volume {report['volume']:.6g} mm3")
    if report.get("area") is not None:
        shown.append(f"area {report['area']:.6g} mm2")
    if report.get("valid") is False:
        shown.append("INVALID")
    return ", ".join(shown)


def format_tree(name: str, tree: dict[str, Any], report: dict[str, Any]) -> str:
    """The document's tree for people (``knotwork info --tree``): one line per node, then the parts.

    A node line: its name, ``[id]``, what it places (``-> part name (pN)``), its local placement when
    it is not the identity (``at (x, y, z)``, ``rotated``, ``scaled s``), its colour and layer. Then
    each part once with its own report, and the whole document's (instance transforms applied).
    """
    nodes = {node["id"]: node for node in tree["nodes"]}
    parts = {part["id"]: part for part in tree["parts"]}
    lines = [f"{name}: {len(nodes)} nodes, {sum(1 for n in nodes.values() if n.get('part'))} instances, "
             f"{len(parts)} parts"]
    stack = [(tree["root"], 0)]
    while stack:
        node_id, depth = stack.pop()
        node = nodes[node_id]
        text = f"{'  ' * depth}{node['name']} [{node_id}]"
        if node.get("part") is not None:
            text += f" -> {parts[node['part']]['name']} ({node['part']})"
        matrix = [node["transform"][4 * i: 4 * i + 4] for i in range(4)]
        translation = [row[3] for row in matrix[:3]]
        linear = [row[:3] for row in matrix[:3]]
        scale = sum(c * c for c in linear[0]) ** 0.5
        if any(translation):
            text += " at ({:.6g}, {:.6g}, {:.6g})".format(*translation)
        if any(abs(linear[i][j] - (scale if i == j else 0.0)) > 1e-12 for i in range(3) for j in range(3)):
            text += " rotated"
        if abs(scale - 1.0) > 1e-12:
            text += f" scaled {scale:.6g}"
        if node.get("color") is not None:
            text += " colour #" + "".join(f"{round(c * 255):02x}" for c in node["color"])
        if node.get("layer"):
            text += f" layer {node['layer']}"
        lines.append(text)
        stack.extend((child, depth + 1) for child in reversed(node.get("children") or []))
    lines.append("parts:")
    for part in tree["parts"]:
        colour = "" if part["color"] is None else " colour #" + "".join(f"{round(c * 255):02x}" for c in part["color"])
        measured = _measures(part.get("report"))
        lines.append(f"  {part['id']} {part['name']} ({part['kind']}, {part['instances']} instance"
                     f"{'' if part['instances'] == 1 else 's'}){colour}{': ' + measured if measured else ''}")
    whole = _measures(report)
    if whole:
        lines.append(f"document: {whole}")
    for warning in report.get("warnings") or ():
        lines.append(f"warning: {warning}")
    return "\n".join(lines) + "\n"


def verify_command(args: argparse.Namespace) -> int:
    def work() -> int:
        from service.verify import verify

        samples = _number(args.samples, "--samples")
        if samples != int(samples):
            raise _BadInput(f"--samples must be an integer, got {args.samples!r}")
        data = _read(args.input)
        try:
            document = json.loads(data)
        except (UnicodeDecodeError, ValueError) as exc:
            raise _BadInput(f"{args.input}: not valid JSON ({exc})") from None
        report = verify(document, samples=int(samples))
        _print_json(report)
        return 0 if report["passed"] else EXIT_FAILED

    return _run(work)
