"""How the argparse commands (export, evaluate, sim2sim, play, plot_training) report a bad input.

As `mjx_morl.train` does: `FATAL: <message>` on stderr and exit status 1, not a traceback. Imports nothing beyond
the standard library, so the numpy-only deploy tools can use it.
"""
import argparse
import contextlib


@contextlib.contextmanager
def reporting_bad_input(parser: argparse.ArgumentParser, *errors: type):
  """Runs a command's body; ValueError, FileNotFoundError or one of `errors` exits with its message.

  These are what the project raises for a missing or broken file, a mismatched checkpoint or an out-of-range value,
  each with what to fix; any other exception is a bug and keeps its traceback.
  """
  try:
    yield
  except (ValueError, FileNotFoundError, *errors) as e:
    parser.exit(1, f"FATAL: {e}\n")
