"""Ablation curves from hand-written metrics.jsonl files."""
import json

import numpy as np
import pytest

from mjx_morl import plot_training


def _write_run(path, n=30, drop=()):
  path.mkdir(parents=True)
  keys = [k for k, _, _ in plot_training.PANELS] + ["loss/force_reconstruction"]
  with open(path / "metrics.jsonl", "w") as f:
    for i in range(n):
      f.write(json.dumps({"env_steps": 100 * i, **{k: float(i) for k in keys if k not in drop}}) + "\n")
    f.write("\n")  # a trailing blank line is tolerated


def test_ema():
  np.testing.assert_allclose(plot_training.ema(np.array([1.0, 3.0, 3.0]), 0.5), [1.0, 2.0, 2.5])
  np.testing.assert_allclose(plot_training.ema(np.array([np.nan, 2.0, np.nan, 4.0]), 0.5), [np.nan, 2.0, 2.0, 3.0])


def test_cli_draws_two_runs(tmp_path):
  _write_run(tmp_path / "MORL")
  _write_run(tmp_path / "SORL")
  out = tmp_path / "ablation.png"
  plot_training.main([str(tmp_path / "MORL"), str(tmp_path / "SORL"), f"--out={out}"])
  assert out.stat().st_size > 0
  fig = plot_training.plot({n: plot_training.load_metrics(tmp_path / n) for n in ("MORL", "SORL")})
  axes = fig.get_axes()
  assert [a.get_title() for a in axes] == [t for _, t, _ in plot_training.PANELS]
  assert [a.get_yscale() for a in axes] == [s for _, _, s in plot_training.PANELS]
  assert [t.get_text() for t in axes[0].get_legend().get_texts()] == ["MORL", "SORL"]
  assert len(axes[0].lines) == 4  # raw + smoothed per run


def test_missing_key_and_empty_file_are_clear_errors(tmp_path):
  _write_run(tmp_path / "a", drop=("loss/reconstruction",))
  with pytest.raises(ValueError, match="loss/reconstruction"):
    plot_training.plot({"a": plot_training.load_metrics(tmp_path / "a")})
  (tmp_path / "b").mkdir()
  (tmp_path / "b" / "metrics.jsonl").write_text("")
  with pytest.raises(ValueError, match="no metric lines"):
    plot_training.load_metrics(tmp_path / "b")
  with pytest.raises(FileNotFoundError, match="metrics.jsonl"):
    plot_training.load_metrics(tmp_path / "c")
