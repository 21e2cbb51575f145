"""The formats table and the export options: what the server needs of the exchange layer, without OpenCascade.

:data:`FORMATS` says what each format is (extensions, media type, directions,
the options it reads, the module that handles it); :class:`ExportOptions`
validates options; :func:`normalize_options` keeps the ones a format uses.
:mod:`service.exchange` re-exports all of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from datetime import datetime
from types import MappingProxyType
from typing import Any

from service.errors import ExchangeError


@dataclass(frozen=True)
class FormatInfo:
    """One format: names, media type, directions, the options it reads, and the module that reads and writes it.

    ``module`` is the name of the module of :mod:`service.exchange` whose ``HANDLERS`` hold this format's
    reader and writer (:mod:`service.exchange.registry` imports it the first time the format is used).
    ``extensions[0]`` is the one written.
    """

    name: str
    extensions: tuple[str, ...]
    media_type: str
    can_import: bool
    can_export: bool
    mesh: bool
    options: tuple[str, ...]
    module: str


_MESH_OPTIONS = ("tolerance", "relative", "angular_tolerance", "mesher")

#: Every format, in the order the API lists them. A new format is a module of this package with its
#: ``HANDLERS`` (see :mod:`service.exchange.registry`) and one line here.
FORMATS: Mapping[str, FormatInfo] = MappingProxyType({
    "step": FormatInfo("step", (".step", ".stp"), "model/step", True, True, False, ("schema", "unit", "timestamp"),
                       "step"),
    "iges": FormatInfo("iges", (".iges", ".igs"), "model/iges", True, True, False, ("iges_mode", "unit", "timestamp"),
                       "iges"),
    "brep": FormatInfo("brep", (".brep",), "application/vnd.opencascade.brep", True, True, False, (), "brep"),
    "stl": FormatInfo("stl", (".stl",), "model/stl", True, True, True, _MESH_OPTIONS + ("ascii",), "stl"),
    "obj": FormatInfo("obj", (".obj",), "model/obj", True, True, True, _MESH_OPTIONS, "obj"),
    "ply": FormatInfo("ply", (".ply",), "application/x-ply", True, True, True, _MESH_OPTIONS + ("ascii",), "ply"),
    "glb": FormatInfo("glb", (".glb",), "model/gltf-binary", True, True, True, _MESH_OPTIONS + ("compression",),
                      "gltf"),
    "3mf": FormatInfo("3mf", (".3mf",), "model/3mf", True, True, True, _MESH_OPTIONS + ("timestamp",), "threemf"),
    "amf": FormatInfo("amf", (".amf",), "application/x-amf", False, True, True, _MESH_OPTIONS, "amf"),
    "wrl": FormatInfo("wrl", (".wrl", ".vrml"), "model/vrml", False, True, True, _MESH_OPTIONS, "vrml"),
    "json": FormatInfo("json", (".json",), "application/json", True, True, False, (), "kernel_json"),
})

SCHEMAS = ("AP203", "AP214", "AP242")
UNITS = ("mm", "cm", "m", "inch")
IGES_MODES = ("faces", "brep")
MESHERS = ("knotwork", "occ")
#: Mesh compression: none, or Draco (GLB's ``KHR_draco_mesh_compression``; :mod:`service.exchange.draco`).
COMPRESSIONS = ("none", "draco")

#: Millimetres per unit.
UNIT_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "inch": 25.4}


def _choice(value: object, allowed: tuple[str, ...], name: str) -> None:
    if not isinstance(value, str) or value not in allowed:
        raise ExchangeError(f"{name} must be one of {', '.join(allowed)}, got {value!r}", name)


@dataclass(frozen=True)
class ExportOptions:
    """Options of every exporter; each format reads those in its ``FormatInfo.options``.

    Attributes
    ----------
    schema : {"AP203", "AP214", "AP242"}
        STEP application protocol.
    unit : {"mm", "cm", "m", "inch"}
        Length unit written to STEP and IGES (coordinates are converted).
    iges_mode : {"faces", "brep"}
        IGES: trimmed surfaces (144/128) or B-rep solids (186).
    tolerance : float > 0
        Largest distance from a mesh to the exact surface (mm, or relative).
    relative : bool
        ``tolerance`` is a fraction of the model's bounding-box diagonal.
    angular_tolerance : float > 0
        Largest angle (radians) between neighbouring triangles' normals along a curved face.
    ascii : bool
        STL and PLY as text.
    mesher : {"knotwork", "occ"}
        Tessellator of kernel faces.
    timestamp : str or None
        ISO 8601 date-time (``"2024-01-01T00:00:00"``) written in place of the
        current time (STEP FILE_NAME, IGES dates, 3MF zip entries): the same
        model and options then give the same bytes.
    compression : {"none", "draco"}
        GLB: Draco-compressed primitives (never by default); refused for other formats
        (:func:`check_compression`).
    """

    schema: str = "AP214"
    unit: str = "mm"
    iges_mode: str = "faces"
    tolerance: float = 0.01
    relative: bool = False
    angular_tolerance: float = 0.5
    ascii: bool = False
    mesher: str = "knotwork"
    timestamp: str | None = None
    compression: str = "none"

    def __post_init__(self) -> None:
        _choice(self.schema, SCHEMAS, "schema")
        _choice(self.compression, COMPRESSIONS, "compression")
        _choice(self.unit, UNITS, "unit")
        _choice(self.iges_mode, IGES_MODES, "iges_mode")
        _choice(self.mesher, MESHERS, "mesher")
        for name in ("tolerance", "angular_tolerance"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ExchangeError(f"{name} must be a finite positive number, got {value!r}", name)
        if self.angular_tolerance > math.pi:
            raise ExchangeError(f"angular_tolerance must be at most pi radians, got {self.angular_tolerance!r}",
                                "angular_tolerance")
        if self.relative and self.tolerance >= 1:
            raise ExchangeError(f"a relative tolerance must be below 1, got {self.tolerance!r}", "tolerance")
        for name in ("relative", "ascii"):
            if not isinstance(getattr(self, name), bool):
                raise ExchangeError(f"{name} must be true or false, got {getattr(self, name)!r}", name)
        if self.timestamp is not None:
            if not isinstance(self.timestamp, str):
                raise ExchangeError("timestamp must be an ISO 8601 string", "timestamp")
            try:
                moment = datetime.fromisoformat(self.timestamp)
            except ValueError:
                raise ExchangeError(
                    f"timestamp must be ISO 8601 like '2024-01-01T00:00:00', got {self.timestamp!r}", "timestamp"
                ) from None
            if moment.tzinfo is not None or not 1980 <= moment.year <= 9999:
                raise ExchangeError("timestamp must be a local date-time from 1980 on, without a time zone",
                                    "timestamp")
            object.__setattr__(self, "timestamp", moment.strftime("%Y-%m-%dT%H:%M:%S"))


def format_info(fmt: object) -> FormatInfo:
    """The format named ``fmt`` (case-insensitive, a leading dot allowed); ``ExchangeError`` for an unknown one."""
    if not isinstance(fmt, str) or fmt.lower().lstrip(".") not in FORMATS:
        names = ", ".join(FORMATS)
        raise ExchangeError(f"unknown format {fmt!r}; known formats: {names}", "format")
    return FORMATS[fmt.lower().lstrip(".")]


def format_from_filename(filename: str) -> str:
    """The format whose extensions include ``filename``'s (case-insensitive).

    Raises
    ------
    ExchangeError
        ``field="format"`` for an unknown or missing extension.
    """
    if not isinstance(filename, str):
        raise ExchangeError(f"a file name must be a string, got {type(filename).__name__}", "format")
    lower = filename.lower()
    for info in FORMATS.values():
        if any(lower.endswith(ext) for ext in info.extensions):
            return info.name
    known = ", ".join(ext for info in FORMATS.values() for ext in info.extensions)
    raise ExchangeError(f"cannot tell the format of {filename!r} from its extension (known: {known})", "format")


def check_compression(fmt: str, compression: str) -> None:
    """Refuse a compression that ``fmt`` cannot write (``ExchangeError``, ``field="compression"``)."""
    if compression != "none" and "compression" not in FORMATS[fmt].options:
        can = ", ".join(info.name for info in FORMATS.values() if "compression" in info.options)
        raise ExchangeError(f"{fmt} cannot be compressed (compression is for {can} only)", "compression")


def normalize_options(fmt: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The options that matter to ``fmt`` (its ``FormatInfo.options``), validated, with defaults filled in.

    What a cached export is keyed by (:func:`service.repository.export_key`) and what a job carries.
    Raises ``ExchangeError`` (with the option's name as ``field``) for an unknown format or a bad value.
    Pure: no OpenCascade.
    """
    info = FORMATS.get(fmt)
    if info is None:
        raise ExchangeError(f"format must be one of {', '.join(sorted(FORMATS))}, got {fmt!r}", "format")
    if not info.can_export:
        raise ExchangeError(f"{fmt} cannot be exported", "format")
    known = {k: v for k, v in options.items() if v is not None}
    checked = asdict(ExportOptions(**known))
    check_compression(fmt, checked["compression"])
    if checked["compression"] == "none":  # the default leaves the cache keys of uncompressed exports as they were
        del checked["compression"]
    # A fixed timestamp changes the bytes, so it is part of the cache key; without one the export's own time is used.
    return {name: checked[name] for name in info.options if name in checked and checked[name] is not None}
