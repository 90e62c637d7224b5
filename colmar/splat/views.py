"""`ViewSet`: V RGB-D views taken with one pinhole camera, stacked in gsplat's layout. Episodes save
them (views.npz, test_views.npz), the fit trains on them, scoring renders at them."""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colmar.errors import ColmarError
from colmar.geometry import PinholeCamera


@dataclass(frozen=True, eq=False)
class ViewSet:
    rgb: np.ndarray  # (V, H, W, 3) uint8
    depth: np.ndarray  # (V, H, W) float32 metres, 0 where the ray hit nothing
    viewmats: np.ndarray  # (V, 4, 4) float64 world-to-camera (Open3D extrinsics, OpenCV camera frame)
    camera: PinholeCamera  # the intrinsics every view shares

    def __post_init__(self):
        count, height, width = len(self.viewmats), self.camera.height, self.camera.width
        for name, array, shape in (("rgb", self.rgb, (count, height, width, 3)),
                                   ("depth", self.depth, (count, height, width)),
                                   ("viewmats", self.viewmats, (count, 4, 4))):
            if tuple(np.shape(array)) != shape:
                raise ValueError(f"ViewSet.{name}: expected shape {shape} (V = {count} views of the "
                                 f"{width}x{height} camera), got {tuple(np.shape(array))}")

    def __len__(self) -> int:
        return len(self.viewmats)

    def __getitem__(self, index) -> "ViewSet":
        """The views at a slice or an index array, as a ViewSet (one view: `views[i:i + 1]`)."""
        if isinstance(index, (int, np.integer)):
            raise TypeError(f"ViewSet[{index}]: index with a slice or an index array (views[{index}:{index + 1}])")
        return ViewSet(self.rgb[index], self.depth[index], self.viewmats[index], self.camera)

    @property
    def Ks(self) -> np.ndarray:
        """(V, 3, 3) float64 pinhole intrinsics, pixels."""
        return np.broadcast_to(self.camera.intrinsic, (len(self), 3, 3))

    def save(self, path: str | Path, **extra: np.ndarray) -> None:
        """An .npz with rgb, depth and extrinsics (the viewmats, under the name saved episodes use), plus `extra`."""
        np.savez_compressed(path, rgb=self.rgb, depth=self.depth, extrinsics=self.viewmats, **extra)

    @classmethod
    def load(cls, path: str | Path, camera: PinholeCamera) -> "ViewSet":
        """The views of a views.npz / test_views.npz taken with `camera`; a bad file is one ColmarError."""
        rgb, depth, extrinsics = load_arrays(path, ("rgb", "depth", "extrinsics"))
        if not len(rgb) == len(depth) == len(extrinsics) or len(rgb) == 0:
            raise ColmarError(f"{path}: {len(rgb)} rgb, {len(depth)} depth and {len(extrinsics)} extrinsics; "
                              f"they must match, and there must be at least one view")
        if rgb.ndim != 4 or rgb.shape[1:3] != (camera.height, camera.width):
            raise ColmarError(f"{path}: rgb of shape {rgb.shape}, but the episode's camera takes "
                              f"(views, {camera.height}, {camera.width}, 3) images")
        return cls(rgb, depth, np.asarray(extrinsics, dtype=np.float64), camera)


def load_arrays(path: str | Path, keys: tuple[str, ...]) -> list[np.ndarray]:
    """The named arrays of an .npz; a missing array or a bad file is one ColmarError naming the file."""
    path = Path(path)
    try:
        with np.load(path) as arrays:
            missing = [key for key in keys if key not in arrays.files]
            if missing:
                raise ColmarError(f"{path}: no array {', '.join(missing)}; it needs the arrays {', '.join(keys)}")
            return [arrays[key] for key in keys]
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        # numpy's own text for a foreign file advises allow_pickle (an unsafe load): not passed on.
        raise ColmarError(f"{path}: unreadable (corrupt, truncated or not an .npz archive: {type(error).__name__}); "
                          f"it needs the arrays {', '.join(keys)}") from error
