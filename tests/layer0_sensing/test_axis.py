"""The Axis VAPIX driver against a real HTTP server that behaves as Axis documents, and
against response bodies recorded from real Axis cameras."""

import asyncio
import importlib.util
import pathlib
import socket
import ssl
import urllib.request

import pytest
from hypothesis import given
from hypothesis import strategies as st

from acn_mw.layer0_sensing.axis import AxisDrive, MountCalibration, parse_limits, parse_position
from acn_mw.layer0_sensing.drive import DriveError
from acn_mw.layer0_sensing.vapix import VapixClient, VapixError, challenge_schemes

_spec = importlib.util.spec_from_file_location("fake_axis", pathlib.Path(__file__).with_name("fake_axis.py"))
fake_axis = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fake_axis)

# --- recorded bodies -------------------------------------------------------------------------

# query=limits and query=position of a real camera, recorded in the tests of the "axis"
# library (Home Assistant's Axis integration): github.com/Kane610/axis, tests/test_ptz.py
# (commit 0ad773d51ea163741a6c07e1e6c2b7a9d5d026e3, test_query_limit).
KANE610_LIMITS = """MinPan=-170
MaxPan=170
MinTilt=-20
MaxTilt=90
MinZoom=1
MaxZoom=9999
MinIris=1
MaxIris=9999
MinFocus=770
MaxFocus=9999
MinFieldAngle=22
MaxFieldAngle=623
MinBrightness=1
MaxBrightness=9999"""
KANE610_POSITION = """pan=51.2891
tilt=46.1914
zoom=1
iris=6427
focus=8265
brightness=4999
autofocus=off
autoiris=on"""
# query=position as printed by an Axis PTZ camera, recorded in the ROS 2 Axis driver:
# github.com/FremontRobotics/axis_camera, axis_camera/axis_ptz.py
# (commit 0200e6abd0232fda809837070a4f338dcc9bce48, StateThread.queryCameraPosition).
FREMONT_POSITION = """pan=-0.01
tilt=-45.03
zoom=1
iris=5748
focus=4642
brightness=4999
autofocus=on
autoiris=on
"""
# The error body VAPIX documents for query=[invalid value] (Pan/tilt/zoom API, "Error for
# query=[invalid value]"), sent with HTTP 200.
VAPIX_QUERY_ERROR = "Error:query: unknown value: speedy"


def test_recorded_bodies_parse():
    assert parse_position(KANE610_POSITION) == (p := parse_position(KANE610_POSITION))
    assert (p.pan, p.tilt, p.zoom) == (51.2891, 46.1914, 1)
    q = parse_position(FREMONT_POSITION)
    assert (q.pan, q.tilt, q.zoom) == (-0.01, -45.03, 1)
    lim = parse_limits(KANE610_LIMITS)
    assert (lim.pan_min, lim.pan_max, lim.tilt_min, lim.tilt_max, lim.zoom_min, lim.zoom_max) == (
        -170, 170, -20, 90, 1, 9999)


def test_bodies_without_a_pan_or_with_garbage_are_device_errors():
    with pytest.raises(VapixError, match="no pan") as err:
        parse_position(VAPIX_QUERY_ERROR)
    assert err.value.code == "device"
    with pytest.raises(VapixError, match="not numeric"):
        parse_limits("MinPan=left")


# --- Digest: the fake camera's check, which judges aiohttp's client -----------------------


def test_the_fake_cameras_digest_check_meets_the_golden_vectors_of_rfc_2617_and_rfc_7616():
    digest_response = fake_axis.digest_response
    # RFC 2617 §3.5
    assert digest_response(algorithm="MD5", username="Mufasa", realm="testrealm@host.com",
                           password="Circle Of Life", method="GET", uri="/dir/index.html",
                           nonce="dcd98b7102dd2f0e8b11d0f600bfb0c093", nc="00000001", cnonce="0a4f113b",
                           qop="auth") == "6629fae49393a05397450978507c4ef1"
    # RFC 7616 §3.9.1
    common = dict(username="Mufasa", realm="http-auth@example.org", password="Circle of Life", method="GET",
                  uri="/dir/index.html", nonce="7ypf/xlj9XXwfDPEoM4URrv/xwf94BcCAzFZH4GiTo0v", nc="00000001",
                  cnonce="f2/wE4q74E6zIJEtWaHKaf5wv/H5QzzpXusqGemxURZJ", qop="auth")
    assert digest_response(algorithm="MD5", **common) == "8ca523f5e9506fed4657c9700eebdbec"
    assert digest_response(algorithm="SHA-256", **common) == (
        "753927fa0e85d155564e2e272a28d1802ca10daf4496794697cf8db5856cb6c1")


def test_challenge_schemes():
    assert challenge_schemes(['Digest realm="AXIS, main", nonce="abc"', 'Basic realm="x"', " "]) == {
        "digest", "basic"}


def test_the_fake_camera_is_right_by_urllibs_independent_digest_client(axis_camera):
    camera = axis_camera("root", "secret")
    manager = urllib.request.HTTPPasswordMgrWithDefaultRealm()
    manager.add_password(None, camera.url, "root", "secret")
    opener = urllib.request.build_opener(urllib.request.HTTPDigestAuthHandler(manager))
    with opener.open(camera.url + "/axis-cgi/com/ptz.cgi?query=limits", timeout=5) as response:
        assert response.status == 200 and parse_limits(response.read().decode()).pan_max == 170
    assert [r["status"] for r in camera.requests] == [401, 200]


# --- the client ------------------------------------------------------------------------------


def client(camera, password="pass", **kw):
    return VapixClient(camera.url, "root", password, timeout=kw.pop("timeout", 2.0), backoff=0.01, **kw)


def requests(vapix: VapixClient, *params: dict, idempotent: bool = True) -> list[str]:
    """Send ``params`` one after the other on one event loop; the bodies."""

    async def scenario():
        try:
            return [await vapix.request(p, idempotent=idempotent) for p in params]
        finally:
            await vapix.close()

    return asyncio.run(scenario())


def test_digest_once_then_authenticated_requests(axis_camera):
    camera = axis_camera()
    position, moved, again = requests(client(camera), {"query": "position"}, {"pan": "10", "tilt": "-5", "zoom": 100},
                                      {"query": "position"})
    assert parse_position(position).pan == 0.0
    assert moved == ""  # 204
    assert parse_position(again) is not None
    assert [r["status"] for r in camera.requests] == [401, 200, 204, 200]
    assert [r["auth"] for r in camera.requests] == [None, "digest", "digest", "digest"]
    assert camera.requests[2]["params"] == {"pan": "10", "tilt": "-5", "zoom": "100"}


def test_sha256_when_the_camera_prefers_it_and_a_stale_nonce_is_renewed(axis_camera):
    camera = axis_camera(algorithms=("SHA-256", "MD5"), nonce_uses=2)
    requests(client(camera), *[{"query": "position"}] * 5)
    statuses = [r["status"] for r in camera.requests]
    assert statuses.count(200) == 5 and statuses.count(401) == 3  # first challenge + two stale nonces
    assert {r["algorithm"] for r in camera.requests if r["auth"]} == {"SHA-256"}


def test_an_md5_only_camera(axis_camera):
    camera = axis_camera(algorithms=("MD5",))
    requests(client(camera), {"query": "position"})
    assert [r["algorithm"] for r in camera.requests] == [None, "MD5"]


def test_wrong_password_is_a_clear_auth_error(axis_camera):
    camera = axis_camera("root", "right")
    with pytest.raises(VapixError, match="refused user 'root' \\(HTTP 401\\): wrong user name or password") as err:
        requests(client(camera, password="wrong"), {"query": "position"})
    assert err.value.code == "auth"
    assert [r["status"] for r in camera.requests] == [401, 401]


def test_basic_only_over_plain_http_is_refused_before_the_password_leaves(axis_camera):
    camera = axis_camera(basic_only=True)
    with pytest.raises(VapixError, match="only HTTP Basic .* plain HTTP") as err:
        requests(client(camera), {"query": "position"})
    assert err.value.code == "auth"
    assert [r["auth"] for r in camera.requests] == [None]


TLS = (str(pathlib.Path(__file__).with_name("tls") / "cert.pem"), str(pathlib.Path(__file__).with_name("tls") / "key.pem"))
"""A self-signed certificate for 127.0.0.1, valid 2000 … 2100 (made with ``openssl ca -selfsign``)."""


def test_basic_over_https_with_the_cameras_certificate(axis_camera):
    camera = axis_camera(basic_only=True, tls=TLS)
    assert camera.url.startswith("https://")
    position, moved = requests(client(camera, ssl_context=ssl.create_default_context(cafile=TLS[0])),
                               {"query": "position"}, {"pan": "10", "tilt": "-5", "zoom": 100})
    assert parse_position(position).pan == 0.0 and moved == ""
    assert [r["auth"] for r in camera.requests] == [None, "basic", "basic"]  # challenged once, then Basic


def test_wrong_password_over_basic_is_refused(axis_camera):
    camera = axis_camera(basic_only=True, tls=TLS)
    with pytest.raises(VapixError, match="refused user 'root'"):
        requests(client(camera, password="wrong", ssl_context=ssl.create_default_context(cafile=TLS[0])),
                 {"query": "position"})
    assert [r["auth"] for r in camera.requests] == [None, "basic"]


def test_digest_over_https(axis_camera):
    camera = axis_camera(tls=TLS)
    (position,) = requests(client(camera, ssl_context=ssl.create_default_context(cafile=TLS[0])),
                           {"query": "position"})
    assert parse_position(position).tilt == 0.0
    assert camera.requests[-1]["auth"] == "digest"


def test_an_unverified_certificate_is_a_clear_error_not_retried(axis_camera):
    camera = axis_camera(basic_only=True, tls=TLS)
    vapix = client(camera, ssl_context=ssl.create_default_context())  # the system's CAs: not this one
    with pytest.raises(VapixError, match="TLS certificate was not accepted .* --ca-file, or --insecure") as err:
        requests(vapix, {"query": "position"})
    assert err.value.code == "auth"
    assert vapix.requests_sent == 1 and camera.requests == []  # no retry, and no password sent


def test_error_body_with_status_200_is_an_error(axis_camera):
    camera = axis_camera()
    with pytest.raises(VapixError, match="Error:query: unknown value: speedy") as err:
        requests(client(camera), {"query": "speedy"})
    assert err.value.code == "device"
    assert camera.requests[-1]["status"] == 200


def test_server_errors_are_retried_with_backoff(axis_camera):
    camera = axis_camera(fail_first=[503, 503])
    (position,) = requests(client(camera, retries=2), {"query": "position"})
    assert parse_position(position).zoom == 1
    with pytest.raises(VapixError, match="HTTP 503") as err:
        requests(client(axis_camera(fail_first=[503] * 5), retries=1), {"query": "position"})
    assert err.value.code == "device"


def test_timeouts_are_bounded_and_relative_moves_are_not_repeated(axis_camera):
    camera = axis_camera(delay=0.4)
    with pytest.raises(VapixError, match="did not answer") as err:
        requests(client(camera, timeout=0.1, retries=2), {"query": "position"})
    assert err.value.code == "timeout" and len(camera.requests) == 3
    slow = axis_camera(delay=0.4)
    with pytest.raises(VapixError, match="did not answer"):
        requests(client(slow, timeout=0.1, retries=2), {"rpan": "10"}, idempotent=False)
    assert len(slow.requests) == 1


def test_nobody_listening_is_unreachable():
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    vapix = VapixClient(f"http://127.0.0.1:{port}", "root", "x", retries=1, backoff=0.01)
    with pytest.raises(VapixError, match="cannot reach camera") as err:
        requests(vapix, {"query": "position"})
    assert err.value.code == "unreachable" and vapix.requests_sent == 2  # refused connections are retried


@pytest.mark.parametrize("url, text", [
    ("ftp://cam", "http://HOST"), ("http://root:pw@cam", "--password-file"), ("http://cam:port", "bad port"),
])
def test_bad_urls_are_refused(url, text):
    with pytest.raises(ValueError, match=text):
        VapixClient(url, "root", "x")


def test_a_colon_in_the_user_name_is_refused():
    with pytest.raises(ValueError, match="--user 'a:b'"):
        VapixClient("http://cam", "a:b", "x")


# --- the drive -------------------------------------------------------------------------------


@given(st.floats(-720, 720), st.floats(-180, 180), st.sampled_from([-1, 1]))
def test_mount_calibration_maps_heading_to_pan_and_back(heading, zero, sign):
    mount = MountCalibration(pan_zero_heading_deg=zero, pan_sign=sign)
    back = mount.to_heading(mount.to_pan(heading))
    assert abs((back - heading + 180) % 360 - 180) < 1e-6


def test_upright_mount_pans_right_for_a_clockwise_turn():
    mount = MountCalibration(pan_zero_heading_deg=90.0, pan_sign=-1)  # pan 0 looks north (+y)
    assert mount.to_pan(0.0) == pytest.approx(90.0)  # east is 90° to the right of north
    assert mount.to_heading(-90.0) == pytest.approx(-180.0)  # west, in [−180, 180)


def test_axis_drive_moves_the_camera_and_reports_arrival(axis_camera):
    camera = axis_camera(speed=100.0)

    async def scenario():
        drive = AxisDrive(client(camera), MountCalibration(x=5.0, y=6.0, z=4.0, pan_zero_heading_deg=90.0),
                          poll_interval=0.05)
        events = []
        drive.set_listener(lambda event, state: events.append((event, state)))
        await drive.open()
        await drive.move_to(0.0, 0.0, 0.0, 60.0)  # heading 60° → pan 30°
        for _ in range(100):
            if events and events[-1][0] == "arrived":
                break
            await asyncio.sleep(0.05)
        state = await drive.state()
        with pytest.raises(DriveError, match="tilt 95° outside the camera's -20 … 90°") as refused:
            await drive.absolute(None, 95.0, None)
        sent = len(camera.requests)
        await drive.continuous(50, 0, 0)
        await asyncio.sleep(0.2)
        await drive.stop()
        rest = await drive.state()
        await drive.close()
        return events, state, refused.value, sent, rest

    events, state, refused, sent, rest = asyncio.run(scenario())
    assert [e for e, _ in events][:1] == ["moving"] and events[-1][0] == "stopped"
    assert "arrived" in [e for e, _ in events]
    assert state.pan_deg == pytest.approx(30.0) and state.orientation_deg == pytest.approx(60.0)
    assert (state.x, state.y, state.z, state.driver, state.kind) == (5.0, 6.0, 4.0, "axis", "ptz")
    assert state.limits.tilt_min == -20 and state.arrived
    assert refused.code == "out_of_range"
    assert camera.requests[sent]["params"] == {"continuouspantiltmove": "50,0", "continuouszoommove": "0"}
    assert rest.pan_deg > 30.0 and not rest.moving
    assert any(r["params"] == {"move": "stop"} for r in camera.requests)


def test_axis_drive_refuses_an_orientation_beyond_the_pan_limits(axis_camera):
    camera = axis_camera()

    async def scenario():
        drive = AxisDrive(client(camera), MountCalibration(pan_zero_heading_deg=0.0))
        await drive.open()
        with pytest.raises(DriveError, match="orientation 180° maps to pan -180°") as err:
            await drive.move_to(0.0, 0.0, 0.0, 180.0)
        await drive.close()
        return err.value

    assert asyncio.run(scenario()).code == "out_of_range"


def test_relative_move_reaches_its_target(axis_camera):
    camera = axis_camera(speed=400.0)

    async def scenario():
        drive = AxisDrive(client(camera), poll_interval=0.02)
        got = asyncio.get_running_loop().create_future()
        drive.set_listener(lambda e, s: e in ("arrived", "stopped") and not got.done() and got.set_result((e, s)))
        await drive.open()
        await drive.relative(-20.0, 10.0, None)
        event, state = await asyncio.wait_for(got, 5)
        await drive.close()
        return event, state

    event, state = asyncio.run(scenario())
    assert event == "arrived" and state.pan_deg == pytest.approx(-20.0) and state.tilt_deg == pytest.approx(10.0)
    assert any(r["params"] == {"rpan": "-20", "rtilt": "10"} for r in camera.requests)


def test_move_to_with_a_planned_zoom_is_one_vapix_request_with_zoom(axis_camera):
    camera = axis_camera(speed=100.0)

    async def scenario():
        drive = AxisDrive(client(camera), MountCalibration(pan_zero_heading_deg=90.0), poll_interval=0.05)
        await drive.open()
        await drive.move_to(0.0, 0.0, 0.0, 60.0, zoom=2500)
        await drive.move_to(0.0, 0.0, 0.0, 60.0, zoom=20000)  # beyond the optics: its end stop
        await drive.close()

    asyncio.run(scenario())
    moves = [r["params"] for r in camera.requests if r["status"] == 204 and "pan" in r["params"]]
    assert moves == [{"pan": "30", "zoom": "2500"}, {"pan": "30", "zoom": "9999"}]
