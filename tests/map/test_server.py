"""The map's web side over real sockets: HTTP GETs with urllib, the websocket with the
``websockets`` client, thumbnails from a capture store of real JPEG files."""

import asyncio
import json
import re
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest
from websockets.asyncio.client import connect

from acn_mw.config.map import MapConfig
from acn_mw.layer1_comm.messages import CaptureReport
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, Heartbeat
from acn_mw.map.server import MapServer
from acn_mw.map.state import MapState
from acn_mw.map.store import CaptureStore


def get(port: int, path: str) -> tuple[int, dict, bytes]:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as reply:
            return reply.status, dict(reply.headers), reply.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def serve(cfg: MapConfig, body):
    """Run ``body(server, port)`` against a started server; the state is fed by hand."""
    started = time.monotonic()

    async def main():
        server = MapServer(cfg, MapState(cfg), lambda: time.monotonic() - started)
        _, port = await server.start()
        try:
            return await body(server, port)
        finally:
            await server.close()

    return asyncio.run(main())


def jpeg(seed: int) -> bytes:
    image = np.random.default_rng(seed).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    ok, data = cv2.imencode(".jpg", image)
    assert ok
    return data.tobytes()


def test_the_page_its_files_and_nothing_else():
    async def body(server, port):
        return [await asyncio.to_thread(get, port, p) for p in ("/", "/map.js", "/map.css", "/nope", "/ws",
                                                                  "/captures/1/9-5000.jpg")]

    page, script, style, missing, plain_ws, no_store = serve(MapConfig(listen="127.0.0.1:0"), body)
    assert page[0] == 200 and page[1]["Content-Type"].startswith("text/html")
    assert b'<script src="/map.js">' in page[2]
    assert re.findall(rb'(?:src|href)="([^"]*)"', page[2]) == [b"/map.css", b"/map.js"]  # nothing off-site
    assert "script-src 'self'" in page[1]["Content-Security-Policy"]
    assert script[0] == 200 and script[1]["Content-Type"].startswith("text/javascript") and b"WebSocket" in script[2]
    assert style[0] == 200 and style[1]["Content-Type"].startswith("text/css")
    assert missing[0] == 404 and no_store[0] == 404
    assert plain_ws[0] == 426  # a GET without the upgrade


def test_a_browser_gets_a_snapshot_then_only_the_news():
    cfg = MapConfig(listen="127.0.0.1:0", push_period_s=0.05)

    async def body(server, port):
        state = server.state
        state.receive(0.0, "acn/acn/hb/0_0/2", Heartbeat(2, 1, 0, 1000, 2000, 0, 0, 4800, 10_000, 0, 0).encode())
        async with connect(f"ws://127.0.0.1:{port}/ws") as ws:
            first = json.loads(await asyncio.wait_for(ws.recv(), 5))
            state.receive(0.5, "acn/acn/tr/0", TIM(11, NO_CAMERA, 3000, 4000, 0, 0, 1000, 0, 0).encode())
            second = json.loads(await asyncio.wait_for(ws.recv(), 5))
            state.receive(0.6, "acn/acn/tr/0", TIM(11, NO_CAMERA, 3500, 4000, 0, 0, 2000, 0, 0).encode())
            third = json.loads(await asyncio.wait_for(ws.recv(), 5))
        return first, second, third, server.sent_messages

    first, second, third, sent = serve(cfg, body)
    assert first["type"] == "snapshot" and [c["id"] for c in first["cameras"]] == [2] and first["targets"] == []
    assert second["type"] == "update" and second["cameras"] == []
    assert [(t["id"], t["points"]) for t in second["targets"]] == [(11, [[0.5, 3.0, 4.0]])]
    assert [t["points"] for t in third["targets"]] == [[[0.6, 3.5, 4.0]]]  # the new point only
    assert sent == 3


def test_thumbnails_come_from_the_capture_store(tmp_path):
    (tmp_path / "1").mkdir()
    image, other = jpeg(1), jpeg(2)
    (tmp_path / "1" / "9-5003.jpg").write_bytes(image)
    (tmp_path / "1" / "9-5003.json").write_text(json.dumps({"target_id": 9, "camera_id": 1, "time_ms": 5003,
                                                            "quality": 0.8123, "score": 0.97}))
    (tmp_path / "1" / "9-900000.jpg").write_bytes(other)  # the same target, much later
    (tmp_path / "secret.jpg").write_bytes(b"no")
    cfg = MapConfig(listen="127.0.0.1:0", captures=str(tmp_path), push_period_s=0.05)

    async def body(server, port):
        server.state.receive(1.0, "acn/acn/capture/1", CaptureReport(1, 9, 5000, 0, 0, 0, 0.9).encode())
        await asyncio.sleep(0.3)
        snapshot = json.loads((await asyncio.to_thread(get, port, "/state.json"))[2])
        paths = ["/captures/1/9-5003.jpg", "/captures/1/..%2Fsecret.jpg", "/captures/../secret.jpg",
                 "/captures/1/9-5003.json"]
        return snapshot, [await asyncio.to_thread(get, port, p) for p in paths]

    snapshot, (ok, *refused) = serve(cfg, body)
    capture = snapshot["captures"][0]
    assert (capture["thumbnail"], capture["quality"], capture["score"]) == ("/captures/1/9-5003.jpg", 0.812, 0.97)
    assert ok[0] == 200 and ok[1]["Content-Type"] == "image/jpeg" and ok[2] == image
    assert [r[0] for r in refused] == [404, 404, 404]


def test_the_store_picks_the_nearest_time_modulo_a_day(tmp_path):
    folder = tmp_path / "3"
    folder.mkdir()
    for name in ("4-86399000.jpg", "4-43200000.jpg", "5-100.jpg", "4-junk.jpg"):
        (folder / name).write_bytes(b"x")
    (folder / "4-86399000.json").write_text("{not json")
    store = CaptureStore(tmp_path)
    found = store.find(3, 4, 200)  # 1.2 s after midnight: nearest is just before it
    assert found is not None and found.url == "/captures/3/4-86399000.jpg"
    assert (found.quality, found.score) == (None, None)
    assert store.find(3, 6, 0) is None and store.find(8, 4, 0) is None
    assert store.read("3", "5-100.jpg") == b"x"
    assert store.read("3", "4-junk.jpg") is None and store.read("..", "5-100.jpg") is None


@pytest.mark.parametrize("listen", ["nope", "127.0.0.1", "host:99999", ":80"])
def test_listen_must_be_host_port(listen):
    with pytest.raises(ValueError, match="HOST:PORT"):
        MapConfig(listen=listen)
