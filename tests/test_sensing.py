import numpy as np
import trimesh

from colmar.geometry import PinholeCamera, Pose, backproject, extrinsic_matrix, extrinsic_matrices
from colmar.sensing import MeshRenderer
from tests.conftest import box_room


def analytic_box_depth(camera: PinholeCamera, pose: Pose, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """z-depth from inside an axis-aligned box, by ray/plane intersection (independent of Open3D)."""
    extrinsic = extrinsic_matrix(pose)
    directions = camera.pixel_rays() @ extrinsic[:3, :3]  # z = 1 in the camera frame
    origin = pose.position
    with np.errstate(divide="ignore", invalid="ignore"):
        t_far = np.maximum((lo - origin) / directions, (hi - origin) / directions)
    return t_far.min(axis=-1)


def test_box_room_depth_matches_analytic_within_1mm():
    mesh = box_room()
    renderer = MeshRenderer(mesh.vertices, mesh.faces, mesh.visual.vertex_colors)
    camera = PinholeCamera(64, 48, 90.0, 20.0)
    lo, hi = mesh.bounds
    for pose in [Pose(0.0, 0.0, 1.5, 0.0, 0.0), Pose(1.0, -0.5, 1.0, 0.7, 0.3), Pose(-2.0, 1.0, 2.0, -2.5, -0.6)]:
        depth, _ = renderer.render(camera, extrinsic_matrix(pose)[None])
        expected = analytic_box_depth(camera, pose, lo, hi)
        assert depth.shape == (1, 48, 64)
        assert np.abs(depth[0] - expected).max() < 1e-3


def test_depth_beyond_max_range_is_invalid():
    mesh = box_room()
    renderer = MeshRenderer(mesh.vertices, mesh.faces, mesh.visual.vertex_colors)
    camera = PinholeCamera(32, 32, 20.0, 2.0)
    depth, _ = renderer.render(camera, extrinsic_matrix(Pose(-2.5, 0.0, 1.5, 0.0))[None])
    assert (depth == 0).all()  # the facing wall is 5.5 m away, beyond the 2 m range


def test_rgb_is_barycentric_interpolation_of_vertex_colours():
    triangle = trimesh.Trimesh(vertices=[[2.0, -1.5, -1.0], [2.0, 1.5, -1.0], [2.0, 0.0, 2.0]], faces=[[0, 1, 2]],
                               vertex_colors=[[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]], process=False)
    renderer = MeshRenderer(triangle.vertices, triangle.faces, triangle.visual.vertex_colors)
    camera = PinholeCamera(48, 48, 90.0, 8.0)
    extrinsic = extrinsic_matrix(Pose(0.0, 0.0, 0.0, 0.0))
    depth, rgb = renderer.render(camera, extrinsic[None])
    valid = depth[0] > 0
    assert valid.sum() > 200
    points = backproject(depth[0], camera, extrinsic)
    barycentric = trimesh.triangles.points_to_barycentric(np.repeat(triangle.triangles, len(points), 0), points)
    expected = barycentric @ np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], dtype=float)
    assert np.abs(rgb[0][valid].astype(float) - expected).max() <= 1.0
    assert (rgb[0][~valid] == 0).all()


def test_per_wall_colours_and_batched_cameras():
    mesh = box_room()
    renderer = MeshRenderer(mesh.vertices, mesh.faces, mesh.visual.vertex_colors)
    camera = PinholeCamera(16, 16, 30.0, 10.0)
    poses = np.array([[0, 0, 1.5, 0, 0], [0, 0, 1.5, np.pi, 0], [0, 0, 1.5, np.pi / 2, 0]])
    depth, rgb = renderer.render(camera, extrinsic_matrices(poses))
    assert depth.shape == (3, 16, 16) and rgb.shape == (3, 16, 16, 3)
    np.testing.assert_allclose(depth[:, 8, 8], [3.0, 3.0, 2.5], atol=1e-3)
    colours = {tuple(rgb[i].reshape(-1, 3)[0]) for i in range(3)}
    assert len(colours) == 3  # three different walls, three different colours
    for i in range(3):
        assert (rgb[i] == rgb[i][0, 0]).all()  # a narrow view sees one wall only


def test_extrinsic_follows_design_conventions():
    extrinsic = extrinsic_matrix(Pose(1.0, 2.0, 3.0, 0.0, 0.0))
    # yaw 0 faces +x: world +x is camera forward (z), world +z is camera up (-y).
    np.testing.assert_allclose(extrinsic[:3, :3] @ [1, 0, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(extrinsic[:3, :3] @ [0, 0, 1], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(extrinsic[:3, :3] @ [0, -1, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(extrinsic @ [1, 2, 3, 1], [0, 0, 0, 1], atol=1e-12)
    looking_up = extrinsic_matrix(Pose(0, 0, 0, 0.0, np.deg2rad(30)))
    forward = looking_up[2, :3]
    assert forward[2] > 0  # positive pitch looks up


def test_supersampled_colour_is_box_filtered_and_depth_stays_the_pixel_centres():
    # A white triangle on black: its edges fall inside pixels, which one ray per pixel cannot show.
    corners = np.array([[2.0, -1.3, -0.9], [2.0, 1.1, -0.4], [2.0, 0.2, 1.2]])
    triangle = trimesh.Trimesh(vertices=corners, faces=[[0, 1, 2]], vertex_colors=[[255, 255, 255, 255]] * 3,
                               process=False)
    renderer = MeshRenderer(triangle.vertices, triangle.faces, triangle.visual.vertex_colors)
    camera = PinholeCamera(40, 30, 90.0, 8.0)
    extrinsic = extrinsic_matrix(Pose(0.0, 0.0, 0.0, 0.0))[None]
    depth_1, rgb_1 = renderer.render(camera, extrinsic)
    depth_3, rgb_3 = renderer.render(camera, extrinsic, supersample=3)
    np.testing.assert_array_equal(depth_3, depth_1)
    grey = rgb_3[0, ..., 0].astype(float) / 255.0
    assert set(np.unique(rgb_1)) == {0, 255}
    edge = (grey > 0) & (grey < 1)
    assert edge.sum() > 30  # the triangle's outline
    assert (rgb_3[0][~edge] == rgb_1[0][~edge]).all()  # within the triangle and outside it nothing changes
    # Covered area in pixels: the projected triangle (a pinhole keeps it a triangle), by the shoelace formula.
    local = corners @ extrinsic[0, :3, :3].T + extrinsic[0, :3, 3]
    uv = camera.focal * local[:, :2] / local[:, 2:] + [0.5 * camera.width, 0.5 * camera.height]
    (du1, dv1), (du2, dv2) = uv[1] - uv[0], uv[2] - uv[0]
    area = 0.5 * abs(du1 * dv2 - dv1 * du2)
    assert abs(grey.sum() - area) < 0.01 * area
    assert abs(grey.sum() - area) < abs(rgb_1[0, ..., 0].sum() / 255.0 - area)


def test_supersample_must_be_odd():
    mesh = box_room()
    renderer = MeshRenderer(mesh.vertices, mesh.faces, mesh.visual.vertex_colors)
    with np.testing.assert_raises_regex(ValueError, "odd positive integer"):
        renderer.render(PinholeCamera(8, 8), extrinsic_matrix(Pose(0.0, 0.0, 1.5, 0.0))[None], supersample=2)


_COUNT_THREADS_AFTER_RENDERS = """
import os
import numpy as np
import trimesh
from colmar.geometry import PinholeCamera
from colmar.sensing import MeshRenderer
box = trimesh.creation.box((4, 4, 3))
renderer = MeshRenderer(box.vertices, box.faces, np.full((len(box.vertices), 3), 128, np.uint8))
for _ in range(50):
    renderer.render(PinholeCamera(64, 64, 90.0, 8.0), np.stack([np.eye(4)] * 4))
renderer.distance(np.zeros((1000, 3)))
print(len(os.listdir("/proc/self/task")))
"""


def test_ray_casts_take_no_more_threads_than_omp_num_threads(monkeypatch):
    """Open3D casts on TBB, which ignores OMP_NUM_THREADS: capped by it, a process told one thread (a Ray
    worker reserved one CPU) casts on its own thread and starts no pool beside it."""
    import os
    import subprocess
    import sys

    from colmar.sensing.renderer import raycast_threads

    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    threads = subprocess.run([sys.executable, "-c", _COUNT_THREADS_AFTER_RENDERS], env=environment, check=True,
                             capture_output=True, text=True).stdout.split()[-1]
    assert threads == "1"
    for value, expected in (("3", 3), ("", 0), ("auto", 0), ("0", 0)):
        monkeypatch.setenv("OMP_NUM_THREADS", value)
        assert raycast_threads() == expected
