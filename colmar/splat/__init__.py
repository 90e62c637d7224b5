"""3D Gaussian splatting: one rasterization function over gsplat (CUDA) and a torch CPU backend."""

from colmar.splat.rasterizer import project_gaussians, rasterization, rasterize_dense_reference

__all__ = ["rasterization", "rasterize_dense_reference", "project_gaussians"]
