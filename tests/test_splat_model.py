"""3DGS model, .ply export, photometric metrics (incl. LPIPS weights), test views and a tiny fit."""

import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest
import torch

from colmar.errors import ColmarError
from colmar.geometry import PinholeCamera, extrinsic_matrices
from colmar.splat import metrics as M
from colmar.splat import testviews
from colmar.splat.export import load_ply, save_ply
from colmar.splat.model import SH_C0, init_params, points_from_views, voxel_downsample
from colmar.splat.views import ViewSet

from conftest import box_room


def _random_params(n=50, k=15, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"means": torch.randn(n, 3, generator=g), "scales": torch.randn(n, 3, generator=g) - 3,
            "quats": torch.randn(n, 4, generator=g), "opacities": torch.randn(n, generator=g),
            "sh0": torch.randn(n, 1, 3, generator=g), "shN": torch.randn(n, k, 3, generator=g)}


# ---------------------------------------------------------------------------- export

@pytest.mark.parametrize("k", [15, 3, 0])
def test_ply_round_trip_is_exact(tmp_path, k):
    params = _random_params(k=k)
    path = save_ply(params, tmp_path / "splat.ply")
    # always the reference layout's degree 3 (the reference code and SIBR read exactly 45 f_rest)
    assert path.read_bytes().count(b"property float f_rest_") == 45
    loaded = load_ply(path)  # without the zero padding
    for key, value in params.items():
        np.testing.assert_array_equal(loaded[key], value.numpy())
    as_tensors = load_ply(path, as_tensors=True)
    assert isinstance(as_tensors["means"], torch.nn.Parameter)


def test_ply_layout_is_the_3dgs_one(tmp_path):
    params = _random_params(n=4)
    path = save_ply(params, tmp_path / "splat.ply")
    data = path.read_bytes()
    header = data[:data.index(b"end_header\n")].decode().splitlines()
    assert header[:3] == ["ply", "format binary_little_endian 1.0", "element vertex 4"]
    names = [line.split()[2] for line in header if line.startswith("property")]
    assert names == (["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
                     + [f"f_rest_{i}" for i in range(45)]
                     + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"])
    assert all(line.startswith("property float ") for line in header if line.startswith("property"))
    body = np.frombuffer(data[data.index(b"end_header\n") + 11:], dtype="<f4").reshape(4, 62)
    np.testing.assert_array_equal(body[:, :3], params["means"].numpy())
    # channel-major f_rest: the first 15 are the red coefficients
    np.testing.assert_array_equal(body[:, 9:24], params["shN"][:, :, 0].numpy())
    np.testing.assert_array_equal(body[:, 54], params["opacities"].numpy())
    np.testing.assert_array_equal(body[:, 58:62], params["quats"].numpy())


def test_ply_opens_as_point_cloud(tmp_path):
    import open3d as o3d
    import trimesh

    params = _random_params(n=30)
    path = save_ply(params, tmp_path / "splat.ply")
    cloud = o3d.io.read_point_cloud(str(path))
    np.testing.assert_allclose(np.asarray(cloud.points), params["means"].numpy(), atol=1e-6)
    loaded = trimesh.load(str(path))
    assert len(loaded.vertices) == 30


# ---------------------------------------------------------------------------- model init

def test_voxel_downsample_averages_each_cell():
    points = np.array([[0.01, 0.01, 0.01], [0.09, 0.09, 0.09], [0.51, 0.5, 0.5]])
    colors = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    down, down_colors = voxel_downsample(points, colors, 0.1)
    assert len(down) == 2
    np.testing.assert_allclose(down[0], [0.05, 0.05, 0.05])
    np.testing.assert_allclose(down_colors[0], [0.5, 0, 0.5])


def test_init_params_from_cloud():
    rng = np.random.default_rng(0)
    # a 4 m x 4 m plane sampled densely: 10 cm voxels -> ~1600 Gaussians
    points = np.column_stack([rng.uniform(0, 4, 100_000), rng.uniform(0, 4, 100_000), np.zeros(100_000)])
    colors = np.tile([[0.2, 0.4, 0.6]], (len(points), 1))
    params = init_params(points, colors, voxel=0.1, max_count=25_000, sh_degree=3)
    n = len(params["means"])
    assert 1500 <= n <= 1700
    assert params["shN"].shape == (n, 15, 3) and params["sh0"].shape == (n, 1, 3)
    assert params["opacities"].shape == (n,)
    np.testing.assert_allclose(torch.sigmoid(params["opacities"]).detach().numpy(), 0.1, rtol=1e-5)
    np.testing.assert_allclose(params["sh0"].detach().numpy()[:, 0] * SH_C0 + 0.5, np.tile([0.2, 0.4, 0.6], (n, 1)),
                               atol=1e-6)
    scales = torch.exp(params["scales"]).detach().numpy()
    assert 0.07 < np.median(scales) < 0.15  # RMS distance to 3 neighbours on a ~10 cm lattice
    capped = init_params(points, colors, voxel=0.02, max_count=5000)
    assert len(capped["means"]) == 5000
    again = init_params(points, colors, voxel=0.02, max_count=5000)
    assert all(torch.equal(capped[key], again[key]) for key in capped)


def test_points_from_views_backprojects_valid_pixels():
    camera = PinholeCamera(8, 6, 90.0)
    depth = np.full((6, 8), 2.0, np.float32)
    depth[0, 0] = 0
    rgb = np.full((6, 8, 3), 255, np.uint8)
    extrinsic = extrinsic_matrices(np.array([[0, 0, 1, 0, 0]]))[0]
    points, colors = points_from_views(ViewSet(rgb[None], depth[None], extrinsic[None], camera))
    assert len(points) == 47
    np.testing.assert_allclose(points[:, 0], 2.0, atol=1e-9)  # yaw 0 looks along +x
    np.testing.assert_allclose(colors, 1.0)


# ---------------------------------------------------------------------------- metrics

def test_psnr_of_constant_offset():
    rng = np.random.default_rng(0)
    target = rng.uniform(0.2, 0.8, (2, 16, 16, 3)).astype(np.float32)
    pred = target + 0.1
    assert M.psnr(pred, target) == pytest.approx(20.0, abs=1e-4)
    mask = np.zeros((16, 16), bool)
    mask[:8] = True
    pred_masked = target.copy()
    pred_masked[:, :8] += 0.01  # observed half off by 0.01, the rest perfect
    assert M.psnr(pred_masked, target, mask) == pytest.approx(40.0, abs=1e-3)
    assert M.psnr(pred_masked, target) == pytest.approx(40.0 + 10 * np.log10(2), abs=1e-3)
    empty = M.psnr_per_image(pred, target, np.zeros((16, 16), bool))
    assert torch.isnan(empty).all()


def test_error_shares_split_the_error_by_what_the_episode_saw():
    target = np.full((2, 4, 4, 3), 0.5, np.float32)
    depth = np.full((2, 4, 4), 2.0, np.float32)
    depth[:, 0] = 0  # row 0: no surface (a window)
    observed = np.zeros((2, 4, 4), bool)
    observed[:, 1:3] = True  # rows 1-2 seen, row 3 an unseen surface
    observed[:, 0] = True  # claimed seen, but a pixel without a surface is never "observed"
    pred = target.copy()
    pred[:, 0] += 0.1  # error 0.01 per pixel on the window row
    pred[:, 1] += 0.2  # 0.04 on one observed row
    pred[:, 3] += 0.3  # 0.09 on the unseen row
    classes = M.pixel_classes(depth, observed)
    assert classes["observed"][:, 0].sum() == 0 and classes["no_surface"][:, 0].all()
    assert classes["unseen_surface"][:, 3].all() and sum(mask.sum() for mask in classes.values()) == 2 * 16
    shares = M.error_shares(pred, target, classes)
    assert shares["pixels"] == pytest.approx({"observed": 0.5, "unseen_surface": 0.25, "no_surface": 0.25})
    assert shares["squared_error"] == pytest.approx({"observed": 4 / 14, "unseen_surface": 9 / 14,
                                                     "no_surface": 1 / 14}, rel=1e-5)
    assert np.isnan(M.error_shares(target, target, classes)["squared_error"]["observed"])


def test_ssim_identity_and_depth_l1():
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, (2, 32, 32, 3), dtype=np.uint8)
    assert M.ssim(image, image) == pytest.approx(1.0, abs=1e-6)
    noisy = np.clip(image.astype(np.int32) + rng.integers(-120, 120, image.shape), 0, 255).astype(np.uint8)
    assert 0.0 < M.ssim(noisy, image) < 0.9
    gt = np.full((2, 4, 4), 2.0, np.float32)
    gt[:, 0] = 0  # invalid rows are ignored
    pred = gt + 0.05
    pred[:, 0] = 100.0
    assert M.depth_l1_cm(pred, gt) == pytest.approx(5.0, abs=1e-4)


def test_the_fits_ssim_loss_is_torchmetrics_ssim_over_the_pixels_whose_window_fits():
    """The loss's separable SSIM (3x faster than torchmetrics' 2-D kernel, run every iteration) is the
    reported metric's SSIM, restricted to the pixels whose 11x11 window lies inside the image."""
    from torchmetrics.functional.image import structural_similarity_index_measure

    from colmar.splat.fit import mean_ssim

    generator = torch.Generator().manual_seed(0)
    target = torch.rand(2, 3, 40, 48, generator=generator)
    rendered = (target + 0.1 * torch.randn(target.shape, generator=generator)).clamp(0, 1)
    _, full = structural_similarity_index_measure(rendered, target, data_range=1.0, return_full_image=True)
    assert float(mean_ssim(rendered, target)) == pytest.approx(float(full[..., 5:-5, 5:-5].mean()), abs=1e-5)


def test_the_surface_only_colour_loss_ignores_pixels_without_depth():
    """rgb_loss_pixels=surface: a view's pixels with no depth within range (black) neither count in the L1
    nor at the SSIM window centres."""
    from colmar.splat.fit import mean_ssim

    generator = torch.Generator().manual_seed(1)
    target = torch.rand(1, 3, 32, 40, generator=generator)
    rendered = target.clone()
    rendered[..., :, 30:] = torch.rand(1, 3, 32, 10, generator=generator)  # wrong only where nothing was hit
    surface = torch.zeros(1, 32, 40, dtype=torch.bool)
    surface[:, :, :20] = True
    assert float(mean_ssim(rendered, target, surface)) == pytest.approx(1.0, abs=1e-6)
    assert float(mean_ssim(rendered, target)) < 0.95
    assert float(mean_ssim(rendered, target, torch.zeros_like(surface))) == 0.0  # nothing to score: no signal


def test_the_gaussian_budget_grows_with_the_observed_surface():
    """Issue 22: a 4-room scene's budget is its area's share more than a 1-room scene's, within the caps."""
    from colmar.scenes.spec import build_scene, parse_scene_spec
    from colmar.splat.fit import SplatFitConfig, gaussian_budget, observed_area_m2

    config = SplatFitConfig()
    plane = np.random.default_rng(0).uniform(0, 1, (200_000, 3)) * [3.0, 2.0, 0.0]  # 6 m^2, densely sampled
    assert observed_area_m2(plane) == pytest.approx(6.0, rel=0.02)
    areas = {rooms: observed_area_m2(build_scene(parse_scene_spec(f"procedural:3:rooms={rooms}")[0]).gt_points)
             for rooms in (1, 4)}
    pixels = 200 * 128 * 96
    budgets = {rooms: gaussian_budget(area, pixels, 1000, config) for rooms, area in areas.items()}
    assert areas[4] > 2.5 * areas[1]
    assert budgets[4] / budgets[1] == pytest.approx(areas[4] / areas[1], rel=0.01)
    assert budgets[1] == int(config.gaussians_per_m2 * areas[1])
    assert gaussian_budget(1e6, pixels, 1000, config) == config.max_gaussians  # the hard cap bounds memory
    assert gaussian_budget(1e6, 1000, 10, config) == 500  # no more Gaussians than the pixels can supervise
    assert gaussian_budget(0.01, pixels, 1000, config) == 1000  # never below the initial cloud


def test_lpips_identity_and_range():
    rng = np.random.default_rng(2)
    image = rng.uniform(0, 1, (3, 48, 64, 3)).astype(np.float32)
    np.testing.assert_allclose(M.lpips_per_image(image, image).numpy(), 0.0, atol=1e-7)
    noisy = np.clip(image + rng.normal(0, 0.05, image.shape), 0, 1)
    other = rng.uniform(0, 1, image.shape)
    near, far = M.lpips(noisy, image), M.lpips(other, image)
    assert 0 < near < far < 1
    assert np.isnan(M.lpips(image[:, :24], image[:, :24]))  # below AlexNet's minimum size


def test_lpips_weights_loader_is_restricted(tmp_path):
    import pickle

    class Evil:
        def __reduce__(self):
            return (print, ("boom",))

    path = tmp_path / "evil.ckpt"
    path.write_bytes(pickle.dumps({"AlexNet_0": Evil()}))
    # (the refused global is whatever `print` is: Ray replaces it in a process that imported it)
    with pytest.raises(ColmarError, match=r"evil.ckpt: unreadable LPIPS AlexNet weights \(UnpicklingError: global "
                                          r"\S+ is not allowed"):
        M.load_lpips_alex_arrays(path)
    path.write_bytes(b"\x80\x04garbage")  # a truncated or foreign file: one line naming it
    with pytest.raises(ColmarError, match="evil.ckpt: unreadable LPIPS AlexNet weights"):
        M.load_lpips_alex_arrays(path)


def _lpips_package(monkeypatch):
    """The `lpips` package's own torch LPIPS, importable without torchvision/tqdm.

    lpips builds its trunk with `torchvision.models.alexnet(pretrained=...).features`; a
    stand-in module gives it torchvision's AlexNet `features` layout (random weights), and
    the caller copies our converted trunk into it.
    """
    if "torchvision" not in sys.modules:
        try:
            import torchvision  # noqa: F401
        except ImportError:
            tv = types.ModuleType("torchvision")
            models = types.ModuleType("torchvision.models")

            class _AlexNet(torch.nn.Module):
                def __init__(self):
                    super().__init__()
                    self.features = M.alexnet_features()

            models.alexnet = lambda pretrained=False, **kwargs: _AlexNet()
            tv.models = models
            monkeypatch.setitem(sys.modules, "torchvision", tv)
            monkeypatch.setitem(sys.modules, "torchvision.models", models)
    try:
        import tqdm  # noqa: F401
    except ImportError:
        stub = types.ModuleType("tqdm")
        stub.tqdm = lambda iterable, *args, **kwargs: iterable
        monkeypatch.setitem(sys.modules, "tqdm", stub)
    return pytest.importorskip("lpips")


def test_lpips_linear_layers_equal_the_official_ones(monkeypatch):
    import torchmetrics  # before the torchvision stand-in, which torchmetrics' import would probe

    lpips_pkg = _lpips_package(monkeypatch)
    arrays = M.load_lpips_alex_arrays()
    official = torch.load(Path(lpips_pkg.__file__).parent / "weights" / "v0.1" / "alex.pth", weights_only=True,
                          map_location="cpu")
    tm_path = Path(torchmetrics.__file__).parent / "functional" / "image" / "lpips_models" / "alex.pth"
    torchmetrics_lins = torch.load(tm_path, weights_only=True, map_location="cpu")
    for k in range(5):
        np.testing.assert_array_equal(arrays[f"lin{k}.weight"], official[f"lin{k}.model.1.weight"].numpy())
        np.testing.assert_array_equal(arrays[f"lin{k}.weight"], torchmetrics_lins[f"lin{k}.model.1.weight"].numpy())


def test_lpips_matches_the_lpips_package(monkeypatch):
    lpips_pkg = _lpips_package(monkeypatch)
    reference = lpips_pkg.LPIPS(net="alex", pretrained=True, pnet_rand=True, verbose=False)
    arrays = M.load_lpips_alex_arrays()
    slices = {0: 1, 3: 2, 6: 3, 8: 4, 10: 5}
    state = reference.state_dict()
    for index, slice_number in slices.items():
        for kind in ("weight", "bias"):
            state[f"net.slice{slice_number}.{index}.{kind}"] = torch.from_numpy(arrays[f"features.{index}.{kind}"])
    reference.load_state_dict(state)
    g = torch.Generator().manual_seed(0)
    a = torch.rand(4, 3, 64, 80, generator=g)
    pairs = [(a, (a + 0.1 * torch.randn(a.shape, generator=g)).clamp(0, 1)),
             (a, torch.rand(a.shape, generator=g)),
             (a, a.flip(-1))]
    for x, y in pairs:
        with torch.no_grad():
            expected = reference(x, y, normalize=True).flatten()
        ours = M.lpips_per_image(x.permute(0, 2, 3, 1), y.permute(0, 2, 3, 1))
        torch.testing.assert_close(ours, expected, atol=1e-5, rtol=0)


# ---------------------------------------------------------------------------- test views

@pytest.fixture(scope="module")
def room_scene():
    from colmar.scenes.scene import Scene

    return Scene("box", box_room(obstacle=True))


def test_test_views_are_deterministic_and_face_surfaces(room_scene):
    camera = PinholeCamera(32, 24, 90.0)
    first = testviews.test_views(room_scene, camera, count=8, seed=0)
    again = testviews.test_views(room_scene, camera, count=8, seed=0)
    other = testviews.test_views(room_scene, camera, count=8, seed=1)
    assert first.shape == (8, 4, 4)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    depth, _ = room_scene.renderer.render(camera, first, with_color=False)
    for image in depth:
        assert (image > 0).mean() >= testviews.MIN_VALID
        assert np.median(image[image > 0]) >= testviews.MIN_MEDIAN_DEPTH
    centers = np.stack([-e[:3, :3].T @ e[:3, 3] for e in first])
    assert room_scene.in_flight_volume(centers).all()
    views = testviews.render_test_views(room_scene, camera, count=3, seed=0)
    assert views.rgb.dtype == np.uint8 and views.rgb.shape == (3, 24, 32, 3)
    assert not testviews.observed_masks(views, views[:0]).any()
    masks = testviews.observed_masks(views, views)  # a view sees all its own surface pixels, and only those
    assert masks.shape == (3, 24, 32)
    np.testing.assert_array_equal(masks, views.depth > 0)
    first = views[:1]
    behind = ViewSet(first.rgb, first.depth, np.diag([-1.0, 1.0, -1.0, 1.0]) @ first.viewmats, camera)  # turned around
    assert not testviews.observed_masks(first, behind).any()


# ---------------------------------------------------------------------------- tiny fit

def _box_views(scene, camera, count, seed):
    rng = np.random.default_rng(seed)
    poses = scene.sample_start_poses(count, rng, min_separation=0.2)
    poses[:, 4] = rng.uniform(-0.3, 0.3, count)
    extrinsics = extrinsic_matrices(poses)
    depth, rgb = scene.renderer.render(camera, extrinsics)
    return ViewSet(rgb, depth, extrinsics, camera)


def _tiny_fit(room_scene, width, height, train_count, min_gain_db=3.0, check_ssim=True, **overrides):
    from colmar.splat.fit import SplatFitConfig, evaluate_views, fit_gaussians
    from colmar.splat.model import points_from_views

    pytest.importorskip("colmar.splat.rasterizer")
    camera = PinholeCamera(width, height, 90.0)
    train = _box_views(room_scene, camera, train_count, seed=3)
    test = testviews.render_test_views(room_scene, camera, count=4, seed=0)
    points, colors = points_from_views(train)
    config = SplatFitConfig(seed=0, **overrides)
    init, _ = fit_gaussians(train, points, colors, SplatFitConfig(iterations=0, init_voxel=config.init_voxel),
                            backend="cpu")
    before, _ = evaluate_views(init, test, backend="cpu")
    start = time.perf_counter()
    params, stats = fit_gaussians(train, points, colors, config, backend="cpu")
    seconds = time.perf_counter() - start
    after, _ = evaluate_views(params, test, backend="cpu")
    print(f"tiny fit {width}x{height}: {seconds:.1f} s, {stats['initial_gaussians']} -> {stats['gaussians']} "
          f"Gaussians, PSNR {before['psnr']:.2f} -> {after['psnr']:.2f}, SSIM {before['ssim']:.3f} -> "
          f"{after['ssim']:.3f}, depth L1 {before['depth_l1_cm']:.1f} -> {after['depth_l1_cm']:.1f} cm")
    assert after["psnr"] > before["psnr"] + min_gain_db
    if check_ssim:  # at 32x24 SSIM's 11x11 window sees mostly borders; checked at 64x48
        assert after["ssim"] > before["ssim"]
    assert after["depth_l1_cm"] < before["depth_l1_cm"]
    assert stats["gaussians"] <= min(config.max_gaussians, stats["gaussian_budget"])
    return train, points, colors, config


def test_tiny_fit_improves_held_out_psnr(room_scene):
    """20 views at 32x24, coarse (30 cm) init, 150 iterations with densification under a 2.5k cap."""
    from dataclasses import replace

    from colmar.splat.fit import fit_gaussians

    train, points, colors, config = _tiny_fit(room_scene, 32, 24, 20, min_gain_db=2.5, check_ssim=False,
                                              iterations=150, init_voxel=0.3, max_gaussians=2500, refine_every=25)
    # deterministic for a seed, densification included
    short = replace(config, iterations=12, refine_start_iter=3, refine_stop_iter=12, refine_every=4)
    a, stats_a = fit_gaussians(train, points, colors, short, backend="cpu")
    b, _ = fit_gaussians(train, points, colors, short, backend="cpu")
    assert stats_a["gaussians"] > stats_a["initial_gaussians"]
    assert all(torch.equal(a[key], b[key]) for key in a)
    # Views whose right third read black with no depth, as beyond the sensor range: the surface-only loss
    # ignores those pixels, the default loss fits them (the same steps give other Gaussians).
    blind = ViewSet(train.rgb.copy(), train.depth.copy(), train.viewmats, train.camera)
    blind.rgb[:, :, 2 * train.camera.width // 3:] = 0
    blind.depth[:, :, 2 * train.camera.width // 3:] = 0
    every, _ = fit_gaussians(blind, points, colors, replace(short, densify=False), backend="cpu")
    surface, _ = fit_gaussians(blind, points, colors, replace(short, densify=False, rgb_loss_pixels="surface"),
                               backend="cpu")
    assert not torch.equal(every["sh0"], surface["sh0"])
    # Far background handled alike in fit and score: what those pixels show (black, or a backdrop) changes
    # neither the surface-only fit nor psnr_surface, and changes both the default fit and psnr.
    backdrop = ViewSet(blind.rgb.copy(), blind.depth, blind.viewmats, blind.camera)
    backdrop.rgb[:, :, 2 * train.camera.width // 3:] = np.random.default_rng(0).integers(
        0, 256, backdrop.rgb[:, :, 2 * train.camera.width // 3:].shape)
    surface_backdrop, _ = fit_gaussians(backdrop, points, colors,
                                        replace(short, densify=False, rgb_loss_pixels="surface"), backend="cpu")
    assert all(torch.equal(surface[key], surface_backdrop[key]) for key in surface)
    every_backdrop, _ = fit_gaussians(backdrop, points, colors, replace(short, densify=False), backend="cpu")
    assert not torch.equal(every["sh0"], every_backdrop["sh0"])
    from colmar.splat.fit import render_gaussians

    rendered = render_gaussians(surface, blind.viewmats, blind.camera, backend="cpu")[0]
    surface_mask = M.surface_pixels(blind.depth)
    assert M.psnr(rendered, blind.rgb, surface_mask) == M.psnr(rendered, backdrop.rgb, surface_mask)
    assert M.psnr(rendered, blind.rgb) != M.psnr(rendered, backdrop.rgb)


@pytest.mark.slow
def test_fit_default_init_64x48(room_scene):
    """Default 10 cm init at 64x48 (LPIPS defined), 300 iterations."""
    _tiny_fit(room_scene, 64, 48, 24, iterations=300, refine_every=50)


def test_fit_stops_after_max_seconds(room_scene):
    from colmar.splat.fit import SplatFitConfig, fit_gaussians

    train = _box_views(room_scene, PinholeCamera(32, 24, 90.0), 4, seed=3)
    _, stats = fit_gaussians(train, config=SplatFitConfig(iterations=100_000, max_seconds=0.5, init_voxel=0.3),
                             backend="cpu")
    assert 0 < stats["iterations"] < 100_000 and stats["seconds"] < 30


def test_auto_backend_falls_back_to_the_cpu_when_gsplat_cannot_build(monkeypatch, capsys):
    """On a GPU machine with no CUDA toolkit (gsplat's `_C` is None), auto fits on the CPU and says why;
    an explicit gsplat is an error naming the cause."""
    from colmar.errors import ColmarError
    from colmar.splat.reconstruct import usable_backend

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr("colmar.splat.toolkit.use_wheel_toolkit", lambda: {})  # leave this process's env alone
    monkeypatch.setitem(sys.modules, "gsplat.cuda._backend", types.SimpleNamespace(_C=None))
    assert usable_backend("auto") == "cpu"
    assert "gsplat found no CUDA toolkit (nvcc)" in capsys.readouterr().err
    with pytest.raises(ColmarError, match="--backend gsplat: gsplat found no CUDA toolkit"):
        usable_backend("gsplat")
    assert usable_backend("cpu") == "cpu"


def test_the_gpu_extras_nvcc_is_found_where_torch_looks_for_none(tmp_path, monkeypatch):
    """The PyPI nvcc (site-packages/nvidia/cu13/bin) becomes CUDA_HOME for torch's extension builder,
    with a libcudart.so link for its -lcudart; a toolkit torch finds by itself is left alone."""
    import os

    import nvidia
    from torch.utils.cpp_extension import _find_cuda_home

    from colmar.splat import toolkit

    home = tmp_path / "site" / "nvidia" / "cu13"
    (home / "bin").mkdir(parents=True)
    (home / "lib").mkdir()
    (home / "bin" / "nvcc").write_text("#!/bin/sh\n")
    (home / "bin" / "nvcc").chmod(0o755)
    (home / "lib" / "libcudart.so.13").write_bytes(b"")
    monkeypatch.setattr(nvidia, "__path__", [str(home.parent)])
    monkeypatch.setattr(toolkit, "SYSTEM_CUDA_HOME", tmp_path / "no-system-cuda")
    monkeypatch.setenv("COLMAR_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no nvcc on PATH
    for name in ("CUDA_HOME", "CUDA_PATH", "LIBRARY_PATH"):
        monkeypatch.delenv(name, raising=False)
    assert _find_cuda_home() is None  # what gsplat asks before it builds or loads its kernels
    runtime_only = tmp_path / "usr-local-cuda"  # libraries, no compiler: torch picks it, gsplat finds no nvcc
    (runtime_only / "lib64").mkdir(parents=True)
    monkeypatch.setattr(toolkit, "SYSTEM_CUDA_HOME", runtime_only)
    assert not toolkit.toolkit_found()

    changes = toolkit.use_wheel_toolkit()
    assert changes["CUDA_HOME"] == str(home) == _find_cuda_home()
    assert os.environ["PATH"].split(os.pathsep)[0] == str(home / "bin")
    link = Path(changes["LIBRARY_PATH"]) / "libcudart.so"
    assert link.resolve() == (home / "lib" / "libcudart.so.13").resolve()
    assert toolkit.use_wheel_toolkit() == {}  # found now: nothing more to set


def test_a_view_set_checks_its_shapes_and_slices_as_one():
    camera = PinholeCamera(8, 6, 90.0)
    rgb, depth = np.zeros((3, 6, 8, 3), np.uint8), np.ones((3, 6, 8), np.float32)
    viewmats = np.tile(np.eye(4), (3, 1, 1))
    views = ViewSet(rgb, depth, viewmats, camera)
    assert len(views) == 3 and len(views[1:]) == 2 and views[[0, 2]].viewmats.shape == (2, 4, 4)
    assert views.Ks.shape == (3, 3, 3) and np.array_equal(views.Ks[0], camera.intrinsic)
    with pytest.raises(ValueError, match=r"ViewSet.depth: expected shape \(3, 6, 8\)"):
        ViewSet(rgb, depth[:, :5], viewmats, camera)
    with pytest.raises(ValueError, match=r"ViewSet.rgb: expected shape \(2, 6, 8, 3\)"):
        ViewSet(rgb, depth[:2], viewmats[:2], camera)
    with pytest.raises(TypeError, match=r"views\[1:2\]"):
        views[1]
