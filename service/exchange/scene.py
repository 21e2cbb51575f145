"""What a mesh writer is given: the document, each part's mesh once, and the flat placed mesh.

A structured mesh format (GLB, 3MF, OBJ) writes :attr:`MeshScene.meshes`
once per part and places them by the document's nodes; a flattened one
(STL, PLY, AMF, VRML) writes :attr:`MeshScene.flat`, every instance placed,
which is also the mesh the export's report describes. Pure NumPy over
:mod:`service.model` and :mod:`service.mesh` (no OpenCascade): readers and
tests can build a scene from meshes they hold.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from service.mesh import MeshData, concatenated, placed_mesh
from service.model import Color, Instance, Model, Part, scale_of


class Piece(NamedTuple):
    """One placed instance inside :attr:`MeshScene.flat` (see :meth:`MeshScene.pieces`).

    Attributes
    ----------
    instance : Instance
    mesh : MeshData
        Its part's mesh (part coordinates).
    vertices, triangles : slice
        Its rows of ``flat.vertices`` and ``flat.triangles``.
    """

    instance: Instance
    mesh: MeshData
    vertices: slice
    triangles: slice


@dataclass(frozen=True)
class MeshScene:
    """A document ready for a mesh writer.

    Attributes
    ----------
    model : Model
    meshes : mapping of str to MeshData
        By part id, in the part's own coordinates (millimetres); a part of curves only has none.
    flat : MeshData
        Every instance's mesh placed by its world transform, instance after instance
        (:meth:`service.model.Model.instances`): what flattened formats write.
    """

    model: Model
    meshes: Mapping[str, MeshData]
    flat: MeshData

    def placed(self) -> list[tuple[Instance, MeshData]]:
        """``(instance, its part's mesh)`` of every instance whose part has a mesh, in :meth:`Model.instances` order."""
        return [(i, self.meshes[i.part.id]) for i in self.model.instances() if i.part.id in self.meshes]

    def pieces(self) -> list[Piece]:
        """Where each placed instance lies in :attr:`flat`: its vertex and triangle ranges, in order.

        :attr:`flat` holds the placed meshes of :meth:`placed` one after the other (not welded),
        so flattened formats can write one solid, object or colour per instance.
        """
        out: list[Piece] = []
        vertex = triangle = 0
        for instance, mesh in self.placed():
            vertices, triangles = int(mesh.vertices.shape[0]), int(mesh.triangles.shape[0])
            out.append(Piece(instance, mesh, slice(vertex, vertex + vertices), slice(triangle, triangle + triangles)))
            vertex += vertices
            triangle += triangles
        if (vertex, triangle) != (self.flat.vertices.shape[0], self.flat.triangles.shape[0]):
            raise ValueError("the flat mesh is not the instances' meshes placed one after the other")
        return out

    def max_scales(self) -> dict[str, float]:
        """The largest scale each meshed part is placed with (the factor its rounding is magnified by)."""
        scales: dict[str, float] = {}
        for instance, _ in self.placed():
            scales[instance.part.id] = max(scales.get(instance.part.id, 0.0), scale_of(instance.transform))
        return scales


def scene_from_meshes(model: Model, meshes: Mapping[str, MeshData]) -> MeshScene:
    """The scene of ``model`` with these part meshes; :attr:`MeshScene.flat` placed here (no tolerance kept)."""
    flat = concatenated([placed_mesh(meshes[i.part.id], i.transform) for i in model.instances()
                         if i.part.id in meshes])
    return MeshScene(model, meshes, flat)


def flat_colors(scene: MeshScene) -> NDArray[np.float64] | None:
    """The sRGB colour each triangle of ``scene.flat`` shows, (m, 3) in [0, 1]; NaN rows where none.

    None when no triangle has a colour (see :func:`triangle_colors`).
    """
    colors = np.full((scene.flat.triangles.shape[0], 3), np.nan)
    for piece in scene.pieces():
        for color, triangles in triangle_colors(piece.instance.part, piece.mesh, piece.instance.color):
            if color is not None:
                colors[piece.triangles.start + triangles] = color
    return None if np.all(np.isnan(colors)) else colors


def triangle_colors(part: Part, mesh: MeshData, color: Color | None) -> list[tuple[Color | None, NDArray[np.int64]]]:
    """The triangles of ``mesh`` grouped by the colour they show (groups in the order of the part's faces).

    A triangle of a face with a face colour (``part.face_colors[mesh.face_index[t]]``) shows that
    colour (a face's colour is more specific than its solid's, as in OpenCascade's ``XCAFPrs``);
    every other triangle shows ``color``, the instance's effective colour.

    Returns
    -------
    list of (colour or None, (k,) int64 triangle indices)
        Every triangle in exactly one group; one group when the part has no face colours.
    """
    count = int(mesh.triangles.shape[0])
    if not part.face_colors or mesh.face_index is None or not any(part.face_colors):
        return [(color, np.arange(count, dtype=np.int64))]
    palette: list[Color | None] = []
    slot: dict[Color | None, int] = {}
    face_slots = np.empty(len(part.face_colors) + 1, dtype=np.int64)
    for face, face_color in enumerate((*part.face_colors, None)):
        shown = face_color if face_color is not None else color
        if shown not in slot:
            slot[shown] = len(palette)
            palette.append(shown)
        face_slots[face] = slot[shown]
    faces = np.asarray(mesh.face_index, dtype=np.int64)
    # A face index past the colour list (should not happen) shows the instance colour.
    faces = np.where((faces >= 0) & (faces < len(part.face_colors)), faces, len(part.face_colors))
    groups = face_slots[faces]
    order = np.argsort(groups, kind="stable")
    bounds = np.searchsorted(groups[order], np.arange(len(palette) + 1))
    found = [(palette[k], order[bounds[k]:bounds[k + 1]]) for k in range(len(palette))]
    return [(shown, triangles) for shown, triangles in found if triangles.size]


# -- what a structured mesh reader finds ----------------------------------------------------------------


@dataclass(frozen=True)
class ReadNode:
    """A node a mesh reader found (see :class:`SceneRead`): an assembly (``children``) or a mesh instance."""

    name: str | None
    transform: NDArray[np.float64]
    color: Color | None = None
    children: tuple[int, ...] = ()
    part: int | None = None


@dataclass(frozen=True)
class ReadPart:
    """A mesh a reader found, stored once: vertices (n, 3) float64 and triangles (m, 3) int64, Z-up mm."""

    name: str | None
    vertices: NDArray[np.float64]
    triangles: NDArray[np.int64]
    color: Color | None = None


@dataclass(frozen=True)
class SceneRead:
    """A mesh file's tree (GLB nodes, 3MF components): nodes by index, ``root`` first, over parts.

    Picklable (it crosses the sandbox). Transforms are placements (rigid or uniformly scaled, Z-up,
    mm); a reader whose file has another kind of transform returns None and the file is read flat.
    """

    nodes: tuple[ReadNode, ...]
    parts: tuple[ReadPart, ...]
    root: int = 0


def settle_colors(nodes: list[ReadNode | None], parts: list[ReadPart],
                  shown: dict[int, Color | None]) -> tuple[list[ReadNode | None], list[ReadPart]]:
    """Part and node colours from what each instance node shows (``shown``: node index -> colour).

    A part's colour is the one all its instances show; when they differ the part has none and
    each instance node carries its own (so every instance keeps its colour).
    """
    by_part: dict[int, set[Color | None]] = {}
    for k, node in enumerate(nodes):
        if node is not None and node.part is not None:
            by_part.setdefault(node.part, set()).add(shown.get(k))
    parts = [ReadPart(p.name, p.vertices, p.triangles, next(iter(by_part[k])) if len(by_part.get(k, ())) == 1
                      else None) for k, p in enumerate(parts)]
    settled: list[ReadNode | None] = []
    for k, node in enumerate(nodes):
        if node is not None and node.part is not None and len(by_part[node.part]) > 1:
            node = ReadNode(node.name, node.transform, shown.get(k), node.children, node.part)
        elif node is not None and node.part is not None:
            node = ReadNode(node.name, node.transform, None, node.children, node.part)
        settled.append(node)
    return settled, parts
