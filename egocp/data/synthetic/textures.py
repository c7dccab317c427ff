"""Procedural textures of the synthetic kitchen's materials.

Each material is a 256 x 256 RGB tile (float32 in [0, 1]) repeated over a surface at
``scale`` millimetres per texel, plus a specular strength. Materials differ on purpose in
how much a feature matcher can hold on to: ``paint`` and ``ceiling`` are nearly uniform
(texture-poor), ``jars``/``jars_wall`` and ``granite`` are busy, metals are smooth but shiny
(moving highlights). Deterministic from a seed.
"""

from __future__ import annotations

from egocp._extras import needs

needs("cv2", extra="vision", what="egocp.data.synthetic (the synthetic renderer)")   # one line naming the extra, not a bare error

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Material", "MATERIALS", "make_texture", "TILE"]

TILE = 256


@dataclass(frozen=True)
class Material:
    """A surface: texture generator name, mm per texel, specular strength and shininess."""

    pattern: str
    colour: tuple
    scale: float
    specular: float = 0.0
    shininess: float = 30.0


MATERIALS = {
    "floor_tiles": Material("tiles", (0.62, 0.58, 0.52), 3.0),
    "wall_tiles": Material("tiles", (0.85, 0.87, 0.88), 1.2, specular=0.25),
    "paint": Material("paint", (0.80, 0.78, 0.72), 6.0),
    "ceiling": Material("paint", (0.92, 0.92, 0.90), 8.0),
    "jars_wall": Material("labels", (0.70, 0.62, 0.50), 2.5),
    "jars": Material("labels", (0.55, 0.45, 0.30), 1.2),
    "wood": Material("wood", (0.55, 0.36, 0.20), 2.0),
    "wood_cabinet": Material("cabinet", (0.60, 0.42, 0.26), 3.0),
    "granite": Material("granite", (0.35, 0.33, 0.32), 1.0, specular=0.15),
    "metal": Material("metal", (0.70, 0.72, 0.74), 2.0, specular=0.9, shininess=60.0),
    "metal_white": Material("metal", (0.90, 0.90, 0.88), 4.0, specular=0.6, shininess=40.0),
    "stove_top": Material("burners", (0.10, 0.10, 0.11), 2.5, specular=0.5),
    "cutting_board": Material("wood", (0.72, 0.55, 0.34), 1.0),
    "labels_box": Material("labels", (0.75, 0.20, 0.15), 1.0),
    "bottles": Material("stripes", (0.20, 0.45, 0.25), 0.8, specular=0.4),
    "pot": Material("stripes", (0.55, 0.56, 0.58), 0.7, specular=0.8, shininess=50.0),
    "dish_rack": Material("stripes", (0.85, 0.85, 0.82), 0.6, specular=0.2),
    "fruit": Material("spots", (0.80, 0.55, 0.10), 0.8),
    "newspaper": Material("print", (0.88, 0.87, 0.82), 0.8),
    "poster": Material("spots", (0.25, 0.35, 0.60), 3.0),
    "fridge_shelves": Material("labels", (0.92, 0.93, 0.95), 1.6),
    "window": Material("spots", (0.55, 0.70, 0.85), 4.0),
}


def _noise(rng: np.random.Generator, cells: int, size: int = TILE) -> np.ndarray:
    """Smooth value noise in [-1, 1] with ``cells`` features across the (periodic) tile."""
    g = rng.uniform(-1, 1, size=(cells, cells)).astype(np.float32)
    g = np.pad(g, 2, mode="wrap")
    big = cv2.resize(g, ((cells + 4) * size // cells,) * 2, interpolation=cv2.INTER_CUBIC)
    off = 2 * size // cells
    return big[off: off + size, off: off + size]


def _fractal(rng, octaves=(4, 8, 16, 32), gain=0.55) -> np.ndarray:
    out, amp = np.zeros((TILE, TILE), np.float32), 1.0
    for cells in octaves:
        out += amp * _noise(rng, cells)
        amp *= gain
    return out / np.abs(out).max()


def make_texture(name: str, seed: int) -> np.ndarray:
    """The RGB tile (256, 256, 3) float32 in [0, 1] of material ``name``."""
    m = MATERIALS[name]
    rng = np.random.default_rng([seed, sorted(MATERIALS).index(name)])
    base = np.array(m.colour, np.float32)
    y, x = np.mgrid[0:TILE, 0:TILE].astype(np.float32)
    if m.pattern == "paint":
        lum = 1 + 0.015 * _noise(rng, 4)
        img = base * lum[..., None]
    elif m.pattern == "tiles":
        n = 4
        cell = TILE // n
        ti, tj = (y // cell).astype(int), (x // cell).astype(int)
        shade = rng.uniform(0.85, 1.1, size=(n, n)).astype(np.float32)[ti, tj]
        grout = ((y % cell) < 4) | ((x % cell) < 4)
        lum = shade * (1 + 0.05 * _fractal(rng))
        img = base * lum[..., None]
        img[grout] = base * 0.45
    elif m.pattern == "wood":
        warp = 6 * _fractal(rng, (4, 8))
        grain = 0.5 + 0.5 * np.sin(2 * np.pi * (x / 18.0 + warp))
        lum = 0.75 + 0.35 * grain + 0.08 * _noise(rng, 64)
        img = base * lum[..., None]
    elif m.pattern == "cabinet":
        warp = 4 * _fractal(rng, (4,))
        grain = 0.5 + 0.5 * np.sin(2 * np.pi * (y / 25.0 + warp))
        img = base * (0.85 + 0.2 * grain)[..., None]
        frame = ((x % 128) < 10) | ((x % 128) > 118) | ((y % 256) < 10) | ((y % 256) > 246)
        img[frame] *= 0.65
        handle = ((x % 128) > 100) & ((x % 128) < 108) & ((y % 256) > 100) & ((y % 256) < 156)
        img[handle] = (0.15, 0.15, 0.15)
    elif m.pattern == "granite":
        speck = rng.uniform(size=(TILE, TILE)).astype(np.float32)
        lum = 0.8 + 0.25 * _fractal(rng, (8, 16, 32, 64)) + 0.6 * (speck > 0.93) - 0.3 * (speck < 0.05)
        img = base * lum[..., None]
    elif m.pattern == "metal":
        brushed = _noise(rng, 128)[:, :1] * np.ones((1, TILE), np.float32)
        lum = 0.9 + 0.1 * (y / TILE) + 0.03 * brushed
        img = base * lum[..., None]
    elif m.pattern == "burners":
        img = np.tile(base, (TILE, TILE, 1))
        for cy, cx, r in ((64, 64, 44), (64, 192, 34), (192, 64, 34), (192, 192, 44)):
            d = np.hypot(y - cy, x - cx)
            ring = (np.abs(d - r) < 4) | (np.abs(d - r * 0.55) < 3)
            img[ring] = (0.45, 0.45, 0.47)
    elif m.pattern == "labels":
        img = np.tile(base, (TILE, TILE, 1)) * (1 + 0.1 * _fractal(rng))[..., None]
        for _ in range(60):
            h, w = rng.integers(12, 60), rng.integers(10, 40)
            i, j = rng.integers(0, TILE - h), rng.integers(0, TILE - w)
            img[i: i + h, j: j + w] = rng.uniform(0.05, 0.95, size=3)
            for k in range(i + 3, i + h - 3, 6):  # "text" lines on the label
                img[k: k + 2, j + 2: j + w - rng.integers(2, max(3, w // 2))] *= 0.3
    elif m.pattern == "stripes":  # bottles, plates in a rack, a pot's rim: vertical bands
        widths = rng.integers(6, 28, size=40)
        edges = np.cumsum(widths) % TILE
        band = np.searchsorted(np.sort(edges), x.astype(int) % TILE) % len(edges)
        shade = rng.uniform(0.55, 1.25, size=len(edges)).astype(np.float32)[band]
        hue = rng.uniform(0.7, 1.3, size=(len(edges), 3)).astype(np.float32)[band]
        img = base * hue * (shade * (1 + 0.04 * _fractal(rng)))[..., None]
    elif m.pattern == "spots":  # fruit in a bowl, a poster: blobs of colour
        img = np.tile(base, (TILE, TILE, 1)) * (1 + 0.15 * _fractal(rng))[..., None]
        for _ in range(45):
            cy, cx, r = rng.uniform(0, TILE), rng.uniform(0, TILE), rng.uniform(8, 30)
            d = np.hypot((y - cy + TILE / 2) % TILE - TILE / 2, (x - cx + TILE / 2) % TILE - TILE / 2)
            img[d < r] = rng.uniform(0.1, 0.95, size=3) * (0.8 + 0.2 * (1 - d[d < r, None] / r))
    elif m.pattern == "print":  # newspaper, calendar, a note: columns of text lines
        img = np.tile(base, (TILE, TILE, 1))
        for col in range(0, TILE, 64):
            for k in range(4, TILE - 4, 7):
                end = col + 58 - int(rng.integers(0, 30))
                img[k: k + 3, col + 4: end] *= rng.uniform(0.15, 0.45)
        for _ in range(3):  # photographs
            h, w = rng.integers(30, 70), rng.integers(30, 60)
            i, j = rng.integers(0, TILE - h), rng.integers(0, TILE - w)
            img[i: i + h, j: j + w] = base * (0.6 + 0.4 * _fractal(rng)[i: i + h, j: j + w, None])
    else:  # pragma: no cover - MATERIALS is fixed
        raise ValueError(f"unknown pattern {m.pattern!r}")
    return np.clip(img, 0, 1).astype(np.float32)
