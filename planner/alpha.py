"""α-shapes of formations (Edelsbrunner): the contour drawn over the robots.

A Delaunay triangle is kept when its circumradius R satisfies ``R * α <= 1``. α = 0 keeps every
triangle, so the shape is the convex hull; a larger α drops the large triangles and carves the
shape concave. α is in units of 1 / (side of the unit square the formation lives in).

``alpha_limit(points)`` is the paper's α_f: the largest α whose shape is still one simple polygon
(one boundary loop, no holes) with every robot on or inside it. Beyond it the shape splits,
grows holes or loses robots.

α = :data:`ORDERED` marks a formation drawn as the polygon through its robots *in order* (the
outline they already stand on, e.g. a shape-library outline being refined): its contour is that
polygon when it is simple, and nothing when it crosses itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, QhullError

#: The α of an ordered formation: drawn as the polygon through its robots in order (see the module docstring).
ORDERED = -1.0


#: Orientations (cross products, unit square²) this small count as zero: the end points of the edges
#: lie on one line (evenly spaced robots along a straight side, up to rounding)
COLLINEAR_EPS = 1e-12


def is_simple_ring(ring: np.ndarray) -> bool:
    """Whether the closed polygon (K, 2) through ``ring`` in order has an area and never crosses or
    touches itself (no two non-adjacent edges meet)."""
    ring = np.asarray(ring, dtype=np.float64)
    k = len(ring)
    if k < 3 or abs(signed_area(ring)) < 1e-9:
        return False
    a, b = ring, np.roll(ring, -1, axis=0)
    d = b - a

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    # orientation of each edge's end points against every other edge: (K, K)
    o1 = cross(d[:, None], a[None] - a[:, None])
    o2 = cross(d[:, None], b[None] - a[:, None])
    straddle = (o1 * o2 <= 0) & (o1.T * o2.T <= 0)
    # two edges on one line straddle each other by the signs alone: they meet only where they overlap
    near = np.maximum(np.abs(o1), np.abs(o2)) <= COLLINEAR_EPS
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    overlap = ((np.maximum(lo[:, None], lo[None]) <= np.minimum(hi[:, None], hi[None])).all(axis=-1))
    meet = straddle & (~(near & near.T) | overlap)
    i, j = np.triu_indices(k, 2)
    far = (j - i) != k - 1  # first and last edge share a vertex
    return not bool(meet[i[far], j[far]].any())


def ordered_ring(points: np.ndarray) -> np.ndarray | None:
    """The contour of an :data:`ORDERED` formation: its robots in order, counter-clockwise, or
    ``None`` when that polygon crosses itself or spans no area."""
    if not is_simple_ring(points):
        return None
    return np.asarray(points, dtype=np.float64) if signed_area(points) > 0 else np.asarray(points, dtype=np.float64)[::-1]


@dataclass(frozen=True)
class Triangulation:
    """Delaunay triangles of a formation with their circumradii.

    ``simplices``: (T, 3) int, counter-clockwise; ``radii``: (T,) float64;
    ``vertex_of``: (M,) int, the Delaunay vertex standing for each point (itself, or the
    vertex it coincides with when points are duplicated).
    """

    points: np.ndarray
    simplices: np.ndarray
    radii: np.ndarray
    vertex_of: np.ndarray


def triangulate(points: np.ndarray) -> Triangulation | None:
    """Delaunay triangulation of ``points`` (M, 2); ``None`` when they span no area."""
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 3:
        return None
    try:
        tri = Delaunay(pts)
    except QhullError:
        return None
    simp = tri.simplices.astype(np.int64)
    a, b, c = pts[simp[:, 0]], pts[simp[:, 1]], pts[simp[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    keep = np.abs(cross) > 1e-12
    if not keep.any():
        return None
    simp, a, b, c, cross = simp[keep], a[keep], b[keep], c[keep], cross[keep]
    cw = cross < 0
    simp[cw] = simp[cw][:, [0, 2, 1]]
    la = np.hypot(*(b - c).T)
    lb = np.hypot(*(c - a).T)
    lc = np.hypot(*(a - b).T)
    radii = la * lb * lc / (2.0 * np.abs(cross))
    vertex_of = np.arange(len(pts))
    if len(tri.coplanar):
        vertex_of[tri.coplanar[:, 0]] = tri.coplanar[:, 2]
    return Triangulation(pts, simp, radii, vertex_of)


def triangulate_many(formations: list[np.ndarray]) -> list[Triangulation | None]:
    """:func:`triangulate` of many formations (each (M, 2)): one Qhull call each, the rest (radii,
    orientation) for all of them at once, with the same numbers."""
    pts_list = [np.asarray(p, dtype=np.float64) for p in formations]
    found: list[tuple[int, np.ndarray, np.ndarray]] = []
    for n, pts in enumerate(pts_list):
        if len(pts) < 3:
            continue
        try:
            tri = Delaunay(pts)
        except QhullError:
            continue
        found.append((n, tri.simplices.astype(np.int64), tri.coplanar))
    out: list[Triangulation | None] = [None] * len(pts_list)
    if not found:
        return out
    offsets = np.cumsum([0] + [len(pts_list[n]) for n, _, _ in found])
    sizes = np.cumsum([0] + [len(simp) for _, simp, _ in found])
    allp = np.concatenate([pts_list[n] for n, _, _ in found])
    simp = np.concatenate([sm + off for (_, sm, _), off in zip(found, offsets, strict=False)])
    a, b, c = allp[simp[:, 0]], allp[simp[:, 1]], allp[simp[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    la = np.hypot(*(b - c).T)
    lb = np.hypot(*(c - a).T)
    lc = np.hypot(*(a - b).T)
    with np.errstate(divide="ignore", invalid="ignore"):  # degenerate triangles are dropped below
        radii = la * lb * lc / (2.0 * np.abs(cross))
    keep = np.abs(cross) > 1e-12
    for f, (n, sm, coplanar) in enumerate(found):
        lo, hi = sizes[f], sizes[f + 1]
        k = keep[lo:hi]
        if not k.any():
            continue
        s_f = sm[k]
        cw = cross[lo:hi][k] < 0
        s_f[cw] = s_f[cw][:, [0, 2, 1]]
        vertex_of = np.arange(len(pts_list[n]))
        if len(coplanar):
            vertex_of[coplanar[:, 0]] = coplanar[:, 2]
        out[n] = Triangulation(pts_list[n], s_f, radii[lo:hi][k], vertex_of)
    return out


def kept_triangles(tri: Triangulation, alpha: float) -> np.ndarray:
    """Simplices (K, 3) kept at ``alpha``."""
    if alpha <= 0:
        return tri.simplices
    return tri.simplices[tri.radii * alpha <= 1.0]


def boundary_loops(simplices: np.ndarray) -> list[np.ndarray]:
    """Closed boundary loops of a set of CCW triangles, as vertex-index arrays (not repeated at the end).

    Outer boundaries come out counter-clockwise, holes clockwise.
    """
    if len(simplices) == 0:
        return []
    edges = np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [2, 0]]])
    n = int(simplices.max()) + 1
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    boundary = edges[np.bincount(key, minlength=n * n)[key] == 1]  # an edge of one triangle only
    nexts: dict[int, list[int]] = {}
    for s, e in boundary.tolist():
        nexts.setdefault(s, []).append(e)
    loops = []
    while nexts:
        start = next(iter(nexts))
        loop = [start]
        cur = start
        while True:
            targets = nexts[cur]
            nxt = targets.pop()
            if not targets:
                del nexts[cur]
            if nxt == start:
                break
            loop.append(nxt)
            cur = nxt
        loops.append(np.asarray(loop, dtype=np.int64))
    return loops


def signed_area(ring: np.ndarray) -> float:
    """Shoelace area of a closed ring (K, 2); positive when counter-clockwise."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(x[:-1] @ y[1:] - y[:-1] @ x[1:] + x[-1] * y[0] - y[-1] * x[0])


def _simple_polygon(tri: Triangulation, simplices: np.ndarray) -> np.ndarray | None:
    """The single boundary loop of ``simplices`` when they form one simple polygon holding every point.

    The loop is the one :func:`boundary_loops` chains (same start, same order): when no vertex has two
    boundary edges leaving it, the boundary is disjoint cycles and the one from the first boundary
    edge is followed; a vertex with two would be visited twice or split the boundary (no polygon)."""
    if len(simplices) == 0:
        return None
    covered = np.zeros(len(tri.points), dtype=bool)
    covered[simplices.ravel()] = True
    if not covered[tri.vertex_of].all():
        return None
    edges = np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [2, 0]]])
    n = int(simplices.max()) + 1
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    boundary = edges[np.bincount(key, minlength=n * n)[key] == 1]  # an edge of one triangle only
    src = boundary[:, 0]
    if len(src) == 0 or np.bincount(src, minlength=n).max() > 1:
        return None
    nxt = np.full(n, -1, dtype=np.int64)
    nxt[src] = boundary[:, 1]
    step = nxt.tolist()
    start = int(src[0])
    loop = [start]
    cur = step[start]
    while cur != start and len(loop) <= len(src):
        loop.append(cur)
        cur = step[cur]
    if len(loop) != len(src):  # more than one loop
        return None
    return np.asarray(loop, dtype=np.int64)


def _simple_polygons(tris: list[Triangulation], kept: list[np.ndarray]) -> list[np.ndarray | None]:
    """:func:`_simple_polygon` of many triangulations (each with its kept simplices) at once: the
    same loops (same start, same order), the counting done for all of them together."""
    out: list[np.ndarray | None] = [None] * len(tris)
    todo = [n for n in range(len(tris)) if len(kept[n])]
    if not todo:
        return out
    sizes = np.array([len(tris[n].points) for n in todo])
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    width = int(sizes.max())
    simp = np.concatenate([kept[n] + offsets[f] for f, n in enumerate(todo)])
    owner = np.repeat(np.arange(len(todo)), [len(kept[n]) for n in todo])
    covered = np.zeros(offsets[-1], dtype=bool)
    covered[simp.ravel()] = True
    vertex_of = np.concatenate([tris[n].vertex_of + offsets[f] for f, n in enumerate(todo)])
    lost = np.bincount(np.repeat(np.arange(len(todo)), sizes)[~covered[vertex_of]], minlength=len(todo)) > 0
    edges = np.concatenate([simp[:, [0, 1]], simp[:, [1, 2]], simp[:, [2, 0]]])
    edge_owner = np.tile(owner, 3)
    local = edges - offsets[edge_owner][:, None]
    key = (edge_owner * width + np.minimum(local[:, 0], local[:, 1])) * width + np.maximum(local[:, 0], local[:, 1])
    single = np.bincount(key, minlength=len(todo) * width * width)[key] == 1  # an edge of one triangle only
    src, dst, b_owner = edges[single, 0], edges[single, 1], edge_owner[single]
    pinched = np.bincount(b_owner[np.bincount(src, minlength=offsets[-1])[src] > 1], minlength=len(todo)) > 0
    count = np.bincount(b_owner, minlength=len(todo))
    nxt = np.full(offsets[-1], -1, dtype=np.int64)
    nxt[src] = dst
    firsts, first_at = np.unique(b_owner, return_index=True)  # each formation's first boundary edge
    start = np.full(len(todo), -1, dtype=np.int64)
    start[firsts] = src[first_at]
    walkers = np.flatnonzero(~lost & ~pinched & (count > 0))
    if not len(walkers):
        return out
    # every formation's boundary followed from its first edge, all at once: one polygon when the walk
    # first comes back to its start after exactly its number of boundary edges
    length = int(count[walkers].max())
    walk = np.empty((length + 1, len(walkers)), dtype=np.int64)
    walk[0] = start[walkers]
    for s in range(1, length + 1):
        walk[s] = nxt[walk[s - 1]]
    back = walk[1:] == walk[0]
    first_back = np.where(back.any(axis=0), np.argmax(back, axis=0) + 1, -1)
    for w in np.flatnonzero(first_back == count[walkers]):
        f = walkers[w]
        out[todo[f]] = walk[: count[f], w] - offsets[f]
    return out


def alpha_limit(points: np.ndarray) -> float:
    """α_f of a formation (M, 2): the largest α whose α-shape is one simple polygon holding every point.

    At least 1 / (largest circumradius), the last α that still keeps the convex hull; 0.0 when the
    points span no area.
    """
    tri = triangulate(points)
    return 0.0 if tri is None else _alpha_limit(tri)


def _alpha_limit(tri: Triangulation) -> float:
    """α_f of a triangulated formation (see :func:`alpha_limit`)."""
    n_tri, n_pts = len(tri.simplices), len(tri.points)
    order = np.argsort(-tri.radii, kind="stable")
    r_sorted = tri.radii[order]
    # Candidate α: dropping the k largest triangles, at k where the radius changes (ties go together).
    ks = np.concatenate([[0], 1 + np.flatnonzero(r_sorted[1:] != r_sorted[:-1])])
    simp = tri.simplices[order]  # largest circumradius first: candidate k keeps simp[k:]
    edges = np.sort(np.concatenate([simp[:, [0, 1]], simp[:, [1, 2]], simp[:, [2, 0]]]), axis=1)
    key = edges[:, 0] * n_pts + edges[:, 1]
    uniq, edge_id = np.unique(key, return_inverse=True)
    rows = np.tile(np.arange(n_tri), 3)
    tri_vert = np.zeros((n_tri, n_pts))  # 0/1 incidences as floats: exact counts, BLAS products
    tri_vert[rows, simp.T.ravel()] = 1
    tri_edge = np.zeros((n_tri, len(uniq)))
    tri_edge[rows, edge_id.ravel()] = 1  # a triangle's three edges are distinct
    edge_vert = np.zeros((len(uniq), n_pts))
    edge_vert[np.arange(len(uniq)), uniq // n_pts] = 1
    edge_vert[np.arange(len(uniq)), uniq % n_pts] = 1
    # Necessary conditions, for every candidate at once (counts over the kept triangles simp[k:], as
    # suffix sums): every point covered, no pinched vertex (a boundary vertex has exactly 2 boundary
    # edges) and Euler characteristic V - E + F = 1.
    vert_count = np.cumsum(tri_vert[::-1], axis=0)[::-1][ks]
    edge_count = np.cumsum(tri_edge[::-1], axis=0)[::-1][ks]
    used_vert = vert_count > 0
    boundary_degree = (edge_count == 1).astype(np.float64) @ edge_vert
    euler = used_vert.sum(1) - (edge_count > 0).sum(1) + (n_tri - ks)
    ok = (
        used_vert[:, tri.vertex_of].all(axis=1)
        & ((boundary_degree == 0) | (boundary_degree == 2)).all(axis=1)
        & (euler == 1)
    )
    # Confirm from the largest α down (two parts, one with a hole, pass the counts too).
    for j in np.flatnonzero(ok)[::-1]:
        if _simple_polygon(tri, tri.simplices[order[ks[j]:]]) is not None:
            return float(1.0 / tri.radii[order[ks[j]]])
    return float(1.0 / tri.radii[order[0]])


def _alpha_limits(tris: list[Triangulation]) -> np.ndarray:
    """:func:`_alpha_limit` of many triangulations at once: (B,) float64, the same numbers. The
    necessary conditions are counted for every candidate α of every formation together (formations
    of one point count in groups), each from what changes where: a vertex stays used while the cut
    is at or before its last triangle, an edge is on the boundary between its first triangle's cut
    and its last's; the confirmations are batched (:func:`_simple_polygons`)."""
    out = np.empty(len(tris))
    by_n: dict[int, list[int]] = {}
    for i, t in enumerate(tris):
        by_n.setdefault(len(t.points), []).append(i)
    for n_pts, members in by_n.items():
        for lo in range(0, len(members), 256):
            idx = members[lo : lo + 256]
            out[idx] = _alpha_limits_of([tris[i] for i in idx], n_pts)
    return out


def _alpha_limits_of(group: list[Triangulation], n: int) -> np.ndarray:
    """:func:`_alpha_limits` of triangulations of ``n`` points each."""
    b = len(group)
    n_tri = np.array([len(t.simplices) for t in group])
    t_max = int(n_tri.max())
    width = t_max + 1
    k = np.arange(t_max)
    real = k[None, :] < n_tri[:, None]
    rows, cols = np.nonzero(real)
    radii = np.full((b, t_max), -np.inf)  # padding sorts last
    radii[rows, cols] = np.concatenate([t.radii for t in group])
    raw = np.full((b, t_max, 3), n, dtype=np.int64)  # padding: vertex n, of no real triangle
    raw[rows, cols] = np.concatenate([t.simplices for t in group])
    order = np.argsort(-radii, axis=1, kind="stable")  # largest circumradius first: cut k keeps simp[k:]
    rs = np.take_along_axis(radii, order, axis=1)
    simp = np.take_along_axis(raw, order[..., None], axis=1)
    valid = real.copy()  # a candidate cut: where the radius changes (ties go together)
    valid[:, 1:] &= rs[:, 1:] != rs[:, :-1]
    tri_f = np.broadcast_to(np.arange(b)[:, None, None], simp.shape)[real].ravel()
    tri_k = np.broadcast_to(k[None, :, None], simp.shape)[real].ravel()
    # the last triangle using each vertex: the vertex is used while the cut is at or before it
    last = np.full((b, n + 1), -1, dtype=np.int64)
    np.maximum.at(last, (tri_f, simp[real].ravel()), tri_k)
    last[:, n] = -1
    # edges (formation, u < v) with their first and last triangle
    nxt = np.roll(simp, -1, axis=2)
    key = (tri_f * (n + 1) + np.minimum(simp, nxt)[real].ravel()) * (n + 1) + np.maximum(simp, nxt)[real].ravel()
    by_key = np.argsort(key, kind="stable")
    key, at = key[by_key], tri_k[by_key]
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    final = np.r_[first[1:], len(key)] - 1
    t1, t2, shared = at[first], at[final], final > first
    e_f, e_u, e_v = key[first] // ((n + 1) * (n + 1)), (key[first] // (n + 1)) % (n + 1), key[first] % (n + 1)
    # a shared edge is on the boundary for t1 < k <= t2, an edge of one triangle for k <= t1
    lo, hi = np.where(shared, t1 + 1, 0), t2
    ends = np.concatenate([e_f * (n + 1) + e_u, e_f * (n + 1) + e_v]) * width
    steps = np.bincount(np.concatenate([ends + np.tile(lo, 2), ends + np.tile(hi, 2) + 1]),
                        weights=np.repeat([1.0, -1.0], 2 * len(lo)), minlength=b * (n + 1) * width)
    degree = np.cumsum(steps.reshape(b, n + 1, width), axis=2)[:, :, :t_max]
    pinch_free = ((degree == 0) | (degree == 2)).all(axis=1)  # every vertex on 0 or 2 boundary edges

    def at_or_after(f: np.ndarray, value: np.ndarray) -> np.ndarray:
        """(b, t_max): how many of the items (formation ``f``, ``value``) have value >= k."""
        keep = value >= 0
        counts = np.bincount(f[keep] * width + value[keep], minlength=b * width).reshape(b, width)
        return np.cumsum(counts[:, ::-1], axis=1)[:, ::-1][:, :t_max]

    used = at_or_after(np.repeat(np.arange(b), n + 1), last.ravel())
    euler = used - at_or_after(e_f, t2) + (n_tri[:, None] - k[None, :])
    vertex_of = np.stack([t.vertex_of for t in group])
    covered = k[None, :] <= np.take_along_axis(last, vertex_of, axis=1).min(axis=1)[:, None]
    ok = valid & covered & pinch_free & (euler == 1)
    # confirm from the largest α down, every formation's next candidate at once
    result = 1.0 / rs[:, 0]
    cands = [np.flatnonzero(ok[f])[::-1].tolist() for f in range(b)]
    todo = [f for f in range(b) if cands[f]]
    while todo:
        cuts = [cands[f].pop(0) for f in todo]
        loops = _simple_polygons([group[f] for f in todo], [simp[f, c : n_tri[f]] for f, c in zip(todo, cuts, strict=True)])
        for f, c, loop in zip(todo, cuts, loops, strict=True):
            if loop is not None:
                result[f] = 1.0 / rs[f, c]
                cands[f] = []
        todo = [f for f in todo if cands[f]]
    return result


def alpha_shape_rings(points: np.ndarray, alpha: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Outer rings and hole rings (each (K, 2) float64) of the α-shape of ``points`` at ``alpha``
    (at α = :data:`ORDERED`, the ordered polygon alone, when it is simple)."""
    if alpha < 0:
        ring = ordered_ring(points)
        return ([ring] if ring is not None else []), []
    tri = triangulate(points)
    if tri is None:
        return [], []
    outers: list[np.ndarray] = []
    holes: list[np.ndarray] = []
    for loop in boundary_loops(kept_triangles(tri, alpha)):
        ring = tri.points[loop]
        (outers if signed_area(ring) > 0 else holes).append(ring)
    return outers, holes


def _contour_loop(tri: Triangulation, alpha: float) -> tuple[np.ndarray, float]:
    """Boundary loop and α actually used: ``alpha`` when its shape is one simple polygon holding
    every point, else α_f."""
    loop = _simple_polygon(tri, kept_triangles(tri, alpha))
    if loop is not None:
        return loop, alpha
    a_f = _alpha_limit(tri)
    loop = _simple_polygon(tri, kept_triangles(tri, a_f))
    if loop is None:  # cannot happen: α_f is at most the convex hull's α, always simple
        return boundary_loops(tri.simplices)[0], 0.0
    return loop, a_f


def contour_ring(points: np.ndarray, alpha: float) -> np.ndarray | None:
    """The contour the drones fly: the outline (K, 2), CCW, of the α-shape at ``alpha``.

    When ``alpha`` splits the shape, opens holes or loses robots (past α_f), the shape at α_f is
    used, so the contour is always one simple polygon holding every robot. ``None`` when the
    points span no area. At α = :data:`ORDERED`: :func:`ordered_ring`.
    """
    if alpha < 0:
        return ordered_ring(points)
    tri = triangulate(points)
    return None if tri is None else tri.points[_contour_loop(tri, alpha)[0]]


def effective_alpha(points: np.ndarray, alpha: float) -> float:
    """The α that :func:`contour_ring` uses for ``points`` at ``alpha`` (``alpha`` itself, or α_f)."""
    if alpha < 0:
        return ORDERED
    tri = triangulate(points)
    return 0.0 if tri is None else _contour_loop(tri, alpha)[1]


def alpha_shape(points: np.ndarray, alpha: float):  # -> shapely geometry
    """The α-shape as a shapely (Multi)Polygon (empty when the points span no area)."""
    from shapely.geometry import MultiPolygon, Point, Polygon

    outers, holes = alpha_shape_rings(points, alpha)
    polys = []
    for outer in outers:
        shell = Polygon(outer)
        inner = [h for h in holes if shell.contains(Point(h.mean(axis=0)))]
        polys.append(Polygon(outer, inner))
    if not polys:
        return Polygon()
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


# --- whole populations at once --------------------------------------------------------------------

#: Below this |cross product| (unit square²) a hull candidate counts as collinear with a hull edge,
#: or two points as coincident: the batched convex hull leaves that formation to the exact path.
_HULL_EPS = 1e-10


def _convex_hull_rings(points: np.ndarray) -> list[np.ndarray | None]:
    """The α = 0 contours (convex hulls, CCW) of formations (B, M, 2) by gift wrapping all at once:
    an entry is ``None`` where the formation is degenerate (coincident points, three nearly collinear
    on the hull, which Qhull might triangulate otherwise), left to :func:`contour_ring`. The vertices
    are the points themselves, so a ring equals Qhull's up to its first vertex."""
    b, m, _ = points.shape
    x, y = points[..., 0], points[..., 1]
    # two points closer than 1e-3 (Qhull may drop a sliver between them): the exact path
    sq = (x[:, :, None] - x[:, None, :]) ** 2 + (y[:, :, None] - y[:, None, :]) ** 2
    sq[:, np.arange(m), np.arange(m)] = np.inf
    ok = sq.min(axis=(1, 2)) >= 1e-6 if b else np.zeros(0, dtype=bool)
    rows = np.arange(b)
    start = np.lexsort((y, x), axis=1)[:, 0] if b else np.zeros(0, dtype=np.int64)  # leftmost, then lowest
    hull = [start]
    cur = start.copy()
    dx, dy = np.zeros(b), np.full(b, -1.0)  # the leftmost point's hull edge turns left from straight down
    done = ~ok
    for _ in range(m):
        vx, vy = x - x[rows, cur][:, None], y - y[rows, cur][:, None]
        # the next vertex: the least left turn from the last edge, every point being on its left: the
        # largest cosine to it (the pick is checked exactly below)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = (dx[:, None] * vx + dy[:, None] * vy) / np.sqrt(vx * vx + vy * vy)
        cos[rows, cur] = -np.inf
        cand = np.argmax(cos, axis=1)
        qx, qy = vx[rows, cand][:, None], vy[rows, cand][:, None]
        cross = qx * vy - qy * vx  # every other point strictly left of the edge cur -> cand
        cross[rows, cur] = np.inf
        cross[rows, cand] = np.inf
        ok &= ~((cross <= _HULL_EPS) & ~done[:, None]).any(axis=1)
        closed = cand == start
        done = done | closed
        if done.all():
            break
        hull.append(np.where(done, -1, cand))
        dx, dy = qx[:, 0], qy[:, 0]
        cur = np.where(done, cur, cand)
    else:
        ok &= done
    idx = np.stack(hull, axis=1)
    out: list[np.ndarray | None] = []
    for i in range(b):
        if not ok[i]:
            out.append(None)
            continue
        loop = idx[i][idx[i] >= 0]
        out.append(points[i][loop])
    return out


def simple_rings(points: np.ndarray) -> np.ndarray:
    """:func:`is_simple_ring` for rings (B, K, 2) of one length at once: (B,) bool (the area test on
    a band near its threshold is left to the exact function)."""
    return _simple_rings(points)[0]


#: Elements of one (B, K, K) array of the crossing test: rings are tested in chunks of at most this
#: many, so that memory stays near 100 MB whatever K (a whole batch at once took 10 GB at K = 1000)
CROSSING_CHUNK = 1 << 22


def _simple_rings(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`simple_rings`, with the rings' signed areas (B,)."""
    b, k, _ = points.shape
    step = max(1, CROSSING_CHUNK // max(k * k, 1))
    if b <= step:
        return _simple_rings_chunk(points)
    parts = [_simple_rings_chunk(points[lo : lo + step]) for lo in range(0, b, step)]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _simple_rings_chunk(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    b, k, _ = points.shape
    if k < 3:
        return np.zeros(b, dtype=bool), np.zeros(b)
    a, c = points, np.roll(points, -1, axis=1)
    x, y = a[..., 0], a[..., 1]
    area = 0.5 * (np.einsum("bi,bi->b", x[:, :-1], y[:, 1:]) - np.einsum("bi,bi->b", y[:, :-1], x[:, 1:])
                  + x[:, -1] * y[:, 0] - y[:, -1] * x[:, 0])

    ax, ay = np.ascontiguousarray(x), np.ascontiguousarray(y)
    dx, dy = c[..., 0] - ax, c[..., 1] - ay
    # is_simple_ring's orientations, every edge e against every point f: (B, K, K); edge f's end points
    # are points f and f + 1, so o * roll(o) <= 0 is its o1 * o2 <= 0 (the same products, to the bit)
    o = dx[:, :, None] * (ay[:, None, :] - ay[:, :, None]) - dy[:, :, None] * (ax[:, None, :] - ax[:, :, None])
    o_next = np.roll(o, -1, axis=2)
    straddle = (o * o_next) <= 0
    near = np.maximum(np.abs(o), np.abs(o_next)) <= COLLINEAR_EPS  # as is_simple_ring: collinear edges
    del o, o_next
    cx, cy = np.ascontiguousarray(c[..., 0]), np.ascontiguousarray(c[..., 1])
    lx, hx, ly, hy = np.minimum(ax, cx), np.maximum(ax, cx), np.minimum(ay, cy), np.maximum(ay, cy)
    overlap = ((np.maximum(lx[:, :, None], lx[:, None]) <= np.minimum(hx[:, :, None], hx[:, None]))
               & (np.maximum(ly[:, :, None], ly[:, None]) <= np.minimum(hy[:, :, None], hy[:, None])))
    meet = straddle & straddle.transpose(0, 2, 1) & (~(near & near.transpose(0, 2, 1)) | overlap)
    i, j = np.triu_indices(k, 2)
    far = (j - i) != k - 1  # first and last edge share a vertex
    crossing = meet[:, i[far], j[far]].any(axis=1)
    simple = ~crossing & (np.abs(area) >= 1e-9)
    for n in np.flatnonzero(np.abs(np.abs(area) - 1e-9) < 1e-12):  # exact test where the band is in doubt
        simple[n] = is_simple_ring(points[n])
    return simple, area


def ordered_rings(points: np.ndarray) -> list[np.ndarray | None]:
    """:func:`ordered_ring` of formations (B, M, 2) at once (the same arrays)."""
    points = np.asarray(points, dtype=np.float64)
    simple, area = _simple_rings(points)
    # a simple ring's |area| is at least 1e-9, far from where the two sums' rounding could flip its sign
    return [None if not s else (p if a > 0 else p[::-1]) for p, s, a in zip(points, simple, area, strict=True)]


def _contour_rings(
    points: np.ndarray, alphas: np.ndarray
) -> tuple[list[np.ndarray | None], dict[int, tuple[Triangulation | None, float | None]]]:
    """:func:`contour_rings`, with the triangulation and α_f of the formations that took the exact path."""
    points = np.asarray(points, dtype=np.float64)
    alphas = np.broadcast_to(np.asarray(alphas, dtype=np.float64), (len(points),))
    out: list[np.ndarray | None] = [None] * len(points)
    ordered = np.flatnonzero(alphas < 0)
    for i, ring in zip(ordered, ordered_rings(points[ordered]), strict=True):
        out[i] = ring
    hull = np.flatnonzero(alphas == 0)
    rest = [int(i) for i in np.flatnonzero(alphas > 0)]
    for i, ring in zip(hull, _convex_hull_rings(points[hull]), strict=True):
        if ring is None:
            rest.append(int(i))
        else:
            out[i] = ring
    extras: dict[int, tuple[Triangulation | None, float | None]] = {}
    tris = triangulate_many([points[n] for n in rest])
    have = [i for i, t in enumerate(tris) if t is not None]
    # the shape at α itself, for all of them at once; where it is no simple polygon: the shape at α_f
    loops = _simple_polygons([tris[i] for i in have], [kept_triangles(tris[i], float(alphas[rest[i]])) for i in have])  # type: ignore[misc, arg-type]
    at_alpha = dict(zip(have, loops, strict=True))
    split = [i for i in have if at_alpha[i] is None]
    split_tris: list[Triangulation] = [tris[i] for i in split]  # type: ignore[misc]
    limits = _alpha_limits(split_tris) if split else np.zeros(0)
    at_limit = dict(zip(split, _simple_polygons(split_tris, [kept_triangles(t, float(a)) for t, a in zip(split_tris, limits, strict=True)]), strict=True))
    limit_of = dict(zip(split, limits.tolist(), strict=True))
    for k, (n, tri) in enumerate(zip(rest, tris, strict=True)):
        a_f: float | None = None
        if tri is None:
            out[n], a_f = None, 0.0
        elif at_alpha[k] is not None:
            out[n] = tri.points[at_alpha[k]]
        else:
            a_f, loop = limit_of[k], at_limit[k]
            # (None cannot happen: α_f is at most the convex hull's α, always simple; see _contour_loop)
            out[n] = tri.points[loop if loop is not None else boundary_loops(tri.simplices)[0]]
        extras[n] = (tri, a_f)
    return out, extras


def contour_rings(points: np.ndarray, alphas: np.ndarray) -> list[np.ndarray | None]:
    """:func:`contour_ring` of a population (points (B, M, 2), alphas (B,)) at once: the same rings,
    each with the same vertices in the same (CCW) order, though a ring may start at another vertex.
    Ordered formations are checked all together, convex hulls (α = 0) wrapped all together; the rest
    (and any degenerate hull) take the exact per-formation path."""
    return _contour_rings(points, alphas)[0]


class ContourMemo:
    """Contours and α_f of the formations a search has already met, so that what survives from one
    iteration to the next (the kept best, the formation at its own α_f) is not worked out again.
    Keys are the exact points and α; values are what :func:`contour_rings` and :func:`alpha_limit`
    return (a ring may start at another vertex than :func:`contour_ring`'s)."""

    def __init__(self) -> None:
        self._rings: dict[bytes, np.ndarray | None] = {}
        self._alpha_f: dict[bytes, float] = {}
        self._tri: dict[bytes, Triangulation | None] = {}

    @staticmethod
    def key(points: np.ndarray, alpha: float) -> bytes:
        """The memo key of one formation (M, 2) at ``alpha``."""
        return np.ascontiguousarray(points, dtype=np.float64).tobytes() + np.float64(alpha).tobytes()

    def rings(self, points: np.ndarray, alphas: np.ndarray) -> list[np.ndarray | None]:
        """:func:`contour_rings` of a population (B, M, 2), (B,), from the memo where known."""
        points = np.asarray(points, dtype=np.float64)
        alphas = np.broadcast_to(np.asarray(alphas, dtype=np.float64), (len(points),))
        keys = [self.key(p, a) for p, a in zip(points, alphas, strict=True)]
        missing = list({k: i for i, k in reversed(list(enumerate(keys))) if k not in self._rings}.values())
        if missing:
            fresh, extras = _contour_rings(points[missing], alphas[missing])
            for n, (i, ring) in enumerate(zip(missing, fresh, strict=True)):
                self._rings[keys[i]] = ring
                if n in extras:  # keep what α_f of these points will need
                    tri, a_f = extras[n]
                    pkey = keys[i][:-8]
                    self._tri[pkey] = tri
                    if a_f is not None:
                        self._alpha_f[pkey] = a_f
        return [self._rings[k] for k in keys]

    def ring(self, points: np.ndarray, alpha: float) -> np.ndarray | None:
        """The contour of one formation (see :meth:`rings`)."""
        return self.rings(np.asarray(points)[None], np.array([alpha]))[0]

    def alpha_limits(self, points: np.ndarray) -> np.ndarray:
        """:func:`alpha_limit` of formations (B, M, 2), from the memo (or the triangulations their
        contours used) where known, the rest triangulated together: (B,) float64."""
        keys = [np.ascontiguousarray(p, dtype=np.float64).tobytes() for p in points]
        todo = [n for n, k in enumerate(keys) if k not in self._alpha_f and k not in self._tri]
        for n, tri in zip(todo, triangulate_many([points[n] for n in todo]), strict=True):
            self._tri[keys[n]] = tri
        fresh = list(dict.fromkeys(k for k in keys if k not in self._alpha_f))
        for k in fresh:
            if self._tri[k] is None:
                self._alpha_f[k] = 0.0
        known = [k for k in fresh if self._tri[k] is not None]
        if known:
            self._alpha_f.update(zip(known, _alpha_limits([self._tri[k] for k in known]).tolist(), strict=True))  # type: ignore[misc]
        return np.array([self._alpha_f[k] for k in keys], dtype=np.float64)

    def alpha_limit(self, points: np.ndarray) -> float:
        """:func:`alpha_limit` of one formation, from the memo (or its triangulation) where known."""
        k = np.ascontiguousarray(points, dtype=np.float64).tobytes()
        if k not in self._alpha_f:
            if k in self._tri:
                tri = self._tri[k]
                self._alpha_f[k] = 0.0 if tri is None else _alpha_limit(tri)
            else:
                self._alpha_f[k] = alpha_limit(points)
        return self._alpha_f[k]
