"""A local occupancy grid from one LiDAR scan, with its Euclidean distance transform.

A square grid centred on the robot and aligned with its heading (local x forward, local y
left), rebuilt from every scan:

* **cells**: ``resolution_m`` (0.1 m) squares; the robot sits on the centre cell. The half
  side defaults to the inscribed square of the sensor range, ``range_max / sqrt 2`` (3.5 m
  for the 5 m LiDAR), so that every cell of the window is within sensing range (released
  MedlarTea/follow-bench ``socialRPF/BSO_HFC_planner/local_map.py``,
  ``crop_inscribed_square_occupancy``);
* **probability** (inverse sensor model, one scan): a cell hit by ``n`` scan points has
  ``1 - (1 - hit_probability)^n``; a cell a beam passed through without a hit is
  ``free_probability``; a cell nobody observed is unknown, 0.5. The defaults 1 / 0 / 0.5 are
  the values of the released grid (ir-sim's ``GridMap``: occupied 1, free 0, unknown 0.5).
  A cell is **occupied** when its probability is at least ``threshold`` (released 0.65);
  unknown cells count as free unless ``unknown_is_occupied`` (released: free). A return
  marks its nearest cell (the released grid marked the 2 x 2 block from the floor index, a
  one-cell dilation toward +x, +y);
* **discs**: people can be added as filled discs (``occupy``) and points can be removed
  around a centre before rasterising (``clear``: the followed person, released margin 0.1 m);
* **distance** (:attr:`OccupancyGrid.distance_m`): ``scipy.ndimage.distance_transform_edt``
  of the free cells, in metres from each cell centre to the nearest occupied cell centre; 0
  on occupied cells, ``no_obstacle_distance_m`` everywhere when nothing is occupied.

The grid is rebuilt from the current scan only, so nothing goes stale: the released map
(ir-sim's LiDAR local map) kept cells outside the current scan window.

Queries take points in the grid (robot) frame; :meth:`OccupancyGrid.to_local` and
:meth:`OccupancyGrid.to_world` convert. :meth:`OccupancyGrid.clearance` interpolates the
distance bilinearly (0 outside the window, as released), :meth:`OccupancyGrid.clearance_gradient`
also returns its gradient, :meth:`OccupancyGrid.is_occupied` is the cell test.

Example::

    mapper = OccupancyMapper(OccupancyParams(), range_max_m=5.0)
    grid = mapper.build_from_scan(obs.scan, obs.robot, clear=(target_xy[None], [0.3 + 0.1]))
    d = grid.clearance(grid.to_local(points_world))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import distance_transform_edt

from followbench.errors import FollowbenchError
from followbench.types import BoolArray, FloatArray, LidarScan, RobotState

__all__ = ["OccupancyGrid", "OccupancyMapper", "OccupancyParams"]


@dataclass(frozen=True, slots=True, kw_only=True)
class OccupancyParams:
    """How a scan becomes a grid (SI units).

    ``half_size_m``: half the window's side; ``None`` = the inscribed square of the
    sensor range. ``hit_probability`` / ``free_probability``: the inverse sensor model of
    one return / one pass-through. ``threshold``: occupied at this probability and above
    (released 0.65). ``unknown_is_occupied``: unobserved cells are occupied (released:
    false); it needs the beams, so only :meth:`OccupancyMapper.build_from_scan` honours it.
    ``no_obstacle_distance_m``: the distance reported when no cell is occupied.
    """

    resolution_m: float = 0.1
    half_size_m: float | None = None
    hit_probability: float = 1.0
    free_probability: float = 0.0
    threshold: float = 0.65
    unknown_is_occupied: bool = False
    no_obstacle_distance_m: float = 100.0

    def validate(self) -> None:
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise FollowbenchError(f"occupancy resolution_m must be > 0, got {self.resolution_m!r}")
        if self.half_size_m is not None and not (math.isfinite(self.half_size_m) and self.half_size_m > 0):
            raise FollowbenchError(f"occupancy half_size_m must be > 0 or None, got {self.half_size_m!r}")
        for name in ("hit_probability", "free_probability", "threshold"):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):
                raise FollowbenchError(f"occupancy {name} must be in [0, 1], got {value!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class OccupancyGrid:
    """One robot-centred, robot-aligned grid.

    ``occupied`` and ``distance_m`` are (n, n) arrays indexed ``[row, col]`` with
    ``col = round(x / resolution) + half_cells`` and ``row = round(y / resolution) +
    half_cells`` for a point (x, y) of the grid frame. ``probability`` is the occupancy
    probability of each cell. ``pose`` is the world pose (x, y, theta) of the grid frame's
    origin (the robot when the scan was taken).
    """

    occupied: BoolArray
    distance_m: FloatArray
    probability: FloatArray
    pose: tuple[float, float, float]
    resolution_m: float
    half_cells: int

    @property
    def size(self) -> int:
        """Cells per side (2 half_cells + 1)."""
        return 2 * self.half_cells + 1

    @property
    def half_size_m(self) -> float:
        """Distance from the origin to the outermost cell centres along x or y (m)."""
        return self.half_cells * self.resolution_m

    # ------------------------------------------------------------------ frames

    def to_local(self, points_world: npt.ArrayLike) -> FloatArray:
        """World points (N, 2) -> grid frame (N, 2)."""
        p = np.asarray(points_world, float).reshape(-1, 2)
        x0, y0, th = self.pose
        c, s = math.cos(th), math.sin(th)
        dx, dy = p[:, 0] - x0, p[:, 1] - y0
        return np.column_stack((c * dx + s * dy, -s * dx + c * dy))

    def to_world(self, points_local: npt.ArrayLike) -> FloatArray:
        """Grid-frame points (N, 2) -> world (N, 2)."""
        p = np.asarray(points_local, float).reshape(-1, 2)
        x0, y0, th = self.pose
        c, s = math.cos(th), math.sin(th)
        return np.column_stack((x0 + c * p[:, 0] - s * p[:, 1], y0 + s * p[:, 0] + c * p[:, 1]))

    # ------------------------------------------------------------------ queries

    def cells(self, points_local: npt.ArrayLike) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], BoolArray]:
        """Nearest cell (rows, cols) of grid-frame points and whether it is in the window."""
        p = np.asarray(points_local, float).reshape(-1, 2)
        inv = 1.0 / self.resolution_m
        cols = np.rint(p[:, 0] * inv).astype(np.intp) + self.half_cells
        rows = np.rint(p[:, 1] * inv).astype(np.intp) + self.half_cells
        n = self.size
        inside = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
        return rows, cols, inside

    def contains(self, points_local: npt.ArrayLike) -> BoolArray:
        """Whether each grid-frame point's nearest cell lies in the window."""
        return self.cells(points_local)[2]

    def is_occupied(self, points_local: npt.ArrayLike, outside: bool = False) -> BoolArray:
        """Cell test of grid-frame points; points outside the window get ``outside``."""
        rows, cols, inside = self.cells(points_local)
        out = np.full(rows.shape, bool(outside))
        out[inside] = self.occupied[rows[inside], cols[inside]]
        return out

    def clearance(self, points_local: npt.ArrayLike) -> FloatArray:
        """Bilinearly interpolated distance (m) at grid-frame points; 0 outside the window."""
        return self.clearance_gradient(points_local, gradient=False)[0]

    def clearance_gradient(
        self, points_local: npt.ArrayLike, gradient: bool = True
    ) -> tuple[FloatArray, FloatArray | None]:
        """Bilinear distance (N,) and its gradient d/d(x, y) (N, 2) at grid-frame points.

        Inside a cell the interpolant is smooth; on a cell border the gradient is the one
        of the cell with the larger index (one-sided). Outside the window the distance and
        gradient are 0.
        """
        p = np.asarray(points_local, float).reshape(-1, 2)
        inv = 1.0 / self.resolution_m
        n = self.size
        cf = p[:, 0] * inv + self.half_cells
        rf = p[:, 1] * inv + self.half_cells
        valid = (rf >= 0.0) & (rf <= n - 1) & (cf >= 0.0) & (cf <= n - 1)
        d = np.zeros(p.shape[0])
        g = np.zeros((p.shape[0], 2)) if gradient else None
        if not valid.any():
            return d, g
        rf, cf = rf[valid], cf[valid]
        r0 = np.minimum(np.floor(rf).astype(np.intp), n - 2)
        c0 = np.minimum(np.floor(cf).astype(np.intp), n - 2)
        wy, wx = rf - r0, cf - c0
        e = self.distance_m
        v00, v01 = e[r0, c0], e[r0, c0 + 1]
        v10, v11 = e[r0 + 1, c0], e[r0 + 1, c0 + 1]
        top = v00 + wx * (v01 - v00)
        bottom = v10 + wx * (v11 - v10)
        d[valid] = top + wy * (bottom - top)
        if g is not None:
            g[valid, 0] = ((1.0 - wy) * (v01 - v00) + wy * (v11 - v10)) * inv
            g[valid, 1] = (bottom - top) * inv
        return d, g

    def occupied_points(self) -> FloatArray:
        """Grid-frame centres of the occupied cells (K, 2)."""
        rows, cols = np.nonzero(self.occupied)
        res = self.resolution_m
        return np.column_stack(((cols - self.half_cells) * res, (rows - self.half_cells) * res))


class OccupancyMapper:
    """Builds :class:`OccupancyGrid` s with one set of :class:`OccupancyParams`.

    ``range_max_m`` sizes the default window (its inscribed square). Buffers and disc
    templates are kept between calls.
    """

    def __init__(self, params: OccupancyParams | None = None, range_max_m: float = 5.0) -> None:
        self.params = params or OccupancyParams()
        self.params.validate()
        res = self.params.resolution_m
        half = self.params.half_size_m if self.params.half_size_m is not None else range_max_m / math.sqrt(2.0)
        self.half_cells = max(1, math.floor(half / res + 1e-9))
        self.size = 2 * self.half_cells + 1
        self._templates: dict[float, tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]] = {}
        p = self.params
        # probability of a cell with n hits, n = 0 .. 8 (more hits saturate)
        self._hit_table = 1.0 - (1.0 - p.hit_probability) ** np.arange(9, dtype=float)

    # ------------------------------------------------------------------ public

    def build(
        self,
        pose: RobotState | tuple[float, float, float],
        points_world: npt.ArrayLike,
        *,
        clear: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
        occupy: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    ) -> OccupancyGrid:
        """Grid from scan points (world frame, (M, 2)) around ``pose``.

        ``clear``: (centres (K, 2), radii (K,)), world frame: points within a radius of a
        centre are dropped before rasterising. ``occupy``: (centres, radii): cells whose
        centre lies within a radius of a centre become occupied (after the scan).
        Without the beams, unobserved cells are unknown and ``unknown_is_occupied`` does
        not apply (use :meth:`build_from_scan`).
        """
        return self._build(_pose(pose), np.asarray(points_world, float).reshape(-1, 2), clear, occupy, None)

    def build_from_scan(
        self,
        scan: LidarScan,
        robot: RobotState,
        *,
        clear: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
        occupy: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    ) -> OccupancyGrid:
        """Grid from a scan taken at ``robot``: its returns are the hits, and with
        ``unknown_is_occupied`` the cells its beams crossed are the known-free ones."""
        ranges = np.asarray(scan.ranges, float)
        angles = np.asarray(scan.angles, float) + robot.theta
        hit = (ranges < scan.range_max_m) & (ranges > scan.range_min_m)
        pts = np.column_stack(
            (robot.x + ranges[hit] * np.cos(angles[hit]), robot.y + ranges[hit] * np.sin(angles[hit]))
        )
        beams = None
        if self.params.unknown_is_occupied:
            r = np.where(np.isfinite(ranges), np.minimum(ranges, scan.range_max_m), scan.range_max_m)
            beams = (angles - robot.theta, r)
        return self._build(_pose(robot), pts, clear, occupy, beams)

    # ------------------------------------------------------------------ internals

    def _build(
        self,
        pose: tuple[float, float, float],
        pts: FloatArray,
        clear: tuple[npt.ArrayLike, npt.ArrayLike] | None,
        occupy: tuple[npt.ArrayLike, npt.ArrayLike] | None,
        beams: tuple[FloatArray, FloatArray] | None,
    ) -> OccupancyGrid:
        p = self.params
        res, h, n = p.resolution_m, self.half_cells, self.size
        x0, y0, th = pose
        c, s = math.cos(th), math.sin(th)
        if clear is not None and pts.shape[0]:
            cc = np.asarray(clear[0], float).reshape(-1, 2)
            cr = np.asarray(clear[1], float).reshape(-1)
            if cc.shape[0]:
                d2 = ((pts[:, None, :] - cc[None, :, :]) ** 2).sum(axis=2)
                pts = pts[~(d2 <= cr[None, :] ** 2).any(axis=1)]
        inv = 1.0 / res
        dx, dy = pts[:, 0] - x0, pts[:, 1] - y0
        cols = np.rint((c * dx + s * dy) * inv).astype(np.intp) + h
        rows = np.rint((-s * dx + c * dy) * inv).astype(np.intp) + h
        inside = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
        flat = rows[inside] * n + cols[inside]
        counts = np.bincount(flat, minlength=n * n)
        pflat = np.full(n * n, 0.5)
        if beams is not None:
            pflat[self._traced_free(*beams)] = p.free_probability
        hits = counts > 0
        pflat[hits] = self._hit_table[np.minimum(counts[hits], self._hit_table.size - 1)]
        oflat = pflat >= p.threshold
        if p.unknown_is_occupied and beams is not None:
            oflat |= pflat == 0.5
        occupied = oflat.reshape(n, n)
        prob = pflat.reshape(n, n)
        if occupy is not None:
            oc = np.asarray(occupy[0], float).reshape(-1, 2)
            orad = np.asarray(occupy[1], float).reshape(-1)
            if oc.shape[0]:
                self._occupy_discs(occupied, prob, oc, orad, pose)
        if occupied.any():
            dist = distance_transform_edt(~occupied, sampling=res)
        else:
            dist = np.full((n, n), p.no_obstacle_distance_m)
        return OccupancyGrid(
            occupied=occupied,
            distance_m=np.asarray(dist, float),
            probability=prob,
            pose=pose,
            resolution_m=res,
            half_cells=h,
        )

    def _traced_free(self, angles_local: FloatArray, ranges: FloatArray) -> npt.NDArray[np.intp]:
        """Flat indices of the cells the beams cross before their return (half-cell steps)."""
        res, h, n = self.params.resolution_m, self.half_cells, self.size
        steps = np.arange(0.0, float(ranges.max(initial=0.0)), 0.5 * res)
        rr = steps[None, :]
        keep = rr < (ranges[:, None] - 0.5 * res)
        x = (rr * np.cos(angles_local)[:, None])[keep]
        y = (rr * np.sin(angles_local)[:, None])[keep]
        cols = np.rint(x / res).astype(np.intp) + h
        rows = np.rint(y / res).astype(np.intp) + h
        inside = (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
        return np.unique(rows[inside] * n + cols[inside])

    def _template(self, radius: float) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        key = round(float(radius), 6)
        t = self._templates.get(key)
        if t is None:
            k = math.ceil(radius / self.params.resolution_m) + 1
            dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
            t = (dr.ravel().astype(np.intp), dc.ravel().astype(np.intp))
            self._templates[key] = t
        return t

    def _occupy_discs(
        self,
        occupied: BoolArray,
        prob: FloatArray,
        centres_world: FloatArray,
        radii: FloatArray,
        pose: tuple[float, float, float],
    ) -> None:
        res, h, n = self.params.resolution_m, self.half_cells, self.size
        x0, y0, th = pose
        c, s = math.cos(th), math.sin(th)
        dx, dy = centres_world[:, 0] - x0, centres_world[:, 1] - y0
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        for rad in np.unique(radii):
            sel = radii == rad
            if rad <= 0.0:
                continue
            dr, dc = self._template(float(rad))
            r0 = np.rint(ly[sel] / res).astype(np.intp)[:, None] + dr[None, :]
            c0 = np.rint(lx[sel] / res).astype(np.intp)[:, None] + dc[None, :]
            # cell centres within the radius of the true centre
            d2 = (c0 * res - lx[sel][:, None]) ** 2 + (r0 * res - ly[sel][:, None]) ** 2
            inside = d2 <= rad * rad + 1e-9  # boundary cells count (and survive rounding)
            rows, cols = r0 + h, c0 + h
            inside &= (rows >= 0) & (rows < n) & (cols >= 0) & (cols < n)
            occupied[rows[inside], cols[inside]] = True
            prob[rows[inside], cols[inside]] = 1.0


def _pose(pose: RobotState | tuple[float, float, float]) -> tuple[float, float, float]:
    if isinstance(pose, RobotState):
        return (float(pose.x), float(pose.y), float(pose.theta))
    x, y, th = pose
    return (float(x), float(y), float(th))
