"""Hypothesis strategies for valid random B-spline and NURBS curves."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

import geometry


@st.composite
def knot_vectors(draw: st.DrawFn, degree: int, n_control: int, clamped: bool = True) -> np.ndarray:
    """Non-decreasing knots with repeated interior knots (multiplicity <= degree)."""
    interior_count = n_control - degree - 1
    distinct = draw(st.lists(st.floats(0.02, 0.98), min_size=0, max_size=interior_count).map(sorted))
    values: list[float] = []
    remaining = interior_count
    for value in distinct:
        if remaining == 0:
            break
        if values and value - values[-1] < 1e-3:
            continue
        times = draw(st.integers(1, min(degree, remaining)))
        values.extend([value] * times)
        remaining -= times
    # fill what is left with simple knots spread over the free room
    while remaining > 0:
        candidate = draw(st.floats(0.02, 0.98))
        if all(abs(candidate - v) >= 1e-3 for v in values):
            values.append(candidate)
            remaining -= 1
    values.sort()
    if clamped:
        return np.array([0.0] * (degree + 1) + values + [1.0] * (degree + 1))
    left = sorted(draw(st.lists(st.floats(-1.0, -0.01), min_size=degree, max_size=degree, unique=True)))
    right = sorted(draw(st.lists(st.floats(1.01, 2.0), min_size=degree, max_size=degree, unique=True)))
    return np.array(left + [0.0] + values + [1.0] + right)


@st.composite
def curves(
    draw: st.DrawFn,
    min_degree: int = 1,
    max_degree: int = 8,
    rational: bool | None = None,
    dims: tuple[int, ...] = (1, 2, 3),
    clamped: bool | None = True,
) -> geometry.BSplineCurve:
    """Valid random curves: degrees 1-8, repeated interior knots, random weights."""
    degree = draw(st.integers(min_degree, max_degree))
    n_control = draw(st.integers(degree + 1, degree + 10))
    is_clamped = draw(st.booleans()) if clamped is None else clamped
    knots = draw(knot_vectors(degree, n_control, is_clamped))
    dim = draw(st.sampled_from(dims))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    points = rng.uniform(-10.0, 10.0, (n_control, dim))
    is_rational = draw(st.booleans()) if rational is None else rational
    weights = rng.uniform(0.2, 5.0, n_control) if is_rational else None
    return geometry.BSplineCurve(degree, knots, points, weights)


@st.composite
def increasing_parameters(
    draw: st.DrawFn, min_size: int = 2, max_size: int = 120, spreads: tuple[float, ...] = (0.0, 1.0, 5.0, 20.0)
) -> np.ndarray:
    """Strictly increasing parameters on [0, 1] (exact ends) whose gaps span up to nine orders of magnitude.

    Uniform, clustered and wildly uneven spacings: the gaps are ``exp(x)`` for ``x`` uniform on
    ``[-spread, 0]``, with ``spread`` drawn from ``spreads`` (0: even; 20: gaps from 2e-9 to 1).
    """
    size = draw(st.integers(min_size, max_size))
    spread = draw(st.sampled_from(spreads))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    gaps = np.exp(rng.uniform(-spread, 0.0, size - 1))
    parameters = np.concatenate(([0.0], np.cumsum(gaps)))
    parameters /= parameters[-1]
    parameters[-1] = 1.0
    return parameters


# -- CAD documents (service.model) ----------------------------------------------------------------------
def rotation_matrix(quaternion: np.ndarray) -> np.ndarray:
    """The (3, 3) rotation of a quaternion ``(w, x, y, z)`` (normalised here; near zero: the identity)."""
    norm = float(np.linalg.norm(quaternion))
    w, x, y, z = quaternion / norm if norm > 1e-3 else np.array([1.0, 0.0, 0.0, 0.0])
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@st.composite
def placements(draw: st.DrawFn, scaled: bool = True) -> np.ndarray:
    """A rigid (or, with ``scaled``, sometimes uniformly scaled) (4, 4) placement; sometimes the identity."""
    if draw(st.integers(0, 4)) == 0:
        return np.eye(4)
    matrix = np.eye(4)
    scale = draw(st.sampled_from([1.0, 1.0, 1.0, 0.5, 2.0, 25.4])) if scaled else 1.0
    matrix[:3, :3] = scale * rotation_matrix(np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4))))
    matrix[:3, 3] = draw(st.tuples(*[st.floats(-500.0, 500.0)] * 3))
    return matrix


@st.composite
def documents(draw: st.DrawFn, max_depth: int = 4, scaled: bool = True):  # type: ignore[no-untyped-def]
    """A random :class:`service.model.Model`: a tree of assemblies over 1-3 kernel parts placed 1-n times.

    Parts are small sphere and torus patches (cheap to build), nodes get random placements
    (:func:`placements`), colours (or none), layers and product names; every part is placed at least once.
    """
    from geometry import primitives
    from service.model import Model, Node, Part

    colors = st.one_of(st.none(), st.tuples(*[st.sampled_from([0.0, 0.25, 0.5, 0.8, 1.0])] * 3))
    shapes = [primitives.sphere(1.0), primitives.torus(5.0, 1.5), primitives.sphere(2.0, (1.0, 2.0, 3.0))]
    count = draw(st.integers(1, 3))
    parts = [Part(f"p{k}", f"part {k}", draw(colors), faces=(shapes[k],), layers=draw(st.sampled_from([(), ("L1",)])))
             for k in range(count)]
    nodes: list[Node] = []
    counter = iter(range(100_000))

    def make(depth: int) -> str:
        node_id = f"n{next(counter)}"
        if depth >= max_depth or (depth > 0 and draw(st.booleans())):
            nodes.append(Node(node_id, f"leaf {node_id}", draw(placements(scaled)), draw(colors),
                              draw(st.sampled_from([None, "layer"])), part=f"p{draw(st.integers(0, count - 1))}"))
            return node_id
        at = len(nodes)
        nodes.append(Node(node_id))  # placeholder: the children get their ids first
        children = tuple(make(depth + 1) for _ in range(draw(st.integers(1, 3))))
        nodes[at] = Node(node_id, f"asm {node_id}", draw(placements(scaled)) if depth else np.eye(4), draw(colors),
                         None, children, product=draw(st.sampled_from([None, f"product {node_id}"])))
        return node_id

    root = make(0)
    used = {node.part for node in nodes}
    missing = [part.id for part in parts if part.id not in used]
    if missing:
        top = nodes[0]
        extra = [Node(f"x{part_id}", f"extra {part_id}", part=part_id) for part_id in missing]
        children = (*top.children, *(n.id for n in extra)) if top.part is None else None
        if children is None:  # the root is a leaf: put it and the extra instances under a new root
            nodes = [Node("top", "top", children=(top.id, *(n.id for n in extra))), *nodes, *extra]
            root = "top"
        else:
            nodes[0] = Node(top.id, top.name, top.transform, top.color, top.layer, children, product=top.product)
            nodes.extend(extra)
    return Model(draw(st.sampled_from(["doc", "assembly"])), tuple(parts), tuple(nodes), root)
