"""Config loading, validation messages, derived sizes, JSON round trip and the resume compatibility check."""
import json
import os

import pytest

from mjx_morl import config as config_lib
from mjx_morl import export, warm_start
from mjx_morl.envs import t1

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMOKE = os.path.join(ROOT, "configs", "smoke.py")


def test_load_locks_the_config():
  cfg = config_lib.load(SMOKE)
  with pytest.raises(AttributeError):
    cfg.ppo.learning_rat = 1.0
  cfg.ppo.learning_rate = 3e-4  # existing keys stay writable


def test_unknown_override_key_names_the_valid_keys():
  cfg = config_lib.load(SMOKE)
  config_lib.check_override_keys(cfg, ["--config.ppo.learning_rate=1", "--workdir=x", "--config.num_envs=8"])
  with pytest.raises(ValueError, match="foo") as e:
    config_lib.check_override_keys(cfg, ["--config.ppo.foo=1"])
  assert "learning_rate" in str(e.value) and "num_minibatches" in str(e.value)
  assert "a config file can" in str(e.value)
  with pytest.raises(ValueError, match="num_envs"):
    config_lib.check_override_keys(cfg, ["--config.num_env=8"])


@pytest.mark.parametrize("changes, devices, expected", [
    (dict(num_envs=6), 4, "multiple of 4"),
    (dict(ppo=dict(num_minibatches=3)), 1, "num_minibatches"),
    (dict(num_envs=4, ppo=dict(unroll_length=2, num_minibatches=4)), 4, "split evenly over 4 devices"),
    (dict(ppo=dict(lr_schedule="cosine")), 1, "lr_schedule"),
    (dict(network=dict(vector_critic=True)), 1, "only_positive=False"),
    (dict(reward=dict(only_positive=False, signed_when_still=True)), 1, "signed_when_still"),
    (dict(run=dict(stop_at_env_steps=-1)), 1, "stop_at_env_steps must be >= 0"),
    (dict(ppo=dict(critic_warmup_steps=-1)), 1, "critic_warmup_steps must be >= 0"),
])
def test_sizes_that_do_not_divide_say_what_to_change(changes, devices, expected):
  cfg = config_lib.load(SMOKE)
  for k, v in changes.items():
    cfg[k].update(v) if isinstance(v, dict) else setattr(cfg, k, v)
  with pytest.raises(ValueError, match=expected):
    config_lib.derived_sizes(cfg, devices)


def test_derived_sizes_do_not_mutate_the_config():
  cfg = config_lib.load(SMOKE)
  cfg.num_timesteps = 100
  before = config_lib.to_json(cfg)
  sizes = config_lib.derived_sizes(cfg, 2)
  assert config_lib.to_json(cfg) == before
  assert sizes.env_steps_per_train_step == cfg.num_envs * cfg.ppo.unroll_length == 32
  assert sizes.num_train_steps == sizes.last_train_step == 4  # ceil(100 / 32)
  cfg.run.stop_at_env_steps = 33
  assert config_lib.derived_sizes(cfg, 2).last_train_step == 2  # the first train step reaching it
  cfg.run.stop_at_env_steps = 10_000
  assert config_lib.derived_sizes(cfg, 2).last_train_step == 4  # never past the schedule
  assert sizes.envs_per_device == cfg.num_envs // 2
  assert sizes.minibatch_size == 32 // cfg.ppo.num_minibatches


def test_json_round_trip():
  cfg = config_lib.load(SMOKE)
  back = config_lib.from_json(config_lib.to_json(cfg))
  assert config_lib.to_json(back) == config_lib.to_json(cfg)
  assert back.network.encoder_hidden == tuple(cfg.network.encoder_hidden)
  assert config_lib.incompatible_keys(cfg, back) == []


def test_before_field_names_fields_whose_default_changed():
  defaults = config_lib.load(SMOKE)
  for key, value in config_lib.BEFORE_FIELD.items():
    section, field = key.split(".")
    assert field in defaults[section], key
    assert defaults[section][field] != value, f"{key}: today's default already is {value}; drop it"


def test_stored_configs_from_before_a_field_get_its_default():
  stored = json.loads(config_lib.to_json(config_lib.load(SMOKE)))
  del stored["perturb"]["force_warmup"], stored["env"]["solver_iterations"], stored["env"]["stand_when_still"]
  del stored["env"]["still_probability"]
  del stored["reward"]["scales"]["feet_swing"]  # a term the run had no scale for: 0, not today's 3.0
  back = config_lib.from_json(json.dumps(stored))
  # Fields whose default changed take the value they had before they existed, the others today's default.
  assert back.perturb.force_warmup == 0.0 and back.env.solver_iterations == 3 and back.env.stand_when_still is True
  assert back.env.ls_iterations == config_lib.load(SMOKE).env.ls_iterations  # stored: kept
  assert back.env.still_probability == config_lib.load(SMOKE).env.still_probability
  assert back.reward.scales.feet_swing == 0.0
  assert back.num_envs == 4  # stored values stay


# Each shipped policy, the config file whose run it is, and the export that run was seeded with (None: from scratch).
TRAINED_BY = (("t1_morl_stage1", "t1.py", None), ("t1_morl_stage2", "t1_finetune.py", "t1_morl_stage1"),
              ("t1_morl", "t1_track.py", "t1_morl_stage2"), ("t1_morl_stand", "t1_stand.py", "t1_morl_stage2"),
              ("t1_morl_tracker", "t1_tracker.py", "t1_morl_stage2"),
              ("t1_morl_no_warmup", "t1_track_no_warmup.py", "t1_morl_stage2"),
              ("t1_baseline_stage1", "t1_baseline.py", None),
              ("t1_baseline", "t1_baseline_track.py", "t1_baseline_stage1"),
              ("t1_baseline_tracker", "t1_baseline_tracker.py", "t1_baseline_stage1"), ("t1_sorl", "t1_sorl.py", None))


def test_shipped_policies_load_and_build_their_env():
  assert sorted(f"{name}.npz" for name, _, _ in TRAINED_BY) == sorted(os.listdir(os.path.join(ROOT, "policies")))
  for name, _, _ in TRAINED_BY:
    cfg, _ = export.load_params(os.path.join(ROOT, "policies", f"{name}.npz"))
    env = t1.T1Env(cfg.env, cfg.reward, cfg.perturb, evaluation=True)
    assert env.action_size == 12


def test_shipped_policies_were_trained_by_their_config_files():
  for name, config_file, seed in TRAINED_BY:
    trained, _ = export.load_params(os.path.join(ROOT, "policies", f"{name}.npz"))
    cfg = config_lib.load(os.path.join(ROOT, "configs", config_file))
    assert config_lib.incompatible_keys(trained, cfg) == [], name
    assert cfg.run.init_policy == ("" if seed is None else f"policies/{seed}.npz")  # relative to the root
    if seed is not None:
      cfg.run.init_policy = os.path.join(ROOT, cfg.run.init_policy)
      init = warm_start.load(cfg)  # raises if the export does not fit the config's networks
      assert {"actor/hidden_0/kernel", "normalizer/actor/mean"} <= set(init.arrays)


def test_resume_compatibility():
  saved, now = config_lib.load(SMOKE), config_lib.load(SMOKE)
  now.num_timesteps *= 10
  now.run.checkpoint_every = 7
  config_lib.check_resumable(saved, now)  # length and host-loop settings may change
  now.ppo.learning_rate = 1.0
  now.env.history_length = 5
  assert config_lib.incompatible_keys(saved, now) == ["env.history_length", "ppo.learning_rate"]
  with pytest.raises(ValueError, match="env.history_length.*ppo.learning_rate"):
    config_lib.check_resumable(saved, now)
