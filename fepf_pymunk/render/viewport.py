"""The one place that turns metres into pixels (y up in the world, down on screen)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MARGIN_PX = 12  # [px] border around the region


@dataclass(frozen=True)
class Viewport:
    world_size: tuple[float, float]  # [m]
    pixels: tuple[int, int]          # frame width, height [px], both even
    margin: int = MARGIN_PX

    @classmethod
    def fit(cls, world_size: tuple[float, float], width: int) -> "Viewport":
        """A frame ``width`` pixels wide (rounded to even) with the region's aspect ratio."""
        w, h = world_size
        width = max(16, int(width) // 2 * 2)
        inner = width - 2 * MARGIN_PX
        height = int(round(inner * h / w)) + 2 * MARGIN_PX
        return cls(world_size, (width, height + height % 2))

    @property
    def scale(self) -> float:
        """[px/m]"""
        w, h = self.world_size
        return min((self.pixels[0] - 2 * self.margin) / w, (self.pixels[1] - 2 * self.margin) / h)

    def to_px(self, xy) -> np.ndarray:
        """World points (..., 2) [m] -> pixel coordinates (..., 2) [px]."""
        xy = np.asarray(xy, dtype=float)
        s = self.scale
        return np.stack([self.margin + xy[..., 0] * s, self.pixels[1] - self.margin - xy[..., 1] * s], axis=-1)

    def length(self, metres: float) -> float:
        return metres * self.scale
