"""The paper's ablation figure (MORL vs SORL training curves) from the trainers' `metrics.jsonl`.

    python -m mjx_morl.plot_training DIR [DIR ...] [--out=FILE.png] [--alpha=0.05]

Five panels against `env_steps`: total reward, tracking reward, compliance reward, survival steps and
reconstruction loss, each EMA-smoothed (weight `alpha` of the newest value) over the raw values drawn faded.
The legend names each run by its directory.
"""
import argparse
import json
import pathlib

import numpy as np
from matplotlib.figure import Figure

from mjx_morl import cli

PANELS = (  # (metrics.jsonl key, panel title, y scale)
    ("reward/total", "total reward", "linear"),
    ("objective/command", "tracking reward", "linear"),
    ("objective/force", "compliance reward", "linear"),
    ("env/episode_length", "survival steps", "linear"),
    ("loss/reconstruction", "reconstruction loss", "log"),  # starts ~100x above where it settles
)
STEP_KEY = "env_steps"


def load_metrics(run_dir) -> dict:
  """{key: [N] array} over the lines of `run_dir/metrics.jsonl` holding `env_steps` (the x axis under STEP_KEY)."""
  path = pathlib.Path(run_dir) / "metrics.jsonl"
  if not path.is_file():
    raise FileNotFoundError(f"{path} not found: pass training workdirs holding metrics.jsonl")
  lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
  lines = [line for line in lines if STEP_KEY in line]
  if not lines:
    raise ValueError(f"{path} has no metric lines with {STEP_KEY!r}")
  keys = dict.fromkeys(k for line in lines for k in line)
  return {k: np.array([line.get(k, np.nan) for line in lines], np.float64) for k in keys}


def ema(values: np.ndarray, alpha: float) -> np.ndarray:
  """Exponential moving average s_t = alpha x_t + (1 - alpha) s_{t-1}, s_0 = x_0; NaNs are skipped (held)."""
  out = np.empty_like(values, dtype=np.float64)
  s = np.nan
  for i, x in enumerate(values):
    if np.isfinite(x):
      s = x if not np.isfinite(s) else alpha * x + (1.0 - alpha) * s
    out[i] = s
  return out


def plot(runs: dict, alpha: float = 0.05) -> Figure:
  """The five-panel figure of `runs` ({name: metrics from load_metrics}); every run needs every panel's key."""
  for name, metrics in runs.items():
    missing = [k for k, _, _ in PANELS if k not in metrics or not np.any(np.isfinite(metrics[k]))]
    if missing:
      raise ValueError(f"run {name!r} has no values for {missing} (keys present: {sorted(metrics)})")
  fig = Figure(figsize=(4 * len(PANELS), 3.6), layout="constrained")
  axes = fig.subplots(1, len(PANELS))
  for n, (name, metrics) in enumerate(runs.items()):
    color = f"C{n}"
    for ax, (key, title, scale) in zip(axes, PANELS):
      x, y = metrics[STEP_KEY], metrics[key]
      ax.plot(x, y, color=color, alpha=0.2, lw=0.8)
      ax.plot(x, ema(y, alpha), color=color, lw=1.6, label=name)
      ax.set(title=title, xlabel="env steps", yscale=scale)
      ax.grid(alpha=0.3)
  axes[0].legend()
  return fig


def main(argv=None) -> None:
  parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  parser.add_argument("dirs", nargs="+", help="training workdirs, each with a metrics.jsonl")
  parser.add_argument("--out", default="ablation.png", help="output image")
  parser.add_argument("--alpha", type=float, default=0.05,
                      help="EMA weight of the newest value (one point per train step: ~1,500 in a 300 M-step run)")
  args = parser.parse_args(argv)
  with cli.reporting_bad_input(parser):
    runs = {pathlib.Path(d).resolve().name: load_metrics(d) for d in args.dirs}
    if len(runs) != len(args.dirs):
      raise ValueError(f"run names (directory names) must be distinct: {args.dirs}")
    plot(runs, args.alpha).savefig(args.out, dpi=120, bbox_inches="tight")
  print(args.out)


if __name__ == "__main__":
  main()
