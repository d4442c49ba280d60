"""The ONVIF PTZ driver over real HTTP against the fake ONVIF camera of fake_onvif.py, whose SOAP
comes from the WSDLs onvif-zeep-async ships."""

import asyncio
import socket
import urllib.request

import pytest
from hypothesis import given
from hypothesis import strategies as st

from acn_mw.layer0_sensing.drive import DriveError, MountCalibration
from acn_mw.layer0_sensing.onvif import (
    PT_POSITION_DEGREES,
    PT_POSITION_GENERIC,
    OnvifDrive,
    Scale,
    parse_url,
)


def onvif_drive(camera, password="pass", **kw) -> OnvifDrive:
    kw.setdefault("poll_interval", 0.03)
    kw.setdefault("timeout", 2.0)
    return OnvifDrive(camera.url, "admin", password, **kw)


def run(camera, scenario, **kw):
    """Open a drive on ``camera``, run ``scenario(drive, events)``, close the drive; its result."""

    async def main():
        drive = onvif_drive(camera, **kw)
        events = []
        drive.set_listener(lambda event, state: events.append((event, state)))
        try:
            await drive.open()
            return await scenario(drive, events)
        finally:
            await drive.close()

    return asyncio.run(main())


async def at_rest(events, since=0, timeout=10.0):
    """The first ``arrived`` or ``stopped`` event after index ``since``."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while loop.time() < deadline:
        done = [e for e in events[since:] if e[0] in ("arrived", "stopped")]
        if done:
            return done[0]
        await asyncio.sleep(0.02)
    raise AssertionError(f"no arrival within {timeout} s: {[e for e, _ in events]}")


def sent(camera, operation):
    return [r["params"] for r in camera.requests if r["operation"] == operation]


# --- units ---------------------------------------------------------------------------------


@given(st.floats(-1, 1), st.floats(-180, 0), st.floats(1, 180))
def test_a_scale_maps_the_generic_space_to_degrees_and_back(x, a, width):
    scale = Scale(-1.0, 1.0, a, a + width)
    assert scale.to_device(scale.to_drive(x)) == pytest.approx(x, abs=1e-9)
    assert scale.delta_to_device(scale.to_drive(x) - scale.to_drive(0.0)) == pytest.approx(x, abs=1e-9)


@pytest.mark.parametrize("url, text", [
    ("ftp://cam", "http://HOST"), ("http://u:p@cam", "--password-file"), ("http://cam:x", "bad port"),
    ("http://cam/other/path", "/onvif/device_service"),
])
def test_bad_urls_are_refused(url, text):
    with pytest.raises(ValueError, match=text):
        parse_url(url)
    assert parse_url("http://[::1]:8080/onvif/device_service") == ("http://[::1]", 8080)
    assert parse_url("https://cam") == ("https://cam", 443)


# --- the fake camera is what ONVIF documents -----------------------------------------------


def test_the_fake_refuses_a_request_without_credentials_with_the_documented_fault(onvif_camera):
    camera = onvif_camera()
    body = ('<?xml version="1.0"?><e:Envelope xmlns:e="http://www.w3.org/2003/05/soap-envelope"><e:Body>'
            '<GetProfiles xmlns="http://www.onvif.org/ver10/media/wsdl"/></e:Body></e:Envelope>').encode()
    request = urllib.request.Request(camera.url + "/onvif/media_service", data=body,
                                     headers={"Content-Type": "application/soap+xml"})
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(request, timeout=5)
    text = err.value.read().decode()
    assert err.value.code == 400
    assert "env:Sender" in text and "ter:NotAuthorized" in text and "Sender not Authorized" in text


def test_digest_tokens_are_checked_and_nonces_not_replayed(onvif_camera):
    camera = onvif_camera("admin", "right")
    with pytest.raises(DriveError) as err:
        run(camera, lambda drive, events: asyncio.sleep(0), password="wrong")
    assert err.value.code == "auth"
    assert "refused user 'admin' (GetProfiles: Sender not Authorized)" in err.value.message
    assert camera.url in err.value.message
    assert [r["auth"] for r in camera.requests] == ["wrong user or password"] * 2  # GetServices is pre-auth
    assert camera.requests[0]["status"] == 200 and camera.requests[1]["status"] == 400

    good = onvif_camera("admin", "right")
    run(good, lambda drive, events: drive.state(), password="right")
    assert {r["auth"] for r in good.requests} == {"ok"} and len(good.nonces) == len(good.requests)


def test_a_camera_clock_far_ahead_needs_adjust_time(onvif_camera):
    camera = onvif_camera(clock_offset=3600.0)
    with pytest.raises(DriveError, match="--adjust-time"):
        run(camera, lambda drive, events: asyncio.sleep(0))
    assert camera.requests[-1]["auth"] == "created too far from the device's clock"
    state = run(onvif_camera(clock_offset=3600.0), lambda drive, events: drive.state(), adjust_time=True)
    assert state.driver == "onvif"


# --- moving --------------------------------------------------------------------------------


def test_absolute_move_in_the_generic_space_arrives(onvif_camera):
    camera = onvif_camera(speed=1.0)

    async def scenario(drive, events):
        await drive.move_to(0.0, 0.0, 0.0, 60.0)  # heading 60° → pan 30°
        event, state = await at_rest(events)
        with pytest.raises(DriveError, match="tilt 95° outside the camera's -90 … 90°") as refused:
            await drive.absolute(None, 95.0, None)
        mark = len(events)
        await drive.absolute(None, -45.0, 5000)
        return event, state, refused.value, await at_rest(events, mark)

    event, state, refused, (event2, state2) = run(
        camera, scenario, mount=MountCalibration(x=5.0, y=6.0, z=4.0, pan_zero_heading_deg=90.0))
    assert event == "arrived" and state.pan_deg == pytest.approx(30.0) and state.orientation_deg == pytest.approx(60.0)
    assert (state.x, state.y, state.z, state.driver, state.kind) == (5.0, 6.0, 4.0, "onvif", "ptz")
    assert refused.code == "out_of_range"
    moves = sent(camera, "AbsoluteMove")
    assert moves[0]["Position"]["PanTilt"] == {"x": pytest.approx(30 / 180), "y": 0.0, "space": PT_POSITION_GENERIC}
    assert moves[0]["Position"]["Zoom"] is None
    # Arrived is judged settled within a tenth of the tolerance (0.05°): on a loaded host the poll
    # that says so can see the head 0.03° short of the goal it then reaches.
    assert event2 == "arrived" and (state2.pan_deg, state2.tilt_deg, state2.zoom) == (
        pytest.approx(30.0), pytest.approx(-45.0, abs=0.05), 5000)
    assert camera.head.position() == pytest.approx([30 / 180, -0.5, 4999 / 9998])


def test_relative_commands_use_relative_move(onvif_camera):
    camera = onvif_camera(speed=2.0)

    async def scenario(drive, events):
        await drive.relative(-20.0, 10.0, None)
        return await at_rest(events)

    event, state = run(camera, scenario)
    assert event == "arrived" and (state.pan_deg, state.tilt_deg) == (pytest.approx(-20.0), pytest.approx(10.0))
    assert sent(camera, "RelativeMove")[0]["Translation"]["PanTilt"]["x"] == pytest.approx(-20 / 180)
    assert sent(camera, "AbsoluteMove") == []


def test_spherical_degrees_are_used_where_the_node_lists_them(onvif_camera):
    camera = onvif_camera(spherical=True)

    async def scenario(drive, events):
        await drive.absolute(-100.0, 20.0, None)
        return await at_rest(events)

    event, state = run(camera, scenario, pan_range=(-90.0, 90.0))  # the calibration is not needed in degrees
    assert event == "arrived" and state.pan_deg == pytest.approx(-100.0) and state.tilt_deg == pytest.approx(20.0)
    position = sent(camera, "AbsoluteMove")[0]["Position"]["PanTilt"]
    assert position == {"x": -100.0, "y": 20.0, "space": PT_POSITION_DEGREES}


def test_the_configurations_pan_tilt_limits_are_the_drives_limits(onvif_camera):
    camera = onvif_camera(pan_tilt_limits=((-0.5, 0.5), (-1.0, 0.25)))

    async def scenario(drive, events):
        with pytest.raises(DriveError, match="pan 100° outside the camera's -90 … 90°") as err:
            await drive.absolute(100.0, None, None)
        return drive.limits, err.value

    limits, err = run(camera, scenario)
    assert (limits.pan_min, limits.pan_max, limits.tilt_min, limits.tilt_max) == (-90.0, 90.0, -90.0, 22.5)
    assert err.code == "out_of_range" and sent(camera, "AbsoluteMove") == []


@pytest.mark.parametrize("frozen", [False, True])
def test_a_continuous_only_camera_is_steered_to_the_goal_by_its_position(onvif_camera, frozen):
    camera = onvif_camera(continuous_only=True, frozen_move_status=frozen, speed=0.5, zoom_speed=0.5)

    async def scenario(drive, events):
        await drive.absolute(40.0, -15.0, 3000)
        return await at_rest(events)

    event, state = run(camera, scenario)
    assert event == "arrived", state
    assert state.pan_deg == pytest.approx(40.0, abs=0.5) and state.tilt_deg == pytest.approx(-15.0, abs=0.5)
    assert state.zoom == pytest.approx(3000, abs=20)
    assert sent(camera, "AbsoluteMove") == [] and sent(camera, "RelativeMove") == []
    assert len(sent(camera, "ContinuousMove")) >= 2 and sent(camera, "Stop")
    assert not any(camera.head.moving())  # halted, not still creeping


def test_a_frozen_move_status_does_not_end_a_move_early(onvif_camera):
    camera = onvif_camera(frozen_move_status=True, speed=0.4)  # 90° takes 1.25 s, MoveStatus IDLE all along

    async def scenario(drive, events):
        await drive.absolute(90.0, None, None)
        return await at_rest(events)

    event, state = run(camera, scenario)
    assert event == "arrived" and state.pan_deg == pytest.approx(90.0)


def test_a_goal_not_reached_in_time_is_a_stop(onvif_camera):
    camera = onvif_camera(speed=0.05)  # 90° would take 10 s

    async def scenario(drive, events):
        await drive.absolute(90.0, None, None)
        return await at_rest(events)

    event, state = run(camera, scenario, arrive_timeout=0.3)
    assert event == "stopped" and 0.0 < state.pan_deg < 90.0


def test_continuous_speeds_and_stop(onvif_camera):
    camera = onvif_camera(speed=0.5)

    async def scenario(drive, events):
        await drive.continuous(50, -20, 0)
        await asyncio.sleep(0.2)
        await drive.stop()
        return [e for e, _ in events], await drive.state()

    names, rest = run(camera, scenario)
    assert names == ["moving", "stopped"] and rest.pan_deg > 0 and rest.tilt_deg < 0 and not rest.moving
    velocity = sent(camera, "ContinuousMove")[0]["Velocity"]
    assert velocity["PanTilt"]["x"] == 0.5 and velocity["PanTilt"]["y"] == -0.2
    assert sent(camera, "Stop")[-1]["PanTilt"] is True and not any(camera.head.moving())


# --- presets -------------------------------------------------------------------------------


def test_presets_set_list_and_go_to(onvif_camera):
    camera = onvif_camera(speed=2.0)

    async def scenario(drive, events):
        await drive.absolute(45.0, 30.0, 2000)
        await at_rest(events)
        token = await drive.set_preset("gate")
        await drive.absolute(-10.0, 0.0, None)
        await at_rest(events, len(events) - 1)
        listed = await drive.presets()
        mark = len(events)
        await drive.goto_preset(token)
        arrival = await at_rest(events, mark)
        with pytest.raises(DriveError, match="has no preset 'nope' \\(its presets: 1 \\(gate\\)\\)") as err:
            await drive.goto_preset("nope")
        return token, listed, arrival, err.value

    token, listed, (event, state), err = run(camera, scenario)
    assert token == "1" and len(listed) == 1 and listed[0].name == "gate"
    assert (listed[0].pan_deg, listed[0].tilt_deg, listed[0].zoom) == (pytest.approx(45.0), pytest.approx(30.0), 2000)
    assert event == "arrived" and (state.pan_deg, state.tilt_deg, state.zoom) == (
        pytest.approx(45.0), pytest.approx(30.0), 2000)
    assert sent(camera, "GotoPreset") == [{"ProfileToken": "profile_1", "PresetToken": "1", "Speed": None}]
    assert err.code == "out_of_range"


# --- bad cameras ---------------------------------------------------------------------------


def test_a_camera_without_ptz_is_unsupported(onvif_camera):
    camera = onvif_camera(no_ptz=True)
    with pytest.raises(DriveError, match="has no PTZ service \\(it offers: device, media\\)") as err:
        run(camera, lambda drive, events: asyncio.sleep(0))
    assert err.value.code == "unsupported" and camera.url in err.value.message


def test_a_missing_profile_is_named(onvif_camera):
    with pytest.raises(DriveError, match="no media profile 'cam2' with a PTZ configuration .*profile_1") as err:
        run(onvif_camera(), lambda drive, events: asyncio.sleep(0), profile="cam2")
    assert err.value.code == "unsupported"


def test_a_camera_that_does_not_answer_times_out(onvif_camera):
    camera = onvif_camera(delay=1.0)
    with pytest.raises(DriveError, match="did not answer GetServices within 0.6 s") as err:
        run(camera, lambda drive, events: asyncio.sleep(0), timeout=0.2)
    assert err.value.code == "timeout"


def test_nobody_listening_is_unreachable():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]

    async def main():
        drive = OnvifDrive(f"http://127.0.0.1:{port}", "admin", "x", timeout=2.0)
        try:
            await drive.open()
        finally:
            await drive.close()

    with pytest.raises(DriveError, match=f"cannot reach camera at http://127.0.0.1:{port}") as err:
        asyncio.run(main())
    assert err.value.code == "unreachable"


def test_a_preset_that_does_not_say_where_it_points_arrives_once_the_head_rests(onvif_camera):
    camera = onvif_camera(speed=0.5, preset_positions=False)
    camera.presets["home"] = ("home", [0.5, 0.0, 0.0])  # pan 90°, 0.5 s away at this speed

    async def scenario(drive, events):
        assert (await drive.presets())[0].pan_deg is None
        await drive.goto_preset("home")
        return await at_rest(events)

    event, state = run(camera, scenario)
    assert event == "arrived" and state.pan_deg == pytest.approx(90.0)


def test_absolute_pan_tilt_with_a_continuous_only_zoom(onvif_camera):
    camera = onvif_camera(continuous_zoom=True, speed=1.0, zoom_speed=0.3)  # the zoom outlasts the pan

    async def scenario(drive, events):
        await drive.absolute(20.0, 5.0, 4000)
        return await at_rest(events)

    event, state = run(camera, scenario)
    assert event == "arrived" and state.pan_deg == pytest.approx(20.0) and state.zoom == pytest.approx(4000, abs=20)
    (absolute,) = sent(camera, "AbsoluteMove")
    assert absolute["Position"]["Zoom"] is None and absolute["Position"]["PanTilt"]["x"] == pytest.approx(20 / 180)
    assert all(v["PanTilt"] is None for v in (m["Velocity"] for m in sent(camera, "ContinuousMove")))
    stops = {(s["PanTilt"], s["Zoom"]) for s in sent(camera, "Stop")}
    assert stops == {(False, True)}  # the servo halts its zoom, never the pan/tilt AbsoluteMove drives
