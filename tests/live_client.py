"""A Foxglove WebSocket client for the live-view tests (the `websockets` package), speaking the protocol
as the Foxglove app does: subprotocol foxglove.sdk.v1 (or foxglove.websocket.v1), `serverInfo` and
`advertise` as JSON text, `subscribe` sent back, messages as binary frames
(opcode 0x01, u32 subscription id, u64 log time in ns, little-endian, then the payload).

    with Client(port) as c:          # connects (in its thread, trying again while refused), subscribes
                                     # to everything advertised, reads
        ...
    c.channels                       # topic -> the advertised channel (id, encoding, schemaName, schema)
    c.messages                       # [(topic, log_time_ns, payload bytes)], in arrival order

Client(port, read=False): subscribes, then never reads again (a small receive buffer, so the server
sees the backlog at once). Everything it starts it stops on exit, also when a test fails.
"""
from __future__ import annotations

import contextlib
import json
import socket
import struct
import threading
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01


class Client:
    def __init__(self, port: int, host: str = "127.0.0.1", read: bool = True, topics=None, timeout: float = 10.0):
        self.channels: dict[str, dict] = {}
        self.messages: list[tuple[str, int, bytes]] = []
        self.server_info: dict | None = None
        self.closed_by_server = False
        self.error: BaseException | None = None
        self._topics = topics
        self._subscriptions: dict[int, str] = {}
        self._next_sub = 1
        self._read = read
        self._subscribed = threading.Event()
        self._connected = threading.Event()
        self._address, self._timeout = (host, port), timeout
        self._exit = contextlib.ExitStack()
        self.ws = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="foxglove-test-client", daemon=True)
        self._thread.start()

    def _connect(self) -> bool:
        """Connect, trying again while the server refuses (it serves once the run's channels exist)."""
        end = time.monotonic() + self._timeout
        while not self._stop.is_set():
            try:
                sock = socket.create_connection(self._address, timeout=self._timeout)
            except ConnectionRefusedError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.01)
                continue
            if not self._read:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            host, port = self._address
            self.ws = self._exit.enter_context(connect(
                f"ws://{host}:{port}", sock=sock, subprotocols=SUBPROTOCOLS, open_timeout=self._timeout,
                max_queue=1 if not self._read else 4096, compression=None))
            self._connected.set()
            return True
        return False

    # -- the protocol ------------------------------------------------------------------------------
    def _subscribe(self, channels) -> None:
        subs = []
        for ch in channels:
            if self._topics is not None and ch["topic"] not in self._topics:
                continue
            sid = self._next_sub
            self._next_sub += 1
            self._subscriptions[sid] = ch["topic"]
            subs.append({"id": sid, "channelId": ch["id"]})
        if subs:
            self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            self._subscribed.set()

    def _handle(self, frame) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                for ch in msg["channels"]:
                    self.channels[ch["topic"]] = ch
                self._subscribe(msg["channels"])
            elif msg["op"] == "unadvertise":
                for topic, ch in list(self.channels.items()):
                    if ch["id"] in msg["channelIds"]:
                        ch["unadvertised"] = True
            return
        if frame[0] == MESSAGE_DATA:
            sid, log_time = struct.unpack_from("<IQ", frame, 1)
            self.messages.append((self._subscriptions[sid], log_time, bytes(frame[13:])))

    def _run(self) -> None:
        try:
            if not self._connect():
                return
            while not self._stop.is_set():
                if not self._read and self._subscribed.is_set():
                    self._stop.wait(0.05)                  # subscribed: never read again
                    continue
                try:
                    frame = self.ws.recv(timeout=0.05)
                except TimeoutError:
                    continue
                self._handle(frame)
        except ConnectionClosed:
            self.closed_by_server = not self._stop.is_set()
        except BaseException as e:  # reported by the test through .error
            self.error = e

    # -- the test's side ---------------------------------------------------------------------------
    def wait_subscribed(self, timeout: float = 20.0) -> None:
        assert self._subscribed.wait(timeout), "no channel advertised in time"

    def wait_messages(self, n: int, timeout: float = 20.0) -> None:
        end = time.monotonic() + timeout
        while len(self.messages) < n:
            assert time.monotonic() < end, f"only {len(self.messages)} messages of {n} in {timeout} s"
            time.sleep(0.01)

    def wait_closed(self, timeout: float = 20.0) -> None:
        self._thread.join(timeout)
        assert not self._thread.is_alive(), "the server did not close the connection"

    def close(self) -> None:
        self._stop.set()
        self._thread.join(10)
        try:
            self._exit.close()
        except Exception:  # already gone
            pass

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def decoded(self, topic: str) -> list[tuple[int, dict]]:
        return [(t, json.loads(p)) for tp, t, p in self.messages if tp == topic]
