"""Each argparse command reports a bad input as one `FATAL:` line and exit status 1, as `mjx_morl.train` does."""
import pytest

from mjx_morl import evaluate, export, play, plot_training, sim2sim


@pytest.mark.parametrize("main, argv, message", [
    (export.main, ["--workdir={tmp}/none", "--out={tmp}/x.npz"], "No checkpoint in {tmp}/none"),
    (evaluate.main, ["--policy={tmp}/none.npz", "--protocol=tradeoff"], "No exported policy at {tmp}/none.npz"),
    (evaluate.main, ["--workdir={tmp}/none", "--protocol=tradeoff"], "No checkpoint in {tmp}/none"),
    (sim2sim.main, ["--policy={tmp}/none.npz"], "No exported policy at {tmp}/none.npz"),
    (play.main, ["--policy={tmp}/none.npz"], "No exported policy at {tmp}/none.npz"),
    (plot_training.main, ["{tmp}/none", "--out={tmp}/x.png"], "{tmp}/none"),
])
def test_a_missing_file_is_one_fatal_line(main, argv, message, tmp_path, capsys):
  with pytest.raises(SystemExit) as exit_info:
    main([a.format(tmp=tmp_path) for a in argv])
  assert exit_info.value.code == 1
  err = capsys.readouterr().err
  assert err.startswith("FATAL: ") and message.format(tmp=tmp_path) in err and "Traceback" not in err
