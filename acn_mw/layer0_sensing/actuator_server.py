"""Serve one :class:`~acn_mw.layer0_sensing.drive.Drive` over the actuator socket protocol.

Thesis §4.2.2: the Actuators component "is implemented as standalone process able to control
IP-based position drives … A socket-based communication scheme is used as unified interface."
:class:`ActuatorServer` listens on ``HOST:PORT`` or a Unix socket path, accepts several
clients at once, answers each request in order with ``ok`` / ``status`` / ``error``, and pushes
the drive's events to every client.

Robustness: a frame that does not decode is answered with an ``error`` (code ``bad_request``,
naming the field) and counted; a length prefix out of range cannot be resynchronised, so the
server answers and closes that connection. A client that stops reading is disconnected once
its unsent events pass ``max_write_buffer`` bytes — it never slows the drive or the other
clients. At most ``max_clients`` connections are served at once (issue 14; before, 2,000 idle
connections were all kept open): when all are taken, a newcomer takes the slot of the oldest
connection that has sent no whole frame in the ``first_frame_s`` since it connected (that one
is closed), or else is answered with an ``error``, code ``busy``, and closed. So idle
connections cannot hold the server's slots, while a client that only listens to the events
keeps its connection as long as there is room.

A TCP server started with a ``token`` serves a connection only once its first request is an
``auth`` carrying that token (compared in constant time); any other first request, or a wrong
token, is answered ``error`` ``auth`` and the connection closed. A Unix socket takes no token:
its file is made readable and writable by its owner only (mode 0600), and the file system
decides who may connect. An exception out of the drive other than DriveError is logged with its traceback,
answered as ``internal`` and the server goes on.

Use::

    server = ActuatorServer(drive, "127.0.0.1:7600")
    await server.start()          # binds; OSError if the address is taken
    ...                           # serve until
    await server.close()          # closes clients, the socket and the drive
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import logging
import os
import socket
import stat
from dataclasses import dataclass

from acn_mw.layer0_sensing import actuator_protocol as proto
from acn_mw.layer0_sensing.drive import Drive, DriveError, DriveState, Preset
from acn_mw.codec import DecodeError

log = logging.getLogger(__name__)


def _mm(metres: float) -> int:
    return int(round(metres * 1000.0))


def _cdeg(degrees: float, lo: int, hi: int) -> int:
    return min(max(int(round(degrees * 100.0)), lo), hi)


def _wrap_cdeg(degrees: float) -> int:
    value = int(round(degrees * 100.0))
    return (value + 18000) % 36000 - 18000


def state_to_wire(state: DriveState) -> dict:
    """DriveState (m, °) → the protocol's state fields (mm, cdeg)."""
    lim = state.limits
    return {
        "driver": state.driver, "kind": state.kind,
        "x_mm": _mm(state.x), "y_mm": _mm(state.y), "z_mm": _mm(state.z),
        "orientation_cdeg": _wrap_cdeg(state.orientation_deg),
        "pan_cdeg": _cdeg(state.pan_deg, -36000, 36000),
        "tilt_cdeg": _cdeg(state.tilt_deg, -18000, 18000),
        "zoom": min(max(int(state.zoom), 0), 99_999),
        "moving": bool(state.moving), "arrived": bool(state.arrived),
        "vx_mm_s": _mm(state.vx), "vy_mm_s": _mm(state.vy),
        "pan_min_cdeg": _cdeg(lim.pan_min, -36000, 36000), "pan_max_cdeg": _cdeg(lim.pan_max, -36000, 36000),
        "tilt_min_cdeg": _cdeg(lim.tilt_min, -18000, 18000), "tilt_max_cdeg": _cdeg(lim.tilt_max, -18000, 18000),
        "zoom_min": min(max(lim.zoom_min, 0), 99_999), "zoom_max": min(max(lim.zoom_max, 0), 99_999),
    }


def preset_to_wire(preset: Preset) -> dict:
    """Preset (°) → a ``preset_list`` entry (cdeg); names and tokens cut to the protocol's 64 characters."""
    return {"token": preset.token[:64], "name": preset.name[:64],
            "pan_cdeg": None if preset.pan_deg is None else _cdeg(preset.pan_deg, -36000, 36000),
            "tilt_cdeg": None if preset.tilt_deg is None else _cdeg(preset.tilt_deg, -18000, 18000),
            "zoom": None if preset.zoom is None else min(max(int(preset.zoom), 0), 99_999)}


@dataclass
class ServerStats:
    """Counters, for logs and tests."""

    connections: int = 0
    requests: int = 0
    bad_frames: int = 0
    errors: int = 0
    events: int = 0
    slow_clients_dropped: int = 0
    refused_busy: int = 0
    idle_closed: int = 0
    auth_refused: int = 0


class _Client:
    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        self.reader, self.writer = reader, writer
        peer = writer.get_extra_info("peername")
        self.name = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) and len(peer) >= 2 else "unix client"
        self.warned = False
        self.spoken = False
        self.connected_at = asyncio.get_running_loop().time()


class ActuatorServer:
    """An asyncio server of the actuator protocol in front of ``drive``."""

    def __init__(self, drive: Drive, address: str | proto.Address, *, max_write_buffer: int = 1 << 20,
                 max_clients: int = 32, first_frame_s: float = 10.0, token: str | None = None):
        self.drive = drive
        self.requested = address if isinstance(address, proto.Address) else proto.parse_address(address)
        self.max_write_buffer = max_write_buffer
        self.max_clients, self.first_frame_s = max_clients, first_frame_s
        self.token = token.encode() if token is not None and self.requested.kind == "tcp" else None
        self.stats = ServerStats()
        self._server: asyncio.base_events.Server | None = None
        self._clients: set[_Client] = set()
        self._tasks: set[asyncio.Task] = set()
        self._seq = 0
        self._goal: int | None = None  # the goal of the last move_to, for the events it leads to
        self._closed = asyncio.Event()

    @property
    def address(self) -> proto.Address:
        """The bound address (with the real port when 0 was asked for)."""
        if self._server is not None and self.requested.kind == "tcp":
            host, port = self._server.sockets[0].getsockname()[:2]
            return proto.Address("tcp", host=host, port=port)
        return self.requested

    async def start(self) -> None:
        """Bind and start accepting; raises OSError (address in use, bad path …)."""
        self.drive.set_listener(self._on_event)
        if self.requested.kind == "unix":
            _remove_stale_socket(self.requested.path)
            self._server = await asyncio.start_unix_server(self._serve_client, path=self.requested.path)
            os.chmod(self.requested.path, 0o600)
        else:
            self._server = await asyncio.start_server(self._serve_client, self.requested.host, self.requested.port)
        log.info("actuator server (%s drive) listening on %s", self.drive.driver, self.address)

    async def serve_forever(self) -> None:
        """Wait until :meth:`close` is called."""
        await self._closed.wait()

    async def close(self) -> None:
        """Stop accepting, close every client, remove a Unix socket file, close the drive."""
        self.drive.set_listener(None)
        if self._server is not None:
            self._server.close()
        for client in list(self._clients):
            client.writer.close()
        for task in list(self._tasks):
            task.cancel()
        if self._tasks:
            await asyncio.gather(*self._tasks, return_exceptions=True)
        if self._server is not None:
            await self._server.wait_closed()
            self._server = None
        if self.requested.kind == "unix":
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.requested.path)
        await self.drive.close()
        self._closed.set()

    # --- per client -------------------------------------------------------------------------

    async def _serve_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        self._tasks.add(task)
        client = _Client(reader, writer)
        if len(self._clients) >= self.max_clients:
            self._evict_a_silent_client(client.connected_at)
        if len(self._clients) >= self.max_clients:
            self.stats.refused_busy += 1
            if self.stats.refused_busy == 1:
                log.warning("actuator server: %d clients already; refusing %s (further ones are only counted)",
                            self.max_clients, client.name)
            with contextlib.suppress(Exception):
                writer.write(proto.encode_frame(proto.Error(0, "busy", f"{self.max_clients} clients already")))
                writer.close()
                await writer.wait_closed()
            self._tasks.discard(task)
            return
        self._clients.add(client)
        self.stats.connections += 1
        log.debug("actuator client %s connected", client.name)
        decoder = proto.FrameDecoder()
        authed = self.token is None
        try:
            while True:
                data = await reader.read(65536)
                if not data:
                    break
                try:
                    payloads = decoder.feed(data)
                except proto.FrameError as exc:
                    self._bad(client, f"{exc}; closing the connection")
                    await self._send(client, proto.Error(0, "bad_request", f"{exc}; closing the connection"))
                    break
                for payload in payloads:
                    client.spoken = True
                    if not authed:
                        reply = self._authenticate(payload)
                        await self._send(client, reply)
                        if isinstance(reply, proto.Error):
                            raise ConnectionResetError("refused: no valid token")
                        authed = True
                        continue
                    await self._send(client, await self._reply(client, payload))
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        except asyncio.CancelledError:
            pass
        finally:
            self._clients.discard(client)
            self._tasks.discard(task)
            writer.close()
            with contextlib.suppress(Exception):
                await writer.wait_closed()
            log.debug("actuator client %s gone", client.name)

    def _authenticate(self, payload: bytes) -> proto.ActuatorMessage:
        """The reply to a connection's first request when the server has a token."""
        try:
            request = proto.decode_message(payload, proto.COMMANDS)
        except DecodeError:
            request = None
        if isinstance(request, proto.Auth) and hmac.compare_digest(request.token.encode(), self.token):
            return proto.Ok(request.id)
        self.stats.auth_refused += 1
        if self.stats.auth_refused == 1:
            log.warning("actuator server: a client without the token was refused (further ones are only counted)")
        return proto.Error(proto.request_id_of(payload), "auth", "this server needs an auth request with its token first")

    def _evict_a_silent_client(self, now: float) -> None:
        """Close the oldest connection that has sent no frame for ``first_frame_s`` since it came."""
        silent = [c for c in self._clients if not c.spoken and now - c.connected_at >= self.first_frame_s]
        if silent:
            oldest = min(silent, key=lambda c: c.connected_at)
            self._clients.discard(oldest)
            oldest.writer.close()
            self.stats.idle_closed += 1
            log.debug("actuator client %s never spoke; its slot goes to a newcomer", oldest.name)

    def _bad(self, client: _Client, text: str) -> None:
        self.stats.bad_frames += 1
        if not client.warned:
            client.warned = True
            log.warning("actuator client %s sent a bad frame: %s (further ones are only counted)", client.name, text)

    async def _send(self, client: _Client, message: proto.ActuatorMessage) -> None:
        client.writer.write(proto.encode_frame(message))
        await client.writer.drain()

    async def _reply(self, client: _Client, payload: bytes) -> proto.ActuatorMessage:
        try:
            request = proto.decode_message(payload, proto.COMMANDS)
        except DecodeError as exc:
            self._bad(client, str(exc))
            self.stats.errors += 1
            return proto.Error(proto.request_id_of(payload), "bad_request", str(exc)[:1024])
        self.stats.requests += 1
        try:
            return await self._dispatch(request)
        except DriveError as exc:
            self.stats.errors += 1
            return proto.Error(request.id, exc.code if exc.code in proto.ERROR_CODES else "device", exc.message[:1024])
        except Exception as exc:  # a bug in a drive must not take the server down
            self.stats.errors += 1
            log.exception("drive failed on %s", request.OP)
            return proto.Error(request.id, "internal", f"{type(exc).__name__}: {exc}"[:1024])

    async def _dispatch(self, request: proto.ActuatorMessage) -> proto.ActuatorMessage:
        drive = self.drive
        if not isinstance(request, (proto.MoveTo, proto.Query)):
            self._goal = None  # another command replaces the motion
        match request:
            case proto.MoveTo():
                self._goal = request.goal
                eta = await drive.move_to(request.x_mm / 1000.0, request.y_mm / 1000.0, request.z_mm / 1000.0,
                                          request.orientation_cdeg / 100.0, request.zoom)
            case proto.Absolute():
                eta = await drive.absolute(_deg(request.pan_cdeg), _deg(request.tilt_cdeg), request.zoom)
            case proto.Relative():
                eta = await drive.relative(_deg(request.pan_cdeg), _deg(request.tilt_cdeg), request.zoom)
            case proto.Continuous():
                eta = await drive.continuous(request.pan_speed, request.tilt_speed, request.zoom_speed)
            case proto.Stop():
                eta = await drive.stop()
            case proto.Query():
                return proto.Status(id=request.id, **state_to_wire(await drive.state()))
            case proto.Presets():
                presets = await drive.presets()
                if len(presets) > proto.MAX_PRESETS:
                    raise DriveError("device", f"the camera has {len(presets)} presets; a preset_list carries at "
                                               f"most {proto.MAX_PRESETS}")
                return proto.PresetList(request.id, [preset_to_wire(p) for p in presets])
            case proto.GotoPreset():
                eta = await drive.goto_preset(request.token)
            case proto.SetPreset():
                return proto.PresetSet(request.id, await drive.set_preset(request.name, request.token))
            case _:
                raise DriveError("unsupported", f"op {request.OP!r} is not a command")
        eta_ms = None if eta is None else min(max(int(round(eta * 1000.0)), 0), 0xFFFFFFFF)
        return proto.Ok(request.id, eta_ms)

    # --- events -----------------------------------------------------------------------------

    def _on_event(self, event: str, state: DriveState) -> None:
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        frame = proto.encode_frame(proto.Event(event=event, seq=self._seq, goal=self._goal, **state_to_wire(state)))
        self.stats.events += 1
        for client in list(self._clients):
            transport = client.writer.transport
            if transport.is_closing():
                continue
            if transport.get_write_buffer_size() > self.max_write_buffer:
                self.stats.slow_clients_dropped += 1
                log.warning("actuator client %s does not read its events; disconnecting it", client.name)
                transport.abort()
                continue
            client.writer.write(frame)


def _deg(cdeg: int | None) -> float | None:
    return None if cdeg is None else cdeg / 100.0


def _remove_stale_socket(path: str) -> None:
    """Remove a Unix socket file left by a dead server; refuse one a live server holds."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(mode):
        raise OSError(f"{path} exists and is not a socket")
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.connect(path)
    except (ConnectionRefusedError, FileNotFoundError):
        os.unlink(path)
        return
    finally:
        probe.close()
    raise OSError(f"{path}: another actuator server is listening there")
