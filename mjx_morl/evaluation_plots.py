"""The figures of the evaluation protocols (evaluate.py): trade-off curves, traces, Table II bars, sweeps.

Each function takes the rows a protocol wrote to its CSV tables and returns a matplotlib Figure.
"""
import numpy as np
from matplotlib.figure import Figure


def tradeoff(rows, setups) -> Figure:
  fig = Figure(figsize=(12, 8), layout="constrained")
  axes = fig.subplots(2, 2)
  groups = (("force", "v_x", axes[:, 0]), ("torque", "w_z", axes[:, 1]))
  for kind, comp, (ax_front, ax_v) in groups:
    for name in [s[0] for s in setups if s[0].startswith(kind)]:
      policy = [r for r in rows if r["policy"] == "policy" and r["condition"] == name]
      line, = ax_front.plot([r["mse_command"] for r in policy], [r["mse_force"] for r in policy], "o-", ms=3,
                            label=name)
      ax_v.plot([r["w_c"] for r in policy], [r[f"mean_{comp}"] for r in policy], "o-", ms=3, color=line.get_color(),
                label=name)
      for r in (r for r in rows if r["policy"] == "baseline" and r["condition"] == name):
        ax_front.plot(r["mse_command"], r["mse_force"], "x", ms=9, color=line.get_color())
        ax_v.plot(2.1, r[f"mean_{comp}"], "x", ms=9, color=line.get_color())
    unit = "m/s" if kind == "force" else "rad/s"
    ax_front.set(xlabel=f"MSE to the command [({unit})²]", ylabel=f"MSE to k·{kind} [({unit})²]",
                 title=f"trade-off, {kind} (x: baseline)")
    ax_v.set(xlabel="w_c (w_f = 2 - w_c); baseline at 2.1", ylabel=f"steady mean {comp} [{unit}]",
             title=f"velocity response, {kind}")
    for ax in (ax_front, ax_v):
      ax.grid(alpha=0.3)
      ax.legend(fontsize=8)
  return fig


def orthogonal(rows, traces) -> Figure:
  fig = Figure(figsize=(14, 4), layout="constrained")
  ax_front, ax_x, ax_y = fig.subplots(1, 3)
  policy = [r for r in rows if r["policy"] == "policy"]
  ax_front.plot([r["mse_command"] for r in policy], [r["mse_force"] for r in policy], "o-", ms=3, label="policy")
  for r in (r for r in rows if r["policy"] == "baseline"):
    ax_front.plot(r["mse_command"], r["mse_force"], "kx", ms=9, label="baseline")
  ax_front.set(xlabel="planar MSE to the command [(m/s)²]", ylabel="planar MSE to k·F [(m/s)²]", title="trade-off")
  ax_front.legend(fontsize=8)
  cmap = _colormap()
  for (role, w_c), pts in group_by(traces, ("policy", "w_c")).items():
    style = dict(color="k", ls="--", label="baseline") if role == "baseline" else dict(
        color=cmap(w_c / 2.0), label=f"w_c = {w_c:g}")
    for ax, comp in ((ax_x, "v_x"), (ax_y, "v_y")):
      ax.plot([p["t"] for p in pts], [p[comp] for p in pts], lw=1, **style)
  ax_x.set(xlabel="t [s]", ylabel="v_x [m/s]", title="forward velocity")
  ax_y.set(xlabel="t [s]", ylabel="v_y [m/s]", title="lateral velocity")
  ax_y.legend(fontsize=6, ncol=2)
  for ax in (ax_front, ax_x, ax_y):
    ax.grid(alpha=0.3)
  return fig


def switching(traces, tracked: dict) -> Figure:
  """`tracked`: condition name -> the velocity component ("v_x", "w_z") its panel shows."""
  fig = Figure(figsize=(12, 3 * ((len(tracked) + 1) // 2)), layout="constrained")
  axes = np.atleast_1d(fig.subplots((len(tracked) + 1) // 2, 2, squeeze=False)).ravel()
  groups = group_by(traces, ("condition", "policy", "pattern"))
  for ax, (name, comp) in zip(axes, tracked.items()):
    for (c, role, pattern), pts in groups.items():
      if c != name:
        continue
      style = dict(ls="--", color="k") if role == "baseline" else {}
      ax.plot([p["t"] for p in pts], [p[comp] for p in pts], lw=1, label=f"{role} w_c: {pattern}", **style)
    ax.set(xlabel="t [s]", ylabel=f"{comp} [{'rad/s' if comp == 'w_z' else 'm/s'}]", title=name)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
  return fig


def robustness(table, magnitudes) -> Figure:
  fig = Figure(figsize=(11, 4), layout="constrained")
  ax_s, ax_t = fig.subplots(1, 2)
  settings = list(dict.fromkeys(t["setting"] for t in table))
  width = 0.8 / len(settings)
  cell = {(t["setting"], t["force"]): t for t in table}
  for n, s in enumerate(settings):
    x = np.arange(len(magnitudes)) + n * width
    entries = [cell[(s, float(m))] for m in magnitudes]
    rate = np.array([e["success_rate"] for e in entries])
    interval = np.array([[e["success_low"], e["success_high"]] for e in entries]).T  # Wilson 95 %
    ax_s.bar(x, 100 * rate, width, yerr=100 * np.abs(interval - rate), label=s)
    ax_t.bar(x, [e["peak_torque"] for e in entries], width, yerr=[e["std"] for e in entries], label=s)
  for ax, label in ((ax_s, "success rate [%]"), (ax_t, "peak RMS joint torque [N m]")):
    ax.set_xticks(np.arange(len(magnitudes)) + 0.4 - width / 2, [f"{m:g} N" for m in magnitudes])
    ax.set(ylabel=label)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
  return fig


def compliance(rows, axes) -> Figure:
  fig = Figure(figsize=(13, 4), layout="constrained")
  for ax, (name, _, _, thr) in zip(fig.subplots(1, 3), axes):
    for role, style in (("policy", "o-"), ("baseline", "x--")):
      trials = [r for r in rows if r["policy"] == role and r["axis"] == name]
      if trials:
        ax.plot([t["magnitude"] for t in trials], [t["response"] for t in trials], style, ms=3, label=role)
    ax.axhline(thr, color="r", lw=0.8, label="threshold")
    unit = ("N m", "rad/s") if name == "yaw" else ("N", "m/s")
    ax.set(xlabel=f"{'torque' if name == 'yaw' else 'force'} [{unit[0]}]", ylabel=f"steady velocity [{unit[1]}]",
           title=f"compliance, {name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
  return fig


def release(traces, threshold, within_s) -> Figure:
  """Planar speed around the release (t = 0) of every trial, one panel per role."""
  roles = list(dict.fromkeys(t["policy"] for t in traces))
  fig = Figure(figsize=(6 * len(roles), 4), layout="constrained")
  cmap = _colormap()
  for ax, role in zip(np.atleast_1d(fig.subplots(1, len(roles))), roles):
    for (_, w_c), pts in group_by([t for t in traces if t["policy"] == role], ("condition", "w_c")).items():
      ax.plot([p["t"] for p in pts], [p["speed"] for p in pts], lw=0.8, color=cmap(w_c / 2.0))
    ax.axhline(threshold, color="r", lw=0.8, label=f"{threshold:g} m/s")
    ax.axvline(0.0, color="k", lw=0.8, label="release")
    ax.axvline(within_s, color="k", ls="--", lw=0.8, label=f"release + {within_s:g} s")
    ax.set(xlabel="t after release [s]", ylabel="planar speed [m/s]", title=f"release, {role} (colour: w_c)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
  return fig


def _colormap():
  from matplotlib import colormaps  # pylint: disable=import-outside-toplevel
  return colormaps["viridis"]


def group_by(rows, keys) -> dict:
  out = {}
  for r in rows:
    out.setdefault(tuple(r[k] for k in keys), []).append(r)
  return out
