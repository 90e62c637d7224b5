"""Shared team TSDF map on Open3D's tensor VoxelBlockGrid (DESIGN.md, Grids and traps).

Depth is float32 z-depth in metres (0 = invalid); colour goes in as uint8 or float in
[0, 1] and comes out of `render` and the extractors in [0, 1] (Open3D keeps the `color`
attribute scaled by 255 internally).

Open3D 0.20 behaviours absorbed here (numbers: one 64x64 view of the test box room,
rendered back from its own pose, over 40 random poses; each pinned by tests/test_tsdf.py):
- `depth_scale`, `depth_max` and `trunc_voxel_multiplier` go on every call; the defaults
  (1000, 3 m) drop most of a metric scene.
- Pixel conventions differ inside Open3D: `ray_cast` and the colour lookup of `integrate`
  put pixel centres at integer K coordinates, the depth lookup of `integrate` truncates
  (centres at u + 0.5, as in this project and RaycastingScene). One K for all of them
  shifts the map by half a pixel (1.2 cm on a wall seen at 60 deg); each gets its own.
- `ray_cast` reads the voxel at the lower corner of each sample's cell, so surfaces render
  half a voxel towards +x+y+z (86 % of the pixels within 1 voxel); casting from a camera
  moved by that half voxel reads the nearest voxel (99 %).
- The depth overload of `compute_unique_block_coordinates` reads every 4th pixel, which at
  64x64 misses about half the blocks (holes; 96.3 % of the pixels within 2 voxels). It is
  given the frame with each pixel repeated (see TOUCH_REPEAT): 99.5 %.
- `integrate` skips voxels projecting outside the image, but the zero crossing of an edge
  pixel's ray needs voxels just outside it: the first/last rows rendered 7-75 % valid.
  Frames are fused padded by PAD pixels (95-99.7 %).
- `ray_cast` keeps a per-grid fragment buffer that grows only after a call overflowed it,
  and that call comes back partial or all zeros ("the first ray_cast is empty"). Every new
  grid is warmed with one large synthetic cast, and a render that could need more
  fragments than any earlier one is cast twice.
- `ray_cast` builds its range map from `block_coords`; `render` passes the active blocks
  in the view frustum (DESIGN.md measured casting all blocks >100x slower; with ~1-3k
  blocks on one or two cores here both cost the same). Every CPU call also copies the
  whole hash map, ~0.3 us per allocated block whatever the frustum: 1 ms at 4k blocks,
  7 ms at 16k. Depth-only renders (the env's d_before and d_after) therefore run
  `colmar.mapping.raycast`, the same cast compiled on the grid's buffers.
- `integrate` visits every voxel of the frame's blocks, ~30 ns each (4.8-5.7 ms per 64x64 frame in
  `colmar bench sensing`); `colmar.mapping.integration`, its voxel loop compiled on the same buffers,
  takes 2.6-3.1 ms.
- `extract_point_cloud` / `extract_triangle_mesh` raise on an empty hash map (with blocks
  but no weight above the threshold they return nothing, without error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh

from colmar.geometry import PinholeCamera, camera_center
from colmar.mapping import integration, raycast

CPU = o3d.core.Device("CPU:0")
# The warm-up cast below overflows Open3D's fragment buffer on purpose, which it reports
# as a warning on every new grid; only errors are worth a user's attention.
o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)

# Render range: ray_cast starts each ray at its range-map minimum, so depth_min only
# has to be positive.
RENDER_DEPTH_MIN = 0.01
# Range map cell = 8x8 pixels: 8x8 cells at 64x64, one 16x16 fragment per block. ray_cast needs the
# image size divisible by it (at 12x12 its range map misses pixels 8-11 and the whole render comes back
# empty, or a call runs on for minutes), so a camera whose size 8 does not divide takes the largest of
# 4, 2, 1 that does.
RANGE_MAP_DOWN_FACTOR = 8
RANGE_FRAGMENT_SIZE = 16  # Open3D's fragment edge, in range-map cells
# Fragment capacity of the warm-up cast: above any frustum of a room-sized scene at the
# policy and 3DGS resolutions; costs ~2 ms per new grid on one core.
WARMUP_FRAGMENTS = 8192
# Pixels fused beyond each image edge: an edge ray's zero crossing reads voxels up to a
# voxel outside the frustum (~2 pixels at 1 m). Smooth surfaces are continued linearly,
# across a relative depth step above DISCONTINUITY the edge pixel repeats.
PAD = 2
DISCONTINUITY = 0.05
# The depth overload of compute_unique_block_coordinates reads every 4th pixel; the
# frame it gets has each pixel repeated TOUCH_REPEAT x, i.e. one ray per 2x2 pixels.
TOUCH_REPEAT = 2
# Colour channels and voxel attributes, all float32 so depth may be float32 metres
# (Open3D only accepts (float depth, float colour) or (uint16 depth, uint8 colour)).
ATTRIBUTES = ("tsdf", "weight", "color")
ATTRIBUTE_CHANNELS = (1, 1, 3)


@dataclass(frozen=True)
class TSDFConfig:
    voxel_size: float = 0.05
    block_resolution: int = 8
    trunc_voxels: float = 8.0
    # Blocks are allocated within this many voxels of each depth sample along its ray; the
    # TSDF inside them is still truncated at trunc_voxels. 4 instead of 8: 33-43 % fewer
    # blocks (integrate time, memory, ray_cast's per-block copy) at the same render and
    # extraction accuracy (box room and living-room, measured).
    alloc_band_voxels: float = 4.0
    depth_max: float = 8.0
    # The CPU hash map rehashes (grows) when full; this only sets the first allocation.
    initial_block_count: int = 4000
    weight_threshold: float = 1.0
    extract_weight_threshold: float = 0.5

    @property
    def block_size(self) -> float:
        return self.voxel_size * self.block_resolution


@dataclass(frozen=True)
class _CameraTensors:
    render_intrinsic: o3d.core.Tensor  # for ray_cast
    fuse_intrinsic: o3d.core.Tensor  # for integrate, of the PAD-padded frame
    touch_intrinsic: o3d.core.Tensor  # for the block search, of the padded frame repeated (half a pixel is moot)
    frustum_tangents: np.ndarray  # (4,) tan of the right, left, bottom, top image bounds
    fragments_per_block: int  # upper bound of range-map fragments one block can take
    range_map_down_factor: int  # pixels per range-map cell side: RANGE_MAP_DOWN_FACTOR, or what divides the size


@dataclass(frozen=True)
class Frame:
    """A depth frame as it is fused, so that its blocks and its fusion share one preparation."""

    padded_depth: np.ndarray | None  # the PAD-padded float32 depth; None when no pixel is valid within range
    extrinsic: o3d.core.Tensor
    blocks: o3d.core.Tensor  # (M, 3) int32 blocks it is fused into


def _camera_tensors(camera: PinholeCamera) -> _CameraTensors:
    intrinsic = camera.intrinsic
    # ray_cast casts pixel x through K coordinate x: centres at integers.
    render = intrinsic.copy()
    render[:2, 2] -= 0.5
    # integrate reads depth pixel int(u), so pixel i spans [i, i + 1) as in this project,
    # and colour at round() of that pixel's corner reprojected: the same pixel.
    fuse = intrinsic.copy()
    fuse[:2, 2] += PAD
    touch = fuse.copy()
    touch[:2] *= TOUCH_REPEAT
    fx, fy, cx, cy = intrinsic[0, 0], intrinsic[1, 1], intrinsic[0, 2], intrinsic[1, 2]
    tangents = np.array([(camera.width - cx) / fx, cx / fx, (camera.height - cy) / fy, cy / fy])
    factor = next(f for f in (RANGE_MAP_DOWN_FACTOR, 4, 2, 1) if camera.width % f == 0 and camera.height % f == 0)
    cells = factor * RANGE_FRAGMENT_SIZE
    fragments = math.ceil(camera.height / cells) * math.ceil(camera.width / cells)
    return _CameraTensors(o3d.core.Tensor(render), o3d.core.Tensor(fuse), o3d.core.Tensor(touch), tangents, fragments,
                          factor)


def _pad_depth(depth: np.ndarray) -> np.ndarray:
    """Pad PAD pixels: smooth surfaces continue linearly (point reflection about the edge), else the edge repeats."""
    edge = np.pad(depth, PAD, mode="edge")
    linear = np.pad(depth, PAD, mode="reflect", reflect_type="odd")
    smooth = (linear > 0) & (np.abs(linear - edge) <= DISCONTINUITY * PAD * edge)
    return np.where(smooth, linear, edge)


def _empty_block_coords(device: o3d.core.Device) -> o3d.core.Tensor:
    return o3d.core.Tensor(np.zeros((0, 3), dtype=np.int32), device=device)


class TSDFMap:
    """One team's fused TSDF. Call `reset()` between episodes for a fresh, warmed grid.

    `compiled` (on the CPU): integrate and depth-only renders run `colmar.mapping.integration` and
    `colmar.mapping.raycast` on the grid's buffers, Open3D's arithmetic to the bit; False keeps Open3D's own
    calls (the reference of the tests and benchmarks).
    """

    def __init__(self, config: TSDFConfig | None = None, device: o3d.core.Device = CPU, compiled: bool = True):
        self.config = config or TSDFConfig()
        self.device = device
        self.compiled = compiled and device == CPU
        self._cameras: dict[PinholeCamera, _CameraTensors] = {}
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        """Drop everything and start a fresh grid, already warmed up for `ray_cast`."""
        cfg = self.config
        self._grid = o3d.t.geometry.VoxelBlockGrid(
            attr_names=list(ATTRIBUTES),
            attr_dtypes=[o3d.core.float32] * len(ATTRIBUTES),
            attr_channels=[[c] for c in ATTRIBUTE_CHANNELS],
            voxel_size=cfg.voxel_size,
            block_resolution=cfg.block_resolution,
            block_count=cfg.initial_block_count,
            device=self.device,
        )
        self._block_lookup = None  # the compiled cast's (hash map (size, capacity), lo, lookup), built on first use
        self._warm_up()

    def _warm_up(self) -> None:
        # The fragment buffer is sized by the calls that overflowed it, not by the hash
        # map, so casting WARMUP_FRAGMENTS blocks that do not exist (a square wall of
        # them in front of an identity camera, one fragment each) grows it for good. That
        # cast's "could not generate full range map" warning is expected and silenced.
        side = math.ceil(math.sqrt(WARMUP_FRAGMENTS))
        ij = np.indices((side, side)).reshape(2, -1).T[:WARMUP_FRAGMENTS] - side // 2
        coords = np.column_stack([ij, np.full(len(ij), side)]).astype(np.int32)
        focal = 32.0  # 64x64 image, 90 deg: the +-side/2 wall spans the middle half
        intrinsic = o3d.core.Tensor(np.array([[focal, 0.0, 32.0], [0.0, focal, 32.0], [0.0, 0.0, 1.0]]))
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            self._grid.ray_cast(
                o3d.core.Tensor(coords, device=self.device), intrinsic, o3d.core.Tensor(np.eye(4)), 64, 64,
                render_attributes=["depth"], depth_scale=1.0, depth_min=RENDER_DEPTH_MIN,
                depth_max=2.0 * side * self.config.block_size, weight_threshold=self.config.weight_threshold,
                trunc_voxel_multiplier=self.config.trunc_voxels, range_map_down_factor=RANGE_MAP_DOWN_FACTOR,
            )
        self._fragment_capacity = WARMUP_FRAGMENTS

    # ------------------------------------------------------------------ properties
    @property
    def grid(self) -> o3d.t.geometry.VoxelBlockGrid:
        return self._grid

    @property
    def num_blocks(self) -> int:
        return int(self._grid.hashmap().size())

    @property
    def memory_bytes(self) -> int:
        """Bytes allocated for voxel values and keys (the hash map's capacity, not its size)."""
        cfg = self.config
        per_block = cfg.block_resolution**3 * sum(ATTRIBUTE_CHANNELS) * 4 + 3 * 4
        return int(self._grid.hashmap().capacity()) * per_block

    # ------------------------------------------------------------------ helpers
    def _camera(self, camera: PinholeCamera) -> _CameraTensors:
        if camera not in self._cameras:
            self._cameras[camera] = _camera_tensors(camera)
        return self._cameras[camera]

    def _depth_max(self, camera: PinholeCamera) -> float:
        return min(self.config.depth_max, camera.max_range)

    def _padded_depth(self, depth: np.ndarray, camera: PinholeCamera) -> np.ndarray | None:
        """The padded frame Open3D fuses, or None when no pixel is valid within range."""
        depth = np.asarray(depth, dtype=np.float32)
        if depth.shape != (camera.height, camera.width):
            raise ValueError(f"depth shape {depth.shape} does not match camera {camera.height}x{camera.width}")
        depth = np.where(np.isfinite(depth), depth, np.float32(0.0))
        if not np.any((depth > 0) & (depth <= self._depth_max(camera))):
            return None  # Open3D raises "No block is touched" on such a frame
        return _pad_depth(depth)

    def _touched_blocks(self, padded: np.ndarray, camera: PinholeCamera, extrinsic: o3d.core.Tensor) -> o3d.core.Tensor:
        repeated = np.repeat(np.repeat(padded, TOUCH_REPEAT, axis=0), TOUCH_REPEAT, axis=1)
        return self._grid.compute_unique_block_coordinates(
            o3d.t.geometry.Image(o3d.core.Tensor(repeated, device=self.device)), self._camera(camera).touch_intrinsic,
            extrinsic, depth_scale=1.0, depth_max=self._depth_max(camera),
            trunc_voxel_multiplier=self.config.alloc_band_voxels,
        )

    # ------------------------------------------------------------------ fusion
    def frame(self, depth: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray,
              block_coords: o3d.core.Tensor | None = None) -> Frame:
        """A depth frame prepared for `integrate_frame`, with its `frustum_blocks` unless `block_coords` is given."""
        padded = self._padded_depth(depth, camera)
        extrinsic_t = o3d.core.Tensor(extrinsic)
        if block_coords is None:
            block_coords = _empty_block_coords(self.device) if padded is None else \
                self._touched_blocks(padded, camera, extrinsic_t)
        return Frame(padded, extrinsic_t, block_coords)

    def frustum_blocks(self, depth: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray) -> o3d.core.Tensor:
        """(M, 3) int32 blocks within alloc_band_voxels of a depth frame's samples, along their rays."""
        return self.frame(depth, camera, extrinsic).blocks

    def integrate(self, depth: np.ndarray, color: np.ndarray, camera: PinholeCamera, extrinsic: np.ndarray,
                  block_coords: o3d.core.Tensor | None = None) -> o3d.core.Tensor:
        """Fuse one RGB-D frame into `block_coords` (default: its `frustum_blocks`); returns the blocks used."""
        frame = self.frame(depth, camera, extrinsic, block_coords)
        self.integrate_frame(frame, color, camera)
        return frame.blocks

    def integrate_frame(self, frame: Frame, color: np.ndarray, camera: PinholeCamera) -> None:
        """Fuse a prepared frame with its colour image into the frame's blocks."""
        rgb = np.asarray(color)
        if rgb.shape != (camera.height, camera.width, 3):
            raise ValueError(f"color shape {rgb.shape} does not match camera {camera.height}x{camera.width}x3")
        if frame.padded_depth is None:
            return
        rgb = rgb.astype(np.float32) / np.float32(255.0) if rgb.dtype == np.uint8 else rgb.astype(np.float32)
        rgb = np.pad(rgb, ((PAD, PAD), (PAD, PAD), (0, 0)), mode="edge")
        if self.compiled:
            self._integrate_compiled(frame, rgb, camera)
        else:
            self._integrate_open3d(frame, rgb, camera)

    def _integrate_open3d(self, frame: Frame, padded_rgb: np.ndarray, camera: PinholeCamera) -> None:
        """Open3D's integrate of a prepared frame and its padded (H, W, 3) float32 colour."""
        self._grid.integrate(
            frame.blocks, o3d.t.geometry.Image(o3d.core.Tensor(frame.padded_depth, device=self.device)),
            o3d.t.geometry.Image(o3d.core.Tensor(padded_rgb, device=self.device)),
            self._camera(camera).fuse_intrinsic, frame.extrinsic, depth_scale=1.0,
            depth_max=self._depth_max(camera), trunc_voxel_multiplier=self.config.trunc_voxels,
        )

    def _integrate_compiled(self, frame: Frame, padded_rgb: np.ndarray, camera: PinholeCamera) -> None:
        """`_integrate_open3d` with the voxel loop by `colmar.mapping.integration`: Open3D's hash map activates
        and finds the blocks (as its integrate does), the kernel updates their voxels in place."""
        hashmap = self._grid.hashmap()
        hashmap.activate(frame.blocks)
        buffers, _ = hashmap.find(frame.blocks)
        # After the activation: a rehash moves the buffers.
        attribute = self._grid.attribute
        integration.integrate(attribute("tsdf").numpy()[..., 0], attribute("weight").numpy()[..., 0],
                              attribute("color").numpy(), hashmap.key_tensor().numpy(), buffers.numpy(),
                              frame.padded_depth, padded_rgb, self._camera(camera).fuse_intrinsic.numpy(),
                              frame.extrinsic.numpy(), self.config.voxel_size, self.config.trunc_voxels,
                              self._depth_max(camera))

    # ------------------------------------------------------------------ rendering
    def active_block_coords(self) -> np.ndarray:
        """(N, 3) int32 coordinates of every allocated block."""
        hashmap = self._grid.hashmap()
        # Gathering in numpy is ~4x faster than Open3D's advanced indexing here.
        return hashmap.key_tensor().cpu().numpy()[hashmap.active_buf_indices().cpu().numpy()]

    def visible_blocks(self, camera: PinholeCamera, extrinsic: np.ndarray) -> o3d.core.Tensor:
        """(M, 3) int32 active blocks whose bounding sphere meets the camera frustum (near 0, far depth_max)."""
        keys = self.active_block_coords()
        block_size = self.config.block_size
        radius = 0.5 * math.sqrt(3.0) * block_size
        centres = (keys.astype(np.float64) + 0.5) * block_size
        x, y, z = extrinsic[:3, :3] @ centres.T + extrinsic[:3, 3:4]
        # Signed distance from the sphere centre to each side plane through the optical centre.
        tan_r, tan_l, tan_b, tan_t = self._camera(camera).frustum_tangents
        inside = (z > -radius) & (z < self._depth_max(camera) + radius)
        inside &= (tan_r * z - x) > -radius * math.hypot(1.0, tan_r)
        inside &= (tan_l * z + x) > -radius * math.hypot(1.0, tan_l)
        inside &= (tan_b * z - y) > -radius * math.hypot(1.0, tan_b)
        inside &= (tan_t * z + y) > -radius * math.hypot(1.0, tan_t)
        return o3d.core.Tensor(np.ascontiguousarray(keys[inside]), device=self.device)

    def _ray_cast(self, block_coords: o3d.core.Tensor, camera: PinholeCamera, extrinsic: o3d.core.Tensor,
                  attributes: list[str]) -> o3d.t.geometry.TensorMap:
        return self._grid.ray_cast(
            block_coords, self._camera(camera).render_intrinsic, extrinsic, camera.width, camera.height,
            render_attributes=attributes, depth_scale=1.0, depth_min=RENDER_DEPTH_MIN,
            depth_max=self._depth_max(camera), weight_threshold=self.config.weight_threshold,
            trunc_voxel_multiplier=self.config.trunc_voxels,
            range_map_down_factor=self._camera(camera).range_map_down_factor,
        )

    def render(self, camera: PinholeCamera, extrinsic: np.ndarray, block_coords: o3d.core.Tensor | None = None,
               with_color: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Ray-cast the map: z-depth (H, W) float32 metres (0 = no surface) and colour (H, W, 3) float32 in [0, 1].

        `block_coords` bounds the cast (e.g. a depth frame's `frustum_blocks`); by default
        the active blocks in the view frustum. Without colour (None) the cast is compiled
        (`colmar.mapping.raycast`: Open3D's depth to the bit, 2-3x faster) unless `compiled` is off.
        """
        if block_coords is None:
            block_coords = self.visible_blocks(camera, extrinsic)
        # ray_cast reads the voxel at the lower corner of each sample's cell, which moves
        # every surface half a voxel towards +x+y+z; casting from a camera shifted by that
        # half voxel makes it read the nearest voxel instead.
        extrinsic = np.array(extrinsic, dtype=np.float64)
        extrinsic[:3, 3] -= extrinsic[:3, :3] @ np.full(3, 0.5 * self.config.voxel_size)
        if with_color or not self.compiled:
            depth, color = self._render_open3d(camera, extrinsic, block_coords, with_color)
        else:
            depth, color = self._render_depth_compiled(camera, extrinsic, block_coords), None
        valid = np.isfinite(depth) & (depth > 0.0)
        depth = np.where(valid, depth, np.float32(0.0)).astype(np.float32, copy=False)
        if color is None:
            return depth, None
        color = np.where(valid[..., None], np.clip(color, 0.0, 1.0), np.float32(0.0))
        return depth, color.astype(np.float32, copy=False)

    def _render_open3d(self, camera: PinholeCamera, extrinsic: np.ndarray, block_coords: o3d.core.Tensor,
                       with_color: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Open3D's ray_cast from the (already shifted) `extrinsic`: raw depth (H, W) and colour (H, W, 3) or None."""
        extrinsic_t = o3d.core.Tensor(extrinsic)
        attributes = ["depth", "color"] if with_color else ["depth"]
        fragments = block_coords.shape[0] * self._camera(camera).fragments_per_block
        if fragments > self._fragment_capacity:
            with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
                self._ray_cast(block_coords, camera, extrinsic_t, attributes)  # may overflow once, growing the buffer
            self._fragment_capacity = fragments
        result = self._ray_cast(block_coords, camera, extrinsic_t, attributes)
        return result["depth"].cpu().numpy()[..., 0], result["color"].cpu().numpy() if with_color else None

    def _render_depth_compiled(self, camera: PinholeCamera, extrinsic: np.ndarray,
                               block_coords: o3d.core.Tensor) -> np.ndarray:
        """`_render_open3d`'s raw depth, without colour, by `colmar.mapping.raycast` on the grid's buffers."""
        hashmap = self._grid.hashmap()
        version = (int(hashmap.size()), int(hashmap.capacity()))  # blocks are only ever added, or moved by a rehash
        if self._block_lookup is None or self._block_lookup[0] != version:
            self._block_lookup = (version, *raycast.block_lookup(hashmap.key_tensor().numpy(),
                                                                 hashmap.active_buf_indices().numpy()))
        tensors = self._camera(camera)
        intrinsic = tensors.render_intrinsic.numpy()
        cfg = self.config
        ranges = raycast.estimate_range(block_coords.numpy(), intrinsic, extrinsic, camera.height, camera.width,
                                        tensors.range_map_down_factor, cfg.block_resolution, cfg.voxel_size,
                                        RENDER_DEPTH_MIN, self._depth_max(camera))
        camera_to_world = np.eye(4)
        camera_to_world[:3, :3] = extrinsic[:3, :3].T
        camera_to_world[:3, 3] = camera_center(extrinsic)
        _, lo, lookup = self._block_lookup
        return raycast.ray_cast_depth(lo, lookup, self._grid.attribute("tsdf").numpy()[..., 0],
                                      self._grid.attribute("weight").numpy()[..., 0], ranges, intrinsic,
                                      camera_to_world, camera.height, camera.width, tensors.range_map_down_factor,
                                      cfg.block_resolution, cfg.voxel_size, cfg.weight_threshold, cfg.trunc_voxels)

    # ------------------------------------------------------------------ extraction
    def extract_point_cloud(self) -> tuple[np.ndarray, np.ndarray]:
        """Surface points (M, 3) float64 and colours (M, 3) float32 in [0, 1]; empty arrays if none."""
        if self.num_blocks == 0:
            # The only case Open3D raises in ("Input number of keys should > 0").
            return np.zeros((0, 3), dtype=np.float64), np.zeros((0, 3), dtype=np.float32)
        cloud = self._grid.extract_point_cloud(weight_threshold=self.config.extract_weight_threshold)
        points = cloud.point.positions.cpu().numpy().astype(np.float64)
        colors = cloud.point.colors.cpu().numpy().astype(np.float32)
        return points, np.clip(colors, 0.0, 1.0)

    def extract_mesh(self) -> trimesh.Trimesh:
        """Marching-cubes surface with uint8 RGBA vertex colours; an empty mesh when nothing is fused."""
        if self.num_blocks == 0:
            return trimesh.Trimesh()
        mesh = self._grid.extract_triangle_mesh(weight_threshold=self.config.extract_weight_threshold)
        vertices = mesh.vertex.positions.cpu().numpy().astype(np.float64)
        faces = mesh.triangle.indices.cpu().numpy().astype(np.int64)
        rgb = np.clip(np.rint(mesh.vertex.colors.cpu().numpy() * 255.0), 0, 255).astype(np.uint8)
        rgba = np.column_stack([rgb, np.full(len(rgb), 255, dtype=np.uint8)])
        return trimesh.Trimesh(vertices=vertices, faces=faces, vertex_colors=rgba, process=False)
