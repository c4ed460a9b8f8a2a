"""Multi-objective metrics on a set of points, pure numpy. Every objective is **maximized**.

- `pareto_front(points)`: the non-dominated points (duplicates removed), sorted.
- `hypervolume(points, ref)`: the volume dominated by the points and bounded below by `ref`, a point worse
  than every point in each objective; points that do not strictly dominate `ref` add nothing. Exact in 2-D
  (a sweep) and 3-D (slices along the last objective).
- `expected_utility(points, weights)`: EUM (Zintgraf et al. 2015), the mean over weights of the best linear
  utility `max_p w . p`.
- `equally_spaced_weights(dim, n)`: weights on the simplex; an even grid (exactly `n` in 2-D).
- `cardinality(points)`: the number of non-dominated points.
"""
import itertools
import math

import numpy as np


def _as_points(points) -> np.ndarray:
  points = np.asarray(points, dtype=np.float64)
  if points.ndim != 2:
    raise ValueError(f"points must be [N, D], got shape {points.shape}")
  return points[np.all(np.isfinite(points), axis=1)]


def pareto_front(points) -> np.ndarray:
  """[M, D] the non-dominated rows of `points` [N, D] (non-finite rows dropped), unique, lexicographically sorted."""
  points = _as_points(points)
  if len(points) == 0:
    return points
  points = np.unique(points, axis=0)
  # q dominates p when q >= p everywhere and q > p somewhere (rows are unique, so q != p means somewhere).
  geq = np.all(points[:, None, :] >= points[None, :, :], axis=-1)  # [q, p]
  np.fill_diagonal(geq, False)
  return points[~np.any(geq, axis=0)]


def cardinality(points) -> int:
  return len(pareto_front(points))


def hypervolume(points, ref) -> float:
  """Exact hypervolume of `points` [N, D] (D = 2 or 3) above the reference point `ref` [D]."""
  ref = np.asarray(ref, dtype=np.float64)
  points = _as_points(points)
  if points.shape[1] != ref.shape[0]:
    raise ValueError(f"points have {points.shape[1]} objectives, ref has {ref.shape[0]}")
  points = pareto_front(points[np.all(points > ref, axis=1)])
  if len(points) == 0:
    return 0.0
  if ref.shape[0] == 2:
    return _hypervolume_2d(points, ref)
  if ref.shape[0] == 3:
    return _hypervolume_3d(points, ref)
  raise ValueError(f"hypervolume is implemented for 2 or 3 objectives, got {ref.shape[0]}")


def _hypervolume_2d(points, ref) -> float:
  """Sweep along x (descending): each point adds the strip between it and the best y seen so far."""
  order = np.argsort(-points[:, 0])
  volume, best_y = 0.0, ref[1]
  for x, y in points[order]:
    if y > best_y:
      volume += (x - ref[0]) * (y - best_y)
      best_y = y
  return float(volume)


def _hypervolume_3d(points, ref) -> float:
  """Slices between consecutive z levels: each slice is the 2-D volume of the points at or above it."""
  levels = np.sort(np.unique(points[:, 2]))[::-1]
  volume = 0.0
  for upper, lower in zip(levels, np.append(levels[1:], ref[2])):
    above = points[points[:, 2] >= upper]
    volume += _hypervolume_2d(pareto_front(above[:, :2]), ref[:2]) * (upper - lower)
  return float(volume)


def equally_spaced_weights(dim: int, n: int) -> np.ndarray:
  """[M, dim] non-negative weights summing to 1 on an even simplex grid.

  In 2-D exactly `n` weights (i / (n - 1), 1 - i / (n - 1)). In higher dimensions the grid of step 1 / H
  with the smallest H giving at least `n` points (all C(H + dim - 1, dim - 1) of them).
  """
  if dim < 1 or n < 1:
    raise ValueError(f"need dim >= 1 and n >= 1, got dim={dim}, n={n}")
  if dim == 1 or n == 1:
    return np.full((1, dim), 1.0 / dim)
  divisions = n - 1 if dim == 2 else next(h for h in itertools.count(1) if math.comb(h + dim - 1, dim - 1) >= n)
  grid = [c for c in itertools.product(range(divisions + 1), repeat=dim - 1) if sum(c) <= divisions]
  weights = np.array([list(c) + [divisions - sum(c)] for c in grid], dtype=np.float64) / divisions
  return weights[::-1] if dim == 2 else weights


def expected_utility(points, weights) -> float:
  """EUM: mean over `weights` [W, D] of max over `points` [N, D] of the linear utility w . p."""
  points = _as_points(points)
  if len(points) == 0:
    return float("nan")
  weights = np.asarray(weights, dtype=np.float64)
  return float(np.mean(np.max(weights @ points.T, axis=1)))
