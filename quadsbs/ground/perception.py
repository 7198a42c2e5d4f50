"""Perceptive footholds: a height map around each planned foothold, the foothold moved to the nearest safe
cell, and a swing apex above the highest point of the swing's path.

The map is whatever the plant can give as a function of world points: ``HeightMap``, (n, 2) x, y -> (n,)
ground heights [m], NaN where nothing was seen. In our simulator it is MuJoCo's ray casts straight down
that see only the ground (``World.ground_heights``); on a robot, a lookup in its elevation map.

Like the paper's code (Quadruped-PyMPC's height-map footholds: one small grid per leg around the
reference foothold, the foothold's height from the map), and further: the grid is centred where the hip
will be at touch-down; a cell is safe when the ground within ``margin`` of it is level to ``edge_height``
(no edge under the foot), no ground behind it within ``shank_clearance`` stands higher (no edge under the
shank), and it lies within ``reach`` of the ground estimate (no gap, nothing out of the leg's reach); the
foothold goes to the nearest safe cell, and legs that stand together (a trot's diagonals) choose as a pair
that keeps its midpoint under the trunk across the heading (``pair_balance``). The choice is refreshed at
the MPC rate, kept unless a new one is nearer by more than a cell, and frozen once a swing is half done,
so the foot never chases a target that jumps late in its swing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

import quadsbs.units as units
from quadsbs.ground.touch_down import TouchDownConfig
from quadsbs.plane import GroundPlane
from quadsbs.units import scaled
from quadsbs.validation import finite, non_negative, positive, require

HeightMap = Callable[[np.ndarray], np.ndarray]  # world x, y (n, 2) -> ground heights (n,) [m], NaN: unseen


@dataclass
class PerceptionConfig:
    """``perception``: footholds and swing apexes from a height map (off: blind)."""

    enabled: bool = False
    # The grid's side per leg (odd: the nominal foothold is its centre cell): 11 x 3 cm reaches 15 cm either
    # way, past a 10 cm gap and 3 cm of margin to the stone beyond.
    cells: int = 11
    resolution: float = scaled(units.LENGTH, 0.03)  # between cells
    margin: float = scaled(units.LENGTH, 0.03)  # around a cell that must be level: the foot's radius, its landing error
    edge_height: float = scaled(units.LENGTH, 0.02)  # a height difference within ``margin`` beyond this is an edge
    reach: float = scaled(units.LENGTH, 0.2)  # a cell further above or below the ground estimate: a gap, out of reach
    # [m] behind a cell (towards the trunk, where the shank slopes down to the foot) no ground may stand
    # higher than ``edge_height`` above it: stepping down, the shank would meet the edge left behind.
    shank_clearance: float = scaled(units.LENGTH, 0.1)
    path_points: int = 8  # height samples along each swing's path for its apex
    freeze_after: float = 0.5  # swing progress after which a leg's foothold is no longer moved
    # Legs that stand together (a trot's diagonals) choose together: the squared sideways shift of their
    # midpoint (across the heading), times this, adds to their squared distances from the nominal footholds
    # (0: leg by leg).
    pair_balance: float = 16.0
    # ... and the squared narrowing of the pair's width across the heading, times this: two feet drawn in
    # towards the trunk's middle (a column of stones under it) leave the four-legged phases no width to roll on.
    narrowing_weight: float = 4.0
    touch_down: TouchDownConfig = field(default_factory=TouchDownConfig)

    def __post_init__(self) -> None:
        require(self.cells >= 1 and self.cells % 2 == 1, "perception.cells", "must be a positive odd integer",
                self.cells)
        require(self.path_points >= 2, "perception.path_points", "must be at least 2", self.path_points)
        positive(self, "perception", "resolution", "reach")
        non_negative(self, "perception", "margin", "edge_height", "shank_clearance", "pair_balance", "narrowing_weight")
        require(finite(self.freeze_after) and 0 <= self.freeze_after <= 1, "perception.freeze_after",
                "must be within [0, 1]", self.freeze_after)


class PerceivedFootholds(NamedTuple):
    footholds: np.ndarray  # (4, 3) touch-down targets of the feet's centres (world)
    apex: np.ndarray  # (4,) each swing's apex height for the feet's centres (world)


class FootholdPerception:
    def __init__(self, cfg: PerceptionConfig, foot_radius: float, step_height: float,
                 pairs: tuple[tuple[int, int], ...] = ()):
        """``pairs``: legs (indices, FL FR RL RR) that the gait puts down together. A front and a rear leg (a
        trot's diagonal, a pace's side) stand on a line along the heading, which a sideways shift tips over,
        and choose together; a bound's two front legs stand across it, where a sideways shift tips nothing."""
        self.cfg, self.foot_radius, self.step_height = cfg, foot_radius, step_height
        self.pairs = tuple(pair for pair in pairs if (pair[0] < 2) != (pair[1] < 2)) if cfg.pair_balance > 0 else ()
        half = cfg.cells // 2
        offsets = cfg.resolution * np.arange(-half, half + 1)
        gx, gy = np.meshgrid(offsets, offsets, indexing="ij")
        # (cells^2, 2) about the grid's centre, in the heading frame: the first index runs forward.
        self._grid = np.stack([gx.reshape(-1), gy.reshape(-1)], axis=1)
        self._distance = np.hypot(gx, gy).reshape(-1)
        self._half_width = half * cfg.resolution
        self._margin_cells = int(math.ceil(cfg.margin / cfg.resolution - 1e-9))
        self._shank_cells = int(math.ceil(cfg.shank_clearance / cfg.resolution - 1e-9))
        self._path = np.linspace(0.0, 1.0, cfg.path_points)
        self.reset()

    def reset(self) -> None:
        self.unsafe = 0  # foothold choices that found no safe cell in their grid (left at its centre)
        self._target: np.ndarray | None = None  # (4, 2) the chosen footholds, held between refreshes (world)
        self._height = np.zeros(4)  # their ground heights
        self._apex = np.zeros(4)

    def update(self, nominal: np.ndarray, yaw: float, velocity: np.ndarray, touch_down_in: np.ndarray,
               ground: GroundPlane, swing_start: np.ndarray, swing_progress: np.ndarray, contact: np.ndarray,
               height_map: HeightMap | None, refresh: bool = True) -> PerceivedFootholds:
        """Footholds and apexes from the ``nominal`` footholds of now (4, 3), the trunk's heading ``yaw``, the
        reference ``velocity`` (2,, world) the hips move at until each leg touches down, in ``touch_down_in``
        (4,) [s], and where each swing starts (4, 3: the lift-off point, or the foot of a stance leg). Without
        ``refresh`` (between two reads of the map) the last choice is held; legs in swing past
        ``freeze_after`` keep theirs."""
        if refresh or self._target is None:
            if height_map is None:
                raise RuntimeError("perception.enabled is true but no height map was given: set "
                                   "LocomotionController.height_map (docs/integration.md)")
            centre = nominal[:, :2] + velocity[None, :2] * touch_down_in[:, None]  # where the nominal will be
            frozen = ~contact & (swing_progress > self.cfg.freeze_after)
            self._refresh(centre, yaw, ground, swing_start, frozen, height_map)
        return PerceivedFootholds(self.footholds, self._apex.copy())

    @property
    def footholds(self) -> np.ndarray | None:
        """(4, 3) the footholds last chosen (the feet's centres, world); None before the first choice."""
        if self._target is None:
            return None
        return np.column_stack([self._target, self._height + self.foot_radius])

    def _refresh(self, centre: np.ndarray, yaw: float, ground: GroundPlane, start: np.ndarray, frozen: np.ndarray,
                 height_map: HeightMap) -> None:
        cfg, n = self.cfg, len(self._grid)
        c, s = math.cos(yaw), math.sin(yaw)
        to_heading = np.array([[c, s], [-s, c]])  # world -> heading frame; its transpose the other way
        cells = centre[:, None, :] + (self._grid @ to_heading)[None]  # (4, cells^2, 2)
        previous = centre if self._target is None else self._target
        heights = np.asarray(height_map(np.concatenate([cells.reshape(-1, 2), previous])), dtype=float)
        grid = heights[:4 * n].reshape(4, cfg.cells, cfg.cells)
        safe = self._safe(grid, ground.at(cells).reshape(grid.shape)).reshape(4, n)
        flat = grid.reshape(4, n)
        # Each leg's candidates are its safe cells (a frozen swing's: only its last choice); the last choice is
        # kept while it stays safe, unless a new one is cheaper by more than a cell's distance.
        options, held = [], []
        for leg in range(4):
            points, distance, height = cells[leg, safe[leg]], self._distance[safe[leg]], flat[leg, safe[leg]]
            last = None
            if self._target is not None:
                offset = to_heading @ (self._target[leg] - centre[leg])
                i, j = np.rint(offset / cfg.resolution).astype(int) + cfg.cells // 2  # its cell
                if frozen[leg] or (np.abs(offset).max() <= self._half_width and safe[leg, i * cfg.cells + j]):
                    last = (self._target[leg][None], np.array([math.hypot(*offset)]),
                            self._height[leg:leg + 1] if frozen[leg] else heights[4 * n + leg:4 * n + leg + 1])
            if frozen[leg] and last is not None:
                points, distance, height = last
            if not len(points):
                self.unsafe += 1
                points, distance, height = cells[leg, n // 2][None], np.zeros(1), flat[leg, n // 2:n // 2 + 1]
            options.append((points, distance, height))
            held.append(None if last is None else (last[0], np.maximum(last[1] - cfg.resolution, 0.0), last[2]))
        paired = {leg for pair in self.pairs for leg in pair}
        chosen = [None] * 4
        for group in [*self.pairs, *((leg,) for leg in range(4) if leg not in paired)]:
            picks, cost = self._cheapest([options[leg] for leg in group], centre[list(group)], to_heading[1])
            if all(held[leg] is not None for leg in group):
                kept, kept_cost = self._cheapest([held[leg] for leg in group], centre[list(group)], to_heading[1])
                if kept_cost <= cost:
                    picks = kept
            for leg, (option, k) in zip(group, picks, strict=True):
                chosen[leg] = option[0][k], option[2][k]
        target = np.array([point for point, _ in chosen])
        height = np.array([ground for _, ground in chosen], dtype=float)
        unseen = ~np.isfinite(height)  # nothing seen there: the ground estimate's
        height[unseen] = ground.at(target[unseen]) - self.foot_radius
        # The swing's path from its start to the foothold, for an apex above the highest ground on the way.
        path = start[:, None, :2] + self._path[None, :, None] * (target[:, None] - start[:, None, :2])
        along = np.asarray(height_map(path.reshape(-1, 2)), dtype=float).reshape(4, -1)
        top = np.maximum(np.where(np.isfinite(along), along, -np.inf).max(axis=1), height) + self.foot_radius
        apex = np.maximum(start[:, 2], top) + self.step_height
        self._apex = apex if self._target is None else np.where(frozen, self._apex, apex)
        self._target, self._height = target, height

    def _cheapest(self, options: list[tuple], centres: np.ndarray, lateral: np.ndarray) -> tuple[list, float]:
        """The cheapest candidates, (option, index) per leg, among the ``options`` (points, distances from the
        nominal ``centres``, heights) of one leg or of two that stand together (a trot's diagonal), and their
        cost. A leg's cost is its squared distance from the nominal; a pair's adds
        the sideways shift of its midpoint (across the heading, ``lateral``, world) and the narrowing of its
        width: two point feet hold no moment about the line between them, so footholds moved to one side of
        the trunk tip it over that side, and feet drawn in leave the four-legged phases nothing to roll on.
        Along the heading a moved pair only changes when the trunk crosses its line, which the stance absorbs
        (on stairs every foothold moves so)."""
        if len(options) == 1:
            cost = options[0][1] ** 2
        else:
            (a, b), (centre_a, centre_b) = options, centres
            side_a, side_b = (a[0] @ lateral)[:, None], (b[0] @ lateral)[None, :]
            shift = 0.5 * (((a[0] - centre_a) @ lateral)[:, None] + ((b[0] - centre_b) @ lateral)[None, :])
            narrowed = np.maximum(abs(float((centre_a - centre_b) @ lateral)) - np.abs(side_a - side_b), 0.0)
            cost = (a[1][:, None] ** 2 + b[1][None, :] ** 2 + self.cfg.pair_balance * shift ** 2
                    + self.cfg.narrowing_weight * narrowed ** 2)
        index = np.unravel_index(int(np.argmin(cost)), cost.shape)
        return [(option, int(k)) for option, k in zip(options, index, strict=True)], float(cost[index])

    def _safe(self, grid: np.ndarray, plane: np.ndarray) -> np.ndarray:
        """(4, cells, cells) cells with level ground within the margin, no higher ground where the shank
        passes (behind: lower first index), near the ground estimate, seen."""
        m, back, c = self._margin_cells, max(self._margin_cells, self._shank_cells), self.cfg.cells
        padded = np.pad(grid, ((0, 0), (back, m), (m, m)), mode="edge")  # beyond the grid: as its border

        def shifted(di: int, dj: int) -> np.ndarray:
            return padded[:, back + di:back + di + c, m + dj:m + dj + c]

        spread = np.zeros_like(grid)
        for di in range(-m, m + 1):
            for dj in range(-m, m + 1):
                if di * di + dj * dj <= m * m:
                    spread = np.maximum(spread, np.abs(shifted(di, dj) - grid))  # NaN: unsafe
        for di in range(1, self._shank_cells + 1):
            spread = np.maximum(spread, shifted(-di, 0) - grid)
        return (spread <= self.cfg.edge_height) & (np.abs(grid - plane) <= self.cfg.reach)  # NaN compares false
