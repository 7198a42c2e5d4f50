"""Terrains for the MuJoCo plant (the ``terrain`` config group): flat, slope, stairs, blocks, stepping stones
and rough ground, built into the model with ``mujoco.MjSpec`` (boxes and a heightfield).

Each terrain starts ``start`` metres ahead of the robot's start (x = 0, facing +x) after a flat run-up at
z = 0, and is drawn from the episode's seed, so every controller of an evaluation meets the same ground:
the random ones (blocks, rough) their heights, the regular ones (slope, stairs, stones) their placement,
shifted by up to ``placement`` (stones across the path too), so that each seed meets the first edge at
another phase of its gait and not one episode twenty times.
:meth:`Terrain.height` is the ground's height under a point, computed from the same description MuJoCo
gets (a test checks it against MuJoCo's ray casts); the plant's termination rules measure height and tilt
against it, not against z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter

from quadsbs.validation import finite, non_negative, positive, require

_STREAM = 0x7E44  # the terrain's random stream beside the disturbances' (same seed)
_FAR = 20.0  # [m] how far the run-up and the landing reach
_THICKNESS = 1.0  # [m] of the boxes under every walking surface
_CELL = 0.04  # [m] heightfield resolution of rough ground
_COLOR = (0.55, 0.5, 0.42, 1.0)
GROUND_GROUP = 1  # the geom group of every ground geom (shown by default): what the height map's rays see


@dataclass
class TerrainConfig:
    """``terrain``: the ground of an episode, where it lies (each kind's own config adds its shape). Every
    size in metres, every angle in degrees. This class itself is flat ground (``terrain=flat``)."""

    kind: ClassVar[str] = "flat"
    name: str = "flat"
    start: float = 1.0  # where the terrain begins ahead of the robot (flat run-up before)
    placement: float = 0.3  # slope, stairs, stones: up to this much further per seed (stones: and across)
    length: float = 6.0  # along the path (x)
    width: float = 3.0  # across the path (y), centred on it

    def __post_init__(self) -> None:
        positive(self, "terrain", "length", "width")
        non_negative(self, "terrain", "start", "placement")


@dataclass
class SlopeConfig(TerrainConfig):
    """``terrain=slope``: a ramp of ``angle`` (negative: down), or with ``across`` the whole ground tilted."""

    kind: ClassVar[str] = "slope"
    angle: float = 15.0  # up positive, down negative
    across: bool = False  # the fall line across the path (y) instead of along it, over the whole ground

    def __post_init__(self) -> None:
        super().__post_init__()
        require(finite(self.angle) and abs(self.angle) < 45.0, "terrain.angle", "must be within (-45, 45) deg",
                self.angle)


@dataclass
class StairsConfig(TerrainConfig):
    """``terrain=stairs``: ``steps`` steps of ``rise`` (negative: down) and ``tread``."""

    kind: ClassVar[str] = "stairs"
    rise: float = 0.08  # per step, negative down
    tread: float = 0.25
    steps: int = 8

    def __post_init__(self) -> None:
        super().__post_init__()
        positive(self, "terrain", "tread")
        require(finite(self.rise) and abs(self.rise) < 0.5, "terrain.rise", "must be within (-0.5, 0.5) m", self.rise)
        require(self.steps >= 1, "terrain.steps", "must be a positive integer", self.steps)


@dataclass
class BlocksConfig(TerrainConfig):
    """``terrain=blocks``: random boxes of side ``size``, their heights uniform in [0, ``height``]."""

    kind: ClassVar[str] = "blocks"
    height: float = 0.04  # the highest block
    size: float = 0.3  # side of a block

    def __post_init__(self) -> None:
        super().__post_init__()
        positive(self, "terrain", "size")
        non_negative(self, "terrain", "height")


@dataclass
class StonesConfig(TerrainConfig):
    """``terrain=stones``: square stones of side ``size``, ``gap`` apart, over a pit ``depth`` deep."""

    kind: ClassVar[str] = "stones"
    size: float = 0.2  # side of a stone
    gap: float = 0.1  # between two stones
    depth: float = 0.3  # of the pit between them

    def __post_init__(self) -> None:
        super().__post_init__()
        positive(self, "terrain", "size", "depth")
        non_negative(self, "terrain", "gap")


@dataclass
class RoughConfig(TerrainConfig):
    """``terrain=rough``: smooth noise of largest height ``amplitude`` and smoothing length ``wavelength``."""

    kind: ClassVar[str] = "rough"
    amplitude: float = 0.03  # the noise's largest height
    wavelength: float = 0.5  # the noise's smoothing length

    def __post_init__(self) -> None:
        super().__post_init__()
        positive(self, "terrain", "wavelength")
        non_negative(self, "terrain", "amplitude")


@dataclass(frozen=True)
class Box:
    """An axis-aligned box or, with ``roll`` or ``pitch``, one tilted about x or y: its top face is the
    walking surface."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]
    euler: tuple[float, float] = (0.0, 0.0)  # roll, pitch [rad], at most one of them non-zero


class Terrain:
    """The ground of ``cfg`` for ``seed``: the boxes and heightfield MuJoCo gets, and its height function."""

    def __init__(self, cfg: TerrainConfig, seed: int = 0):
        self.cfg = cfg
        self.rng = np.random.default_rng([seed, _STREAM])
        self.boxes: list[Box] = []
        self.floor = 0.0  # the infinite plane's height (below every surface)
        self._heights: np.ndarray | None = None  # rough: the grid (nx, ny) and its origin
        self._origin = (0.0, 0.0)
        placement = np.random.default_rng([seed, _STREAM, 1]).uniform(0.0, 1.0, 2)  # beside the heights' stream
        self.start = cfg.start + cfg.placement * placement[0]  # slope, stairs, stones: where they begin
        self._across = cfg.placement * (placement[1] - 0.5)  # stones: their rows' lateral shift
        _BUILDERS[type(cfg)](self, cfg)
        # The level boxes as arrays, so that a height is one vectorised test per point (500 Hz, ~200 blocks).
        level = [box for box in self.boxes if box.euler == (0.0, 0.0)]
        self._tilted = [box for box in self.boxes if box.euler != (0.0, 0.0)]
        centers = np.array([box.center for box in level]).reshape(-1, 3)
        halves = np.array([box.half for box in level]).reshape(-1, 3)
        self._low, self._high = centers[:, :2] - halves[:, :2], centers[:, :2] + halves[:, :2]
        self._tops = centers[:, 2] + halves[:, 2]

    @property
    def level(self) -> bool:
        """Whether the ground is the plane z = ``floor`` everywhere (no boxes, no heightfield)."""
        return not self.boxes and self._heights is None

    # The builders fill ``boxes`` (or the heightfield) and set ``floor``.
    def _build_flat(self, c: TerrainConfig) -> None:
        pass

    def _build_slope(self, c: SlopeConfig) -> None:
        tilt = math.radians(c.angle)
        if c.across:  # one plane through the origin, rising towards +y
            self.boxes.append(_tilted(0.0, 0.0, 2 * _FAR, c.width, tilt, across=True))
            self.floor = -abs(math.tan(tilt)) * c.width - 1.0
            return
        top, start = c.length * math.tan(tilt), self.start
        self._platform(-_FAR, start, 0.0)
        self.boxes.append(_tilted(start, 0.0, c.length / math.cos(tilt), c.width, tilt))
        self._platform(start + c.length, start + c.length + _FAR, top)
        self.floor = min(0.0, top) - _THICKNESS

    def _build_stairs(self, c: StairsConfig) -> None:
        self._platform(-_FAR, self.start, 0.0)
        for i in range(1, c.steps + 1):
            x0 = self.start + (i - 1) * c.tread
            self._platform(x0, x0 + c.tread, i * c.rise)
        end = self.start + c.steps * c.tread
        self._platform(end, end + _FAR, c.steps * c.rise)
        self.floor = min(0.0, c.steps * c.rise) - _THICKNESS

    def _build_blocks(self, c: BlocksConfig) -> None:
        for x0 in np.arange(c.start, c.start + c.length - 1e-9, c.size):
            for y0 in np.arange(-c.width / 2, c.width / 2 - 1e-9, c.size):
                top = float(self.rng.uniform(0.0, c.height))
                if top > 1e-4:
                    half = (c.size / 2, c.size / 2, top / 2)
                    self.boxes.append(Box((x0 + c.size / 2, y0 + c.size / 2, top / 2), half))

    def _build_stones(self, c: StonesConfig) -> None:
        pitch = c.size + c.gap
        self._platform(-_FAR, self.start, 0.0)
        count = max(1, int(math.floor((c.length + c.gap) / pitch)))
        rows = max(1, int(math.floor((c.width + c.gap) / pitch)))
        for i in range(count):
            for j in range(rows):
                x = self.start + c.gap + i * pitch + c.size / 2
                y = -((rows - 1) * pitch) / 2 + j * pitch + self._across
                self.boxes.append(Box((x, y, -c.depth / 2), (c.size / 2, c.size / 2, c.depth / 2)))
        end = self.start + c.gap + count * pitch
        self._platform(end, end + _FAR, 0.0)
        self.floor = -c.depth

    def _build_rough(self, c: RoughConfig) -> None:
        nx = int(math.ceil((c.start + c.length + 4.0) / _CELL)) + 1
        ny = int(math.ceil((c.width) / _CELL)) + 1
        noise = gaussian_filter(self.rng.standard_normal((nx, ny)), sigma=c.wavelength / _CELL / 2, mode="wrap")
        noise *= c.amplitude / max(float(np.abs(noise).max()), 1e-12)
        self._origin = (-2.0, -c.width / 2)
        x = self._origin[0] + np.arange(nx) * _CELL
        ramp = np.clip((x - c.start) / max(c.wavelength, _CELL), 0.0, 1.0)  # flat run-up, eased in
        self._heights = noise * ramp[:, None]
        self.floor = -c.amplitude - 1e-3

    def _platform(self, x0: float, x1: float, top: float) -> None:
        """A flat box from x0 to x1 across the terrain's width, its top at ``top``."""
        half_width = self.cfg.width / 2
        self.boxes.append(Box(((x0 + x1) / 2, 0.0, top - _THICKNESS / 2), ((x1 - x0) / 2, half_width, _THICKNESS / 2)))

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """The ground's height [m] under world points (x, y) (arrays broadcast)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        z = np.full(x.shape, self.floor)
        if len(self._tops):
            px, py = x[..., None], y[..., None]
            inside = ((px >= self._low[:, 0]) & (px <= self._high[:, 0])
                      & (py >= self._low[:, 1]) & (py <= self._high[:, 1]))
            z = np.maximum(z, np.where(inside, self._tops, -np.inf).max(axis=-1))
        for box in self._tilted:
            z = np.maximum(z, _tilted_top(box, x, y))
        if self._heights is not None:
            z = np.maximum(z, self._grid_height(x, y))
        return z

    def support(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """The ground a trunk above (x, y) stands over [m]: the height, except on stepping stones, where a pit
        is not ground: there the highest ground within a gap's width (so tilt and height are the stones')."""
        if not isinstance(self.cfg, StonesConfig):
            return self.height(x, y)
        steps = self.cfg.gap * np.array([-1.0, 0.0, 1.0])
        dx, dy = (offset.reshape(-1) for offset in np.meshgrid(steps, steps))
        x, y = np.asarray(x, dtype=float)[..., None], np.asarray(y, dtype=float)[..., None]
        return self.height(x + dx, y + dy).max(axis=-1)  # the nine offsets in one vectorised height

    def _grid_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of the heightfield (MuJoCo's triangles agree to within the cell's curvature)."""
        heights = self._heights
        u = np.clip((x - self._origin[0]) / _CELL, 0.0, heights.shape[0] - 1.000001)
        v = np.clip((y - self._origin[1]) / _CELL, 0.0, heights.shape[1] - 1.000001)
        i, j = np.floor(u).astype(int), np.floor(v).astype(int)
        fu, fv = u - i, v - j
        return ((1 - fu) * (1 - fv) * heights[i, j] + fu * (1 - fv) * heights[i + 1, j]
                + (1 - fu) * fv * heights[i, j + 1] + fu * fv * heights[i + 1, j + 1])

    def add_to(self, spec: mujoco.MjSpec) -> list[str]:
        """Add the ground to ``spec``; returns the names of its geoms (the plane first)."""
        names = ["floor"]
        floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                                        pos=[0, 0, self.floor], group=GROUND_GROUP)
        _checker(spec, floor)
        for i, box in enumerate(self.boxes):
            roll, pitch = box.euler
            quat = [math.cos((roll + pitch) / 2), math.sin(roll / 2), math.sin(pitch / 2), 0.0]  # one axis at a time
            geom = spec.worldbody.add_geom(name=f"terrain_box_{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                           pos=list(box.center), size=list(box.half), quat=quat, rgba=list(_COLOR),
                                           group=GROUND_GROUP)
            names.append(geom.name)
        if self._heights is not None:
            low, high = float(self._heights.min()), float(self._heights.max())
            span = max(high - low, 1e-6)
            nx, ny = self._heights.shape
            # MuJoCo's heightfield rows run along y and columns along x, elevation in [0, 1] times size[2].
            spec.add_hfield(name="rough", size=[(nx - 1) * _CELL / 2, (ny - 1) * _CELL / 2, span, 0.5],
                            nrow=ny, ncol=nx, userdata=((self._heights - low) / span).T.reshape(-1).tolist())
            center = (self._origin[0] + (nx - 1) * _CELL / 2, self._origin[1] + (ny - 1) * _CELL / 2)
            geom = spec.worldbody.add_geom(name="terrain_rough", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="rough",
                                           pos=[center[0], center[1], low], rgba=list(_COLOR), group=GROUND_GROUP)
            names.append(geom.name)
        return names


# Each kind's config and its builder: the one list of kinds (``TERRAINS`` serves the ``terrain`` group's schemas,
# ``/schema/terrain/<kind>``, as controllers are registered).
_BUILDERS = {TerrainConfig: Terrain._build_flat, SlopeConfig: Terrain._build_slope,
             StairsConfig: Terrain._build_stairs, BlocksConfig: Terrain._build_blocks,
             StonesConfig: Terrain._build_stones, RoughConfig: Terrain._build_rough}
TERRAINS: dict[str, type[TerrainConfig]] = {cls.kind: cls for cls in _BUILDERS}


def _tilted(x0: float, y0: float, length: float, width: float, tilt: float, across: bool = False) -> Box:
    """A ramp box whose top face starts on the line x = ``x0`` (or, ``across``, is centred on y = ``y0``) at
    z = 0 and rises at ``tilt`` rad along +x (``across``: along +y), ``length`` long on its face."""
    c, s = math.cos(tilt), math.sin(tilt)
    if across:
        top = np.array([0.0, y0, 0.0])
        normal = np.array([0.0, -s, c])
        return Box(tuple(top - normal * _THICKNESS / 2), (length / 2, width / (2 * c), _THICKNESS / 2), (tilt, 0.0))
    top = np.array([x0 + length * c / 2, y0, length * s / 2])
    normal = np.array([-s, 0.0, c])
    return Box(tuple(top - normal * _THICKNESS / 2), (length / 2, width / 2, _THICKNESS / 2), (0.0, -tilt))


def _tilted_top(box: Box, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of a tilted box's top face over (x, y), -inf outside its footprint."""
    roll, pitch = box.euler
    hx, hy, hz = box.half
    # The top face: centre + hz n, with n the box's z axis, spanning +-hx, +-hy along its x and y axes.
    rotation = _rotation(roll, pitch)
    n, ax, ay = rotation[:, 2], rotation[:, 0], rotation[:, 1]
    top = np.array(box.center) + hz * n
    # Solve (x, y) = top_xy + a ax_xy + b ay_xy for the face coordinates (a, b).
    matrix = np.array([[ax[0], ay[0]], [ax[1], ay[1]]])
    a, b = np.linalg.solve(matrix, np.stack([x - top[0], y - top[1]]).reshape(2, -1)).reshape(2, *x.shape)
    z = top[2] + a * ax[2] + b * ay[2]
    return np.where((np.abs(a) <= hx) & (np.abs(b) <= hy), z, -np.inf)


def _rotation(roll: float, pitch: float) -> np.ndarray:
    """R = R_y(pitch) R_x(roll) (one of them zero: the order does not matter)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return ry @ rx


def _checker(spec: mujoco.MjSpec, floor) -> None:
    """Looks only (videos): a checker floor and a light; no effect on the physics."""
    spec.add_texture(name="floor_checker", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.35, 0.4, 0.45],
                     rgb2=[0.25, 0.3, 0.35], width=256, height=256)
    material = spec.add_material(name="floor_checker", texrepeat=[2, 2], texuniform=True)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_checker"
    floor.material = "floor_checker"
    spec.worldbody.add_light(pos=[0, 0, 5], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
