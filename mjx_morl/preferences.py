"""Preference sampling w = (w_c, w_f, w_r), one per episode.

Modes:
  morl      w_c ~ U(0, 2), w_f = 2 - w_c, w_r ~ U(1, 2)   (the paper's training distribution)
  fixed     w = env.fixed_preference                       (evaluation; the paper uses w_r = 1)
  baseline  w = (2, 0, 1): tracking + regularization only; forces are disturbances (the paper's baseline)
  sorl      w = (1, 1, 1): one scalar reward for both objectives (the ablation)
"""
import jax
import jax.numpy as jnp

MODES = ("morl", "fixed", "baseline", "sorl")
BASELINE = (2.0, 0.0, 1.0)
SORL = (1.0, 1.0, 1.0)


def check_mode(mode: str, fixed_preference) -> None:
  if mode not in MODES:
    raise ValueError(f"Unknown env.mode {mode!r}; choose one of {MODES}")
  if len(fixed_preference) != 3 or min(fixed_preference) < 0:
    raise ValueError(f"env.fixed_preference must be 3 non-negative weights (w_c, w_f, w_r), got {fixed_preference}")


def constant(mode: str, fixed_preference) -> tuple | None:
  """The one preference a non-MORL mode trains with; None for `morl` (preference-conditioned)."""
  if mode == "morl":
    return None
  return tuple(float(w) for w in {"fixed": tuple(fixed_preference), "baseline": BASELINE, "sorl": SORL}[mode])


def sample(rng: jax.Array, mode: str, fixed_preference) -> jax.Array:
  """Draws one preference [3]; `mode` is static (chosen when the env is built)."""
  if mode == "morl":
    key_c, key_r = jax.random.split(rng)
    w_c = jax.random.uniform(key_c, (), minval=0.0, maxval=2.0)
    w_r = jax.random.uniform(key_r, (), minval=1.0, maxval=2.0)
    return jnp.stack([w_c, 2.0 - w_c, w_r])
  return jnp.asarray(constant(mode, fixed_preference), dtype=jnp.float32)
