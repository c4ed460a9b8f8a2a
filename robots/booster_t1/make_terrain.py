"""Writes assets/rough_terrain.png, the heightfield of scene_rough.xml (run once; the PNG is committed).

Smooth random bumps: white noise blurred at two scales (0.3 m and 1 m), so the feet meet slopes and
steps of a few centimetres, like Booster Gym's random-uniform terrain. Seeded, so the file is reproducible.
"""
import pathlib

import imageio.v3 as iio
import numpy as np

SIZE = 200  # cells per side; with the 10 m half-width in scene_rough.xml that is 0.1 m per cell


def _blur(x: np.ndarray, sigma_cells: float) -> np.ndarray:
  k = np.exp(-0.5 * (np.arange(-3 * sigma_cells, 3 * sigma_cells + 1) / sigma_cells) ** 2)
  k /= k.sum()
  x = np.apply_along_axis(lambda r: np.convolve(r, k, mode="same"), 0, x)
  return np.apply_along_axis(lambda r: np.convolve(r, k, mode="same"), 1, x)


def main() -> None:
  rng = np.random.default_rng(0)
  height = _blur(rng.standard_normal((SIZE, SIZE)), 3) + 0.5 * _blur(rng.standard_normal((SIZE, SIZE)), 10)
  height = (height - height.min()) / (height.max() - height.min())
  centre = slice(SIZE // 2 - 5, SIZE // 2 + 5)
  height[centre, centre] = height[centre, centre].mean()  # a flat pad where episodes start
  out = pathlib.Path(__file__).parent / "assets" / "rough_terrain.png"
  iio.imwrite(out, (height * 255).astype(np.uint8))


if __name__ == "__main__":
  main()
