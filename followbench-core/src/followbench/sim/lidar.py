"""2D LiDAR: exact ray casting against polygon edges, circle obstacles and people's disks.

Beams are spaced over ``[-fov/2, fov/2)`` in the robot frame (:meth:`LidarSpec.angles`);
beam ``k`` points at ``theta - fov/2 + k * fov / beams`` in the world frame.

Algorithm (exact, vectorised, no per-beam loop): every object within range is reduced to
the arc of directions it covers seen from the sensor (a disk: ``phi +- asin(r/d)``; a
segment: the arc between its endpoints). Because beams are evenly spaced, the beams that
can hit an object are a contiguous index range, found with two ``floor``/``ceil`` calls.
Only those (beam, object) pairs are intersected exactly (ray-circle: ``t = tca -
sqrt(r^2 - d_perp^2)``; ray-segment: ``t = cross(a - p, e) / cross(d, e)``), and
``numpy.minimum.at`` keeps the nearest hit per beam. The work is proportional to the
number of beam/object overlaps, not beams x objects.

Ranges are clipped to ``[range_min_m, range_max_m]``; ``range_max_m`` means no return. A
beam starting inside a disk returns 0 (then ``range_min_m``). Noise (Gaussian, std
``noise_std_m``) is added to beams with a return; dropout replaces a beam with
``range_max_m`` with probability ``dropout``. Both draw a fixed number of variates per
scan from the rng passed in (the episode's sensor stream), independent of the geometry.
"""

from __future__ import annotations

import math

import numpy as np

from followbench.sim.world import StaticWorld
from followbench.types import FloatArray, LidarScan, LidarSpec

__all__ = ["Lidar", "covered_arcs_circles", "covered_arcs_segments"]

_TWO_PI = 2.0 * math.pi
_EPS_BEAM = 1e-9  # beams within this many beam spacings of an arc's edge are tested


def covered_arcs_circles(x: float, y: float, circles: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Arc of directions covered by each disk seen from (x, y): start angle (rad, any
    branch), width (rad, ``2 asin(r/d)``; ``2 pi`` when (x, y) is inside), and the centre
    distance ``d`` (m)."""
    fx = circles[:, 0] - x
    fy = circles[:, 1] - y
    d = np.hypot(fx, fy)
    phi = np.arctan2(fy, fx)
    with np.errstate(divide="ignore"):
        ratio = np.minimum(circles[:, 2] / d, 1.0)
    hw = np.arcsin(ratio)
    inside = d <= circles[:, 2]
    hw = np.where(inside, math.pi, hw)
    return phi - hw, 2.0 * hw, d


def covered_arcs_segments(x: float, y: float, segs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Arc of directions covered by each segment seen from (x, y): start angle (rad) and
    width (rad, in ``[0, pi]``)."""
    a1 = np.arctan2(segs[:, 0, 1] - y, segs[:, 0, 0] - x)
    a2 = np.arctan2(segs[:, 1, 1] - y, segs[:, 1, 0] - x)
    delta = (a2 - a1 + math.pi) % _TWO_PI - math.pi
    return a1 + np.minimum(delta, 0.0), np.abs(delta)


class Lidar:
    """A 2D LiDAR with the geometry of ``spec``; see the module docstring."""

    def __init__(self, spec: LidarSpec) -> None:
        self.spec = spec
        self.angles: FloatArray = spec.angles()
        self._beams = int(spec.beams)
        self._da = spec.fov_rad / spec.beams
        self._inv_da = 1.0 / self._da
        self._fov = spec.fov_rad
        self._full = abs(spec.fov_rad - _TWO_PI) < 1e-12
        self._base = np.asarray(self.angles, dtype=np.float64).copy()
        self._no_hit = np.full(self._beams, np.inf)  # copied for each cast (cheaper than np.full)

    # ---------------------------------------------------------------- pairs

    def _beam_pairs(
        self, start: FloatArray, width: FloatArray, theta: float, n_first: int
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """(beam index, object index) of every beam inside an object's arc, and how many
        of the pairs belong to the first ``n_first`` objects (they come first).

        An object with a negative width gets no pairs (that is how culled objects are
        dropped without compressing arrays)."""
        inv = self._inv_da
        u = (start - (theta - 0.5 * self._fov)) % _TWO_PI  # arc start relative to beam 0, [0, 2 pi)
        lo = np.ceil(u * inv - _EPS_BEAM)
        hi = np.floor((u + width) * inv + _EPS_BEAM)
        n = start.shape[0]
        idx = np.arange(n)
        if not self._full:
            # beams lie on [0, fov): keep [lo, min(hi, B-1)] and the arc one turn earlier
            # (which wraps past 2 pi back onto the first beams), [max(lo', 0), hi'].
            turn = _TWO_PI * inv
            lo_b = np.maximum(np.ceil(u * inv - turn - _EPS_BEAM), 0.0)
            hi_b = np.floor((u + width) * inv - turn + _EPS_BEAM)
            m = n_first
            lo = np.concatenate((lo[:m], lo_b[:m], lo[m:], lo_b[m:]))
            hi = np.minimum(np.concatenate((hi[:m], hi_b[:m], hi[m:], hi_b[m:])), self._beams - 1)
            idx = np.concatenate((idx[:m], idx[:m], idx[m:], idx[m:]))
            n_first_int = 2 * m
        else:
            n_first_int = n_first
        counts = np.maximum(hi - lo + 1.0, 0.0).astype(np.int64)
        ends = counts.cumsum()
        total = int(ends[-1]) if ends.shape[0] else 0
        split = int(ends[n_first_int - 1]) if n_first_int else 0
        obj = idx.repeat(counts)
        k = np.arange(total) + (lo.astype(np.int64) - ends + counts).repeat(counts)
        if self._full:
            k %= self._beams
        return k, obj, split

    # ---------------------------------------------------------------- casting

    def ranges(self, x: float, y: float, theta: float, segments: FloatArray, circles: FloatArray) -> FloatArray:
        """Exact noise-free hit distance per beam (m), ``inf`` where nothing is hit
        within ``range_max_m``; a writable array of shape (beams,)."""
        seg_cols = (segments[:, 0, 0], segments[:, 0, 1], segments[:, 1, 0], segments[:, 1, 1])
        return self._cast(x, y, theta, seg_cols, circles[:, 0], circles[:, 1], circles[:, 2])

    def _cast(
        self,
        x: float,
        y: float,
        theta: float,
        seg_cols: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
        cxs: FloatArray,
        cys: FloatArray,
        crs: FloatArray,
    ) -> FloatArray:
        """:meth:`ranges` with the segments as their end-point columns (ax, ay, bx, by)
        and the disks as centre x, centre y and radius columns."""
        rmax = self.spec.range_max_m
        out = self._no_hit.copy()
        nc, ns = crs.shape[0], seg_cols[0].shape[0]
        if nc + ns == 0:
            return out
        ang = self._base + theta
        cb, sb = np.cos(ang), np.sin(ang)
        starts, widths = [], []
        if nc:
            fx = cxs - x
            fy = cys - y
            r = crs
            d2 = fx * fx + fy * fy
            d = np.sqrt(d2)
            ratio = r / np.maximum(d, 1e-300)
            hw = np.arcsin(np.minimum(ratio, 1.0))
            hw[ratio >= 1.0] = math.pi  # the sensor is inside the disk: every beam
            hw[d - r > rmax] = -4.0  # culled: out of range
            starts.append(np.arctan2(fy, fx) - hw)
            widths.append(hw + hw)
            c_a = r * r - d2
        if ns:
            ax = seg_cols[0] - x
            ay = seg_cols[1] - y
            bx = seg_cols[2] - x
            by = seg_cols[3] - y
            ex = bx - ax
            ey = by - ay
            num = ax * ey - ay * ex  # cross(a - p, e): |num| / |e| is the line's distance
            a1 = np.arctan2(ay, ax)
            delta = (np.arctan2(by, bx) - a1 + math.pi) % _TWO_PI - math.pi
            width = np.abs(delta)
            # culled: the whole line is beyond range, or the segment points at the sensor
            width[(np.abs(num) > rmax * np.hypot(ex, ey)) | (width < 1e-12)] = -8.0
            starts.append(a1 + np.minimum(delta, 0.0))
            widths.append(width)
        start = np.concatenate(starts) if len(starts) > 1 else starts[0]
        width = np.concatenate(widths) if len(widths) > 1 else widths[0]
        k, j, split = self._beam_pairs(start, width, theta, nc)
        # hit distances of all (beam, object) pairs, then the nearest per beam (min is exact,
        # so one minimum.at over both kinds gives the same result as one per kind)
        parts = []
        if nc and split:
            kc, jc = k[:split], j[:split]
            q = fx[jc] * cb[kc] + fy[jc] * sb[kc]  # distance to the foot of the centre
            parts.append(q - np.sqrt(np.maximum(q * q + c_a[jc], 0.0)))
        if ns and split < k.shape[0]:
            ks, js = k[split:], j[split:] - nc
            q = ey[js] * cb[ks] - ex[js] * sb[ks]  # cross(d, e), non-zero inside the arc
            parts.append(num[js] / q)
        if parts:
            np.minimum.at(out, k, np.concatenate(parts) if len(parts) > 1 else parts[0])
        out[out > rmax] = np.inf
        np.maximum(out, 0.0, out=out)
        return out

    def scan(
        self,
        pose: FloatArray | tuple[float, float, float],
        static_world: StaticWorld,
        people_xy: FloatArray,
        people_r: FloatArray,
        rng: np.random.Generator | None = None,
    ) -> LidarScan:
        """Scan from ``pose`` = (x, y, theta) against the static world and the people's
        disks (``people_xy`` (N, 2), ``people_r`` (N,)). ``rng`` (the sensor stream) is
        needed only when the spec has noise or dropout."""
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        circles = static_world.circles
        people_xy = np.asarray(people_xy, dtype=np.float64).reshape(-1, 2)
        if circles.shape[0] and len(people_r):
            circles = np.concatenate((circles, np.column_stack((people_xy, people_r))))
        if circles.shape[0] or not len(people_r):
            cxs, cys, crs = circles[:, 0], circles[:, 1], circles[:, 2]
        else:
            cxs, cys, crs = people_xy[:, 0], people_xy[:, 1], np.asarray(people_r, dtype=np.float64)
        cols = static_world.cache.get("lidar")
        if cols is None:
            segs = static_world.segments
            cols = static_world.cache["lidar"] = tuple(
                np.ascontiguousarray(c) for c in (segs[:, 0, 0], segs[:, 0, 1], segs[:, 1, 0], segs[:, 1, 1])
            )
        r = self._cast(x, y, theta, cols, cxs, cys, crs)
        spec = self.spec
        rmax = spec.range_max_m
        if spec.noise_std_m > 0.0 or spec.dropout > 0.0:
            if rng is None:
                raise ValueError("Lidar.scan: an rng is needed for noise or dropout")
            hit = np.isfinite(r)
            if spec.noise_std_m > 0.0:
                noise = rng.normal(0.0, spec.noise_std_m, self._beams)
                r = np.where(hit, r + noise, r)
            if spec.dropout > 0.0:
                drop = rng.random(self._beams) < spec.dropout
                r = np.where(drop, np.inf, r)
        # clip to [range_min, range_max] in place: r is a fresh array here (same values as np.clip)
        np.maximum(r, spec.range_min_m, out=r)
        np.minimum(r, rmax, out=r)
        r.setflags(write=False)
        return LidarScan(angles=self.angles, ranges=r, range_max_m=rmax, range_min_m=spec.range_min_m)
