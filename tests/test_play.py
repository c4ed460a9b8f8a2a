"""play.py in a real viewer window: a virtual X screen (Xvfb), key presses and a mouse pull sent with xdotool."""
import os
import pathlib
import shutil
import subprocess
import sys
import time

import pytest

from mjx_morl import play

ROOT = pathlib.Path(__file__).resolve().parents[1]
POLICY = ROOT / "policies" / "t1_morl.npz"


def test_no_display_says_what_to_do_instead():
  with pytest.raises(SystemExit, match="DISPLAY is not set.*sim2sim"):
    play.check_display(environ={}, platform="linux")
  play.check_display(environ={"DISPLAY": ":0"}, platform="linux")
  play.check_display(environ={}, platform="darwin")  # macOS needs no DISPLAY


def _poll(predicate, timeout_s: float):
  """predicate()'s first truthy value within timeout_s, else None."""
  deadline = time.monotonic() + timeout_s
  while time.monotonic() < deadline:
    value = predicate()
    if value:
      return value
    time.sleep(0.25)
  return None


def _wait_for(predicate, timeout_s: float, what: str):
  value = _poll(predicate, timeout_s)
  if not value:
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
  return value


@pytest.fixture
def screen():
  """DISPLAY of a fresh Xvfb screen."""
  if not (shutil.which("Xvfb") and shutil.which("xdotool")):
    pytest.skip("needs Xvfb and xdotool to open the viewer on a virtual screen (apt install xvfb xdotool)")
  read, write = os.pipe()
  server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x800x24"], pass_fds=(write,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
  os.close(write)
  with os.fdopen(read) as f:
    display = ":" + f.readline().strip()
  yield display
  server.terminate()
  server.wait(timeout=10)


def test_play_window_takes_keys_and_mouse_pulls(screen, tmp_path):
  env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"} | {"DISPLAY": screen, "PYTHONUNBUFFERED": "1"}
  xdo = lambda *args: subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True, check=False).stdout
  log = tmp_path / "play.log"
  with open(log, "w") as out:
    viewer = subprocess.Popen([sys.executable, "-m", "mjx_morl.play", f"--policy={POLICY}"], env=env, cwd=ROOT,
                              stdout=out, stderr=subprocess.STDOUT)
  try:
    window = _wait_for(lambda: xdo("search", "--name", "MuJoCo").split(), 120, "the viewer window")[0]
    _wait_for(lambda: "preference (w_c" in log.read_text(), 30, "the first status line")
    xdo("key", "--window", window, "Up", "Up", "equal")
    _wait_for(lambda: "command (v_x +0.20" in log.read_text() and "w_c 1.25" in log.read_text(), 20,
              "the key presses to change command and preference")
    # The camera tracks the trunk, which sits in the middle of the 3-D view, a little above its centre.
    geometry = dict(line.split("=") for line in xdo("getwindowgeometry", "--shell", window).split())
    x, y = int(geometry["WIDTH"]) // 2, int(geometry["HEIGHT"]) * 42 // 100
    for _ in range(3):  # a busy machine renders slowly: a click can land before the view has settled
      xdo("mousemove", "--window", window, str(x), str(y), "click", "--repeat", "2", "--delay", "80", "1")
      time.sleep(0.5)
      xdo("keydown", "ctrl", "mousedown", "3")
      for dx in range(0, 120, 10):
        xdo("mousemove", "--window", window, str(x + dx), str(y))
        time.sleep(0.05)
      pulled = _poll(lambda: "pull (F_x" in log.read_text(), 15)
      xdo("mouseup", "3", "keyup", "ctrl")
      if pulled:
        break
    assert pulled, "the mouse pull never reached the trunk:\n" + log.read_text()
    assert viewer.poll() is None, log.read_text()
  finally:
    viewer.terminate()
    viewer.wait(timeout=20)
