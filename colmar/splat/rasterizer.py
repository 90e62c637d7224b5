"""3D Gaussian splatting rasterization with two backends behind one function.

`rasterization(...)` mirrors a subset of `gsplat.rasterization`'s signature. With CUDA
tensors and a CUDA build it calls gsplat; otherwise it runs a differentiable CPU
rasterizer written in torch that follows gsplat's conventions:

* EWA projection of the 3D covariances with gsplat's Jacobian (the mean is clamped to
  1.3x the field of view for the Jacobian only), `eps2d` added to the 2D covariance;
* culling: depth outside (near_plane, far_plane), det <= 0, opacity < 1/255, the
  opacity-aware bounding box (extent min(3.33, sqrt(2 ln(255 opacity))) sigma, i.e. the
  3-sigma cut-off) entirely outside the image;
* pixel centres at +0.5; alpha = min(ALPHA_MAX, opacity exp(-sigma)), pairs with
  alpha < 1/255 (or sigma < 0) skipped; front-to-back compositing that stops before the
  Gaussian that would take the transmittance to <= 1e-4 (gsplat's exclusive rule);
* "ED" = accumulated depth / alpha (alpha clamped at 1e-10), as gsplat does.

With autograd on, the CPU path first projects every Gaussian without it, then projects and
shades with autograd only those some camera keeps; info's per-Gaussian tensors are
scattered back to gsplat's (C, N) layout (zeros where culled). It works on sparse
(Gaussian, pixel) pairs instead of padded tiles: each
Gaussian emits, row by row, the pixel span of its alpha >= 1/255 ellipse (clipped to its
bounding box and the image). Pairs are generated in depth order and grouped per pixel
with one stable radix sort on the pixel index, so every pixel's list stays depth sorted;
transmittance is an exclusive segmented cumulative sum of log(1 - alpha) (float64), and
colours are scattered with index_add. Compositing has a hand-written backward (the
3DGS back-to-front gradient with a segmented suffix sum), so autograd stores only a few
per-pair arrays. Projection and SH stay in plain autograd.

`rasterize_dense_reference(...)` evaluates every projected Gaussian at every pixel with
the same culling and per-pixel depth-sorted cumprod compositing (plain autograd, float64
capable); tests and `colmar bench splat` compare against it.
"""

from __future__ import annotations

import math
import sys
import warnings
from typing import Optional

import numpy as np
import torch
from torch import Tensor

ALPHA_MIN = 1.0 / 255.0
ALPHA_MAX = 0.99  # DESIGN.md's clamp (gsplat 1.5's CUDA kernel clamps at 0.999)
TRANSMITTANCE_MIN = 1e-4
EXTEND_MAX = 3.33  # gsplat's bounding-box cut-off in sigmas
RENDER_MODES = ("RGB", "D", "ED", "RGB+D", "RGB+ED")


# ----------------------------------------------------------------------------- projection


def _quat_to_rotmat(quats: Tensor) -> Tensor:
    quats = torch.nn.functional.normalize(quats, p=2, dim=-1)
    w, x, y, z = quats.unbind(-1)
    rot = torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                       2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                       2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], dim=-1)
    return rot.reshape(quats.shape[:-1] + (3, 3))


def project_gaussians(means: Tensor, quats: Tensor, scales: Tensor, opacities: Tensor, viewmats: Tensor,
                      Ks: Tensor, width: int, height: int, eps2d: float = 0.3, near_plane: float = 0.01,
                      far_plane: float = 1e10) -> dict:
    """gsplat's fused EWA projection (pinhole), in torch. Returns per (camera, Gaussian):
    means2d (C,N,2), conics (C,N,3) = (inv00, inv01, inv11), depths (C,N) and, without
    gradient, radii (C,N,2) int32 (0 = culled). Written with broadcast products instead of
    batched 3x3 matmuls (much faster on CPU for many tiny matrices)."""
    C, N = viewmats.shape[0], means.shape[0]
    M = _quat_to_rotmat(quats) * scales[:, None, :]  # (N,3,3) = R S
    R, t = viewmats[:, None, :3, :3], viewmats[:, None, :3, 3]  # (C,1,3,3), (C,1,3)
    means_c = torch.matmul(means[None], R[:, 0].transpose(-1, -2)) + t  # (C,N,3)
    tx, ty, tz = means_c.unbind(-1)
    depth_ok = (tz > near_plane) & (tz < far_plane)
    tz_safe = torch.where(depth_ok, tz, torch.ones_like(tz))
    fx, fy = Ks[:, 0, 0, None], Ks[:, 1, 1, None]
    cx, cy = Ks[:, 0, 2, None], Ks[:, 1, 2, None]
    tan_fovx, tan_fovy = 0.5 * width / fx, 0.5 * height / fy
    lim_x_pos, lim_x_neg = (width - cx) / fx + 0.3 * tan_fovx, cx / fx + 0.3 * tan_fovx
    lim_y_pos, lim_y_neg = (height - cy) / fy + 0.3 * tan_fovy, cy / fy + 0.3 * tan_fovy
    inv_z = 1.0 / tz_safe
    jx = torch.minimum(torch.maximum(tx * inv_z, -lim_x_neg), lim_x_pos)  # clamped x/z (Jacobian only)
    jy = torch.minimum(torch.maximum(ty * inv_z, -lim_y_neg), lim_y_pos)
    # rows of J R: J = [[fx/z, 0, -fx jx/z], [0, fy/z, -fy jy/z]]
    r0, r1, r2 = R[:, :, 0, :], R[:, :, 1, :], R[:, :, 2, :]  # (C,1,3)
    t_row0 = (fx * inv_z)[..., None] * (r0 - jx[..., None] * r2)  # (C,N,3)
    t_row1 = (fy * inv_z)[..., None] * (r1 - jy[..., None] * r2)
    m0, m1, m2 = M[:, 0, :], M[:, 1, :], M[:, 2, :]  # rows of R S, (N,3)
    u0 = t_row0[..., 0:1] * m0 + t_row0[..., 1:2] * m1 + t_row0[..., 2:3] * m2  # row 0 of J R_cam R S
    u1 = t_row1[..., 0:1] * m0 + t_row1[..., 1:2] * m1 + t_row1[..., 2:3] * m2
    c00 = (u0 * u0).sum(-1) + eps2d
    c11 = (u1 * u1).sum(-1) + eps2d
    c01 = (u0 * u1).sum(-1)
    det = c00 * c11 - c01 * c01
    det_ok = det > 0
    inv_det = 1.0 / torch.where(det_ok, det, torch.ones_like(det))
    conics = torch.stack([c11 * inv_det, -c01 * inv_det, c00 * inv_det], dim=-1)
    means2d = torch.stack([fx * tx * inv_z + cx, fy * ty * inv_z + cy], dim=-1)
    with torch.no_grad():
        opac = torch.broadcast_to(opacities.detach(), (C, N))
        extend = torch.clamp(torch.sqrt(2.0 * torch.log(torch.clamp(opac, min=ALPHA_MIN) / ALPHA_MIN)),
                             max=EXTEND_MAX)
        cov_diag = torch.stack([c00, c11], dim=-1).detach().clamp(min=0)
        radius = torch.ceil(extend[..., None] * torch.sqrt(cov_diag))
        m2 = means2d.detach()
        inside = ((m2[..., 0] + radius[..., 0] > 0) & (m2[..., 0] - radius[..., 0] < width)
                  & (m2[..., 1] + radius[..., 1] > 0) & (m2[..., 1] - radius[..., 1] < height))
        valid = depth_ok & det_ok & (opac >= ALPHA_MIN) & inside & (radius > 0).all(-1)
        radii = torch.where(valid[..., None], radius, torch.zeros_like(radius)).to(torch.int32)
    return {"means2d": means2d, "conics": conics, "depths": tz, "radii": radii}


def _colors_per_camera(means: Tensor, colors: Tensor, viewmats: Tensor, sh_degree: Optional[int]) -> Tensor:
    """(C,N,D) post-activation colours, evaluating SH like gsplat (clamp_min(sh + 0.5, 0))."""
    C = viewmats.shape[0]
    if sh_degree is None:
        if colors.dim() == 2:
            return torch.broadcast_to(colors[None], (C,) + colors.shape)
        return colors
    from gsplat.cuda._torch_impl import _spherical_harmonics  # pure torch, no CUDA build needed

    campos = torch.inverse(viewmats)[:, :3, 3]
    dirs = means[None, :, :] - campos[:, None, :]
    shs = torch.broadcast_to(colors[None], (C,) + colors.shape) if colors.dim() == 3 else colors
    return torch.clamp_min(_spherical_harmonics(sh_degree, dirs, shs) + 0.5, 0.0)


def _prepare(means, quats, scales, opacities, colors, viewmats, Ks, width, height, near_plane, far_plane,
             sh_degree, render_mode, backgrounds, eps2d):
    assert render_mode in RENDER_MODES, render_mode
    proj = project_gaussians(means, quats, scales, opacities, viewmats, Ks, width, height, eps2d, near_plane,
                             far_plane)
    C, N = viewmats.shape[0], means.shape[0]
    depths = proj["depths"]
    if render_mode in ("D", "ED"):
        feats = depths[..., None]
        backgrounds = None
    else:
        feats = _colors_per_camera(means, colors, viewmats, sh_degree)
        if render_mode in ("RGB+D", "RGB+ED"):
            feats = torch.cat([feats, depths[..., None]], dim=-1)
            if backgrounds is not None:
                backgrounds = torch.cat([backgrounds, torch.zeros_like(backgrounds[..., :1])], dim=-1)
    opac = torch.broadcast_to(opacities, (C, N))
    return proj, feats, opac, backgrounds


def _finish(render, alphas, backgrounds, render_mode):
    if backgrounds is not None:
        render = render + backgrounds[:, None, None, :] * (1.0 - alphas)
    if render_mode in ("ED", "RGB+ED"):
        render = torch.cat([render[..., :-1], render[..., -1:] / alphas.clamp(min=1e-10)], dim=-1)
    return render


def _info(proj, width, height, tile_size, C, opac):
    means2d = proj["means2d"]
    if means2d.requires_grad:
        means2d.retain_grad()
    return {"camera_ids": None, "gaussian_ids": None, "radii": proj["radii"], "means2d": means2d,
            "depths": proj["depths"], "conics": proj["conics"], "opacities": opac, "width": width,
            "height": height, "tile_size": tile_size, "n_cameras": C, "n_batches": 1,
            "tile_width": math.ceil(width / tile_size), "tile_height": math.ceil(height / tile_size),
            "backend": "cpu"}


# ----------------------------------------------------------------------------- pair generation


def _stable_argsort(keys: Tensor, key_range: int) -> Tensor:
    """Stable argsort of non-negative int keys; NumPy's radix sort when they fit 16 bits."""
    if key_range <= 65536:
        order = np.argsort(keys.numpy().astype(np.uint16), kind="stable")
        return torch.from_numpy(order)
    return torch.sort(keys, stable=True).indices


@torch.no_grad()
def _take(values: Tensor, index: Tensor) -> Tensor:
    """values[index] along dim 0 (index_select: faster than advanced indexing on the CPU)."""
    return torch.index_select(values, 0, index)


def _build_pairs(proj: dict, opac: Tensor, width: int, height: int):
    """(Gaussian, pixel) pairs whose pixel centre lies on the Gaussian's alpha >= 1/255 ellipse
    (row spans, with a 1e-3 px safety pad; the exact test is redone when compositing) and in
    its bounding box. Returns flat Gaussian ids (c*N + n) and flat pixel ids (c*H*W + y*W + x),
    both int64, grouped by pixel and depth sorted within each pixel."""
    radii, depths = proj["radii"], proj["depths"].detach()
    C, N = depths.shape
    device = depths.device
    valid = (radii > 0).all(-1)
    big = torch.finfo(depths.dtype).max
    order = torch.argsort(torch.where(valid, depths, torch.full_like(depths, big)), dim=1, stable=True)
    keep = torch.arange(N, device=device)[None, :] < valid.sum(1)[:, None]
    gids = (order + torch.arange(C, device=device)[:, None] * N)[keep]  # camera-major, depth sorted
    empty = torch.zeros(0, dtype=torch.int64, device=device)
    if gids.numel() == 0:
        return empty, empty

    m2 = proj["means2d"].detach().reshape(-1, 2).double()
    con = proj["conics"].detach().reshape(-1, 3).double()
    rad = radii.reshape(-1, 2).double()
    mx, my = _take(m2[:, 0].contiguous(), gids), _take(m2[:, 1].contiguous(), gids)
    rx, ry = _take(rad[:, 0].contiguous(), gids), _take(rad[:, 1].contiguous(), gids)
    level = torch.log(torch.clamp(_take(opac.detach().reshape(-1).double(), gids), min=ALPHA_MIN) / ALPHA_MIN)
    pad = 1e-3
    y0 = torch.ceil(my - ry - 0.5 - pad).clamp(min=0)
    y1 = torch.floor(my + ry - 0.5 + pad).clamp(max=height - 1)
    nrows = (y1 - y0 + 1).clamp(min=0).long()
    row_g = torch.repeat_interleave(torch.arange(len(gids), device=device), nrows)
    row_start = torch.cumsum(nrows, 0) - nrows
    row_y = _take(y0, row_g) + (torch.arange(len(row_g), device=device) - _take(row_start, row_g)).double()
    row_gid = _take(gids, row_g)
    a, b, c = (_take(con[:, k].contiguous(), row_gid) for k in range(3))
    row_mx = _take(mx, row_g)
    dy = row_y + 0.5 - _take(my, row_g)
    disc = (b * b - a * c) * dy * dy + 2.0 * a * _take(level, row_g)
    half = torch.sqrt(disc.clamp(min=0)) / a
    centre = row_mx - b * dy / a
    row_rx = _take(rx, row_g)
    lo = torch.maximum(centre - half, row_mx - row_rx)
    hi = torch.minimum(centre + half, row_mx + row_rx)
    x0 = torch.ceil(lo - 0.5 - pad).clamp(min=0)
    x1 = torch.floor(hi - 0.5 + pad).clamp(max=width - 1)
    lengths = torch.where(disc >= 0, x1 - x0 + 1, torch.zeros_like(x0)).clamp(min=0).long()
    # first pixel of each row span, as a flat pixel id; pairs step by one pixel along the span
    row_pix0 = row_y.long() * width + x0.long()
    if C > 1:
        row_pix0 = row_pix0 + (row_gid // N) * (height * width)
    pair_row = torch.repeat_interleave(torch.arange(len(row_g), device=device), lengths)
    span_start = torch.cumsum(lengths, 0) - lengths
    pix = _take(row_pix0 - span_start, pair_row) + torch.arange(len(pair_row), device=device)
    perm = _stable_argsort(pix, C * height * width)
    return _take(_take(row_gid, pair_row), perm), _take(pix, perm)


def _pixel_centre_tables(width: int, height: int, n_cameras: int, dtype) -> tuple[Tensor, Tensor]:
    """x + 0.5 and y + 0.5 of every flat pixel id c*H*W + y*W + x."""
    xs = (torch.arange(width, dtype=dtype) + 0.5).repeat(n_cameras * height)
    ys = (torch.arange(height, dtype=dtype) + 0.5).repeat_interleave(width).repeat(n_cameras)
    return xs, ys


class _Composite(torch.autograd.Function):
    """Sparse front-to-back alpha compositing over pixel-grouped, depth-sorted pairs.
    Per-Gaussian inputs are 1-D columns (C*N,) and feats (C*N, D); pairs carry only
    (Gaussian id, pixel id). Forward sums go through one CSR (pixel x Gaussian) matmul."""

    @staticmethod
    def forward(ctx, mx, my, ca, cb, cc, opac, feats, pg, pix, width, height, n_pixels):
        dtype = mx.dtype

        x_table, y_table = _pixel_centre_tables(width, height, n_pixels // (width * height), dtype)
        dx = _take(x_table, pix) - _take(mx, pg)
        dy = _take(y_table, pix) - _take(my, pg)
        sigma = 0.5 * (_take(ca, pg) * dx * dx + _take(cc, pg) * dy * dy) + _take(cb, pg) * dx * dy
        gauss = torch.exp(-sigma)
        raw = _take(opac, pg) * gauss
        ok = (sigma >= 0) & (raw >= ALPHA_MIN)  # alpha >= 1/255 <=> raw >= 1/255 (ALPHA_MAX > 1/255)
        alpha = torch.clamp_max(raw, ALPHA_MAX) * ok
        log1m = torch.log1p(-alpha).double()
        excl = torch.cumsum(log1m, 0) - log1m
        counts = torch.bincount(pix, minlength=n_pixels)
        crow = torch.zeros(n_pixels + 1, dtype=torch.int64)
        torch.cumsum(counts, 0, out=crow[1:])
        trans = torch.exp((excl - _take(excl, _take(crow[:-1], pix))).to(dtype))
        live = ok & (trans * (1.0 - alpha) > TRANSMITTANCE_MIN)
        weight = alpha * trans * live
        ext = torch.cat([feats, torch.ones_like(feats[:, :1])], dim=1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "sparse CSR support is in beta"
            csr = torch.sparse_csr_tensor(crow, pg, weight, size=(n_pixels, feats.shape[0]))
            out = csr @ ext
        grad_ok = live & (raw <= ALPHA_MAX)
        ctx.save_for_backward(ca, cb, cc, feats, pg, pix, dx, dy, alpha, gauss, trans, weight, grad_ok, crow)
        return out[:, :-1].contiguous(), out[:, -1].contiguous()

    @staticmethod
    def backward(ctx, g_render, g_acc):
        ca, cb, cc, feats, pg, pix, dx, dy, alpha, gauss, trans, weight, grad_ok, crow = ctx.saved_tensors
        n, dtype, D = feats.shape[0], alpha.dtype, feats.shape[1]

        def scatter(values):  # per-Gaussian sums of pair values
            return torch.bincount(pg, weights=values, minlength=n).to(dtype)

        if g_render is None:
            g_render = torch.zeros(crow.numel() - 1, D, dtype=dtype)
        g_cols = [_take(g_render[:, d].contiguous(), pix) for d in range(D)]
        s = _take(g_acc.contiguous(), pix) if g_acc is not None else torch.zeros_like(alpha)
        for d in range(D):
            s = s + _take(feats[:, d].contiguous(), pg) * g_cols[d]  # dL/dweight
        # S_k = sum over the later pairs i of the same pixel of w_i s_i
        cs = torch.cumsum((weight * s).double(), 0)
        suffix = (_take(cs, _take(crow[1:] - 1, pix)) - cs).to(dtype)
        g_alpha = (trans * s - suffix / (1.0 - alpha)) * grad_ok
        g_sigma = -alpha * g_alpha
        gdx, gdy = g_sigma * dx, g_sigma * dy
        s_dx, s_dy = scatter(gdx), scatter(gdy)
        g_ca, g_cb, g_cc = scatter(0.5 * gdx * dx), scatter(gdx * dy), scatter(0.5 * gdy * dy)
        g_opac = scatter(g_alpha * gauss)
        g_feats = torch.stack([scatter(weight * g) for g in g_cols], dim=-1)
        # d sigma / d mean = -(a dx + b dy, b dx + c dy), with a, b, c constant per Gaussian
        g_mx = -(ca * s_dx + cb * s_dy)
        g_my = -(cb * s_dx + cc * s_dy)
        return (g_mx, g_my, g_ca, g_cb, g_cc, g_opac, g_feats) + (None,) * 5


def _expand(values: Tensor, kept: Tensor, n: int) -> Tensor:
    """(C, K, ...) values of the `kept` Gaussians -> (C, n, ...), zeros elsewhere (differentiable)."""
    return values.new_zeros((values.shape[0], n) + values.shape[2:]).index_copy(1, kept, values)


def _rasterize_cpu(means, quats, scales, opacities, colors, viewmats, Ks, width, height, near_plane, far_plane,
                   sh_degree, render_mode, backgrounds, eps2d, tile_size):
    C, N = viewmats.shape[0], means.shape[0]
    # Autograd sees only the Gaussians that some camera keeps: indoors most are behind or
    # beside the camera, and the projection's backward would cost as much as the culled ones
    # (index_select: its backward is an index_add, advanced indexing's a slower index_put).
    if torch.is_grad_enabled():
        with torch.no_grad():
            radii = project_gaussians(means, quats, scales, opacities, viewmats, Ks, width, height, eps2d,
                                      near_plane, far_plane)["radii"]
        kept = torch.nonzero((radii > 0).all(-1).any(0)).squeeze(1)
    else:  # one projection is enough
        kept = torch.arange(N, device=means.device)
    per_camera_colors = colors.dim() == (3 if sh_degree is None else 4)
    proj, feats, opac, backgrounds = _prepare(
        means.index_select(0, kept), quats.index_select(0, kept), scales.index_select(0, kept),
        opacities.index_select(-1, kept), colors.index_select(1 if per_camera_colors else 0, kept), viewmats, Ks,
        width, height, near_plane, far_plane, sh_degree, render_mode, backgrounds, eps2d)
    pg, pix = _build_pairs(proj, opac, width, height)
    D = feats.shape[-1]
    n_pixels = C * height * width
    full = {key: _expand(value, kept, N) for key, value in proj.items()}  # gsplat's (C, N) layout, for info
    # the composite reads means2d back from the (C, N) tensor, so that info["means2d"].grad is filled
    m2 = full["means2d"].index_select(1, kept).reshape(-1, 2)
    con = proj["conics"].reshape(-1, 3)
    render, acc = _Composite.apply(m2[:, 0], m2[:, 1], con[:, 0], con[:, 1], con[:, 2], opac.reshape(-1),
                                   feats.reshape(-1, D), pg, pix, width, height, n_pixels)
    render = render.reshape(C, height, width, D)
    alphas = acc.reshape(C, height, width, 1)
    info = _info(full, width, height, tile_size, C, _expand(opac, kept, N))
    info["n_pairs"] = int(pg.numel())
    return _finish(render, alphas, backgrounds, render_mode), alphas, info


# ----------------------------------------------------------------------------- public API


def check_inputs(means: Tensor, quats: Tensor, scales: Tensor, opacities: Tensor, colors: Tensor,
                 viewmats: Tensor, Ks: Tensor, sh_degree: Optional[int] = None) -> None:
    """gsplat's shapes, checked on entry: a wrong one is one ValueError naming the argument, its
    expected shape and the one it has (a mismatch deep in the rasterizer says neither)."""
    if means.dim() != 2 or means.shape[1] != 3:
        raise ValueError(f"means: expected shape (N, 3), got {tuple(means.shape)}")
    if viewmats.dim() != 3 or viewmats.shape[1:] != (4, 4):
        raise ValueError(f"viewmats: expected shape (C, 4, 4), got {tuple(viewmats.shape)}")
    n, c = means.shape[0], viewmats.shape[0]
    for name, tensor, shape in (("quats", quats, (n, 4)), ("scales", scales, (n, 3)), ("opacities", opacities, (n,)),
                                ("Ks", Ks, (c, 3, 3))):
        if tuple(tensor.shape) != shape:
            raise ValueError(f"{name}: expected shape {shape} (N = {n} Gaussians, C = {c} cameras), "
                             f"got {tuple(tensor.shape)}")
    leading = tuple(colors.shape[:-1] if sh_degree is None else colors.shape[:-2])
    if leading not in ((n,), (c, n)) or (sh_degree is not None and colors.shape[-1] != 3):
        expected = "(N, D) or (C, N, D)" if sh_degree is None else "(N, K, 3) or (C, N, K, 3) SH coefficients"
        raise ValueError(f"colors: expected {expected} (N = {n}, C = {c}), got {tuple(colors.shape)}")
    if sh_degree is not None and colors.shape[-2] < (sh_degree + 1) ** 2:
        raise ValueError(f"colors: sh_degree {sh_degree} needs K >= {(sh_degree + 1) ** 2} coefficients, "
                         f"got {colors.shape[-2]}")


def rasterization(means: Tensor,  # (N, 3) centres, world frame
                  quats: Tensor,  # (N, 4) rotations, wxyz (normalised inside)
                  scales: Tensor,  # (N, 3) standard deviations (activated, not log)
                  opacities: Tensor,  # (N,) in [0, 1] (activated)
                  colors: Tensor,  # (N, D) or (C, N, D); with sh_degree (N, K, 3) or (C, N, K, 3) SH coefficients
                  viewmats: Tensor,  # (C, 4, 4) world-to-camera, OpenCV frame
                  Ks: Tensor,  # (C, 3, 3) pinhole intrinsics, pixels
                  width: int, height: int, near_plane: float = 0.01,
                  far_plane: float = 1e10, sh_degree: Optional[int] = None, render_mode: str = "RGB",
                  backgrounds: Optional[Tensor] = None, eps2d: float = 0.3, backend: str = "auto",
                  tile_size: int = 16, packed: bool = False, **gsplat_kwargs):
    """Render C views of N Gaussians. Returns (render_colors (C,H,W,D'), render_alphas (C,H,W,1),
    info), info as gsplat's (means2d with retain_grad, radii (C,N,2) int32, width, height,
    n_cameras, gaussian_ids None...). backend "auto" = gsplat for CUDA tensors when CUDA is
    available, else "cpu". The CPU backend always returns unpacked info (packed is ignored);
    extra keyword arguments go to gsplat only. Shapes are checked on entry (`check_inputs`)."""
    check_inputs(means, quats, scales, opacities, colors, viewmats, Ks, sh_degree)
    if backend == "auto":
        backend = "gsplat" if (torch.cuda.is_available() and means.is_cuda) else "cpu"
    if backend == "gsplat":
        if not means.is_cuda:
            raise ValueError("backend 'gsplat' needs CUDA tensors (gsplat has no CPU rasterizer); "
                             "use backend 'cpu' or 'auto'")
        if "gsplat.cuda._backend" not in sys.modules:  # once its kernels are loaded, the toolkit is moot
            from colmar.splat.toolkit import use_wheel_toolkit

            use_wheel_toolkit()  # before gsplat's kernels load (at its first CUDA call)
        import gsplat

        return gsplat.rasterization(means, quats, scales, opacities, colors, viewmats, Ks, width, height,
                                    near_plane=near_plane, far_plane=far_plane, sh_degree=sh_degree,
                                    render_mode=render_mode, backgrounds=backgrounds, eps2d=eps2d,
                                    tile_size=tile_size, packed=packed, **gsplat_kwargs)
    if backend != "cpu":
        raise ValueError(f"unknown backend {backend!r}")
    return _rasterize_cpu(means, quats, scales, opacities, colors, viewmats, Ks, width, height, near_plane,
                          far_plane, sh_degree, render_mode, backgrounds, eps2d, tile_size)


def _dense_chunk(m2, con, op, feats, rad, pxy):
    """Composite all (depth-sorted) Gaussians of one camera over a chunk of pixel centres."""
    dx = pxy[:, None, 0] - m2[None, :, 0]
    dy = pxy[:, None, 1] - m2[None, :, 1]
    sigma = 0.5 * (con[None, :, 0] * dx * dx + con[None, :, 2] * dy * dy) + con[None, :, 1] * dx * dy
    raw = op[None, :] * torch.exp(-sigma)
    with torch.no_grad():
        ok = (dx.abs() <= rad[None, :, 0]) & (dy.abs() <= rad[None, :, 1]) & (sigma >= 0) & (raw >= ALPHA_MIN)
    alpha = torch.clamp_max(raw, ALPHA_MAX) * ok
    trans_incl = torch.cumprod(1.0 - alpha, dim=1)
    trans = torch.cat([torch.ones_like(trans_incl[:, :1]), trans_incl[:, :-1]], dim=1)
    weight = alpha * trans * (trans_incl > TRANSMITTANCE_MIN).detach()
    return weight @ feats, weight.sum(1)


def rasterize_dense_reference(means: Tensor, quats: Tensor, scales: Tensor, opacities: Tensor, colors: Tensor,
                              viewmats: Tensor, Ks: Tensor, width: int, height: int, near_plane: float = 0.01,
                              far_plane: float = 1e10, sh_degree: Optional[int] = None, render_mode: str = "RGB",
                              backgrounds: Optional[Tensor] = None, eps2d: float = 0.3, tile_size: int = 16,
                              pixel_chunk: int = 1024, cull_to_tiles: bool = False, **_unused):
    """Brute force: every projected Gaussian at every pixel, same culling rules, per-pixel
    depth-sorted cumprod compositing, plain autograd (each pixel chunk checkpointed).
    cull_to_tiles=True (for large benchmarks) evaluates each tile_size^2 tile only against the
    Gaussians whose bounding box overlaps it: exact, as the others have alpha = 0 there. Inputs as
    `rasterization`'s, checked the same way."""
    check_inputs(means, quats, scales, opacities, colors, viewmats, Ks, sh_degree)
    C = viewmats.shape[0]
    proj, feats, opac, backgrounds = _prepare(means, quats, scales, opacities, colors, viewmats, Ks, width,
                                              height, near_plane, far_plane, sh_degree, render_mode,
                                              backgrounds, eps2d)
    dtype = means.dtype
    ys, xs = torch.meshgrid(torch.arange(height, dtype=dtype), torch.arange(width, dtype=dtype), indexing="ij")
    pxy = torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=-1) + 0.5
    if cull_to_tiles:
        tile_of = (ys.long() // tile_size) * math.ceil(width / tile_size) + xs.long() // tile_size
        chunks = [torch.nonzero(tile_of.reshape(-1) == t).squeeze(1) for t in range(int(tile_of.max()) + 1)]
    else:
        chunks = [torch.arange(lo, min(lo + pixel_chunk, height * width)) for lo in range(0, height * width, pixel_chunk)]
    inverse = torch.argsort(torch.cat(chunks))
    renders, accs = [], []
    for cam in range(C):
        valid = (proj["radii"][cam] > 0).all(-1)
        ids = torch.nonzero(valid).squeeze(1)
        ids = ids[torch.argsort(proj["depths"][cam, ids].detach(), stable=True)]
        args = (proj["means2d"][cam, ids], proj["conics"][cam, ids], opac[cam, ids], feats[cam, ids],
                proj["radii"][cam, ids].to(dtype))
        chunks_r, chunks_a = [], []
        for chunk in chunks:
            centres = pxy[chunk]
            chunk_args = args
            if cull_to_tiles:
                m2, rad = args[0].detach(), args[4]
                lo, hi = centres.min(0).values, centres.max(0).values
                near = ((m2 + rad >= lo) & (m2 - rad <= hi)).all(-1)
                chunk_args = tuple(a[near] for a in args)
            if torch.is_grad_enabled() and any(a.requires_grad for a in chunk_args):
                r, a = torch.utils.checkpoint.checkpoint(_dense_chunk, *chunk_args, centres, use_reentrant=False)
            else:
                r, a = _dense_chunk(*chunk_args, centres)
            chunks_r.append(r)
            chunks_a.append(a)
        renders.append(torch.cat(chunks_r)[inverse].reshape(height, width, -1))
        accs.append(torch.cat(chunks_a)[inverse].reshape(height, width, 1))
    render, alphas = torch.stack(renders), torch.stack(accs)
    info = _info(proj, width, height, tile_size, C, opac)
    return _finish(render, alphas, backgrounds, render_mode), alphas, info
