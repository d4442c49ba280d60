"""Client of the actuator socket protocol: how a node's Layer 0 commands its drive (§4.2.2).

:class:`ActuatorClient` (asyncio) is what ``acn-node`` uses; :class:`SyncActuatorClient`
wraps it for scripts and ``acn ptz``. Both speak SI units and degrees and return
:class:`~acn_mw.layer0_sensing.drive.DriveState` snapshots; the wire's mm / centidegrees
stay inside.

Use::

    client = ActuatorClient("127.0.0.1:7600", request_timeout=5.0)
    await client.connect(retry_for=10.0)         # retries with backoff until the server is up
    client.on_event(lambda ev: print(ev.event, ev.state.orientation_deg))
    eta = await client.move_to(10.0, 20.0, 0.0, 90.0)   # s to the goal, or None
    state = await client.query()
    presets = await client.presets()                     # goto_preset(token), set_preset(name)
    event = await client.next_event(timeout=eta + 1)     # or: async for ev in client.events()
    await client.close()

Every request carries an id; replies are matched by id, so requests may overlap. A request
raises :class:`ActuatorError` (``code`` from the protocol, e.g. ``out_of_range``,
``auth``, ``device``) for an error reply, :class:`ActuatorTimeout` when no reply comes within
``request_timeout``, :class:`ActuatorConnectionError` when the link is down. After a lost
connection, call :meth:`ActuatorClient.connect` again.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass

from acn_mw.layer0_sensing import actuator_protocol as proto
from acn_mw.layer0_sensing.drive import DriveLimits, DriveState, Preset
from acn_mw.codec import DecodeError, EncodeError

log = logging.getLogger(__name__)


class ActuatorError(Exception):
    """An error reply (or a local failure) with the protocol's ``code``."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


class ActuatorTimeout(ActuatorError):
    def __init__(self, message: str):
        super().__init__("timeout", message)


class ActuatorConnectionError(ActuatorError):
    def __init__(self, message: str):
        super().__init__("unreachable", message)


@dataclass(frozen=True)
class ActuatorEvent:
    """A pushed event: ``moving``, ``arrived`` or ``stopped``, with the drive's state then;
    ``goal`` is the ``goal`` of the ``move_to`` whose motion it reports (None: another command's)."""

    event: str
    seq: int
    state: DriveState
    goal: int | None = None


def state_from_wire(msg: proto.Status | proto.Event) -> DriveState:
    """The protocol's state fields (mm, cdeg) → DriveState (m, °)."""
    return DriveState(
        driver=msg.driver, kind=msg.kind, x=msg.x_mm / 1000.0, y=msg.y_mm / 1000.0, z=msg.z_mm / 1000.0,
        orientation_deg=msg.orientation_cdeg / 100.0, pan_deg=msg.pan_cdeg / 100.0,
        tilt_deg=msg.tilt_cdeg / 100.0, zoom=msg.zoom, moving=msg.moving, arrived=msg.arrived,
        limits=DriveLimits(msg.pan_min_cdeg / 100.0, msg.pan_max_cdeg / 100.0, msg.tilt_min_cdeg / 100.0,
                           msg.tilt_max_cdeg / 100.0, msg.zoom_min, msg.zoom_max),
        vx=msg.vx_mm_s / 1000.0, vy=msg.vy_mm_s / 1000.0,
    )


def _cdeg(value: float | None) -> int | None:
    return None if value is None else int(round(value * 100.0))


def _deg(cdeg: int | None) -> float | None:
    return None if cdeg is None else cdeg / 100.0


def _mm(value: float) -> int:
    return int(round(value * 1000.0))


class ActuatorClient:
    """asyncio client of one actuator server (TCP ``HOST:PORT`` or a Unix socket path)."""

    def __init__(self, address: str | proto.Address, *, request_timeout: float = 5.0, event_queue: int = 256,
                 token: str | None = None):
        self.address = address if isinstance(address, proto.Address) else proto.parse_address(address)
        self.token = token
        """Sent as the first request of every TCP connection (a server started with a token)."""
        self.request_timeout = request_timeout
        self.bad_frames = 0
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._read_task: asyncio.Task | None = None
        self._pending: dict[int, asyncio.Future] = {}
        self._next_id = 1
        self._callbacks: list[Callable[[ActuatorEvent], None]] = []
        self._events: asyncio.Queue[ActuatorEvent | None] = asyncio.Queue(maxsize=event_queue)
        self.observe: Callable[[str, float, str | None], None] | None = None
        """Told of every request: (op, seconds to the reply, None or the failure — an error code,
        ``timeout`` or ``lost``), e.g. for the node's drive latency metrics."""

    @property
    def connected(self) -> bool:
        return self._read_task is not None and not self._read_task.done()

    async def connect(self, retry_for: float = 0.0, backoff: float = 0.05, max_backoff: float = 1.0) -> None:
        """Open the connection, retrying for up to ``retry_for`` s; ActuatorConnectionError if it fails.

        Does nothing while connected; after a lost connection it connects anew.
        """
        if self.connected:
            return
        loop = asyncio.get_running_loop()
        deadline = loop.time() + retry_for
        delay = backoff
        while True:
            try:
                if self.address.kind == "unix":
                    self._reader, self._writer = await asyncio.open_unix_connection(self.address.path)
                else:
                    self._reader, self._writer = await asyncio.open_connection(self.address.host, self.address.port)
                break
            except OSError as exc:
                if loop.time() + delay > deadline:
                    raise ActuatorConnectionError(f"cannot connect to actuator server {self.address}: "
                                                  f"{exc.strerror or exc}") from None
                await asyncio.sleep(delay)
                delay = min(delay * 2, max_backoff)
        for event in self.drain_events():  # drops the end marker of a former connection
            self._push(event)
        self._read_task = asyncio.create_task(self._read_loop())
        if self.token is not None and self.address.kind == "tcp":
            try:
                await self._command(lambda i: proto.Auth(i, self.token))
            except ActuatorError as exc:
                await self.close()
                raise ActuatorConnectionError(f"actuator server {self.address} refused the token: {exc}") from None

    async def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            with contextlib.suppress(Exception):
                await self._writer.wait_closed()
        if self._read_task is not None:
            self._read_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._read_task
        self._fail_pending("connection closed")

    # --- events -----------------------------------------------------------------------------

    def on_event(self, callback: Callable[[ActuatorEvent], None]) -> None:
        """Call ``callback(event)`` (in the event loop) for every pushed event."""
        self._callbacks.append(callback)

    async def next_event(self, timeout: float | None = None) -> ActuatorEvent:
        """The oldest event not yet taken; ActuatorTimeout if none comes in ``timeout`` s,
        ActuatorConnectionError once the connection is gone and no event is left."""
        if not self.connected and self._events.empty():
            raise ActuatorConnectionError(f"not connected to actuator server {self.address}")
        try:
            event = await asyncio.wait_for(self._events.get(), timeout)
        except TimeoutError:
            raise ActuatorTimeout(f"no event from {self.address} within {timeout:g} s") from None
        if event is None:
            raise ActuatorConnectionError(f"connection to actuator server {self.address} lost")
        return event

    def drain_events(self) -> list[ActuatorEvent]:
        """Take every event received so far."""
        out = []
        while not self._events.empty():
            event = self._events.get_nowait()
            if event is not None:
                out.append(event)
        return out

    async def events(self) -> AsyncIterator[ActuatorEvent]:
        """Iterate over pushed events as they come (oldest dropped if the queue overflows);
        the iteration ends when the connection is lost."""
        while self.connected or not self._events.empty():
            event = await self._events.get()
            if event is None:
                return
            yield event

    # --- commands ---------------------------------------------------------------------------

    async def move_to(self, x: float, y: float, z: float, orientation_deg: float,
                      goal: int | None = None, zoom: int | None = None) -> float | None:
        """Go to (x, y, z) m facing α (°), and zoom to ``zoom`` steps when given; returns the
        expected seconds to arrival. The events of this motion carry ``goal``."""
        return await self._command(lambda i: proto.MoveTo(i, _mm(x), _mm(y), _mm(z),
                                                          _cdeg(((orientation_deg + 180.0) % 360.0) - 180.0), goal,
                                                          zoom))

    async def absolute(self, pan: float | None = None, tilt: float | None = None,
                       zoom: int | None = None) -> float | None:
        return await self._command(lambda i: proto.Absolute(i, _cdeg(pan), _cdeg(tilt), zoom))

    async def relative(self, pan: float | None = None, tilt: float | None = None,
                       zoom: int | None = None) -> float | None:
        return await self._command(lambda i: proto.Relative(i, _cdeg(pan), _cdeg(tilt), zoom))

    async def continuous(self, pan_speed: int = 0, tilt_speed: int = 0, zoom_speed: int = 0) -> None:
        """Move at speeds in percent (−100 … 100) until ``stop``."""
        await self._command(lambda i: proto.Continuous(i, pan_speed, tilt_speed, zoom_speed))

    async def stop(self) -> float | None:
        return await self._command(lambda i: proto.Stop(i))

    async def query(self) -> DriveState:
        reply = await self._request(lambda i: proto.Query(i))
        return state_from_wire(reply)

    async def presets(self) -> list[Preset]:
        """The camera's stored presets (ActuatorError ``unsupported`` for a drive without any)."""
        reply = await self._request(lambda i: proto.Presets(i))
        if not isinstance(reply, proto.PresetList):
            raise ActuatorError("bad_request", f"unexpected reply {reply.OP!r} from {self.address}")
        return [Preset(p["token"], p["name"], _deg(p["pan_cdeg"]), _deg(p["tilt_cdeg"]), p["zoom"])
                for p in reply.presets]

    async def goto_preset(self, token: str) -> float | None:
        """Go to the preset ``token``; returns the expected seconds to arrival, or None."""
        return await self._command(lambda i: proto.GotoPreset(i, token))

    async def set_preset(self, name: str, token: str | None = None) -> str:
        """Store the current position as preset ``name`` (overwriting ``token``); its token."""
        reply = await self._request(lambda i: proto.SetPreset(i, name, token))
        if not isinstance(reply, proto.PresetSet):
            raise ActuatorError("bad_request", f"unexpected reply {reply.OP!r} from {self.address}")
        return reply.token

    async def _command(self, build) -> float | None:
        reply = await self._request(build)
        if not isinstance(reply, proto.Ok):
            raise ActuatorError("bad_request", f"unexpected reply {reply.OP!r} from {self.address}")
        return None if reply.eta_ms is None else reply.eta_ms / 1000.0

    async def _request(self, build) -> proto.ActuatorMessage:
        if not self.connected or self._writer is None:
            raise ActuatorConnectionError(f"not connected to actuator server {self.address}")
        request_id = self._next_id
        self._next_id = self._next_id % 0xFFFFFFFF + 1
        try:
            message = build(request_id)
        except EncodeError as exc:
            raise ActuatorError("out_of_range", str(exc)) from None
        loop = asyncio.get_running_loop()
        future = loop.create_future()
        self._pending[request_id] = future
        started = loop.time()
        try:
            self._writer.write(proto.encode_frame(message))
            await self._writer.drain()
            reply = await asyncio.wait_for(future, self.request_timeout)
        except TimeoutError:
            self._observed(message.OP, loop.time() - started, "timeout")
            raise ActuatorTimeout(f"{message.OP}: no reply from {self.address} within "
                                  f"{self.request_timeout:g} s") from None
        except ConnectionError as exc:
            self._observed(message.OP, loop.time() - started, "lost")
            raise ActuatorConnectionError(f"{message.OP}: connection to {self.address} lost ({exc})") from None
        except ActuatorConnectionError:  # the connection closed while waiting for the reply
            self._observed(message.OP, loop.time() - started, "lost")
            raise
        finally:
            self._pending.pop(request_id, None)
        self._observed(message.OP, loop.time() - started, reply.code if isinstance(reply, proto.Error) else None)
        if isinstance(reply, proto.Error):
            raise ActuatorError(reply.code, reply.message)
        return reply

    def _observed(self, op: str, seconds: float, failure: str | None) -> None:
        if self.observe is not None:
            self.observe(op, seconds, failure)

    # --- reading ----------------------------------------------------------------------------

    async def _read_loop(self) -> None:
        decoder = proto.FrameDecoder()
        warned = False
        try:
            while True:
                data = await self._reader.read(65536)
                if not data:
                    break
                for payload in decoder.feed(data):
                    try:
                        message = proto.decode_message(payload, proto.REPLIES)
                    except DecodeError as exc:
                        self.bad_frames += 1
                        if not warned:
                            warned = True
                            log.warning("bad frame from actuator server %s: %s", self.address, exc)
                        continue
                    self._deliver(message)
        except proto.FrameError as exc:
            log.warning("actuator server %s broke the framing: %s", self.address, exc)
        except ConnectionError:
            pass
        finally:
            self._fail_pending(f"connection to actuator server {self.address} lost")
            self._push(None)

    def _deliver(self, message: proto.ActuatorMessage) -> None:
        if isinstance(message, proto.Event):
            event = ActuatorEvent(message.event, message.seq, state_from_wire(message), message.goal)
            self._push(event)
            for callback in self._callbacks:
                try:
                    callback(event)
                except Exception:
                    log.exception("actuator event callback failed")
            return
        future = self._pending.get(message.id)
        if future is not None and not future.done():
            future.set_result(message)
        elif isinstance(message, proto.Error) and message.id == 0:
            log.warning("actuator server %s: %s", self.address, message.message)

    def _push(self, event: ActuatorEvent | None) -> None:
        if self._events.full():
            self._events.get_nowait()
        self._events.put_nowait(event)

    def _fail_pending(self, text: str) -> None:
        for future in self._pending.values():
            if not future.done():
                future.set_exception(ActuatorConnectionError(text))
        self._pending.clear()


class SyncActuatorClient:
    """Blocking wrapper of :class:`ActuatorClient` on a private event loop (for ``acn ptz``)."""

    def __init__(self, address: str, *, request_timeout: float = 5.0, connect_retry: float = 0.0,
                 token: str | None = None):
        self._loop = asyncio.new_event_loop()
        self._client = ActuatorClient(address, request_timeout=request_timeout, token=token)
        try:
            self._run(self._client.connect(retry_for=connect_retry))
        except BaseException:
            self._loop.close()
            raise

    def _run(self, coroutine):
        return self._loop.run_until_complete(coroutine)

    def __enter__(self) -> SyncActuatorClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if not self._loop.is_closed():
            self._run(self._client.close())
            self._loop.close()

    def move_to(self, x: float, y: float, z: float, orientation_deg: float, zoom: int | None = None) -> float | None:
        return self._run(self._client.move_to(x, y, z, orientation_deg, zoom=zoom))

    def absolute(self, pan=None, tilt=None, zoom=None) -> float | None:
        return self._run(self._client.absolute(pan, tilt, zoom))

    def relative(self, pan=None, tilt=None, zoom=None) -> float | None:
        return self._run(self._client.relative(pan, tilt, zoom))

    def continuous(self, pan_speed=0, tilt_speed=0, zoom_speed=0) -> None:
        self._run(self._client.continuous(pan_speed, tilt_speed, zoom_speed))

    def stop(self) -> float | None:
        return self._run(self._client.stop())

    def query(self) -> DriveState:
        return self._run(self._client.query())

    def presets(self) -> list[Preset]:
        return self._run(self._client.presets())

    def goto_preset(self, token: str) -> float | None:
        return self._run(self._client.goto_preset(token))

    def set_preset(self, name: str, token: str | None = None) -> str:
        return self._run(self._client.set_preset(name, token))

    def drain_events(self) -> list[ActuatorEvent]:
        return self._client.drain_events()

    def next_event(self, timeout: float | None = None) -> ActuatorEvent:
        return self._run(self._client.next_event(timeout))
