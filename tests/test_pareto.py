"""Pareto metrics on hand-made fronts (all objectives maximized)."""
import numpy as np
import pytest

from mjx_morl import pareto


def test_pareto_front_drops_dominated_duplicates_and_nonfinite():
  points = [[1.0, 2.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.5, 0.5], [np.nan, 9.0], [2.0, 0.5]]
  np.testing.assert_array_equal(pareto.pareto_front(points), [[1.0, 2.0], [2.0, 1.0]])
  assert pareto.cardinality(points) == 2
  assert pareto.cardinality(np.zeros((0, 2))) == 0


def test_weakly_dominated_point_is_dropped():
  # (1, 2) is dominated by (2, 2) although equal in the second objective.
  np.testing.assert_array_equal(pareto.pareto_front([[1.0, 2.0], [2.0, 2.0]]), [[2.0, 2.0]])


def test_hypervolume_2d_rectangles():
  assert pareto.hypervolume([[3.0, 2.0]], [0.0, 0.0]) == pytest.approx(6.0)
  # Two overlapping rectangles 2x1 and 1x2 from the origin: 2 + 2 - 1.
  assert pareto.hypervolume([[2.0, 1.0], [1.0, 2.0]], [0.0, 0.0]) == pytest.approx(3.0)
  # A shifted reference, a dominated point and a point not dominating the reference add nothing.
  assert pareto.hypervolume([[-1.0, -2.0], [-2.0, -1.0], [-2.0, -2.0], [-6.0, 0.0]], [-3.0, -3.0]) == pytest.approx(3.0)
  assert pareto.hypervolume([[-4.0, -4.0]], [-3.0, -3.0]) == 0.0


def test_hypervolume_staircase_against_grid_count():
  rng = np.random.default_rng(0)
  points = rng.uniform(0.0, 1.0, (12, 2))
  grid = (np.arange(400) + 0.5) / 400
  gx, gy = np.meshgrid(grid, grid, indexing="ij")
  covered = np.any((gx[..., None] <= points[:, 0]) & (gy[..., None] <= points[:, 1]), axis=-1)
  assert pareto.hypervolume(points, [0.0, 0.0]) == pytest.approx(covered.mean(), abs=5e-3)


def test_hypervolume_3d():
  assert pareto.hypervolume([[1.0, 2.0, 3.0]], [0.0, 0.0, 0.0]) == pytest.approx(6.0)
  # Three 2x1x1 boxes along each axis share the unit cube: 3 * 2 - 3 + 1.
  boxes = [[2.0, 1.0, 1.0], [1.0, 2.0, 1.0], [1.0, 1.0, 2.0]]
  assert pareto.hypervolume(boxes, [0.0, 0.0, 0.0]) == pytest.approx(4.0)
  with pytest.raises(ValueError):
    pareto.hypervolume([[1.0, 1.0]], [0.0, 0.0, 0.0])


def test_equally_spaced_weights():
  np.testing.assert_allclose(pareto.equally_spaced_weights(2, 3), [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
  w = pareto.equally_spaced_weights(3, 10)
  assert w.shape == (10, 3)  # H = 3 divisions give C(5, 2) = 10
  np.testing.assert_allclose(w.sum(axis=1), 1.0)
  assert np.all(w >= 0)
  assert len(np.unique(w, axis=0)) == len(w)


def test_expected_utility_of_a_known_set():
  points = [[1.0, 0.0], [0.0, 1.0], [0.6, 0.6]]
  weights = pareto.equally_spaced_weights(2, 3)  # (1, 0), (.5, .5), (0, 1): best utilities 1, .6, 1
  assert pareto.expected_utility(points, weights) == pytest.approx((1.0 + 0.6 + 1.0) / 3)
  assert np.isnan(pareto.expected_utility(np.zeros((0, 2)), weights))
