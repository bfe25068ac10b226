"""Regenerate the shipped heightmaps (run from the repository root: python assets/seabed/make_terrains.py).

slope_ridges.npy: depths in metres, rows along y from y = 0; a bottom that deepens across the region
with ridges and a few mounds, like the paper's Fig. 4. canyon.png: a 16-bit greyscale image
(bright = shallow, top row = north) of a plateau cut by a winding channel. seamount.npy: a flat-topped
cone with steep flanks whose far sides a passing sonar cannot see; trench.npy: a plateau split by a
narrow, steep-walled trench. All are 101 x 101 points over the 25 m x 25 m region, so every cell
centre lies on a grid point (a scenario stretches them over its own region).
"""
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
N = 101
SIZE = 25.0


def slope_ridges() -> np.ndarray:
    x, y = np.meshgrid(np.linspace(0, SIZE, N), np.linspace(0, SIZE, N))
    slope = (0.7 * x + 0.3 * y) / SIZE  # deeper towards +x
    ridges = 0.12 * np.sin(2 * np.pi * (x + 0.5 * y) / 7.0) + 0.06 * np.sin(2 * np.pi * (y - 0.3 * x) / 4.5)
    mounds = -0.18 * np.exp(-((x - 17) ** 2 + (y - 8) ** 2) / 6.0) - 0.12 * np.exp(-((x - 7) ** 2 + (y - 19) ** 2) / 4.0)
    shape = slope + ridges + mounds
    shape = (shape - shape.min()) / (shape.max() - shape.min())
    return 5.0 + 10.0 * shape


def canyon() -> np.ndarray:
    """Elevation in [0, 1] (1 = shallow), rows along y from y = 0."""
    x, y = np.meshgrid(np.linspace(0, SIZE, N), np.linspace(0, SIZE, N))
    centre = 12.5 + 4.0 * np.sin(2 * np.pi * y / 20.0)
    channel = np.exp(-((x - centre) ** 2) / (2 * 2.2**2))
    terraces = 0.08 * np.round(3 * np.sin(2 * np.pi * x / 12.0) * np.cos(2 * np.pi * y / 15.0)) / 3
    elevation = 1.0 - 0.85 * channel + terraces
    return (elevation - elevation.min()) / (elevation.max() - elevation.min())


def seamount() -> np.ndarray:
    """Depths: 15 m around a flat top 5 m deep, its flanks falling 10 m in about 2 m."""
    x, y = np.meshgrid(np.linspace(0, SIZE, N), np.linspace(0, SIZE, N))
    r = np.hypot(x - 13.0, y - 12.0)
    return 15.0 - 10.0 * np.exp(-((r / 5.0) ** 6))


def trench() -> np.ndarray:
    """Depths: a 6 m plateau split by a 15 m trench 4 m wide with near-vertical walls, bending once."""
    x, y = np.meshgrid(np.linspace(0, SIZE, N), np.linspace(0, SIZE, N))
    axis = 11.0 + 3.0 * np.tanh((y - 12.5) / 3.0)
    return 6.0 + 9.0 / (1.0 + np.exp((np.abs(x - axis) - 2.0) / 0.25))


if __name__ == "__main__":
    np.save(HERE / "seamount.npy", seamount())
    np.save(HERE / "trench.npy", trench())
    np.save(HERE / "slope_ridges.npy", slope_ridges())
    image = (canyon()[::-1] * 65535).round().astype(np.uint16)  # image rows run north to south
    Image.fromarray(image).save(HERE / "canyon.png")
    print("wrote", *(HERE / name for name in ("slope_ridges.npy", "canyon.png", "seamount.npy", "trench.npy")))
