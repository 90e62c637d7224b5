"""TSDFMap against ground truth ray-cast from a box room, plus one test per Open3D trap."""

import numpy as np
import open3d as o3d
import pytest

from colmar.geometry import PinholeCamera, Pose, extrinsic_matrix
import colmar.mapping.tsdf as tsdf_module
from colmar.mapping.tsdf import TSDFConfig, TSDFMap
from tests.conftest import box_room

CAMERA = PinholeCamera(64, 64, 90.0, 8.0)
VOXEL = TSDFConfig().voxel_size
POSE_A = Pose(-2.0, -1.0, 1.2, 0.4, 0.0)  # sees the obstacle and the far +x wall ~5 m away
POSE_B = Pose(2.2, -1.8, 1.5, 2.3, -0.2)  # a second agent across the room
OFFSET = (0.013, 0.027, 0.011)  # keeps the walls off the voxel lattice, as in any real scene


class GroundTruth:
    """Depth and colour of the room by Open3D ray casting, in the project's conventions."""

    def __init__(self):
        mesh = box_room(obstacle=True)
        mesh.apply_translation(OFFSET)
        self.face_colors = np.asarray(mesh.visual.face_colors)[:, :3]
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                                 o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))

    def view(self, pose: Pose, camera: PinholeCamera = CAMERA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        extrinsic = extrinsic_matrix(pose)
        rays = self.scene.create_rays_pinhole(o3d.core.Tensor(camera.intrinsic), o3d.core.Tensor(extrinsic),
                                              camera.width, camera.height)
        hits = self.scene.cast_rays(rays)
        depth = hits["t_hit"].numpy()  # unnormalised K^-1 [u+.5, v+.5, 1] rays: t is z-depth
        valid = np.isfinite(depth) & (depth <= camera.max_range)
        depth = np.where(valid, depth, 0.0).astype(np.float32)
        faces = np.where(valid, hits["primitive_ids"].numpy(), 0).astype(np.int64)
        color = np.where(valid[..., None], self.face_colors[faces], 0).astype(np.uint8)
        return depth, color, extrinsic

    def distance(self, points: np.ndarray) -> np.ndarray:
        return self.scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()


@pytest.fixture(scope="module")
def gt() -> GroundTruth:
    return GroundTruth()


def fused(gt: GroundTruth, *poses: Pose, config: TSDFConfig | None = None) -> TSDFMap:
    tsdf = TSDFMap(config)
    for pose in poses:
        depth, color, extrinsic = gt.view(pose)
        tsdf.integrate(depth, color, CAMERA, extrinsic)
    return tsdf


def close_fraction(rendered: np.ndarray, truth: np.ndarray, tolerance: float = 2 * VOXEL) -> float:
    """Share of the valid ground-truth pixels rendered within `tolerance` (holes count as misses)."""
    valid = truth > 0
    return float(np.mean(np.abs(rendered[valid] - truth[valid]) <= tolerance))


def raw_grid() -> o3d.t.geometry.VoxelBlockGrid:
    return o3d.t.geometry.VoxelBlockGrid(["tsdf", "weight", "color"], [o3d.core.float32] * 3, [[1], [1], [3]],
                                         VOXEL, 8, 4000)


def raw_fused(gt: GroundTruth, pose: Pose, **metric) -> tuple[o3d.t.geometry.VoxelBlockGrid, o3d.core.Tensor]:
    """Plain Open3D: one frame fused with the given (or Open3D's default) scale arguments."""
    depth, color, extrinsic = gt.view(pose)
    grid = raw_grid()
    depth_image = o3d.t.geometry.Image(o3d.core.Tensor(depth))
    color_image = o3d.t.geometry.Image(o3d.core.Tensor(color.astype(np.float32) / 255.0))
    intrinsic, extrinsic_t = o3d.core.Tensor(CAMERA.intrinsic), o3d.core.Tensor(extrinsic)
    blocks = grid.compute_unique_block_coordinates(depth_image, intrinsic, extrinsic_t, **metric)
    grid.integrate(blocks, depth_image, color_image, intrinsic, extrinsic_t, **metric)
    return grid, blocks


METRIC = dict(depth_scale=1.0, depth_max=8.0, trunc_voxel_multiplier=8.0)


def raw_ray_cast(grid, blocks, pose: Pose, weight_threshold: float = 1.0) -> np.ndarray:
    result = grid.ray_cast(blocks, o3d.core.Tensor(CAMERA.intrinsic), o3d.core.Tensor(extrinsic_matrix(pose)),
                           CAMERA.width, CAMERA.height, render_attributes=["depth", "color"], depth_scale=1.0,
                           depth_min=0.01, depth_max=8.0, weight_threshold=weight_threshold,
                           trunc_voxel_multiplier=8.0, range_map_down_factor=8)
    return result["depth"].numpy()[..., 0]


# ---------------------------------------------------------------- accuracy


def test_render_reproduces_the_fused_view(gt):
    depth, color, extrinsic = gt.view(POSE_A)
    tsdf = fused(gt, POSE_A)
    rendered, rendered_color = tsdf.render(CAMERA, extrinsic)
    assert rendered.dtype == np.float32 and rendered.shape == depth.shape
    assert rendered_color.dtype == np.float32 and rendered_color.shape == depth.shape + (3,)
    assert close_fraction(rendered, depth) >= 0.95
    # Regression for the pixel-centre and lower-corner-voxel conventions (86 % without).
    assert close_fraction(rendered, depth, VOXEL) >= 0.95
    # Colours come back in [0, 1]; away from wall seams they are the wall's colour.
    hit = rendered > 0
    error = np.abs(rendered_color[hit] - color[hit] / 255.0).max(axis=1)
    assert rendered_color.min() >= 0.0 and rendered_color.max() <= 1.0
    assert np.mean(error < 0.1) >= 0.9


@pytest.mark.parametrize("side", [12, 20, 36])  # 8 divides none: Open3D's range map would miss pixels
def test_a_camera_whose_size_8_does_not_divide_renders_the_fused_view(gt, side):
    camera = PinholeCamera(side, side, CAMERA.hfov_deg, CAMERA.max_range)
    depth, _, extrinsic = gt.view(POSE_A, camera)
    rendered, _ = fused(gt, POSE_A).render(camera, extrinsic, with_color=False)
    assert close_fraction(rendered, depth) >= 0.85  # coarse pixels: the outer ring is a larger share


def test_border_pixels_render(gt):
    # Regression for Open3D's unfused outer pixel ring (closed by edge padding).
    depth, _, extrinsic = gt.view(POSE_A)
    rendered, _ = fused(gt, POSE_A).render(CAMERA, extrinsic)
    ring = np.ones_like(depth, dtype=bool)
    ring[1:-1, 1:-1] = False
    assert np.mean(rendered[ring] > 0) >= 0.9


def test_render_from_a_slightly_moved_pose_stays_close(gt):
    tsdf = fused(gt, POSE_A)
    moved = Pose(POSE_A.x + 0.1, POSE_A.y + 0.05, POSE_A.z, POSE_A.yaw + np.deg2rad(3.0), POSE_A.pitch)
    depth, _, extrinsic = gt.view(moved)
    rendered, _ = tsdf.render(CAMERA, extrinsic)
    assert np.mean(rendered[depth > 0] > 0) >= 0.9  # a few columns were never seen
    both = (rendered > 0) & (depth > 0)
    assert np.mean(np.abs(rendered[both] - depth[both]) <= 2 * VOXEL) >= 0.93


def test_extraction_after_one_view_lies_on_the_surface(gt):
    points, colors = fused(gt, POSE_A).extract_point_cloud()
    assert points.dtype == np.float64 and colors.dtype == np.float32
    assert len(points) > 1000 and colors.shape == points.shape
    assert np.quantile(gt.distance(points), 0.99) <= 2 * VOXEL
    assert colors.min() >= 0.0 and colors.max() <= 1.0


def test_extracted_wall_is_not_shifted(gt):
    # Regression for integrate's depth-pixel convention: one K for depth and colour put
    # this wall, seen at ~60 deg, 1.2 cm off.
    pose = Pose(-2.0, -1.5, 1.5, 1.2, 0.0)
    points, _ = fused(gt, pose).extract_point_cloud()
    wall_y = 2.5 + OFFSET[1]
    on_wall = ((np.abs(points[:, 1] - wall_y) < 0.15) & (np.abs(points[:, 0]) < 2.7)
               & (points[:, 2] > 0.3) & (points[:, 2] < 2.7))
    assert on_wall.sum() > 1000
    assert abs(np.mean(points[on_wall, 1] - wall_y)) < 0.005


def test_extract_mesh_has_uint8_colours_on_the_surface(gt):
    mesh = fused(gt, POSE_A).extract_mesh()
    assert len(mesh.faces) > 1000
    assert mesh.visual.vertex_colors.dtype == np.uint8
    assert np.quantile(gt.distance(np.asarray(mesh.vertices)), 0.99) <= 2 * VOXEL


def test_depth_only_render_is_the_same_depth(gt):
    tsdf = fused(gt, POSE_A)
    extrinsic = extrinsic_matrix(POSE_A)
    depth, color = tsdf.render(CAMERA, extrinsic, with_color=False)
    assert color is None
    np.testing.assert_array_equal(depth, tsdf.render(CAMERA, extrinsic)[0])


@pytest.mark.parametrize("camera", [CAMERA, PinholeCamera(96, 72, 75.0, 8.0), PinholeCamera(20, 20, 90.0, 8.0)])
def test_the_compiled_depth_cast_is_open3ds_to_the_bit(gt, camera):
    """colmar.mapping.raycast against VoxelBlockGrid.ray_cast: maps of 1-4 frames grown past their first hash map
    (a rehash moves blocks), the env's frame blocks and the frustum's, 12 poses; every pixel equal."""
    rng = np.random.default_rng(5)
    tsdf = TSDFMap(TSDFConfig(initial_block_count=64))
    poses = [Pose(*rng.uniform((-2.5, -2.0, 0.6, -np.pi, -0.4), (2.5, 2.0, 2.0, np.pi, 0.3))) for _ in range(12)]
    compared = 0
    for index, pose in enumerate(poses):
        depth, color, extrinsic = gt.view(pose, camera)
        shifted = np.array(extrinsic)
        shifted[:3, 3] -= shifted[:3, :3] @ np.full(3, 0.5 * VOXEL)
        frame_blocks = tsdf.frustum_blocks(depth, camera, extrinsic)
        for blocks in (frame_blocks, tsdf.visible_blocks(camera, extrinsic)):
            reference, _ = tsdf._render_open3d(camera, shifted, blocks, with_color=False)
            np.testing.assert_array_equal(tsdf._render_depth_compiled(camera, shifted, blocks), reference)
            compared += np.count_nonzero(reference)
        if index % 3 != 2:  # some poses only look
            tsdf.integrate(depth, color, camera, extrinsic)
    assert tsdf.num_blocks > 64 and compared > 0.5 * len(poses) * camera.width * camera.height


def _voxels_by_block(tsdf: TSDFMap) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The active blocks' keys, sorted, and each attribute's voxels in that order."""
    hashmap = tsdf.grid.hashmap()
    active = hashmap.active_buf_indices().numpy()
    keys = hashmap.key_tensor().numpy()[active]
    order = np.lexsort(keys.T[::-1])
    return keys[order], {name: tsdf.grid.attribute(name).numpy()[active[order]] for name in ("tsdf", "weight", "color")}


@pytest.mark.parametrize("camera", [CAMERA, PinholeCamera(96, 72, 75.0, 8.0), PinholeCamera(20, 20, 90.0, 2.5)])
def test_the_compiled_integrate_is_open3ds_to_the_bit(gt, camera):
    """colmar.mapping.integration against VoxelBlockGrid.integrate: 10 frames (uint8 and float colour, one with
    invalid pixels, pixels at and beyond depth_max, one from inside the wall's truncation band) fused into maps grown past their first
    hash map; every block's tsdf, weight and colour equal, after every frame."""
    rng = np.random.default_rng(11)
    poses = [Pose(*rng.uniform((-2.5, -2.0, 0.6, -np.pi, -0.4), (2.5, 2.0, 2.0, np.pi, 0.3))) for _ in range(9)]
    poses.append(Pose(2.95, 0.0, 1.2, 0.0, 0.0))  # 5 cm from the +x wall, facing it
    config = TSDFConfig(initial_block_count=64)
    compiled, reference = TSDFMap(config), TSDFMap(config, compiled=False)
    fused_voxels = 0
    for index, pose in enumerate(poses):
        depth, color, extrinsic = gt.view(pose, camera)
        if index == 3:
            depth[: camera.height // 3] = 0.0
            depth[-2] = 50.0  # beyond depth_max
            depth[-1] = min(tsdf_module.TSDFConfig().depth_max, camera.max_range)  # at it: fused
        if index % 2:
            color = color.astype(np.float32) / 255.0
        compiled.integrate(depth, color, camera, extrinsic)
        reference.integrate(depth, color, camera, extrinsic)
        keys, voxels = _voxels_by_block(compiled)
        reference_keys, reference_voxels = _voxels_by_block(reference)
        np.testing.assert_array_equal(keys, reference_keys)
        for name in voxels:
            np.testing.assert_array_equal(voxels[name], reference_voxels[name], err_msg=f"{name} after frame {index}")
        fused_voxels = np.count_nonzero(voxels["weight"])
    assert compiled.num_blocks > 64 and fused_voxels > 1000


def test_uint8_and_float_colour_fuse_alike(gt):
    depth, color, extrinsic = gt.view(POSE_A)
    as_uint8, as_float = TSDFMap(), TSDFMap()
    as_uint8.integrate(depth, color, CAMERA, extrinsic)
    as_float.integrate(depth, color / 255.0, CAMERA, extrinsic)
    np.testing.assert_allclose(as_float.render(CAMERA, extrinsic)[1], as_uint8.render(CAMERA, extrinsic)[1], atol=1e-5)


def test_nonfinite_depth_is_invalid(gt):
    depth, color, extrinsic = gt.view(POSE_A)
    depth[:16] = np.nan
    depth[16:32] = np.inf
    tsdf = TSDFMap()
    tsdf.integrate(depth, color, CAMERA, extrinsic)
    rendered, _ = tsdf.render(CAMERA, extrinsic)
    assert np.isfinite(rendered).all()
    assert np.mean(rendered[:28] > 0) < 0.05  # a row or two may close from the valid side
    truth, _, _ = gt.view(POSE_A)
    assert close_fraction(rendered[34:], truth[34:]) >= 0.95


def test_mismatched_frame_shape_is_rejected(gt):
    depth, color, extrinsic = gt.view(POSE_A)
    with pytest.raises(ValueError, match="depth shape"):
        TSDFMap().integrate(depth[:, :32], color, CAMERA, extrinsic)
    with pytest.raises(ValueError, match="color shape"):
        TSDFMap().integrate(depth, color[:, :32], CAMERA, extrinsic)


# ---------------------------------------------------------------- Open3D traps


def test_raw_open3d_first_ray_cast_after_integrate_is_all_zeros(gt):
    # Documents the trap TSDFMap.reset warms away: if Open3D fixes it, this fails.
    grid, blocks = raw_fused(gt, POSE_A, **METRIC)
    assert not raw_ray_cast(grid, blocks, POSE_A).any()
    assert np.mean(raw_ray_cast(grid, blocks, POSE_A) > 0) > 0.5


def test_raw_open3d_ray_cast_is_partial_when_it_needs_more_fragments_than_before(gt):
    # The real cause of the trap above: the fragment buffer grows only after overflowing.
    grid, blocks = raw_fused(gt, POSE_A, **METRIC)
    raw_ray_cast(grid, blocks[:5], POSE_A)
    partial = raw_ray_cast(grid, blocks, POSE_A)
    complete = raw_ray_cast(grid, blocks, POSE_A)
    assert np.count_nonzero(partial) < 0.5 * np.count_nonzero(complete)


def test_first_render_after_reset_is_complete(gt):
    depth, color, extrinsic = gt.view(POSE_A)
    tsdf = TSDFMap()
    for _ in range(2):  # the constructor's grid, then reset()'s fresh one
        tsdf.integrate(depth, color, CAMERA, extrinsic)
        first, _ = tsdf.render(CAMERA, extrinsic)
        assert close_fraction(first, depth) >= 0.95
        tsdf.reset()
        assert tsdf.num_blocks == 0


def test_render_needing_more_fragments_than_the_warm_up_is_complete(gt, monkeypatch):
    # A frustum beyond the warm-up's fragment capacity is cast twice, never returned partial.
    monkeypatch.setattr(tsdf_module, "WARMUP_FRAGMENTS", 16)
    depth, color, extrinsic = gt.view(POSE_A)
    tsdf = TSDFMap()
    tsdf.integrate(depth, color, CAMERA, extrinsic)
    assert close_fraction(tsdf.render(CAMERA, extrinsic)[0], depth) >= 0.95


def test_raw_open3d_default_scale_drops_the_far_scene(gt):
    grid, blocks = raw_fused(gt, POSE_A)  # Open3D defaults: depth_scale 1000, depth_max 3
    points = grid.extract_point_cloud(weight_threshold=0.5).point.positions.numpy()
    # Metres read as millimetres: a few blocks around the camera and no room at all.
    assert blocks.shape[0] < 30 and len(points) < 100


def test_metric_depth_fills_the_map_to_the_far_wall(gt):
    depth, _, _ = gt.view(POSE_A)
    assert depth.max() > 4.5
    points, _ = fused(gt, POSE_A).extract_point_cloud()
    far = np.linalg.norm(points - POSE_A.position, axis=1)
    assert np.count_nonzero(far > 3.0) > 500
    assert far.max() > 4.5


def test_weight_threshold_one_renders_after_a_single_frame(gt):
    grid, blocks = raw_fused(gt, POSE_A, **METRIC)
    raw_ray_cast(grid, blocks, POSE_A)  # warm
    assert not raw_ray_cast(grid, blocks, POSE_A, weight_threshold=3.0).any()  # Open3D's default
    depth, _, extrinsic = gt.view(POSE_A)
    rendered, _ = fused(gt, POSE_A).render(CAMERA, extrinsic)
    assert close_fraction(rendered, depth) >= 0.95


def test_raw_open3d_extraction_raises_on_an_empty_grid():
    with pytest.raises(RuntimeError):
        raw_grid().extract_point_cloud(weight_threshold=0.5)


def test_empty_map_extracts_empty_arrays_and_mesh():
    tsdf = TSDFMap()
    points, colors = tsdf.extract_point_cloud()
    assert points.shape == (0, 3) and points.dtype == np.float64
    assert colors.shape == (0, 3) and colors.dtype == np.float32
    assert tsdf.extract_mesh().is_empty
    rendered, rendered_color = tsdf.render(CAMERA, extrinsic_matrix(POSE_A))
    assert not rendered.any() and not rendered_color.any()


def test_frame_with_no_valid_depth_fuses_nothing():
    tsdf = TSDFMap()
    blank = np.zeros((CAMERA.height, CAMERA.width), np.float32)
    blocks = tsdf.integrate(blank, np.zeros(blank.shape + (3,), np.uint8), CAMERA, extrinsic_matrix(POSE_A))
    assert blocks.shape[0] == 0 and tsdf.num_blocks == 0


def test_hash_map_grows_past_its_initial_block_count(gt):
    tsdf = fused(gt, POSE_A, POSE_B, config=TSDFConfig(initial_block_count=64))
    assert tsdf.num_blocks > 64
    depth, _, extrinsic = gt.view(POSE_B)
    assert close_fraction(tsdf.render(CAMERA, extrinsic)[0], depth) >= 0.95


# ---------------------------------------------------------------- frustum selection


def test_frustum_render_equals_all_blocks_render(gt):
    tsdf = fused(gt, POSE_A, POSE_B, Pose(0.0, 2.0, 1.3, -1.6), Pose(-2.5, 2.0, 1.0, -0.8, 0.3))
    _, _, extrinsic = gt.view(POSE_A)
    selected = tsdf.visible_blocks(CAMERA, extrinsic)
    every = o3d.core.Tensor(tsdf.active_block_coords())
    assert 0 < selected.shape[0] < 0.8 * tsdf.num_blocks
    frustum_depth, frustum_color = tsdf.render(CAMERA, extrinsic)
    all_depth, all_color = tsdf.render(CAMERA, extrinsic, every)
    assert np.mean(np.abs(frustum_depth - all_depth) <= 1e-4) >= 0.995
    assert np.mean(np.abs(frustum_color - all_color).max(axis=-1) <= 1e-4) >= 0.995


def test_render_with_the_current_frames_blocks(gt):
    # The env's step: d_before and d_after cast only the blocks the new frame touches.
    tsdf = fused(gt, POSE_A)
    depth, color, extrinsic = gt.view(POSE_B)
    blocks = tsdf.frustum_blocks(depth, CAMERA, extrinsic)
    before, _ = tsdf.render(CAMERA, extrinsic, blocks)
    assert tsdf.integrate(depth, color, CAMERA, extrinsic, blocks) is blocks
    after, _ = tsdf.render(CAMERA, extrinsic, blocks)
    assert np.count_nonzero(before) < 0.8 * np.count_nonzero(after)
    seen = before > 0  # what agent A had mapped of B's view renders right already
    assert np.mean(np.abs(before[seen] - depth[seen]) <= 2 * VOXEL) >= 0.9
    assert close_fraction(after, depth) >= 0.95
    # Another block set only changes where each ray starts marching: same surface, within a voxel.
    assert np.mean(np.abs(after - tsdf.render(CAMERA, extrinsic)[0]) <= VOXEL) >= 0.98


def test_a_prepared_frame_fuses_as_integrate_does(gt):
    # The env prepares each frame once for its blocks, its d_before render and its fusion.
    depth, color, extrinsic = gt.view(POSE_B)
    by_frame, by_integrate = fused(gt, POSE_A), fused(gt, POSE_A)
    frame = by_frame.frame(depth, CAMERA, extrinsic)
    by_frame.integrate_frame(frame, color, CAMERA)
    blocks = by_integrate.integrate(depth, color, CAMERA, extrinsic)
    # The same block set; Open3D's parallel hash map returns it in a thread-dependent order.
    np.testing.assert_array_equal(np.unique(frame.blocks.numpy(), axis=0), np.unique(blocks.numpy(), axis=0))
    for with_color in (False, True):
        for a, b in zip(by_frame.render(CAMERA, extrinsic, blocks, with_color=with_color),
                        by_integrate.render(CAMERA, extrinsic, blocks, with_color=with_color)):
            np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------- multi-agent


def test_two_agents_fuse_into_one_map(gt):
    tsdf = fused(gt, POSE_A)
    blocks_one, memory_one = tsdf.num_blocks, tsdf.memory_bytes
    depth_b, color_b, extrinsic_b = gt.view(POSE_B)
    tsdf.integrate(depth_b, color_b, CAMERA, extrinsic_b)
    assert tsdf.num_blocks > blocks_one
    assert tsdf.memory_bytes >= memory_one > 0
    for pose in (POSE_A, POSE_B):
        depth, _, extrinsic = gt.view(pose)
        assert close_fraction(tsdf.render(CAMERA, extrinsic)[0], depth) >= 0.95
