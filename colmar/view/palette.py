"""The viewer's colours: agents as in the evaluation figures (matplotlib's tab10 cycle), PSNR from
red (the fit's worst test view) to green (its best), depth as turbo (near blue, far red), the team's
floor map as in the map-progress figures."""

from __future__ import annotations

import numpy as np

from colmar.mapping.occupancy import TOP_COLOURS

TAB10 = np.array([(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
                  (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)], np.uint8)


def agent_colour(agent: int) -> tuple[int, int, int]:
    return tuple(int(c) for c in TAB10[agent % len(TAB10)])


def psnr_colours(psnr: np.ndarray) -> np.ndarray:
    """(T, 3) uint8: red at the lowest PSNR of the views, yellow midway, green at the highest."""
    span = np.ptp(psnr) if len(psnr) else 0.0
    t = (psnr - psnr.min()) / span if span > 0 else np.ones_like(psnr)
    red = np.clip(2.0 * (1.0 - t), 0.0, 1.0)
    green = np.clip(2.0 * t, 0.0, 1.0)
    return np.rint(np.stack([red, green * 0.8, np.zeros_like(t)], axis=1) * 255).astype(np.uint8)


def depth_image(depth: np.ndarray, max_range: float) -> np.ndarray:
    """(H, W, 3) uint8 of a (H, W) depth in metres: turbo from 0 to max_range, black where invalid."""
    from matplotlib import colormaps

    rgb = colormaps["turbo"](np.clip(depth / max_range, 0.0, 1.0))[..., :3]
    rgb[depth <= 0] = 0.0
    return np.rint(rgb * 255).astype(np.uint8)


def floor_map_image(codes: np.ndarray) -> np.ndarray:
    """(Y, X, 3) uint8 image of an (X, Y) top-down map: columns along +x, the first row at the largest y
    (an image's top is a plane's +y)."""
    return TOP_COLOURS[codes.T[::-1]]
