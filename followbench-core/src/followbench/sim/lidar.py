"""2D LiDAR: exact ray casting against polygon edges, circle obstacles and people's disks.

Beams are spaced over ``[-fov/2, fov/2)`` in the robot frame (:meth:`LidarSpec.angles`);
beam ``k`` points at ``theta - fov/2 + k * fov / beams`` in the world frame.

Algorithm (exact, vectorised, no per-beam loop): every object within range is reduced to
the arc of directions it covers seen from the sensor (a disk: ``phi +- asin(r/d)``; a
segment: the arc between its endpoints). Because beams are evenly spaced, the beams that
can hit an object are a contiguous index range, found with two ``floor``/``ceil`` calls
(widened by 1e-9 beam spacings against round-off, so the range is a superset). Only
those (beam, object) pairs are intersected exactly (ray-circle: ``t = tca - sqrt(r^2 -
d_perp^2)``; ray-segment: ``t = cross(a - p, e) / cross(d, e)``), and
``numpy.minimum.at`` keeps the nearest hit per beam. The work is proportional to the
number of beam/object overlaps, not beams x objects.

A segment is hit only where the ray really meets it: its end points lie on opposite sides
of the beam's line, or on it (``cross(d, a - p) * cross(d, b - p) <= 0``), ``t >= 0``,
and ``cross(d, e) != 0`` (a ray along the segment's line does not hit it: a collinear
overlap has zero width). A beam more than the widening inside a segment's arc meets the
segment (the arc is narrower than pi), so these tests run only when some pair lies within
the widening of an arc's end or some ``cross(d, e)`` is 0: then a pair that the widening
added, e.g. for an edge pointing almost at the sensor, is a miss instead of a hit behind
the sensor or off the segment, and no division by zero occurs. A vertex shared by two
edges gets the same orientation value in both, so no beam slips between them.

Ranges are clipped to ``[range_min_m, range_max_m]``; ``range_max_m`` means no return. A
beam starting inside a disk returns 0 (then ``range_min_m``). Noise (Gaussian, std
``noise_std_m``) is added to beams with a return; dropout replaces a beam with
``range_max_m`` with probability ``dropout``. Both draw a fixed number of variates per
scan from the rng passed in (the episode's sensor stream), independent of the geometry.
"""

from __future__ import annotations

import math

import numpy as np

from followbench.sim.world import StaticWorld, count_nonzero, record_maker
from followbench.types import FloatArray, LidarScan, LidarSpec

__all__ = ["Lidar", "covered_arcs_circles", "covered_arcs_segments", "disk_terms"]

_TWO_PI = 2.0 * math.pi
_EPS_BEAM = 1e-9  # beams within this many beam spacings of an arc's edge are tested


#: ``LidarScan(...)`` without the frozen dataclass ``__setattr__`` (the same object).
_lidar_scan = record_maker(LidarScan)

#: Rows of :func:`disk_terms`' (8, N) array (``fx, fy, r`` first: one gather takes a disk's
#: centre and radius).
DT_FX, DT_FY, DT_R, DT_D2, DT_D, DT_RATIO, DT_HALF, DT_PHI = range(8)


def disk_terms(x: float, y: float, xy: FloatArray, r: FloatArray) -> FloatArray:
    """Per-disk quantities seen from (x, y) that the LiDAR and the visibility both use
    (the simulator computes them once per step), as the rows of one (8, N) array (so a
    subset is one gather): ``fx = cx - x``, ``fy = cy - y``, ``r``, ``d2 = fx^2 + fy^2``,
    ``d = sqrt(d2)``, ``ratio = r / d`` (``d`` floored at 1e-300), the half-width
    ``asin(min(ratio, 1))`` and the bearing ``atan2(fy, fx)``. ``xy`` (N, 2) centres, ``r``
    (N,) radii."""
    t = np.empty((8, r.shape[0]))
    fx = np.subtract(xy[:, 0], x, out=t[DT_FX])
    fy = np.subtract(xy[:, 1], y, out=t[DT_FY])
    sq = t[0:2] * t[0:2]  # fx^2, fy^2 in one call
    d2 = np.add(sq[0], sq[1], out=t[DT_D2])
    d = np.sqrt(d2, out=t[DT_D])
    # floored at 1e-300 (only a zero distance is changed by the floor: skipped without one)
    ratio = np.divide(r, d if count_nonzero(d) == d.shape[0] else np.maximum(d, 1e-300), out=t[DT_RATIO])
    np.arcsin(np.minimum(ratio, 1.0), out=t[DT_HALF])
    np.arctan2(fy, fx, out=t[DT_PHI])
    t[DT_R] = r
    return t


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


def _seg_rows(segments: FloatArray, range_max: float) -> FloatArray:
    """Segments (M, 2, 2) as a contiguous (5, M) array of rows ``ax, bx, ay, by`` (the x
    rows together and the y rows together: one subtraction each, one ``arctan2``) and
    ``range_max * |b - a|`` (the culling bound of ``|cross(a - p, e)|``)."""
    segs = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    e = segs[:, 1] - segs[:, 0]
    return np.ascontiguousarray(
        np.stack((segs[:, 0, 0], segs[:, 1, 0], segs[:, 0, 1], segs[:, 1, 1], range_max * np.hypot(e[:, 0], e[:, 1])))
    )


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
        self._rmax_row = np.full(self._beams, float(spec.range_max_m))
        self._range = np.arange(0)

    # ---------------------------------------------------------------- pairs

    def _beam_pairs(
        self, start: FloatArray, width: FloatArray, theta: float, n_first: int
    ) -> tuple[np.ndarray, np.ndarray, int, bool]:
        """(beam index, object index) of every beam inside an object's arc, how many of
        the pairs belong to the first ``n_first`` objects (they come first), and whether
        a paired beam lies within the widening (``_EPS_BEAM`` spacings) of its object's
        arc start or end.

        An object with a negative width gets no pairs (that is how culled objects are
        dropped without compressing arrays)."""
        inv = self._inv_da
        n = start.shape[0]
        u = (start - (theta - 0.5 * self._fov)) % _TWO_PI  # arc start relative to beam 0, [0, 2 pi)
        # the arc's ends in beam spacings from beam 0, the end negated: one ceil gives lo = ceil(ui - eps)
        # and -hi, hi = floor(wi + eps) = -ceil(-wi - eps) (negation is exact: the same values as a floor)
        x = np.empty((2, n))
        np.multiply(u, inv, out=x[0])
        np.multiply(np.add(u, width), -inv, out=x[1])
        x -= _EPS_BEAM
        lohi = np.ceil(x)
        lo = lohi[0]
        idx = self._arange(n)
        if self._full:
            n_first_int = n_first
            counts = np.maximum(1.0 - (lo + lohi[1]), 0.0).astype(np.int64)  # hi - lo + 1
            x -= lohi
        else:
            # beams lie on [0, fov): keep [lo, min(hi, B-1)] and the arc one turn earlier
            # (which wraps past 2 pi back onto the first beams), [max(lo', 0), hi'].
            turn = _TWO_PI * inv
            xb = x - np.array([[turn], [-turn]])  # ui - eps - turn, -(wi - turn) - eps
            lohi_b = np.ceil(xb)
            m = n_first
            hi = -lohi[1]
            lo_b = np.maximum(lohi_b[0], 0.0)
            hi_b = -lohi_b[1]
            lo = np.concatenate((lo[:m], lo_b[:m], lo[m:], lo_b[m:]))
            hi = np.minimum(np.concatenate((hi[:m], hi_b[:m], hi[m:], hi_b[m:])), self._beams - 1)
            idx = np.concatenate((idx[:m], idx[:m], idx[m:], idx[m:]))
            n_first_int = 2 * m
            counts = np.maximum(hi - lo + 1.0, 0.0).astype(np.int64)
            x = np.concatenate((x - lohi, xb - lohi_b), axis=1)
        # x - ceil(x) >= -2 eps: the first (last) beam lies within the widening of an arc's start (end),
        # lo - ui <= eps (wi - hi <= eps); disks included (harmless: the segment hits are then checked)
        edge = bool(count_nonzero(x >= -2.0 * _EPS_BEAM))
        ends = counts.cumsum()
        total = int(ends[-1]) if ends.shape[0] else 0
        split = int(ends[n_first_int - 1]) if n_first_int else 0
        obj = idx.repeat(counts)
        k = self._arange(total) + (lo.astype(np.int64) - ends + counts).repeat(counts)
        if self._full:
            k %= self._beams
        return k, obj, split, edge

    def _arange(self, n: int) -> np.ndarray:
        """``np.arange(n)`` (int64) as a read-only view of a cached range (grown on demand)."""
        r = self._range
        if r.shape[0] < n:
            r = self._range = np.arange(max(n, 2 * r.shape[0]))
            r.setflags(write=False)
        return r[:n]

    # ---------------------------------------------------------------- casting

    def ranges(self, x: float, y: float, theta: float, segments: FloatArray, circles: FloatArray) -> FloatArray:
        """Exact noise-free hit distance per beam (m), ``inf`` where nothing is hit
        within ``range_max_m``; a writable array of shape (beams,)."""
        seg4 = _seg_rows(segments, self.spec.range_max_m)
        return self._cast(x, y, theta, seg4, disk_terms(x, y, circles[:, :2], circles[:, 2]), clip=False)

    def _cast(
        self,
        x: float,
        y: float,
        theta: float,
        seg4: FloatArray,
        terms: FloatArray,
        *,
        clip: bool,
    ) -> FloatArray:
        """Hit distance per beam: segments as a (5, M) array of end-point rows (ax, bx,
        ay, by) and their culling bound (:func:`_seg_rows`), disks as their
        :func:`disk_terms` from (x, y). With ``clip`` the result is clipped to
        ``[range_min_m, range_max_m]`` (no hit: ``range_max_m``), else ``inf`` marks no hit
        and negative distances are 0.

        One array holds every object's arc (disks first) and one the per-object factors
        of the hit formulas, so the hit distances of all (beam, object) pairs come from
        two gathers and one product: for a disk ``q = f . d`` (then ``t = q - sqrt(q^2 +
        r^2 - |f|^2)``), for a segment ``q = ey cb + (-ex) sb = cross(d, e)`` (then ``t =
        cross(a - p, e) / q``), the same values as writing each formula out. When a
        segment pair lies within the widening of its arc's end or a ``q`` is 0, every
        segment hit is checked (see the module docstring)."""
        spec = self.spec
        rmax = spec.range_max_m
        # clipped: start from range_max (min(hits, inf) then min(., range_max) is min(hits, range_max))
        out = self._rmax_row.copy() if clip else self._no_hit.copy()
        nc, ns = terms.shape[1], seg4.shape[1]
        n = nc + ns
        if n == 0:
            return self._clip(out) if clip else out
        ang = self._base + theta
        cs = np.empty((2, self._beams))
        np.cos(ang, out=cs[0])
        np.sin(ang, out=cs[1])
        buf = np.empty((5, n))  # one allocation for the per-object rows
        start, width, aux = buf[0], buf[1], buf[2]  # aux: r^2 - |f|^2 of a disk, cross(a - p, e) of a segment
        fac = buf[3:5]  # per object: (fx, fy) of a disk, (ey, -ex) of a segment
        cull = np.empty(n, dtype=bool)
        if nc:
            d2, d, ratio, hw = terms[DT_D2], terms[DT_D], terms[DT_RATIO], terms[DT_HALF]
            phi, crs = terms[DT_PHI], terms[DT_R]
            np.greater(d - crs, rmax, out=cull[:nc])  # culled: out of range
            if count_nonzero(cull[:nc]) == nc:
                # no disk in range (about 30 % of the benchmark's steps): they get no pairs
                # (width -8 below), so only a finite start is needed
                start[:nc] = 0.0
            else:
                inside = ratio >= 1.0  # the sensor is inside the disk: every beam
                if count_nonzero(inside):
                    hw = np.where(inside, math.pi, hw)
                np.subtract(phi, hw, out=start[:nc])
                np.add(hw, hw, out=width[:nc])
                fac[:, :nc] = terms[:2]
                np.subtract(crs * crs, d2, out=aux[:nc])
        if ns:
            rel = np.empty((4, ns))  # rows ax, bx, ay, by relative to the sensor
            np.subtract(seg4[0:2], x, out=rel[0:2])
            np.subtract(seg4[2:4], y, out=rel[2:4])
            ax, bx, ay, by = rel[0], rel[1], rel[2], rel[3]
            ey = np.subtract(by, ay, out=fac[0, nc:])
            nex = np.subtract(ax, bx, out=fac[1, nc:])  # -(bx - ax), exactly
            num = np.add(ax * ey, ay * nex, out=aux[nc:])  # cross(a - p, e): |num| / |e| is the line's distance
            ang = np.arctan2(rel[2:4], rel[0:2])  # bearings of a and b, one call
            a1 = ang[0]
            delta = (ang[1] - a1 + math.pi) % _TWO_PI - math.pi
            w_s = np.abs(delta, out=width[nc:])
            # culled: the whole line is beyond range, or the segment points exactly at the sensor (a segment
            # within 1e-12 rad of that can still be crossed by a beam: hypothesis found one at 3e-13 rad)
            np.logical_or(np.abs(num) > seg4[4], w_s == 0.0, out=cull[nc:])
            np.add(a1, np.minimum(delta, 0.0), out=start[nc:])
        width[cull] = -8.0
        k, j, split, edge = self._beam_pairs(start, width, theta, nc)
        # hit distances of all (beam, object) pairs, then the nearest per beam (min is exact,
        # so one minimum.at over both kinds gives the same result as one per kind)
        total = k.shape[0]
        if total:
            csk = cs.take(k, axis=1)  # take: much cheaper than [:, j] here
            prod = fac.take(j, axis=1) * csk
            q = prod[0] + prod[1]
            a = aux[j]
            hits = np.empty(total)
            if split:
                qd = q[:split]
                np.subtract(qd, np.sqrt(np.maximum(qd * qd + a[:split], 0.0)), out=hits[:split])
            if split < total:
                qs = q[split:]
                th = hits[split:]
                if not edge and count_nonzero(qs) == qs.shape[0]:
                    np.divide(a[split:], qs, out=th)  # every pair is inside its segment's arc: a hit
                else:
                    # the end points' orientations cross(d, a - p), cross(d, b - p) (rel: ax, bx, ay, by)
                    e4 = rel.take(j[split:] - nc, axis=1)
                    cb, sb = csk[0, split:], csk[1, split:]
                    side = (cb * e4[2] - sb * e4[0]) * (cb * e4[3] - sb * e4[1])
                    par = qs == 0.0  # a beam along the segment's line: no hit (and no division by zero)
                    np.divide(a[split:], np.where(par, 1.0, qs), out=th)
                    th[(side > 0.0) | (th < 0.0) | par] = np.inf  # off the segment or behind the sensor: a miss
            np.minimum.at(out, k, hits)
        if clip:  # the same values as marking > range_max as no hit, raising negatives to 0 and clipping
            np.maximum(out, spec.range_min_m, out=out)  # out started at range_max: already <= range_max
            return out
        out[out > rmax] = np.inf
        np.maximum(out, 0.0, out=out)
        return out

    def _clip(self, r: FloatArray) -> FloatArray:
        """Noise-free ranges clipped in place to ``[range_min_m, range_max_m]``: the same
        values as marking ``> range_max_m`` as no hit (inf), raising negatives to 0 and
        clipping (range_min_m >= 0)."""
        np.minimum(r, self.spec.range_max_m, out=r)
        np.maximum(r, self.spec.range_min_m, out=r)
        return r

    def scan(
        self,
        pose: FloatArray | tuple[float, float, float],
        static_world: StaticWorld,
        people_xy: FloatArray,
        people_r: FloatArray,
        rng: np.random.Generator | None = None,
        *,
        people_terms: FloatArray | None = None,
    ) -> LidarScan:
        """Scan from ``pose`` = (x, y, theta) against the static world and the people's
        disks (``people_xy`` (N, 2), ``people_r`` (N,)). ``rng`` (the sensor stream) is
        needed only when the spec has noise or dropout. ``people_terms``: the people's
        :func:`disk_terms` from (x, y), if the caller has them (the simulator shares them
        with the visibility computation); they are computed here otherwise."""
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        circles = static_world.circles
        if people_terms is None:
            people_xy = np.asarray(people_xy, dtype=np.float64).reshape(-1, 2)
            people_terms = disk_terms(x, y, people_xy, np.asarray(people_r, dtype=np.float64).reshape(-1))
        if circles.shape[0]:
            # circle obstacles first, then the people (the terms are elementwise, so the terms
            # of the concatenated disks are the concatenated terms)
            terms = np.concatenate((disk_terms(x, y, circles[:, :2], circles[:, 2]), people_terms), axis=1)
        else:
            terms = people_terms
        key = ("lidar-rows", self.spec.range_max_m)
        seg4 = static_world.cache.get(key)
        if seg4 is None:
            seg4 = static_world.cache[key] = _seg_rows(static_world.segments, self.spec.range_max_m)
        spec = self.spec
        rmax = spec.range_max_m
        if spec.noise_std_m > 0.0 or spec.dropout > 0.0:
            if rng is None:
                raise ValueError("Lidar.scan: an rng is needed for noise or dropout")
            r = self._cast(x, y, theta, seg4, terms, clip=False)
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
        else:
            r = self._cast(x, y, theta, seg4, terms, clip=True)
        r.setflags(write=False)
        return _lidar_scan(angles=self.angles, ranges=r, range_max_m=rmax, range_min_m=spec.range_min_m)
