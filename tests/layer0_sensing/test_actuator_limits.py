"""The actuator server's limits (issue 14 item 5): a bounded number of clients, and idle
connections that never speak are closed — a real asyncio server on loopback and raw sockets."""

import asyncio
import time

from acn_mw.layer0_sensing import actuator_protocol as proto
from acn_mw.layer0_sensing.actuator_server import ActuatorServer
from acn_mw.layer0_sensing.sim_drive import SimulatedDrive


def sim_drive():
    start = time.monotonic()
    return SimulatedDrive(lambda: time.monotonic() - start, kind="mobile", x=1.0, y=2.0, z=3.0)


async def read_frames(reader, timeout=5.0):
    """Frames until the server closes the connection."""
    decoder, frames = proto.FrameDecoder(), []
    while True:
        chunk = await asyncio.wait_for(reader.read(65536), timeout)
        if not chunk:
            return frames
        frames += [proto.decode_message(p) for p in decoder.feed(chunk)]


def test_one_client_beyond_the_limit_is_told_busy_and_closed():
    async def scenario():
        server = ActuatorServer(sim_drive(), "127.0.0.1:0", max_clients=2)
        await server.start()
        host, port = server.address.host, server.address.port
        kept = [await asyncio.open_connection(host, port) for _ in range(2)]
        await asyncio.sleep(0.05)
        reader, writer = await asyncio.open_connection(host, port)
        refused = await read_frames(reader)
        writer.close()
        # The two kept clients are still served.
        r, w = kept[0]
        w.write(proto.encode_frame(proto.Query(5)))
        await w.drain()
        decoder = proto.FrameDecoder()
        reply = []
        while not reply:
            reply = decoder.feed(await asyncio.wait_for(r.read(65536), 5))
        for _, w in kept:
            w.close()
        await server.close()
        return refused, proto.decode_message(reply[0]), server.stats

    refused, reply, stats = asyncio.run(scenario())
    assert [(type(m).__name__, m.code) for m in refused] == [("Error", "busy")]
    assert isinstance(reply, proto.Status) and reply.id == 5
    assert stats.refused_busy == 1 and stats.connections == 2


def test_a_newcomer_takes_the_slot_of_a_connection_that_never_spoke():
    async def scenario():
        server = ActuatorServer(sim_drive(), "127.0.0.1:0", max_clients=2, first_frame_s=0.2)
        await server.start()
        host, port = server.address.host, server.address.port
        silent_r, silent_w = await asyncio.open_connection(host, port)
        talker_r, talker_w = await asyncio.open_connection(host, port)
        talker_w.write(proto.encode_frame(proto.Query(1)))
        await talker_w.drain()
        await asyncio.sleep(0.4)  # both past first_frame_s; only the talker spoke
        new_r, new_w = await asyncio.open_connection(host, port)
        silent_frames = await read_frames(silent_r)  # closed to make room
        new_w.write(proto.encode_frame(proto.Query(2)))
        talker_w.write(proto.encode_frame(proto.Query(3)))
        await new_w.drain()
        await talker_w.drain()
        replies = {}
        for name, r, want in (("new", new_r, 1), ("talker", talker_r, 2)):
            decoder, got = proto.FrameDecoder(), []
            while len(got) < want:
                got += decoder.feed(await asyncio.wait_for(r.read(65536), 5))
            replies[name] = [proto.decode_message(p).id for p in got]
        for w in (silent_w, talker_w, new_w):
            w.close()
        await server.close()
        return silent_frames, replies, server.stats

    silent_frames, replies, stats = asyncio.run(scenario())
    assert silent_frames == [] and replies == {"new": [2], "talker": [1, 3]}
    assert stats.idle_closed == 1 and stats.refused_busy == 0


TOKEN = "s3cret-token-of-the-drive"


def test_a_tcp_server_with_a_token_serves_only_clients_that_send_it():
    from acn_mw.layer0_sensing.actuator_client import ActuatorClient, ActuatorConnectionError, ActuatorError

    async def scenario():
        server = ActuatorServer(sim_drive(), "127.0.0.1:0", token=TOKEN)
        await server.start()
        address = server.address
        good = ActuatorClient(address, token=TOKEN)
        await good.connect()
        state = await good.query()
        outcomes = {}
        stranger = ActuatorClient(address)  # no token: its first request is refused, the connection closed
        await stranger.connect()
        try:
            await stranger.query()
        except ActuatorError as exc:
            outcomes["none"] = exc.code
        await asyncio.sleep(0.05)
        outcomes["closed"] = not stranger.connected
        await stranger.close()
        wrong = ActuatorClient(address, token="not-the-token-at-all")
        try:
            await wrong.connect()
        except ActuatorConnectionError as exc:
            outcomes["wrong"] = str(exc)
        await good.close()
        await server.close()
        return state, outcomes, server.stats

    state, outcomes, stats = asyncio.run(scenario())
    assert state.x == 1.0
    assert outcomes["none"] == "auth" and outcomes["closed"]
    assert "refused the token" in outcomes["wrong"]
    assert stats.auth_refused == 2


def test_a_unix_socket_is_its_owners_only(tmp_path):
    import stat as st

    async def scenario():
        server = ActuatorServer(sim_drive(), str(tmp_path / "drive.sock"), token=TOKEN)  # no token on Unix
        await server.start()
        mode = st.S_IMODE((tmp_path / "drive.sock").stat().st_mode)
        from acn_mw.layer0_sensing.actuator_client import ActuatorClient

        client = ActuatorClient(str(tmp_path / "drive.sock"))
        await client.connect()
        state = await client.query()
        await client.close()
        await server.close()
        return mode, state

    mode, state = asyncio.run(scenario())
    assert mode == 0o600 and state.y == 2.0


def test_token_files_are_checked_by_the_commands_and_the_config(tmp_path, capsys):
    import pytest

    from acn_mw.commands import main
    from acn_mw.config.node import ActuatorSection

    short = tmp_path / "short"
    short.write_text("abc\n")
    good = tmp_path / "good"
    good.write_text(TOKEN + "\n")
    assert main(["actuator", "--driver", "sim", "--listen", str(tmp_path / "s.sock"), "--token-file",
                 str(good)]) == 2
    assert "is a Unix socket" in capsys.readouterr().err
    assert main(["actuator", "--driver", "sim", "--listen", "127.0.0.1:0", "--token-file", str(short)]) == 2
    assert "16 … 256 characters, not 3" in capsys.readouterr().err
    assert ActuatorSection(address="10.0.0.5:7600", token_file=str(good)).token_file == str(good)
    with pytest.raises(ValueError, match="cannot read it"):
        ActuatorSection(address="10.0.0.5:7600", token_file=str(tmp_path / "missing"))
    with pytest.raises(ValueError, match="is a Unix socket"):
        ActuatorSection(address="/run/acn/cam4.sock", token_file=str(good))
