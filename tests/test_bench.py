"""The throughput benchmark runs at a tiny size and writes its JSON."""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_bench_writes_json(tmp_path):
  out = tmp_path / "bench.json"
  env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": ROOT}
  proc = subprocess.run([sys.executable, "-m", "mjx_morl.bench", "--config=configs/smoke.py", "--num_envs=4",
                         "--steps=2", f"--out={out}", "--config.seed=3"], cwd=ROOT, env=env, capture_output=True,
                        text=True, timeout=900)
  assert proc.returncode == 0, proc.stderr[-3000:]
  report = json.loads(out.read_text())
  assert report["jax_version"] and report["device"] and report["overrides"] == ["--config.seed=3"]
  (result,) = report["results"]
  assert result["num_envs"] == 4
  for part in ("physics", "env", "train"):
    assert result[part]["env_steps_per_s"] > 0 and result[part]["compile_s"] >= 0, part
  assert "env steps/s" in proc.stdout and "physics" in proc.stdout


def test_parts_select_what_is_measured(smoke_config):
  from mjx_morl import bench  # pylint: disable=import-outside-toplevel
  result = bench.bench(smoke_config, 4, 2, 1, parts=["physics"])
  assert set(result) == {"num_envs", "physics"} and result["physics"]["env_steps_per_s"] > 0
  with pytest.raises(ValueError, match="Unknown --parts"):
    bench.bench(smoke_config, 4, 2, 1, parts=["physics", "render"])
