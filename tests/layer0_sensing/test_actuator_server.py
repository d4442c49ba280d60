"""Actuator server and client over real TCP and Unix sockets, in front of the simulated drive."""

import asyncio
import os
import time

import msgpack
import pytest

from acn_mw.layer0_sensing import actuator_protocol as proto
from acn_mw.layer0_sensing.actuator_client import (
    ActuatorClient,
    ActuatorConnectionError,
    ActuatorError,
    ActuatorTimeout,
    SyncActuatorClient,
)
from acn_mw.layer0_sensing.actuator_server import ActuatorServer
from acn_mw.layer0_sensing.sim_drive import SimulatedDrive

SCALE = 20.0  # world seconds per wall second, to keep the tests short


def sim_drive(kind="mobile"):
    start = time.monotonic()
    return SimulatedDrive(lambda: (time.monotonic() - start) * SCALE, kind=kind, x=1.0, y=2.0, z=3.0,
                          time_scale=SCALE)


async def started(drive, address="127.0.0.1:0"):
    server = ActuatorServer(drive, address)
    await server.start()
    return server


async def raw_exchange(address, data: bytes, read_frames=1, expect_close=False):
    reader, writer = await asyncio.open_connection(address.host, address.port)
    writer.write(data)
    await writer.drain()
    decoder, frames = proto.FrameDecoder(), []
    while len(frames) < read_frames:
        chunk = await asyncio.wait_for(reader.read(65536), 5)
        if not chunk:
            break
        frames += decoder.feed(chunk)
    closed = await asyncio.wait_for(reader.read(1), 2) == b"" if expect_close else None
    writer.close()
    return [proto.decode_message(f) for f in frames], closed


def test_tcp_query_move_and_events_to_every_client():
    async def scenario():
        server = await started(sim_drive())
        a, b = ActuatorClient(server.address), ActuatorClient(str(server.address))
        await a.connect()
        await b.connect()
        seen_by_callback = []
        b.on_event(seen_by_callback.append)
        state = await a.query()
        assert (state.driver, state.kind, state.x, state.y, state.z) == ("sim", "mobile", 1.0, 2.0, 3.0)
        eta = await a.move_to(11.0, 2.0, 0.0, 90.0)
        assert eta == pytest.approx(4.0, abs=0.01)
        ev_a = [await a.next_event(5), await a.next_event(5)]
        ev_b = [await b.next_event(5), await b.next_event(5)]
        final = await b.query()
        await a.close()
        await b.close()
        await server.close()
        return ev_a, ev_b, final, seen_by_callback, server.stats

    ev_a, ev_b, final, seen, stats = asyncio.run(scenario())
    assert [e.event for e in ev_a] == [e.event for e in ev_b] == ["moving", "arrived"]
    assert ev_a[1].seq == ev_a[0].seq + 1
    assert ev_a[1].state.x == pytest.approx(11.0, abs=0.001) and ev_a[1].state.orientation_deg == 90.0
    assert final.arrived and not final.moving
    assert [e.event for e in seen] == ["moving", "arrived"]
    assert stats.connections == 2 and stats.bad_frames == 0 and stats.events == 2


def test_unix_socket_and_clean_shutdown(tmp_path):
    path = str(tmp_path / "cam0.sock")

    async def scenario():
        server = await started(sim_drive("ptz"), path)
        client = ActuatorClient(path)
        await client.connect()
        await client.absolute(pan=30.0, tilt=-5.0, zoom=100)
        await asyncio.sleep(0.5 / SCALE + 0.05)
        state = await client.query()
        await server.close()
        await asyncio.sleep(0.05)
        with pytest.raises(ActuatorConnectionError):
            await client.query()
        await client.close()
        return state

    state = asyncio.run(scenario())
    assert (state.pan_deg, state.tilt_deg, state.zoom, state.kind) == (30.0, -5.0, 100, "ptz")
    assert not os.path.exists(path)


def test_stale_unix_socket_file_is_replaced(tmp_path):
    import socket
    path = str(tmp_path / "stale.sock")
    dead = socket.socket(socket.AF_UNIX)
    dead.bind(path)
    dead.close()

    async def scenario():
        server = await started(sim_drive(), path)
        client = ActuatorClient(path)
        await client.connect()
        state = await client.query()
        await client.close()
        await server.close()
        return state

    assert asyncio.run(scenario()).driver == "sim"


def test_bad_frames_are_answered_counted_and_survived():
    async def scenario():
        server = await started(sim_drive())
        not_msgpack = b"\x00\x00\x00\x01\xc1"
        bad_field = msgpack.packb({**proto.MoveTo(9, 0, 0, 0, 0).to_map(), "x_mm": "far"})
        unknown_op = msgpack.packb({"v": 1, "op": "ok", "id": 3})
        query = proto.encode_frame(proto.Query(4))
        data = not_msgpack + len(bad_field).to_bytes(4, "big") + bad_field
        data += len(unknown_op).to_bytes(4, "big") + unknown_op + query
        replies, _ = await raw_exchange(server.address, data, read_frames=4)
        oversize, closed = await raw_exchange(server.address, (10**6).to_bytes(4, "big"), 1, True)
        client = ActuatorClient(server.address)
        await client.connect()
        alive = await client.query()
        await client.close()
        await server.close()
        return replies, oversize, closed, alive, server.stats

    replies, oversize, closed, alive, stats = asyncio.run(scenario())
    assert [type(r) for r in replies] == [proto.Error, proto.Error, proto.Error, proto.Status]
    assert replies[0].id == 0 and replies[0].code == "bad_request" and "not msgpack" in replies[0].message
    assert replies[1].id == 9 and "x_mm" in replies[1].message
    assert replies[2].id == 3 and "op" in replies[2].message
    assert replies[3].id == 4
    assert oversize[0].code == "bad_request" and "1000000" in oversize[0].message and closed
    assert alive.driver == "sim"
    assert stats.bad_frames == 4 and stats.requests == 2


class BrokenDrive(SimulatedDrive):
    async def stop(self):
        raise ZeroDivisionError("a bug")


def test_a_drive_bug_is_an_internal_error_not_a_crash():
    async def scenario():
        server = await started(BrokenDrive(lambda: 0.0))
        client = ActuatorClient(server.address)
        await client.connect()
        with pytest.raises(ActuatorError) as err:
            await client.stop()
        state = await client.query()
        await client.close()
        await server.close()
        return err.value, state

    err, state = asyncio.run(scenario())
    assert err.code == "internal" and "ZeroDivisionError" in err.message
    assert state.driver == "sim"


def test_refused_values_come_back_as_errors():
    async def scenario():
        server = await started(sim_drive())
        client = ActuatorClient(server.address)
        await client.connect()
        out = []
        for call in (lambda: client.absolute(tilt=120.0), lambda: client.continuous(pan_speed=500)):
            with pytest.raises(ActuatorError) as err:
                await call()
            out.append(err.value)
        await client.close()
        await server.close()
        return out

    server_side, client_side = asyncio.run(scenario())
    assert server_side.code == "out_of_range" and "tilt 120" in server_side.message
    assert client_side.code == "out_of_range" and "pan_speed" in client_side.message


def test_connect_retries_until_the_server_is_up_and_times_out_on_silence():
    async def scenario():
        probe = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)
        port = probe.sockets[0].getsockname()[1]
        probe.close()
        await probe.wait_closed()
        with pytest.raises(ActuatorConnectionError, match="cannot connect"):
            await ActuatorClient(f"127.0.0.1:{port}").connect()

        async def late_start():
            await asyncio.sleep(0.3)
            return await started(sim_drive(), f"127.0.0.1:{port}")

        starting = asyncio.create_task(late_start())
        client = ActuatorClient(f"127.0.0.1:{port}")
        await client.connect(retry_for=5.0)
        state = await client.query()
        await client.close()
        await (await starting).close()

        async def silent(reader, writer):
            await reader.read()

        mute = await asyncio.start_server(silent, "127.0.0.1", 0)
        quiet = ActuatorClient(f"127.0.0.1:{mute.sockets[0].getsockname()[1]}", request_timeout=0.2)
        await quiet.connect()
        with pytest.raises(ActuatorTimeout, match="query"):
            await quiet.query()
        await quiet.close()
        mute.close()
        return state

    assert asyncio.run(scenario()).driver == "sim"


def test_a_client_that_does_not_read_is_dropped_without_blocking_the_drive():
    async def scenario():
        drive = sim_drive()
        server = ActuatorServer(drive, "127.0.0.1:0", max_write_buffer=4096)
        await server.start()
        reader, writer = await asyncio.open_connection(server.address.host, server.address.port)
        await asyncio.sleep(0.05)
        state = await drive.state()
        for _ in range(200_000):
            drive.emit("moving", state)
            if server.stats.slow_clients_dropped:
                break
            if _ % 1000 == 0:
                await asyncio.sleep(0)
        writer.close()
        await server.close()
        return server.stats

    stats = asyncio.run(scenario())
    assert stats.slow_clients_dropped == 1


def test_sync_client_wraps_the_async_one():
    async def serve(ready, stop):
        server = await started(sim_drive("ptz"))
        ready.append(server.address)
        while not stop:
            await asyncio.sleep(0.01)
        await server.close()

    import threading
    ready, stop = [], []
    thread = threading.Thread(target=lambda: asyncio.run(serve(ready, stop)))
    thread.start()
    try:
        while not ready:
            time.sleep(0.01)
        with SyncActuatorClient(str(ready[0])) as client:
            eta = client.absolute(pan=90.0)
            event = client.next_event(5)
            arrived = client.next_event(5)
            state = client.query()
    finally:
        stop.append(True)
        thread.join(5)
    assert eta == pytest.approx(1.0) and (event.event, arrived.event) == ("moving", "arrived")
    assert state.pan_deg == 90.0


def test_event_iteration_ends_when_the_server_goes_and_a_reconnect_works():
    async def scenario():
        server = await started(sim_drive("ptz"))
        address = server.address
        client = ActuatorClient(address)
        await client.connect()
        await client.absolute(pan=10.0)
        seen = []
        stopper = asyncio.create_task(asyncio.sleep(0.3))
        stopper.add_done_callback(lambda _: asyncio.ensure_future(server.close()))
        async for event in client.events():
            seen.append(event.event)
        with pytest.raises(ActuatorConnectionError):
            await client.next_event(1)
        again = await started(sim_drive("ptz"), str(address))
        await client.connect(retry_for=2)
        state = await client.query()
        await client.close()
        await again.close()
        return seen, state

    seen, state = asyncio.run(scenario())
    assert seen == ["moving", "arrived"] and state.kind == "ptz"


def test_preset_ops_reach_the_drive_and_a_drive_without_presets_says_so():
    async def scenario():
        server = await started(sim_drive())
        client = ActuatorClient(server.address)
        await client.connect()
        errors = []
        for call in (client.presets(), client.goto_preset("1"), client.set_preset("gate")):
            with pytest.raises(ActuatorError) as err:
                await call
            errors.append((err.value.code, err.value.message))
        with pytest.raises(ActuatorError, match="name") as too_long:
            await client.set_preset("x" * 65)
        await client.close()
        await server.close()
        return errors, too_long.value.code

    errors, too_long = asyncio.run(scenario())
    assert errors == [("unsupported", "the sim drive has no presets")] * 3
    assert too_long == "out_of_range"
