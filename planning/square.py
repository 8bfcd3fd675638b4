"""The 10 cm square of thesis sec 7.1 and the path-error metric (distance to the orbit)."""

import dataclasses as dc

import numpy as np


@dc.dataclass
class SquareConfig:
    # Wrist-centre start, m, robot base frame (sec 7.1: x = 0.45, y = 0, z = 0.13).
    start: list[float] = dc.field(default_factory=lambda: [0.45, 0.0, 0.13])
    side: float = 0.1  # m
    # Side directions in order; the thesis' generators are +x, +y, -x, -y (figs 5.1-5.4).
    directions: list[list[float]] = dc.field(
        default_factory=lambda: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0],
                                 [0.0, -1.0, 0.0]])
    # q4..q6 held during the square. Joint 5 is "flipped up" so the tool faces the
    # camera (sec 7.1); at this low pose a vertical tool would need q5 = -3.3 rad,
    # beyond Table 2.2's -2.0071, so the tool is tilted up as far as the limit allows
    # with 0.1 rad margin: it then points forward, 8 degrees above horizontal.
    wrist_angles: list[float] = dc.field(default_factory=lambda: [0.0, -1.9, 0.0])

    def corners(self) -> np.ndarray:
        """The square's vertices in order, first = last (closed polyline), shape (5, 3)."""
        pts = [np.asarray(self.start, float)]
        for u in self.directions:
            u = np.asarray(u, float)
            pts.append(pts[-1] + self.side * u / np.linalg.norm(u))
        return np.array(pts)

    def sides(self):
        """(start point, unit direction) of each side."""
        c = self.corners()
        return [(c[i], (c[i + 1] - c[i]) / self.side) for i in range(len(self.directions))]


# Segments searched exactly per point, nearest midpoints first (closest_on_polyline).
CANDIDATE_SEGMENTS = 32


def closest_on_polyline(points, vertices):
    """Closest point of the polyline through vertices (K, 3) to each point (M, 3).

    Returns (distance (M,), closest point (M, 3)). The distance is the thesis' path
    error (eq 7.3, "the distance to the orbit"): it does not care *when* the tool
    passes, only how far it is from the nominal path.

    Exact, without trying every segment for every point: a k-d tree (scipy) finds the
    CANDIDATE_SEGMENTS segments whose midpoints are nearest. Any other segment j is at
    least |p - m_j| - L_j / 2 >= d_k - max(L) / 2 away (d_k: the farthest candidate's
    midpoint), so where the best candidate is within that bound it is the closest
    segment; the points where it is not are searched over every segment. Ties go to the
    lowest segment index, as in a search over all of them.
    """
    from scipy.spatial import cKDTree

    p = np.atleast_2d(np.asarray(points, float))
    v = np.asarray(vertices, float)
    a, b = v[:-1], v[1:]
    if len(a) <= CANDIDATE_SEGMENTS:
        return _closest_on_segments(p, a, b)
    ab = b - a
    k = CANDIDATE_SEGMENTS
    reach, near = cKDTree(0.5 * (a + b)).query(p, k=k)
    near = np.sort(near, axis=1)  # index order: argmin then breaks ties as the full search
    best, foot = _closest_of(p, a[near], ab[near])
    half = 0.5 * np.sqrt(np.einsum("ij,ij->i", ab, ab)).max()
    unsure = best > reach[:, -1] - half
    if unsure.any():
        best[unsure], foot[unsure] = _closest_on_segments(p[unsure], a, b)
    return best, foot


def _closest_of(p, a, ab):
    """Per point (M, 3), the closest of its own segments a + t ab (each (M, S, 3)):
    (distance, foot), the first of equals."""
    ab2 = np.maximum(np.einsum("mkj,mkj->mk", ab, ab), 1e-300)
    t = np.clip(np.einsum("mkj,mkj->mk", p[:, None, :] - a, ab) / ab2, 0.0, 1.0)
    closest = a + t[..., None] * ab
    d = np.linalg.norm(p[:, None, :] - closest, axis=-1)
    j = d.argmin(axis=1)
    rows = np.arange(len(j))
    return d[rows, j], closest[rows, j]


def _closest_on_segments(p, a, b):
    """The closest point of every segment a_i b_i to each point: all segments, in chunks
    (the same formula as `_closest_of`, each chunk's points against every segment)."""
    ab = b - a
    best = np.full(len(p), np.inf)
    foot = np.full(p.shape, np.nan)
    chunk = max(1, 2_000_000 // max(len(a), 1))
    for i in range(0, len(p), chunk):
        m = len(p[i:i + chunk])
        best[i:i + chunk], foot[i:i + chunk] = _closest_of(
            p[i:i + chunk], np.broadcast_to(a, (m, *a.shape)), np.broadcast_to(ab, (m, *ab.shape)))
    return best, foot


def distance_to_polyline(points, vertices) -> np.ndarray:
    return closest_on_polyline(points, vertices)[0]


def path_error_summary(errors, side_index, num_sides) -> dict:
    """Max and RMS of the path error, overall and per side (samples with side >= 0)."""
    errors = np.asarray(errors, float)
    side_index = np.asarray(side_index)
    ok = np.isfinite(errors)

    def stats(mask):
        e = errors[mask & ok]
        if e.size == 0:
            return {"max_m": float("nan"), "rms_m": float("nan"), "samples": 0}
        return {"max_m": float(e.max()), "rms_m": float(np.sqrt(np.mean(e**2))),
                "samples": int(e.size)}

    moving = side_index >= 0
    return {
        "overall": stats(moving),
        "per_side": [stats(side_index == k) for k in range(num_sides)],
    }
