"""A context manager that records which functions XLA compiles, for tests of what compiles where."""
import contextlib
import threading

import jax


@contextlib.contextmanager
def xla_compiles(main_thread_only=False):
  """Yields a list that collects the names of the functions XLA compiles inside the block (with main_thread_only,
  only those compiled on the main thread)."""
  names = []

  def listener(event, duration, fun_name=None, **_):
    if "backend_compile" in event and (not main_thread_only or threading.current_thread() is threading.main_thread()):
      names.append(fun_name)
  jax.monitoring.register_event_duration_secs_listener(listener)
  try:
    yield names
  finally:
    jax.monitoring.unregister_event_duration_listener(listener)
