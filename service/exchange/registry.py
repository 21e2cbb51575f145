"""Format -> reader and writer: each format module registers its own, this module finds them.

A format module of :mod:`service.exchange` ends with its ``HANDLERS``, a
mapping of the format names it serves to a :class:`Handler` (trimesh's
``exchange/`` modules do the same with their ``_loaders``); the row of the
format in :data:`service.exchange.formats.FORMATS` names the module. The
module is imported the first time :func:`handler` is asked for one of its
formats, so importing :mod:`service.exchange` loads no reader, writer or
OpenCascade. A new format is a module and one line in ``FORMATS``.

Three kinds of handler, one pipeline each (:mod:`service.exchange.exporting`
and :mod:`service.exchange.importing`):

``"brep"``  ``read(data) -> XDocument`` (the file's tree, :class:`service.occ.xcaf.XDocument`; run in the
            sandbox, where :mod:`service.exchange.documents` makes it the document) and
            ``write(built, parts, model, options) -> Written`` (``parts``: each part built once, by id;
            ``built``: every instance placed, :func:`service.occ.bridge.shape_from_model`).
``"mesh"``  ``read(data) -> (vertices (n, 3) float64, triangles (m, 3) int64)`` (run in the sandbox,
            welded after) and ``write(scene, options) -> Written`` (a :class:`service.exchange.scene.MeshScene`:
            the document, each part's mesh once, and every instance placed in one flat mesh).
``"model"`` ``read(data, name) -> (Model, report)`` and ``write(model, options) -> Written``: the format
            holds the model itself (the kernel JSON).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from service.errors import ExchangeError

from .formats import FORMATS

HandlerKind = Literal["brep", "mesh", "model"]


#: The key under which the export pipeline hands a writer's companions to
#: :func:`service.exchange.export_model` (taken out of the report there: :attr:`ExportResult.companions`).
COMPANIONS = "companions"


@dataclass(frozen=True)
class Written:
    """What a writer made: the bytes, and what the export's report learns from writing them.

    Attributes
    ----------
    data : bytes
    report : dict
        Report keys the format sets (``schema``, ``unit``, ``iges_mode``, counts of a ``"model"`` format).
    warnings : tuple of str
    rounding : float
        Mesh formats: how far the written coordinates moved from the mesh's (mm; float32 and text
        formats round), added to the reported deviation; NaN when it could not be measured.
    companions : mapping of str to bytes
        Files that go beside the output, by extension (OBJ: ``{"mtl": ...}``, its materials).
    """

    data: bytes
    report: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    rounding: float = 0.0
    companions: Mapping[str, bytes] = field(default_factory=dict)


@dataclass(frozen=True)
class Handler:
    """How one format is read and written (see the module docstring); None where it goes one way only."""

    kind: HandlerKind
    read: Callable[..., Any] | None = None
    write: Callable[..., Written] | None = None
    #: A mesh format with a tree (GLB, 3MF): ``read_scene(data) -> SceneRead | None``
    #: (:class:`service.exchange.scene.SceneRead`; None: read it flat with ``read``).
    read_scene: Callable[..., Any] | None = None


_FOUND: dict[str, Handler] = {}


def handler(name: str) -> Handler:
    """The handler of format ``name`` (a key of ``FORMATS``), its module imported on first use.

    Raises
    ------
    ExchangeError
        ``field="format"`` when the format's module cannot be imported here (an optional
        dependency missing) or registers no handler for it.
    """
    found = _FOUND.get(name)
    if found is not None:
        return found
    info = FORMATS[name]
    try:
        module = importlib.import_module(f"{__package__}.{info.module}")
    except ImportError as exc:
        raise ExchangeError(f"the {name} format is not available here ({exc})", "format") from None
    handlers: Mapping[str, Handler] = getattr(module, "HANDLERS", {})
    if name not in handlers:
        raise ExchangeError(f"the {name} format is not available here (no handler in {info.module})", "format")
    _FOUND[name] = handlers[name]
    return handlers[name]
