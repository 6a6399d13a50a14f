"""Catmull-Clark subdivision surfaces (closed polygon meshes): the limit surface.

After two Catmull-Clark steps every face is a quad and every extraordinary vertex (valence
other than 4) is isolated. A quad whose four corners have valence 4 is, in the limit, exactly
the uniform bicubic B-spline patch of its 4 x 4 neighbourhood: converted exactly to Bezier.
The quads touching an extraordinary vertex are subdivided further, locally (only a few rings
of faces around each such vertex are kept per level): at each level the three children that
do not touch it are regular and emitted exactly, the one that does is refined again. After
``levels`` extra levels the remaining tiny quads (n around a vertex of valence n) are filled
by bicubic patches (:func:`_fill`, Loop and Schaefer's "geometry patch" of approximate
Catmull-Clark): their two edges away from the vertex are copied from the exact neighbouring
patches and the two through it are computed the same way on both sides, so the surface is
watertight (neighbouring pieces share every edge to rounding). The stated error, reported by
`raytrace info`, is the largest distance found between a fill patch and points of the limit
surface inside it (the limit positions of the vertices two steps finer); Stam's exact
evaluation would not give Bezier pieces for the intersector.
"""

from __future__ import annotations

import numpy as np

from .bezier import homogeneous
from .pack import Piece

_BSPLINE_TO_BEZIER = np.array([[1, 4, 1, 0], [0, 4, 2, 0], [0, 2, 4, 0], [0, 1, 4, 1]]) / 6.0
_RINGS = 4  # rings of faces kept around each extraordinary vertex per level


class MeshError(ValueError):
    """A mesh the Catmull-Clark construction cannot use (the message says why)."""


class QuadMesh:
    def __init__(self, verts: np.ndarray, faces: list[tuple[int, ...]],
                 valence: np.ndarray | None = None) -> None:
        """A polygon mesh; with ``valence`` given (a mesh made by a step from a checked one),
        the directed-edge table is built only when first asked for."""
        self.verts = verts
        self.faces = faces
        self._edge_face: dict[tuple[int, int], int] | None = None
        self._faces_at: dict[int, list[int]] | None = None
        if valence is None:
            self._edges()
        else:
            self.valence = valence

    @property
    def edge_face(self) -> dict[tuple[int, int], int]:
        """Directed edge (a, b) -> the face it belongs to."""
        if self._edge_face is None:
            self._edges()
        return self._edge_face

    def faces_at(self, a: int) -> list[int]:
        """The faces with corner a, in increasing order (a table made on first use)."""
        if self._faces_at is None:
            self._faces_at = {}
            for f, face in enumerate(self.faces):
                for x in face:
                    self._faces_at.setdefault(x, []).append(f)
        return self._faces_at.get(a, [])

    def _edges(self) -> None:
        faces = self.faces
        self._edge_face = {}
        for f, face in enumerate(faces):
            for i, a in enumerate(face):
                b = face[(i + 1) % len(face)]
                if (a, b) in self._edge_face:
                    raise MeshError(f"edge {a}-{b} is used twice in the same direction: "
                                    "faces must be oriented consistently, each edge shared "
                                    "by exactly two faces")
                self._edge_face[(a, b)] = f
        self.valence = np.zeros(len(self.verts), dtype=np.int64)
        for a, _ in self._edge_face:
            self.valence[a] += 1

    def boundary(self) -> list[tuple[int, int]]:
        return [(a, b) for (a, b) in self.edge_face if (b, a) not in self.edge_face]


def _step(mesh: QuadMesh, complete: set[int] | None = None):
    """One Catmull-Clark step. Returns (new mesh, children: face -> list of (corner vertex,
    child face index)). Points whose stencil leaves the mesh (a local patch of faces) are
    computed from what is there and must not be used."""
    v, faces = mesh.verts, mesh.faces
    fpts = np.array([v[list(f)].mean(axis=0) for f in faces])
    new_verts = list(fpts)
    edge_index: dict[tuple[int, int], int] = {}
    for (a, b), f in mesh.edge_face.items():
        key = (min(a, b), max(a, b))
        if key in edge_index:
            continue
        g = mesh.edge_face.get((b, a))
        if g is None:
            pt = 0.5 * (v[a] + v[b])
        else:
            pt = 0.25 * (v[a] + v[b] + fpts[f] + fpts[g])
        edge_index[key] = len(new_verts)
        new_verts.append(pt)
    # vertex points: (F + 2R + (n - 3) P) / n
    nv = len(v)
    fsum = np.zeros((nv, 3))
    fcount = np.zeros(nv)
    for f, face in enumerate(faces):
        for a in face:
            fsum[a] += fpts[f]
            fcount[a] += 1
    rsum = np.zeros((nv, 3))
    rcount = np.zeros(nv)
    for (a, b) in edge_index:
        mid = 0.5 * (v[a] + v[b])
        rsum[a] += mid
        rsum[b] += mid
        rcount[a] += 1
        rcount[b] += 1
    vert_index = {}
    for a in range(nv):
        if fcount[a] == 0:
            continue
        n = rcount[a]
        pt = (fsum[a] / fcount[a] + 2 * rsum[a] / rcount[a] + (n - 3) * v[a]) / n
        vert_index[a] = len(new_verts)
        new_verts.append(pt)
    new_faces = []
    children: dict[int, list[tuple[int, int]]] = {}
    for f, face in enumerate(faces):
        k = len(face)
        for i, a in enumerate(face):
            nxt, prv = face[(i + 1) % k], face[i - 1]
            quad = (vert_index[a], edge_index[(min(a, nxt), max(a, nxt))], f,
                    edge_index[(min(a, prv), max(a, prv))])
            children.setdefault(f, []).append((a, len(new_faces)))
            new_faces.append(quad)
    return QuadMesh(np.array(new_verts), new_faces), children


def _step_closed(mesh: QuadMesh) -> QuadMesh:
    """:func:`_step` of a closed mesh on arrays: the same points by the same operations in the
    same order (sums accumulated face by face and edge by edge, as the loops do), so the
    result is bit-identical; about 10x faster on a mesh of 100,000 faces."""
    v, faces = mesh.verts, mesh.faces
    nv, nf = len(v), len(faces)
    sizes = np.fromiter((len(f) for f in faces), dtype=np.int64, count=nf)
    if sizes.max() >= 8:  # (numpy sums 8 or more rows pairwise: keep the loops' order)
        return _step(mesh)[0]
    flat = np.fromiter((a for f in faces for a in f), dtype=np.int64, count=int(sizes.sum()))
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    owner = np.repeat(np.arange(nf), sizes)
    corner = np.arange(len(flat)) - first[owner]
    nxt = flat[first[owner] + (corner + 1) % sizes[owner]]
    fpts = np.empty((nf, 3))  # face points: the mean of the corners, summed in order
    for k in np.unique(sizes):
        rows = np.flatnonzero(sizes == k)
        acc = v[flat[first[rows]]].copy()
        for i in range(1, k):
            acc = acc + v[flat[first[rows] + i]]
        fpts[rows] = acc / k
    # edges in order of first use (directed edge i runs flat[i] -> nxt[i], in face owner[i])
    directed = flat * nv + nxt
    order = np.argsort(directed, kind="stable")
    other = np.searchsorted(directed[order], nxt * nv + flat)
    if np.any(other >= len(order)) or np.any(directed[order[np.minimum(
            other, len(order) - 1)]] != nxt * nv + flat):
        return _step(mesh)[0]  # (an open edge: the loops handle it)
    opposite = owner[order[other]]
    undirected = np.minimum(flat, nxt) * nv + np.maximum(flat, nxt)
    keys, first_use = np.unique(undirected, return_index=True)
    used = np.sort(first_use)  # the edges' directed uses, in the order they are met
    edge_of_key = np.empty(len(keys), dtype=np.int64)
    edge_of_key[np.argsort(first_use, kind="stable")] = np.arange(len(keys))
    ea, eb = flat[used], nxt[used]
    epts = 0.25 * (v[ea] + v[eb] + fpts[owner[used]] + fpts[opposite[used]])
    # vertex points: (F + 2R + (n - 3) P) / n
    fsum = np.zeros((nv, 3))
    np.add.at(fsum, flat, fpts[owner])
    fcount = np.bincount(flat, minlength=nv).astype(np.float64)
    lo, hi = np.minimum(ea, eb), np.maximum(ea, eb)
    mid = 0.5 * (v[lo] + v[hi])
    rsum = np.zeros((nv, 3))
    np.add.at(rsum, np.stack([lo, hi], axis=1).ravel(), np.repeat(mid, 2, axis=0))
    rcount = np.bincount(np.concatenate([lo, hi]), minlength=nv).astype(np.float64)
    has = np.flatnonzero(fcount > 0)
    n = rcount[has][:, None]
    vpts = (fsum[has] / fcount[has][:, None] + 2 * rsum[has] / n + (n - 3) * v[has]) / n
    vert_index = np.full(nv, -1, dtype=np.int64)
    vert_index[has] = nf + len(keys) + np.arange(len(has))
    edge_index = nf + edge_of_key[np.searchsorted(keys, undirected)]  # of flat -> nxt
    edge_prev = edge_index[first[owner] + (corner - 1) % sizes[owner]]  # of prv -> flat
    quads = np.stack([vert_index[flat], edge_index, owner, edge_prev], axis=1)
    verts = np.concatenate([fpts, epts, vpts])
    return QuadMesh(verts, list(map(tuple, quads.tolist())),
                    np.bincount(quads.ravel(), minlength=len(verts)).astype(np.int64))


def _grid(mesh: QuadMesh, f: int) -> np.ndarray | None:
    """The 4 x 4 vertex grid around quad f (all corners of valence 4), or None."""
    v0, v1, v2, v3 = mesh.faces[f]
    g = np.full((4, 4), -1, dtype=np.int64)
    g[1, 1], g[2, 1], g[2, 2], g[1, 2] = v0, v1, v2, v3

    def across(a, b):  # the face on the other side of directed edge a -> b: [b, a, p, q]
        h = mesh.edge_face.get((b, a))
        if h is None or len(mesh.faces[h]) != 4:
            return None
        face = mesh.faces[h]
        i = face.index(b)
        return face[(i + 2) % 4], face[(i + 3) % 4]  # p (next to a), q (next to b)

    sides = [((v0, v1), (1, 0), (2, 0)), ((v1, v2), (3, 1), (3, 2)),
             ((v2, v3), (2, 3), (1, 3)), ((v3, v0), (0, 2), (0, 1))]
    for (a, b), pa, pb in sides:
        r = across(a, b)
        if r is None:
            return None
        g[pa], g[pb] = r
    corners = [((1, 0), (1, 1), (0, 0)), ((3, 1), (2, 1), (3, 0)),
               ((2, 3), (2, 2), (3, 3)), ((0, 2), (1, 2), (0, 3))]
    for edge_from, centre, target in corners:
        r = across(g[centre], g[edge_from])  # the diagonal face at that corner
        if r is None:
            return None
        g[target] = r[1]  # [edge_from, centre, next to centre, the corner]
    return g


def _regular_grids(mesh: QuadMesh) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_grid` of every face at once, for a mesh of quads: (faces whose grid exists and
    whose corners all have valence 4, their (F, 4, 4) vertex grids), in face order (the same
    lookups on arrays: directed edges found by sorted keys instead of the dictionary)."""
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 4)
    nv = max(len(mesh.verts), 1)
    keys = (faces * nv + np.roll(faces, -1, axis=1)).ravel()  # edge face[i] -> face[i + 1]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    ok = np.all(mesh.valence[faces] == 4, axis=1)

    def across(a, b):  # the other face of directed edge a -> b, [b, a, p, q]: (p, q)
        want = b * nv + a
        at = np.minimum(np.searchsorted(sorted_keys, want), len(sorted_keys) - 1)
        found = sorted_keys[at] == want
        h, i = np.divmod(order[at], 4)  # face h, edge from its corner i (= b)
        return faces[h, (i + 2) % 4], faces[h, (i + 3) % 4], found

    g = np.full((len(faces), 4, 4), -1, dtype=np.int64)
    v0, v1, v2, v3 = faces.T
    g[:, 1, 1], g[:, 2, 1], g[:, 2, 2], g[:, 1, 2] = v0, v1, v2, v3
    sides = [((v0, v1), (1, 0), (2, 0)), ((v1, v2), (3, 1), (3, 2)),
             ((v2, v3), (2, 3), (1, 3)), ((v3, v0), (0, 2), (0, 1))]
    for (a, b), pa, pb in sides:
        p, q, found = across(a, b)
        ok &= found
        g[:, pa[0], pa[1]], g[:, pb[0], pb[1]] = p, q
    corners = [((1, 0), (1, 1), (0, 0)), ((3, 1), (2, 1), (3, 0)),
               ((2, 3), (2, 2), (3, 3)), ((0, 2), (1, 2), (0, 3))]
    for edge_from, centre, target in corners:
        _, q, found = across(g[:, centre[0], centre[1]], g[:, edge_from[0], edge_from[1]])
        ok &= found
        g[:, target[0], target[1]] = q
    regular = np.flatnonzero(ok)
    return regular, g[regular]


def _bezier_from_grids(points: np.ndarray) -> np.ndarray:
    """:func:`_bezier_from_grid` of a stack (F, 4, 4, 3) of grids: the same sum, term by term
    in the order einsum takes them ((m_ai m_bj) p_ij, i then j), so bit-identical to it."""
    m = _BSPLINE_TO_BEZIER
    grid = [[np.ascontiguousarray(points[:, i, j]) for j in range(4)] for i in range(4)]
    out = np.empty((len(points), 4, 4, 3))
    for a in range(4):
        for b in range(4):
            acc = np.zeros((len(points), 3))
            for i in range(4):
                for j in range(4):
                    acc += (m[a, i] * m[b, j]) * grid[i][j]
            out[:, a, b] = acc
    return out


def _bezier_from_grid(points: np.ndarray) -> np.ndarray:
    m = _BSPLINE_TO_BEZIER
    return np.einsum("ai,bj,ijk->abk", m, m, points)


def _limit_position(mesh: QuadMesh, a: int) -> np.ndarray:
    """Limit point of vertex a: (n^2 P + 4 sum(edge neighbours) + sum(diagonals)) / (n (n+5))."""
    n = int(mesh.valence[a])
    edge_sum = np.zeros(3)
    diag_sum = np.zeros(3)
    for f in mesh.faces_at(a):  # (the faces of its outgoing edges, in the edges' order)
        face = mesh.faces[f]
        i = face.index(a)
        edge_sum += mesh.verts[face[(i + 1) % 4]]
        diag_sum += mesh.verts[face[(i + 2) % 4]]
    return (n * n * mesh.verts[a] + 4 * edge_sum + diag_sum) / (n * (n + 5))


_CORNER = ((0, 0), (3, 0), (3, 3), (0, 3))  # Bezier corner of a regular quad's vertex k


def _interior(mesh: QuadMesh, face: tuple[int, ...], k: int) -> np.ndarray:
    """The geometry patch's interior control point of quad ``face`` next to its corner k:
    (n v + 2 (both edge neighbours) + diagonal) / (n + 5), for v of valence n (for n = 4 the
    uniform B-spline's Bezier point). A function of the face and k alone, so the two quads
    that share an edge get the same bits for it."""
    v = mesh.verts
    n = int(mesh.valence[face[k]])
    return (n * v[face[k]] + 2 * v[face[(k + 1) % 4]] + 2 * v[face[k - 1]]
            + v[face[(k + 2) % 4]]) / (n + 5)


def _fill(mesh: QuadMesh, face: tuple[int, ...], pieces: list[Piece],
          emitted: dict[int, int]) -> np.ndarray:
    """The bicubic net (4, 4, 3) of quad ``face`` = (a, b, c, d) of ``mesh`` at an
    extraordinary vertex a (u runs a -> b, v runs a -> d; b, c, d have valence 4), watertight
    with its neighbours: the edges b-c and d-c are copied from the exact patches across them
    (``emitted``: face of ``mesh`` -> index in ``pieces``); on the edges a-b and a-d each
    inner point is the mean of the two quads' interior points beside it (the same sum in
    either quad); the corner a is the limit position; the interior points are
    :func:`_interior`. On a regular quad this is exactly its B-spline patch."""
    a, b, c, d = face
    out = np.empty((4, 4, 3))
    for k, (i, j) in enumerate(((1, 1), (2, 1), (2, 2), (1, 2))):
        out[i, j] = _interior(mesh, face, k)
    out[0, 0] = _limit_position(mesh, a)
    for (x, y), across, row in (((b, c), (c, b), [(3, 0), (3, 1), (3, 2), (3, 3)]),
                                ((d, c), (d, c), [(0, 3), (1, 3), (2, 3), (3, 3)])):
        h = mesh.edge_face.get(across)  # (the quad's own edges run b -> c and c -> d)
        if h not in emitted:
            raise MeshError("internal: a quad at an extraordinary vertex lacks the exact "
                            "patch beside it")
        other = mesh.faces[h]
        p0, p1 = np.array(_CORNER[other.index(x)]), np.array(_CORNER[other.index(y)])
        net = pieces[emitted[h]].cp
        for t, at in enumerate(row):
            i, j = p0 + (p1 - p0) * t // 3
            out[at] = net[i, j, :3]
    for x, k, inner in ((b, 1, [(1, 0), (2, 0)]), (d, 3, [(0, 1), (0, 2)])):
        h = mesh.edge_face[(x, a)] if k == 1 else mesh.edge_face[(a, x)]
        other = mesh.faces[h]  # the quad across the edge a-x, also at a
        for corner, at in zip((a, x), inner):
            mine = _interior(mesh, face, face.index(corner))
            theirs = _interior(mesh, other, other.index(corner))
            out[at] = 0.5 * (mine + theirs)
    return out


def _fill_error(local: QuadMesh, wanted: list[int], fills: list[np.ndarray]) -> float:
    """Largest distance from the limit positions of the vertices two steps finer inside each
    quad of ``wanted`` (5 x 5 points of the limit surface) to the nearest point of its fill
    patch (a grid search, then Gauss-Newton steps on the patch, clamped to its square)."""
    from .bezier import first_derivatives, patch_point

    # those limit positions depend only on the faces touching the quads (two steps' stencils)
    near = _local(local, {x for f in wanted for x in local.faces[f]}, 1)
    index = {face: i for i, face in enumerate(near.faces)}
    local, wanted = near, [index[local.faces[f]] for f in wanted]
    once, first = _step(local)
    twice, second = _step(once)
    error = 0.0
    g = np.linspace(0.0, 1.0, 17)
    gu, gv = np.meshgrid(g, g, indexing="ij")
    for f, cp in zip(wanted, fills):
        net = homogeneous(cp)
        quads = [q for _, child in first[f] for _, q in second[child]]
        ids = sorted({x for q in quads for x in twice.faces[q]})
        targets = np.array([_limit_position(twice, x) for x in ids])
        grid = patch_point(net, gu, gv).reshape(-1, 3)
        start = np.argmin(np.linalg.norm(grid[None] - targets[:, None], axis=2), axis=1)
        u, v = gu.ravel()[start], gv.ravel()[start]
        for _ in range(8):
            su, sv = first_derivatives(net, u, v)
            r = targets - patch_point(net, u, v)
            jac = np.stack([su, sv], axis=2)  # (k, 3, 2)
            normal = np.einsum("kia,kib->kab", jac, jac)
            rhs = np.einsum("kia,ki->ka", jac, r)
            # (2 x 2 solves by hand: where a patch is degenerate, e.g. a mesh whose vertices
            # coincide, the normal matrix is singular and that point keeps its (u, v); the
            # distance found is still an upper bound of the nearest one)
            a, b, c = normal[:, 0, 0], normal[:, 0, 1], normal[:, 1, 1]
            det = a * c - b * b
            solvable = det > 1e-24 * (a + c) ** 2
            det = np.where(solvable, det, 1.0)
            du = np.where(solvable[:, None], np.stack(
                [(c * rhs[:, 0] - b * rhs[:, 1]) / det, (a * rhs[:, 1] - b * rhs[:, 0]) / det],
                axis=1), 0.0)
            u, v = np.clip(u + du[:, 0], 0.0, 1.0), np.clip(v + du[:, 1], 0.0, 1.0)
        dist = np.linalg.norm(targets - patch_point(net, u, v), axis=1)
        error = max(error, float(dist.max()))
    return error


def _local(mesh: QuadMesh, seeds: set[int], rings: int) -> QuadMesh:
    """The faces within ``rings`` rings of the given vertices, as a mesh of its own."""
    vert_faces: dict[int, list[int]] = {}
    for f, face in enumerate(mesh.faces):
        for a in face:
            vert_faces.setdefault(a, []).append(f)
    keep: set[int] = set()
    frontier = set(seeds)
    for _ in range(rings):
        new = {f for a in frontier for f in vert_faces.get(a, [])} - keep
        keep |= new
        frontier = {a for f in new for a in mesh.faces[f]}
    order = sorted(keep)
    return QuadMesh(mesh.verts, [mesh.faces[f] for f in order])


def catmull_clark(verts, faces, levels: int) -> tuple[list[Piece], float]:
    """Bezier pieces of the limit surface and the stated error near extraordinary vertices."""
    mesh = QuadMesh(np.asarray(verts, dtype=np.float64), [tuple(f) for f in faces])
    if mesh.boundary():
        a, b = mesh.boundary()[0]
        raise MeshError(f"the mesh is open (edge {a}-{b} has one face); Catmull-Clark "
                        "surfaces are supported for closed meshes")
    for _ in range(2):
        mesh = _step_closed(mesh)
    regular, grids = _regular_grids(mesh)  # (all faces are quads after two steps)
    nets = homogeneous(_bezier_from_grids(mesh.verts[grids]))
    pieces: list[Piece] = [Piece(nets[k], patch=k) for k in range(len(regular))]
    is_regular = np.zeros(len(mesh.faces), dtype=bool)
    is_regular[regular] = True
    irregular = np.flatnonzero(~is_regular).tolist()
    evs = set(np.flatnonzero(mesh.valence != 4).tolist())
    emitted = dict(zip(regular.tolist(), range(len(regular))))  # face of mesh -> its piece
    error = 0.0
    for level in range(levels + 1):
        if not irregular:
            break
        local = _local(mesh, evs, _RINGS)
        index = {face: i for i, face in enumerate(local.faces)}
        wanted = [index[mesh.faces[f]] for f in irregular]
        if level == levels:
            fills = [_fill(mesh, local.faces[f], pieces, emitted) for f in wanted]
            error = _fill_error(local, wanted, fills)
            pieces.extend(Piece(homogeneous(cp), patch=len(pieces) + k)
                          for k, cp in enumerate(fills))
            break
        nxt, children = _step(local)
        new_irregular = []
        emitted = {}
        for f in wanted:
            for corner, child in children[f]:
                if local.valence[corner] != 4:
                    new_irregular.append(child)
                    continue
                g = _grid(nxt, child)
                if g is None:
                    raise MeshError("internal: a regular child quad lacks its neighbourhood")
                emitted[child] = len(pieces)
                pieces.append(Piece(homogeneous(_bezier_from_grid(nxt.verts[g])),
                                    patch=len(pieces)))
        evs = {nxt.faces[c][0] for c in new_irregular}  # a child quad starts at its corner
        mesh, irregular = nxt, new_irregular
    return pieces, error
