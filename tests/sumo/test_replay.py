"""``rampctl replay``: sumo-gui reruns and FCD playback under Xvfb, the checks, the no-display error.

The pieces that need no SUMO (path comparison, the display check, the overlay on a fake
canvas) are tests/unit/test_gui_pieces.py.

Everything that starts sumo-gui runs in a subprocess under ``xvfb-run``, so a
crash or a hang of the GUI cannot take pytest with it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from controller.config import from_dict
from controller.gui.fcd_play import fcd_frame, load_fcd
from controller.gui.overlay import Style
from controller.sumo.road import road_for

CLI = [sys.executable, "-m", "controller.cli"]
XVFB_RUN = shutil.which("xvfb-run")
GUI_TIMEOUT_S = 60
SIZE = (1200, 400)
AV_RED, FV_YELLOW, RV_BLUE, CHOSEN_MAGENTA = (255, 0, 0), (255, 200, 0), (120, 120, 255), (220, 0, 200)


def gui_test(fn):
    """Marked ``gui``; skipped, with the reason, where Xvfb is missing."""
    skip = pytest.mark.skipif(XVFB_RUN is None, reason="xvfb-run not found: `make sysdeps` installs xvfb and xauth")
    return pytest.mark.gui(skip(fn))


def _gui_cli(args: list[str]) -> subprocess.CompletedProcess:
    """``rampctl ARGS`` under a fresh Xvfb, once: sumo-gui's occasional hang or crash at its
    shutdown is contained by rampctl itself (controller/sumo/process.py)."""
    cmd = [XVFB_RUN, "-a", "-s", "-screen 0 1600x900x24", *CLI, *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=GUI_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # xvfb-run, Xvfb and rampctl
        proc.communicate()
        pytest.fail(f"rampctl did not return within {GUI_TIMEOUT_S} s: {' '.join(args)}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def _cli(args: list[str], **env: str | None) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in {**os.environ, **env}.items() if v is not None}
    return subprocess.run([*CLI, *args], capture_output=True, text=True, env=environ, timeout=GUI_TIMEOUT_S)


def _digest(run_dir: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(run_dir.iterdir())}


@pytest.fixture(scope="module")
def recording(paper_toml, tmp_path_factory) -> Path:
    """A short proposed-method run that merges."""
    out = tmp_path_factory.mktemp("replay") / "rec"
    proc = _cli(
        ["run", str(paper_toml), "--distance", "0", "--seed", "3", "--set", "run.warmup_s=5", "--out", str(out)]
    )
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="module")
def at_s(recording) -> float:
    """Screenshot time: the middle of the lane change, when the plan is on screen."""
    steps = pd.read_parquet(recording / "steps.parquet")
    t = steps.loc[steps["phase"] == "lane_change", "t_rel_s"]
    assert len(t), "the recording has no lane change"
    return round(float(t.median()), 1)


# -- pictures ---------------------------------------------------------------------------
def _rgb(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _pixels(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 12) -> np.ndarray:
    return np.abs(img - np.array(rgb)).max(axis=-1) < tol


def _av_front_px(img: np.ndarray) -> int:
    """Rightmost image column of the AV: the widest run of columns with red in them (brake
    lights of other vehicles are red too, but a few pixels wide)."""
    cols = np.flatnonzero(_pixels(img, AV_RED, tol=40).sum(axis=0) >= 3)
    assert cols.size, "no AV (red) in the picture"
    runs = np.split(cols, np.flatnonzero(np.diff(cols) > 1) + 1)
    return int(max(runs, key=len).max())


def _ramp_end_px(img: np.ndarray, *, ramp_y_m: float, view_y_m: float, px_per_m: float) -> int:
    """Image column where the ramp lane (black) ends, on the row of its centre line."""
    row = round(img.shape[0] / 2 - (ramp_y_m - view_y_m) * px_per_m)
    return int(np.flatnonzero(img[row].mean(axis=-1) < 60).max())


def _check_picture(path: Path, run_dir: Path, at_s: float) -> np.ndarray:
    """Non-blank, full size, FV and RV in their colours, and showing the run at ``at_s``."""
    steps = pd.read_parquet(run_dir / "steps.parquet")
    sc = from_dict(json.loads((run_dir / "scenario.json").read_text()), base_dir=run_dir)
    img = _rgb(path)
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    assert img.std() > 20, "blank screenshot"
    # drawn over the whole canvas, not only into the corner of a smaller one
    dark = np.nonzero(img.mean(axis=-1) < 100)
    assert dark[1].max() > 0.9 * SIZE[0] and dark[0].min() < 0.6 * SIZE[1]
    for name, rgb in (("FV", FV_YELLOW), ("RV", RV_BLUE)):
        assert _pixels(img, rgb).sum() > 50, f"no {name} in its colour"
    # At --at: the view was centred at the step before (controller.gui.overlay), lead_fraction of
    # its width ahead of the AV, and shows the vehicles of --at. The fixed ramp end dates the
    # view, the AV's front the vehicles (one step is ~18 px here, the AV moves ~1.8 m).
    st = Style()
    px_per_m = SIZE[0] / st.view_width_m
    x_av = steps.set_index(steps["t_rel_s"].round(6))["av_x_m"]
    centre_m = x_av[round(at_s - 0.1, 6)] + st.lead_fraction * st.view_width_m
    road = road_for(sc)
    view_y_m = road.lane_line_y_m
    assert _ramp_end_px(img, ramp_y_m=road.ramp_lane_y_m, view_y_m=view_y_m, px_per_m=px_per_m) == pytest.approx(
        SIZE[0] / 2 + (road.ramp_length_m - centre_m) * px_per_m, abs=4
    )
    assert _av_front_px(img) == pytest.approx(SIZE[0] / 2 + (x_av[round(at_s, 6)] - centre_m) * px_per_m, abs=6)
    return img


def _screenshot_args(recording: Path, shot: Path, at_s: float, out: Path) -> list[str]:
    """`rampctl replay` arguments for a screenshot of the recording at `at_s`, the replay into `out`."""
    size = f"{SIZE[0]}x{SIZE[1]}"
    return ["replay", str(recording), "--screenshot", str(shot), "--at", str(at_s), "--size", size, "--out", str(out)]


# -- the command under Xvfb -------------------------------------------------------------------
def _replay_warnings(stderr: str) -> list[str]:
    """The replay's own warnings: without the note that sumo-gui crashed or hung at its shutdown
    after the last step (sumo-gui 1.28 under Xvfb now and then does: controller/sumo/process.py),
    which the run reports and survives; it is SUMO's, not the replay's."""
    lines = [line for line in stderr.splitlines() if line.startswith("rampctl: warning:")]
    return [
        line for line in lines if not (line.startswith("rampctl: warning: sumo-gui ") and "after the last step" in line)
    ]


@gui_test
def test_replay_screenshot_and_same_trajectory(recording, at_s, tmp_path):
    before = _digest(recording)
    shot, out = tmp_path / "shot.png", tmp_path / "replay"
    proc = _gui_cli(_screenshot_args(recording, shot, at_s, out))
    assert proc.returncode == 0, proc.stderr
    assert "replay matches the recording" in proc.stdout and not _replay_warnings(proc.stderr), proc.stderr
    recorded = pd.read_parquet(recording / "steps.parquet")
    replayed = pd.read_parquet(out / "steps.parquet")
    cols = ["t_rel_s", "av_x_m", "av_y_m", "av_heading_rad", "phase"]
    pd.testing.assert_frame_equal(replayed[cols], recorded[cols])
    img = _check_picture(shot, recording, at_s)
    assert _pixels(img, CHOSEN_MAGENTA).sum() > 200, "chosen trajectory not drawn"
    assert json.loads((out / "replay.json").read_text())["matches"] is True
    assert _digest(recording) == before, "the recording was modified"


@gui_test
def test_replay_with_traci_matches(recording):
    proc = _gui_cli(["replay", str(recording), "--backend", "traci"])
    assert proc.returncode == 0, proc.stderr
    assert "replay matches the recording" in proc.stdout


@gui_test
def test_mismatch_is_a_warning_with_the_largest_deviation(recording, tmp_path):
    tampered = tmp_path / "rec"
    shutil.copytree(recording, tampered)
    steps = pd.read_parquet(tampered / "steps.parquet")
    steps.loc[20, "av_y_m"] += 0.5  # as if another SUMO had moved the AV there
    steps.to_parquet(tampered / "steps.parquet", index=False)
    proc = _gui_cli(["replay", str(tampered)])
    assert proc.returncode == 0, proc.stderr
    warning = _replay_warnings(proc.stderr)
    t_rel = steps.loc[20, "t_rel_s"]
    assert len(warning) == 1 and f"largest deviation 0.500 m at t_rel_s={t_rel:g} " in warning[0], proc.stderr
    assert "replay matches" not in proc.stdout


@gui_test
def test_fcd_playback(recording, at_s, tmp_path):
    shot, out = tmp_path / "fcd.png", tmp_path / "played"
    proc = _gui_cli([*_screenshot_args(recording, shot, at_s, out), "--fcd"])
    assert proc.returncode == 0, proc.stderr
    assert "replay matches the recording" in proc.stdout
    # every vehicle of the playback where the recording has it
    rec, played = (fcd_frame(load_fcd(d / "fcd.xml"), 0.1) for d in (recording, out))
    key = ["step", "vid"]
    pd.testing.assert_frame_equal(
        played.sort_values(key).reset_index(drop=True), rec.sort_values(key).reset_index(drop=True)
    )
    _check_picture(shot, recording, at_s)


# -- errors (no GUI is started) -----------------------------------------------------------------
def _free_display() -> str:
    n = next(n for n in range(150, 400) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    return f":{n}"


@pytest.mark.parametrize("display", [None, "stale"])
def test_no_display_is_one_line_exit_2(recording, tmp_path, display):
    env_display = _free_display() if display == "stale" else None
    out = tmp_path / "replay"
    proc = _cli(["replay", str(recording), "--out", str(out)], DISPLAY=env_display)
    assert proc.returncode == 2  # a clean exit: the process was not killed by sumo-gui
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "xvfb-run -a rampctl replay" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()


def test_run_gui_without_display_leaves_nothing(paper_toml, tmp_path):
    out = tmp_path / "run"
    proc = _cli(["run", str(paper_toml), "--gui", "--out", str(out)], DISPLAY=None)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "xvfb-run -a" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--screenshot", "x.png"], "go together"),
        (["--screenshot", "x.png", "--at", "0.1"], "--at: must be between 0.2 and"),
        (["--screenshot", "x.png", "--at", "99"], "--at: must be between 0.2 and"),
        (["--screenshot", "x.png", "--at", "1", "--size", "big"], "--size"),
        (["--delay", "-1"], "--delay"),
    ],
)
def test_bad_options_exit_2(recording, extra, fragment):
    proc = _cli(["replay", str(recording), *extra], DISPLAY=None)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], proc.stderr


def test_out_may_not_touch_the_recording(recording, tmp_path):
    before = _digest(recording)
    for out in (recording, recording.parent, recording / "sub"):
        proc = _cli(["replay", str(recording), "--out", str(out)], DISPLAY=None)
        assert proc.returncode == 2 and "--out" in proc.stderr
    (tmp_path / "notes.txt").write_text("mine")
    proc = _cli(["replay", str(recording), "--out", str(tmp_path)], DISPLAY=None)
    assert proc.returncode == 2 and "not an earlier replay" in proc.stderr
    assert _digest(recording) == before


def test_not_a_run_directory(tmp_path):
    proc = _cli(["replay", str(tmp_path / "nope")], DISPLAY=None)
    assert proc.returncode == 2 and "no such run directory" in proc.stderr
    proc = _cli(["replay", str(tmp_path)], DISPLAY=None)
    assert proc.returncode == 2 and "scenario.json" in proc.stderr
