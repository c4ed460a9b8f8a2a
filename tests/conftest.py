"""Session-wide fixtures: one smoke config and one env, so compiled functions are shared across tests."""
import json
import os
import tempfile

import jax
import numpy as np
import pytest

from configs import smoke
from mjx_morl.envs.t1 import T1Env

# Identical computations compiled by different tests (and by pytest-xdist's workers and subprocesses, which
# inherit the variable) are compiled once: MJX compiles take 15-30 s on the CI's CPU.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
  os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="mjx_morl_jax_cache_")
CACHE = os.environ["JAX_COMPILATION_CACHE_DIR"]
jax.config.update("jax_compilation_cache_dir", CACHE)


@pytest.fixture(scope="module")
def fresh_jax_caches():
  """Empties JAX's in-process caches before a module lowers a program that another process compiled too.

  A program traced after other tests can lower to a different module than in a fresh process (jnp helpers such as
  `where` shared less), so it misses the persistent-cache entry that the bench's subprocess wrote: ~105 s for the
  smoke train call on the CI's CPU.
  """
  jax.clear_caches()


@pytest.fixture(scope="session")
def smoke_config():
  return smoke.get_config()


@pytest.fixture(scope="session")
def env(smoke_config):
  c = smoke_config
  return T1Env(c.env, c.reward, c.perturb)


@pytest.fixture(scope="session")
def eval_env(smoke_config):
  c = smoke_config
  return T1Env(c.env, c.reward, c.perturb, evaluation=True)


@pytest.fixture(scope="session")
def reset_fn(env):
  return jax.jit(jax.vmap(env.reset))


@pytest.fixture(scope="session")
def step_fn(env):
  return jax.jit(jax.vmap(env.step))


@pytest.fixture(scope="session")
def rewrite_export():
  """Writes a copy of an export to `out` without the `drop` entries, with the `replace` arrays ({key: array}) and
  with `metadata(meta)` as its metadata."""
  def rewrite(path, out, drop=(), metadata=None, replace=None):
    with np.load(path) as npz:
      arrays = {k: npz[k] for k in npz.files if k not in drop}
    arrays.update(replace or {})
    if metadata is not None:
      arrays["metadata"] = np.asarray(json.dumps(metadata(json.loads(str(arrays["metadata"])))))
    np.savez(out, **arrays)
    return out
  return rewrite
