"""``acn actuator`` and ``acn ptz`` against the fake Axis and ONVIF cameras and the sim drive: the
actuator as a real process; ``acn ptz`` as one in the Axis test, in this process elsewhere."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from acn_mw.commands import main

ACN = [sys.executable, "-m", "acn_mw"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def acn(*args, timeout=30):
    return subprocess.run([*ACN, *args], capture_output=True, text=True, timeout=timeout)


def acn_here(capsys, *args):
    """Run ``acn`` in this process (the same code path, without a process start)."""
    code = main(list(args))
    out = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, out.out, out.err)


def start_actuator(*args):
    process = subprocess.Popen([*ACN, "actuator", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60  # a start-up under load (20 s was missed at load 12)
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if "serving the" in line:
            return process
        if not line and process.poll() is not None:
            raise AssertionError(f"acn actuator exited {process.returncode}: {process.stderr.read()}")
    process.kill()
    raise AssertionError("acn actuator did not start")


def stop(process):
    process.send_signal(signal.SIGINT)
    return process.wait(10)


@pytest.mark.multiprocess
def test_ptz_goto_moves_an_axis_compatible_camera_and_query_prints_its_position(axis_camera, tmp_path):
    camera = axis_camera("root", "s3cret", speed=300.0)
    password = tmp_path / "password"
    password.write_text("s3cret\n")
    address = f"127.0.0.1:{free_port()}"
    server = start_actuator("--driver", "axis", "--url", camera.url, "--user", "root",
                            "--password-file", str(password), "--listen", address, "--pan-zero-heading", "90")
    try:
        goto = acn("ptz", "--connect", address, "goto", "--pan", "10", "--tilt", "-5", "--zoom", "100", "--wait")
        assert goto.returncode == 0, goto.stderr
        assert goto.stdout.startswith("arrived")
        query = acn("ptz", "--connect", address, "query", "--json")
        assert query.returncode == 0, query.stderr
        state = json.loads(query.stdout)
        assert (state["pan_deg"], state["tilt_deg"], state["zoom"]) == (10.0, -5.0, 100)
        assert state["orientation_deg"] == 80.0 and state["driver"] == "axis"
        assert camera.head.position() == pytest.approx([10.0, -5.0, 100.0])
        assert any(r["params"] == {"pan": "10", "tilt": "-5", "zoom": "100"} for r in camera.requests)
        refused = acn("ptz", "--connect", address, "goto", "--tilt", "100")
        assert refused.returncode == 1 and "tilt 100° outside the camera's -20 … 90°" in refused.stderr
    finally:
        assert stop(server) == 0


def test_a_wrong_password_is_a_clear_error_not_a_traceback(axis_camera, tmp_path, capsys):
    camera = axis_camera("root", "s3cret")
    password = tmp_path / "password"
    password.write_text("guess\n")
    result = acn_here(capsys, "actuator", "--driver", "axis", "--url", camera.url, "--user", "root",
                 "--password-file", str(password), "--listen", f"127.0.0.1:{free_port()}")
    assert result.returncode == 1
    assert "refused user 'root' (HTTP 401): wrong user name or password" in result.stderr
    assert "Traceback" not in result.stderr + result.stdout


@pytest.mark.multiprocess
def test_sim_drive_over_a_unix_socket(tmp_path, capsys):
    path = str(tmp_path / "cam.sock")
    server = start_actuator("--driver", "sim", "--kind", "mobile", "--position", "1,2,3", "--listen", path)
    try:
        moved = acn_here(capsys, "ptz", "--connect", path, "moveto", "--x", "4", "--y", "2", "--orientation", "45",
                    "--wait", "--json")
        assert moved.returncode == 0, moved.stderr
        state = json.loads(moved.stdout)
        assert (state["x_m"], state["y_m"], state["z_m"], state["orientation_deg"]) == (4.0, 2.0, 3.0, 45.0)
        assert acn_here(capsys, "ptz", "--connect", path, "move", "--pan-speed", "20").returncode == 0
        assert json.loads(acn_here(capsys, "ptz", "--connect", path, "query", "--json").stdout)["moving"]
        assert acn_here(capsys, "ptz", "--connect", path, "stop").returncode == 0
    finally:
        assert stop(server) == 0
    assert not os.path.exists(path)


@pytest.mark.parametrize("args, text", [
    (["actuator", "--driver", "axis", "--listen", "127.0.0.1:1"], "needs --url, --user, --password-file"),
    (["actuator", "--driver", "sim", "--listen", "nowhere"], "'nowhere' is neither HOST:PORT"),
    (["actuator", "--driver", "sim", "--listen", "127.0.0.1:1", "--position", "a,b"], "--position 'a,b'"),
    (["ptz", "--connect", "127.0.0.1:1", "goto"], "at least one of --pan, --tilt, --zoom"),
])
def test_usage_errors_name_the_bad_value(args, text, capsys):
    result = acn_here(capsys, *args)
    assert result.returncode == 2 and text in result.stderr and "Traceback" not in result.stderr


# --- ONVIF ----------------------------------------------------------------------------------


@pytest.mark.multiprocess
def test_ptz_goto_and_presets_on_an_onvif_camera(onvif_camera, tmp_path, capsys):
    """The actuator is a real process; ``acn ptz`` runs in this one (the Axis test above starts it
    as a process)."""
    camera = onvif_camera("admin", "s3cret", speed=2.0)
    password = tmp_path / "password"
    password.write_text("s3cret\n")
    address = f"127.0.0.1:{free_port()}"
    server = start_actuator("--driver", "onvif", "--url", camera.url, "--user", "admin", "--password-file",
                            str(password), "--listen", address, "--pan-zero-heading", "90", "--poll-interval", "0.05")
    try:
        goto = acn_here(capsys, "ptz", "--connect", address, "goto", "--pan", "10", "--tilt", "-5", "--zoom", "100",
                        "--wait", "--json")
        assert goto.returncode == 0, goto.stderr
        state = json.loads(goto.stdout)
        assert (state["pan_deg"], state["tilt_deg"], state["zoom"], state["driver"]) == (10.0, -5.0, 100, "onvif")
        assert state["orientation_deg"] == 80.0
        stored = acn_here(capsys, "ptz", "--connect", address, "preset", "set", "gate")
        assert stored.returncode == 0 and stored.stdout.strip() == "1", stored.stderr
        assert acn_here(capsys, "ptz", "--connect", address, "goto", "--pan", "-30", "--wait").returncode == 0
        listed = acn_here(capsys, "ptz", "--connect", address, "preset", "list", "--json")
        assert json.loads(listed.stdout) == [{"token": "1", "name": "gate", "pan_deg": 10.0, "tilt_deg": -5.0,
                                              "zoom": 100}]
        back = acn_here(capsys, "ptz", "--connect", address, "preset", "goto", "1", "--wait")
        assert back.returncode == 0 and back.stdout.startswith("arrived") and "pan 10.00°" in back.stdout
        unknown = acn_here(capsys, "ptz", "--connect", address, "preset", "goto", "9")
        assert unknown.returncode == 1 and unknown.stderr.strip() == (
            f"acn ptz preset goto: out_of_range: camera at {camera.url} has no preset '9' (its presets: 1 (gate))")
        assert "GotoPreset" in camera.operations("ptz")
    finally:
        assert stop(server) == 0


def onvif_actuator(capsys, camera, password_text, tmp_path, *extra):
    password = tmp_path / "password"
    password.write_text(password_text + "\n")
    return acn_here(capsys, "actuator", "--driver", "onvif", "--url", camera.url, "--user", "admin",
                    "--password-file", str(password), "--listen", f"127.0.0.1:{free_port()}", *extra)


@pytest.mark.parametrize("options, password, text", [
    ({}, "guess", "refused user 'admin' (GetProfiles: Sender not Authorized): wrong user name or password"),
    ({"no_ptz": True}, "pass", "has no PTZ service (it offers: device, media)"),
    ({"delay": 1.0}, "pass", "did not answer GetServices within 0.6 s"),
])
def test_a_bad_onvif_camera_is_one_line_and_exit_1(onvif_camera, tmp_path, capsys, options, password, text):
    camera = onvif_camera("admin", "pass", **options)
    result = onvif_actuator(capsys, camera, password, tmp_path, "--timeout", "0.2")
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"acn actuator: camera at {camera.url}") and text in lines[0]
    assert "Traceback" not in result.stderr + result.stdout


@pytest.mark.parametrize("args, text", [
    (["--url", "http://cam"], "--driver onvif needs --user, --password-file"),
    (["--url", "https://cam", "--user", "u", "--password-file", __file__], "pass --insecure"),
    (["--url", "http://cam", "--user", "u", "--password-file", __file__, "--ca-file", "x"], "takes --insecure"),
    (["--url", "http://cam", "--user", "u", "--password-file", __file__, "--pan-range", "10,-10"],
     "--pan-range 10,-10: the maximum must be above the minimum"),
    (["--url", "http://cam/x", "--user", "u", "--password-file", __file__], "/onvif/device_service"),
])
def test_onvif_usage_errors_name_the_bad_value(args, text, capsys):
    result = acn_here(capsys, "actuator", "--driver", "onvif", "--listen", "127.0.0.1:1", *args)
    assert result.returncode == 2 and text in result.stderr and "Traceback" not in result.stderr
