"""``acn beacon …`` and ``acn sync beacon-decode`` as a user runs them: real files; a few calls of
each command start the real process (exit codes, messages), the rest run the same command in
process (``acn_in_process``)."""

import json
import subprocess
import sys

from acn_mw.layer3_coordination.acfsync.beacon.code import channel_bits
from tests.in_process import acn_in_process


def acn(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "acn_mw", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=180)


def test_bits():
    result = acn("beacon", "bits", "12:00:00")
    assert result.returncode == 0
    assert result.stdout.strip() == channel_bits(21_600) == "01000000001000100100100100000001000101010010100000"
    data = json.loads(acn_in_process("beacon", "bits", "23:59:58", "--json").stdout)
    assert data["ts"] == 43_199 and data["channel_bits"] == channel_bits(43_199)


def test_bits_refuses_bad_time():
    result = acn("beacon", "bits", "12:61:00")
    assert result.returncode == 2 and "12:61:00" in result.stderr and "Traceback" not in result.stderr


def test_render_then_decode_lists_consecutive_stamps(tmp_path):
    render = acn_in_process("beacon", "render", "--out", "b.mp4", "--start", "12:00:00", "--seconds", "10", cwd=tmp_path)
    assert render.returncode == 0, render.stderr
    decode = acn_in_process("sync", "beacon-decode", "b.mp4", "--json", cwd=tmp_path)
    assert decode.returncode == 0, decode.stderr
    rows = json.loads(decode.stdout)
    assert [r["timestamp"] for r in rows] == [f"12:00:{s:02d}" for s in range(0, 10, 2)]
    assert [r["frame"] for r in rows] == list(range(0, 250, 50))
    assert [r["seconds"] for r in rows] == list(range(43_200, 43_210, 2))
    assert all(abs(r["offset_s"] - 43_200) < 0.02 for r in rows)
    text = acn_in_process("sync", "beacon-decode", "b.mp4", "--mask", "fixed", "--roi", "203,107,16,16", cwd=tmp_path)
    assert text.returncode == 0 and text.stdout.splitlines()[0].split()[:3] == ["frame", "0", "12:00:00"]


def test_render_mismatched_rate_and_decode_with_t0(tmp_path):
    render = acn_in_process("beacon", "render", "--out", "r.avi", "--codec", "MJPG", "--start", "08:30:01", "--seconds", "7",
                 "--rate-ratio", "1.0377", "--phase-ms", "300", "--jpeg-quality", "60", "--noise", "4", "--json",
                 cwd=tmp_path)
    assert render.returncode == 0, render.stderr
    assert json.loads(render.stdout)["beacon_frames"] == ["08:30:02", "08:30:04", "08:30:06"]
    decode = acn_in_process("sync", "beacon-decode", "r.avi", "--json", "--t0", "08:30:01.300", cwd=tmp_path)
    rows = json.loads(decode.stdout)
    assert [r["timestamp"] for r in rows] == ["08:30:02", "08:30:04", "08:30:06"]
    assert all(abs(r["offset_s"]) < 0.03 for r in rows)  # --t0 was the true time of the first frame


def test_thirty_fps_camera_with_a_short_exposure_in_an_mjpeg_file(tmp_path):
    """A 30 fps MJPEG camera exposing 8 ms, clutter in view (issue 16): every whole frame decoded."""
    render = acn_in_process("beacon", "render", "--out", "c.avi", "--codec", "MJPG", "--fps", "30", "--exposure-ms", "8",
                 "--clutter", "0.5", "--jpeg-quality", "75", "--noise", "3", "--seconds", "12", "--json", cwd=tmp_path)
    assert render.returncode == 0, render.stderr
    sent = json.loads(render.stdout)["beacon_frames"]
    decode = acn_in_process("sync", "beacon-decode", "c.avi", "--json", "--exposure-ms", "8", cwd=tmp_path)
    assert decode.returncode == 0, decode.stderr
    rows = json.loads(decode.stdout)
    assert [r["timestamp"] for r in rows] == sent
    assert all(abs(r["offset_s"] - 43_200) < 0.005 for r in rows)  # the video starts at 12:00:00
    bad = acn_in_process("sync", "beacon-decode", "c.avi", "--exposure-ms", "0", cwd=tmp_path)
    assert bad.returncode == 2 and "--exposure-ms 0" in bad.stderr


def test_decode_errors(tmp_path):
    missing = acn("sync", "beacon-decode", str(tmp_path / "none.mp4"))
    assert missing.returncode != 0 and "does not exist" in missing.stderr
    (tmp_path / "junk.mp4").write_text("not a video")
    junk = acn_in_process("sync", "beacon-decode", str(tmp_path / "junk.mp4"))
    assert junk.returncode != 0 and "cannot open video file" in junk.stderr and "Traceback" not in junk.stderr
    no_roi = acn_in_process("sync", "beacon-decode", str(tmp_path / "junk.mp4"), "--mask", "fixed")
    assert no_roi.returncode == 2 and "--roi" in no_roi.stderr
    bad = acn("beacon", "render", "--out", str(tmp_path / "x.mp4"), "--area", "-3")
    assert bad.returncode == 2 and "--area" in bad.stderr


def test_decode_without_beacon_fails(tmp_path):
    assert acn_in_process("beacon", "render", "--out", "dark.mp4", "--seconds", "3", "--intensity", "0",
               cwd=tmp_path).returncode == 0
    result = acn_in_process("sync", "beacon-decode", "dark.mp4", "--json", cwd=tmp_path)
    assert result.returncode == 1 and json.loads(result.stdout) == []
