"""The stage pipeline: stages in order, each seeded by the export before, compiled ahead, resumed, refused."""
import json
import os
import re
import shutil
import subprocess
import sys
from typing import NamedTuple

import jax
import numpy as np
import pytest

from mjx_morl import config as config_lib
from mjx_morl import inference, pipeline
from configs import smoke
from xla_compiles import xla_compiles

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMOKE = os.path.join(ROOT, "configs", "smoke.py")


def _meta(path):
  return inference.load_arrays(path)[1]


@pytest.fixture(scope="module")
def sharper(tmp_path_factory):
  """A second stage as configs/t1_finetune.py is to configs/t1.py: another tracking kernel."""
  path = tmp_path_factory.mktemp("configs") / "sharper.py"
  path.write_text("from configs import smoke\n\n\ndef get_config():\n  c = smoke.get_config()\n"
                  "  c.reward.tracking_sigma = 0.15\n  return c\n")
  return str(path)


class Trained(NamedTuple):
  workdir: str
  policy: str
  messages: list  # what the pipeline logged
  compiled_on_main: list  # the names of the functions XLA compiled on the main thread
  timeline: list  # ("log", message) and ("compile_ahead", before_training), in order


@pytest.fixture(scope="module")
def two_stages(sharper, tmp_path_factory):
  workdir = str(tmp_path_factory.mktemp("pipeline"))
  messages, timeline = [], []

  def log(message):
    messages.append(message)
    timeline.append(("log", message))
  compile_ahead = pipeline.train.compile_ahead

  def recorded(built, **kwargs):
    timeline.append(("compile_ahead", kwargs.get("before_training", False)))
    return compile_ahead(built, **kwargs)
  with xla_compiles(main_thread_only=True) as on_main, pytest.MonkeyPatch.context() as patch:
    patch.setattr(pipeline.train, "compile_ahead", recorded)
    policy = pipeline.run([SMOKE, sharper], ["--config.seed=3"], workdir, log=log)
  return Trained(workdir, policy, messages, on_main, timeline)


def test_stages_train_in_order_each_seeded_by_the_export_before(two_stages, sharper):
  workdir, policy, messages = two_stages.workdir, two_stages.policy, two_stages.messages
  first, second = os.path.join(workdir, "1_smoke.npz"), os.path.join(workdir, "2_sharper.npz")
  assert policy == second
  a, b = _meta(first)["config"], _meta(second)["config"]
  assert a["seed"] == b["seed"] == 3  # the override reaches every stage
  assert (a["reward"]["tracking_sigma"], b["reward"]["tracking_sigma"]) == (0.25, 0.15)
  assert a["run"]["init_policy"] == "" and b["run"]["init_policy"] == first
  assert any(m.startswith("seeded the encoder") and m.endswith(f"from {first}") for m in messages)
  sizes = config_lib.derived_sizes(smoke.get_config(), jax.device_count())
  for name in ("1_smoke", "2_sharper"):
    with open(os.path.join(workdir, name, "metrics.jsonl")) as f:
      assert len(f.readlines()) == sizes.num_train_steps
  # The second stage trained on from the first: its actor moved off the seed's.
  seed_actor, trained_actor = inference.load_arrays(first)[0], inference.load_arrays(second)[0]
  assert np.max(np.abs(seed_actor["actor/hidden_0/kernel"] - trained_actor["actor/hidden_0/kernel"])) > 0
  with open(os.path.join(workdir, pipeline.TIMING)) as f:
    timing = json.load(f)
  stages = timing["stages"]
  assert [stages[n]["done"] for n in ("1_smoke", "2_sharper")] == [True, True]
  assert all(s["seconds"] > 0 and s["env_steps"] == sizes.num_train_steps * sizes.env_steps_per_train_step
             for s in stages.values())
  assert timing["time_to_policy_s"] == pytest.approx(sum(s["seconds"] for s in stages.values()), abs=0.11)
  assert timing["invocations"][0]["seconds"] == pytest.approx(timing["time_to_policy_s"], abs=0.11)


def test_the_later_stage_compiled_ahead_on_a_thread(two_stages):
  on_main = two_stages.compiled_on_main
  # Only the first stage's init compiles on the main thread: every train call and the warm start's rollout were
  # compiled on threads, the second stage's while the first trained.
  assert "jit(many)" not in on_main and "jit(rollout)" not in on_main, on_main
  assert on_main.count("jit(init)") <= 1, on_main


def test_the_later_stage_compiles_only_once_the_first_trains(two_stages):
  timeline = two_stages.timeline
  started = next(i for i, (kind, what) in enumerate(timeline)
                 if kind == "log" and what.startswith("first train step done"))
  # The first stage's run compiles its own train call; the second stage's compile waits for the first train call, so
  # as not to slow the first stage's compile (docs/RESULTS.md, eighty-second session).
  assert timeline[:started].count(("compile_ahead", False)) == 1, timeline
  assert ("compile_ahead", True) not in timeline[:started], timeline
  assert timeline[started:].count(("compile_ahead", True)) == 1, timeline


def _startup(message: str) -> tuple[float, dict]:
  """(total, {phase: seconds}) of train.run's `first train step done ...` line."""
  total, phases = re.fullmatch(r"first train step done ([\d.]+) s after the start \((.*); seconds\)", message).groups()
  return float(total), {p.rsplit(" ", 1)[0]: float(p.rsplit(" ", 1)[1]) for p in phases.split(", ")}


def test_each_stage_logs_where_its_startup_went(two_stages):
  messages = two_stages.messages
  lines = [_startup(m) for m in messages if m.startswith("first train step done")]
  assert len(lines) == 2
  (total_1, first), (total_2, second) = lines
  assert list(first) == ["setup", "state init", "waiting for the compile", "first train call"]
  assert list(second) == ["setup", "state init", "warm-start rollout", "waiting for the compile", "first train call"]
  for total, phases in lines:
    assert all(s >= 0 for s in phases.values())
    assert total == pytest.approx(sum(phases.values()), abs=0.05 * (len(phases) + 1))  # each rounded to 0.1 s
  # Stage 1 waits for its own compile; stage 2's was done before its run began.
  assert first["waiting for the compile"] > 10 * second["waiting for the compile"]
  assert any(m.startswith("stage 2/2: compiled ahead;") for m in messages)


def test_a_rerun_skips_trained_stages_and_other_settings_are_refused(two_stages, sharper):
  workdir, policy = two_stages.workdir, two_stages.policy
  mtime = os.path.getmtime(policy)
  messages = []
  assert pipeline.run([SMOKE, sharper], ["--config.seed=3"], workdir, log=messages.append) == policy
  assert sum("trained" in m for m in messages) == 2 and not any("training in" in m for m in messages)
  with open(os.path.join(workdir, pipeline.TIMING)) as f:
    timing = json.load(f)
  assert len(timing["invocations"]) == 2 and timing["invocations"][1]["seconds"] == 0.0
  with pytest.raises(ValueError, match=r"1_smoke.npz was trained with other settings.*differing keys: seed"):
    pipeline.run([SMOKE, sharper], ["--config.seed=4"], workdir, log=messages.append)
  assert os.path.getmtime(policy) == mtime


def test_an_interrupted_stage_keeps_its_time_and_writes_no_export(two_stages, sharper, tmp_path, monkeypatch):
  shutil.copy(os.path.join(two_stages.workdir, "1_smoke.npz"), tmp_path / "1_smoke.npz")  # stage 1 trained elsewhere

  def interrupted(*args, **kwargs):
    raise KeyboardInterrupt
  monkeypatch.setattr(pipeline.train, "run", interrupted)
  with pytest.raises(KeyboardInterrupt):
    pipeline.run([SMOKE, sharper], ["--config.seed=3"], str(tmp_path), log=lambda _: None)
  with open(tmp_path / pipeline.TIMING) as f:
    stages = json.load(f)["stages"]
  assert list(stages) == ["2_sharper"] and stages["2_sharper"]["done"] is False
  assert stages["2_sharper"]["env_steps"] == 0 and stages["2_sharper"]["seconds"] > 0
  assert not os.path.exists(tmp_path / "2_sharper.npz")


@pytest.mark.parametrize("overrides, error", [
    (["--config.ppo.nope=1"], r"Unknown config key 'ppo.nope'.*Valid keys of ppo: clipping_epsilon"),
    (["--config.num_envs=many"], r"--config.num_envs=many: .*type"),
    (["--config.num_envs"], r"'--config.num_envs' is not a config override"),
    (["--seed=1"], r"'--seed=1' is not a config override"),
    (["--config.ppo.num_minibatches=5"], r"must be divisible by ppo.num_minibatches \(5\)"),
])
def test_bad_overrides_are_refused_before_anything_runs(overrides, error, tmp_path):
  with pytest.raises(ValueError, match=error):
    pipeline.run([SMOKE], overrides, str(tmp_path / "w"))
  assert not os.path.exists(tmp_path / "w")


def test_cli_reports_a_bad_stage_list(tmp_path, capsys):
  with pytest.raises(SystemExit) as exited:
    pipeline.main([f"--workdir={tmp_path}", "--stages=missing.py", "--compilation_cache="])
  assert exited.value.code == 1
  assert "FATAL: No config file at 'missing.py'" in capsys.readouterr().err


# `run` replaced by one that leaves a thread compiling forever, as the later stages' compiles still ran when a Ctrl-C
# came on the GPU, and then raises. Python's own exit would join that thread: the command would never end.
_EXIT_WHILE_COMPILING = """
import sys, threading
from concurrent import futures
from absl import flags
from mjx_morl import pipeline, train

def run(*args, **kwargs):
  pool = futures.ThreadPoolExecutor(max_workers=1)
  pool.submit(threading.Event().wait)
  pool.shutdown(wait=False)
  raise {error}

pipeline.run = train.run = run
if "{command}" == "pipeline":
  pipeline.main(["--workdir={workdir}", "--compilation_cache="])
else:
  train._define_flags()
  flags.FLAGS(["train", "--config=configs/smoke.py", "--workdir={workdir}", "--compilation_cache="])
  train.main([])
"""


@pytest.mark.parametrize("command, error, code, message", [
    ("pipeline", "KeyboardInterrupt", 130, "interrupted: rerun the same command to resume"),
    ("train", "ValueError('bad input')", 1, "FATAL: bad input"),
    ("train", "train.Interrupted()", 130, ""),  # its loop has logged the checkpoint: nothing more to say
    ("train", "KeyboardInterrupt", 130, "interrupted before the first train step: nothing new was saved"),
])
def test_an_exit_does_not_wait_for_a_compile_in_flight(command, error, code, message, tmp_path):
  script = _EXIT_WHILE_COMPILING.format(error=error, command=command, workdir=tmp_path / "w")
  proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env={**os.environ, "JAX_PLATFORMS": "cpu"},
                        capture_output=True, text=True, timeout=120)
  assert proc.returncode == code, proc.stderr
  if message:
    assert message in proc.stderr
  else:  # train's loop logs where its checkpoint is; the CLI adds no second line
    assert "interrupted" not in proc.stderr, proc.stderr
