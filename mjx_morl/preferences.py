"""Preference sampling w = (w_c, w_f, w_r), one per episode.

Modes:
  morl      w_c ~ U(0, 2), w_f = 2 - w_c, w_r ~ U(1, 2)   (the paper's training distribution); with
            env.preference_edge_probability p > 0, w_c is at an end (0 or 2) and w_r at 1, each with probability p
  fixed     w = env.fixed_preference                       (evaluation; the paper uses w_r = 1)
  baseline  w = (2, 0, 1): tracking + regularization only; forces are disturbances (the paper's baseline)
  sorl      w = (1, 1, 1): one scalar reward for both objectives (the ablation)
"""
import jax
import jax.numpy as jnp

MODES = ("morl", "fixed", "baseline", "sorl")
BASELINE = (2.0, 0.0, 1.0)
SORL = (1.0, 1.0, 1.0)


def check_mode(mode: str, fixed_preference, edge_probability: float = 0.0) -> None:
  if mode not in MODES:
    raise ValueError(f"Unknown env.mode {mode!r}; choose one of {MODES}")
  if len(fixed_preference) != 3 or min(fixed_preference) < 0:
    raise ValueError(f"env.fixed_preference must be 3 non-negative weights (w_c, w_f, w_r), got {fixed_preference}")
  if not 0 <= edge_probability <= 1:
    raise ValueError(f"env.preference_edge_probability must be in [0, 1] (0: the paper's distribution), "
                     f"got {edge_probability}")


def constant(mode: str, fixed_preference) -> tuple | None:
  """The one preference a non-MORL mode trains with; None for `morl` (preference-conditioned)."""
  if mode == "morl":
    return None
  return tuple(float(w) for w in {"fixed": tuple(fixed_preference), "baseline": BASELINE, "sorl": SORL}[mode])


def sample(rng: jax.Array, mode: str, fixed_preference, edge_probability: float = 0.0) -> jax.Array:
  """Draws one preference [3]; `mode` and `edge_probability` are static (chosen when the env is built).

  The evaluated settings (MORL-c, -m, -f at w_r = 1) lie on the edges of the paper's distribution, where it puts
  little mass; `edge_probability` puts that much there.
  """
  if mode == "morl":
    keys = jax.random.split(rng, 3 if edge_probability > 0 else 2)  # 2: the draws of runs made before the option
    w_c = jax.random.uniform(keys[0], (), minval=0.0, maxval=2.0)
    w_r = jax.random.uniform(keys[1], (), minval=1.0, maxval=2.0)
    if edge_probability > 0:
      at_end, at_one, upper = jax.random.uniform(keys[2], (3,)) < jnp.asarray([edge_probability] * 2 + [0.5])
      w_c = jnp.where(at_end, 2.0 * upper, w_c)
      w_r = jnp.where(at_one, 1.0, w_r)
    return jnp.stack([w_c, 2.0 - w_c, w_r])
  return jnp.asarray(constant(mode, fixed_preference), dtype=jnp.float32)
