"""One 3DGS fit in a viser scene: its Gaussians as native splats and, where its episode is known,
the held-out test cameras coloured by their PSNR (red the fit's worst view, green its best); a
click on one shows that view's ground truth | render and its error map."""

from __future__ import annotations

import numpy as np

from colmar.view.data import Reconstruction
from colmar.view.geometry import camera_pose, gaussian_covariances
from colmar.view.palette import psnr_colours

TEST_FRUSTUM_SCALE = 0.2  # metres
SUMMARY_KEYS = ("psnr", "psnr_observed", "ssim", "lpips", "depth_l1_cm", "gaussians")


class SplatScene:
    """Scene nodes `{root}/gaussians` and `{root}/test_cameras/view_NN`, and a GUI folder."""

    def __init__(self, server, fit: Reconstruction, root: str):
        self.fit = fit
        self.splats = server.scene.add_gaussian_splats(
            f"{root}/gaussians", centers=fit.means, covariances=gaussian_covariances(fit.scales, fit.quats),
            rgbs=fit.rgb, opacities=fit.opacities[:, None])
        self.test_cameras = self._add_test_cameras(server, root)
        self.folder = server.gui.add_folder(f"3DGS fit: {fit.label}")
        with self.folder:
            server.gui.add_markdown(self._summary())
            splat_toggle = server.gui.add_checkbox("3DGS splats", initial_value=True)
            splat_toggle.on_update(lambda _: setattr(self.splats, "visible", splat_toggle.value))
            views = fit.test_views
            self.view_caption = server.gui.add_markdown("")
            self.comparison = (server.gui.add_image(views.comparison[0], label="ground truth | 3DGS render")
                               if views is not None and views.comparison is not None else None)
            self.error = (server.gui.add_image(views.errors[0], label="error (red to yellow; blue: unseen surface)")
                          if views is not None and views.errors is not None else None)
        if self.test_cameras:
            self.select_view(int(np.argmin(fit.psnr_per_view)) if fit.psnr_per_view else 0)

    def select_view(self, index: int) -> None:
        """Show test view `index`'s images (what a click on its camera does)."""
        views = self.fit.test_views
        psnr = self.fit.psnr_per_view
        self.view_caption.content = (f"test view {index}" + (f": PSNR {psnr[index]} dB" if index < len(psnr) else ""))
        if self.comparison is not None:
            self.comparison.image = views.comparison[index]
        if self.error is not None:
            self.error.image = views.errors[index]

    def set_visible(self, visible: bool) -> None:
        for handle in (self.splats, *self.test_cameras):
            handle.visible = visible
        self.folder.visible = visible

    def _summary(self) -> str:
        metrics = self.fit.metrics
        shown = ", ".join(f"{key} {metrics[key]}" for key in SUMMARY_KEYS if key in metrics)
        cameras = ("test cameras coloured by PSNR: red the worst, green the best; click one for its images"
                   if self.fit.test_views is not None else
                   "no test cameras: give the episode it was fitted to with --episode DIR")
        return f"{shown or 'no metrics.json'}. {cameras}."

    def _add_test_cameras(self, server, root: str) -> list:
        views = self.fit.test_views
        if views is None:
            return []
        psnr = np.asarray(self.fit.psnr_per_view, dtype=np.float64)
        colours = psnr_colours(psnr) if len(psnr) == len(views.extrinsics) else \
            np.full((len(views.extrinsics), 3), 128, np.uint8)  # grey: metrics.json scored other views
        cameras = []
        for index, extrinsic in enumerate(views.extrinsics):
            wxyz, position = camera_pose(extrinsic)
            camera = server.scene.add_camera_frustum(
                f"{root}/test_cameras/view_{index:02d}", fov=views.camera.vfov_rad,
                aspect=views.camera.width / views.camera.height, scale=TEST_FRUSTUM_SCALE,
                color=tuple(int(c) for c in colours[index]), variant="filled", wxyz=wxyz, position=position)
            camera.on_click(lambda _, index=index: self.select_view(index))
            cameras.append(camera)
        return cameras
