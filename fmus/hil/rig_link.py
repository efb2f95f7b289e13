"""The rig's end of the link: sessions, which commands it applies, and the latching watchdog.

The Python twin of fmus/hil/c/smsi_rig_link.c (same rules, same vectors): no sockets and no clock of
its own; the caller (the rig emulator, or a firmware's main loop) passes datagrams in, asks for the
reply, calls poll() every tick and applies `torque`.

Sessions. A HELLO (its header session field is the adapter's fresh random nonce) is answered by a
WELCOME that echoes the nonce and grants a new random session id; every later datagram of the session
carries that id, so nothing captured in an earlier session is accepted in this one. A HELLO is
  * `replayed` if its nonce was seen among the last 64 HELLOs (unless it retransmits the pending one,
    which is answered with the same WELCOME again);
  * answered BUSY (WELCOME with session 0, no session granted) while another session is active: a
    command was applied within the watchdog time and no fault is latched;
  * otherwise granted: the caller homes the rig (action "session"). With the HELLO_RESET_FAULT flag
    a latched fault is cleared, unless a limit switch is still pressed: the explicit reset.
A COMMAND is applied only if it is of the current session, new in the sequence window (window.py),
and not `late`: it echoes the header time of the newest rig datagram the adapter had accepted, and
that echo must be from this session and at most the watchdog time old on the rig's own clock. So a
command held up in the network, or sent by an adapter that has heard nothing from the rig for the
watchdog time, is never applied. A BYE ends the session: torque zero, watchdog disarmed, no fault.

Watchdog. Once a session has applied a command, poll(now) latches FAULT_WATCHDOG when no command was
applied for the watchdog time: torque zero, and it stays zero whatever arrives later, until a HELLO
with HELLO_RESET_FAULT (a new session) clears it. latch() is how the caller latches its own faults
(limit switch, shutdown); every REPORT carries the fault.
"""
from __future__ import annotations

import secrets
import time
from collections import deque

from . import protocol as p
from .window import Counters, SequenceWindow

IDLE, PENDING, ACTIVE, CLOSED = "idle", "pending", "active", "closed"
HELLO_MEMORY = 64


class RigLink:
    """The rig's link state; see the module docstring."""

    def __init__(self, key: bytes, *, tick_ns: int, watchdog_ns: int, clock=time.monotonic_ns,
                 new_session_id=None):
        self.key = key
        self.tick_ns = int(tick_ns)
        self.watchdog_ns = int(watchdog_ns)
        self.clock = clock
        self._new_session_id = new_session_id or (lambda: secrets.randbits(64) or 1)
        self.counters = Counters()
        self.state = IDLE
        self.session = 0
        self.session_start_ns = 0        # clock at the WELCOME: rig time 0 of the session
        self.hello_nonce = 0
        self.window: SequenceWindow | None = None
        self.recent_hellos: deque[int] = deque(maxlen=HELLO_MEMORY)
        self.sequence = 0                # of the rig's own datagrams, never reset
        self.command_torque = 0.0
        self.command_seq = 0             # sequence of the command being applied (0: none)
        self.command_time = 0.0          # its sim_time (for the rig's trace)
        self.last_applied_ns = 0         # clock when a command was last applied (the watchdog's)
        self.fault = p.FAULT_NONE
        self.fault_time_ns = 0           # the rig's clock (that of header time stamps) when it latched
        self.last_drop = ""              # reason of the last dropped datagram
        self._ack = (0, 0, 0)            # (seq, header time, clock at receipt) of the datagram to answer
        self._reply = "report"           # what reply() builds: 'welcome', 'busy' or 'report'
        self._busy = (0, (0, 0, 0))      # (nonce, ack) of a HELLO answered BUSY
        # the latest sample, set by the caller every tick (set_sample)
        self.sample_time_ns = 0
        self.sample_taken_ns = 0
        self.sample = (0.0, 0.0, 0.0, 0.0, 0.0)   # hub_angle, hub_rate, tip_deflection, tip_arc, applied
        self.sample_status = 0                    # STATUS_LIMIT / STATUS_SATURATED bits

    # -- what the rig applies --------------------------------------------------------------------------
    @property
    def torque(self) -> float:
        """The commanded torque to apply now: zero unless a session is active and no fault is latched."""
        return self.command_torque if self.state == ACTIVE and self.fault == p.FAULT_NONE else 0.0

    def set_sample(self, sample_time_ns: int, taken_ns: int, hub_angle: float, hub_rate: float,
                   tip_deflection: float, tip_arc: float, applied_torque: float, status: int = 0) -> None:
        self.sample_time_ns, self.sample_taken_ns = int(sample_time_ns), int(taken_ns)
        self.sample = (hub_angle, hub_rate, tip_deflection, tip_arc, applied_torque)
        self.sample_status = status & (p.STATUS_LIMIT | p.STATUS_SATURATED)

    # -- faults ----------------------------------------------------------------------------------------
    def poll(self, now_ns: int) -> bool:
        """The watchdog: True if it latched a fault now (tell the peer: report())."""
        if (self.state == ACTIVE and self.fault == p.FAULT_NONE
                and now_ns - self.last_applied_ns > self.watchdog_ns):
            self.latch(p.FAULT_WATCHDOG, now_ns)
            return True
        return False

    def latch(self, code: int, now_ns: int) -> None:
        """Latch a fault (the first one stays): torque zero until an explicit reset."""
        if self.fault == p.FAULT_NONE:
            self.fault, self.fault_time_ns = code, int(now_ns)

    # -- receiving -------------------------------------------------------------------------------------
    def receive(self, data: bytes, now_ns: int) -> str:
        """Screen one datagram; the action: 'dropped' (see last_drop), 'session' (granted: home the
        rig, set the sample, then reply), 'retry', 'busy', 'command', 'bye' (reply to each)."""
        c = self.counters
        c.received += 1
        try:
            d = p.decode(self.key, data)
        except p.Dropped as e:
            return self._drop(e.reason)
        h = d.header
        if h.type not in p.FROM_ADAPTER:
            return self._drop("malformed")
        if h.type == p.HELLO:
            return self._hello(d, now_ns)
        if self.state not in (PENDING, ACTIVE) or h.session != self.session:
            return self._drop("wrong_session")
        verdict = self.window.verdict(h.sequence)
        if verdict:
            return self._drop(verdict)
        if h.type == p.COMMAND:
            echo = d.body.echo_time_ns
            if echo > now_ns or echo < self.session_start_ns:
                return self._drop("malformed")
            if now_ns - echo > self.watchdog_ns:
                return self._drop("late")
        c.lost += self.window.accept(h.sequence)
        self._answer(h, now_ns, "report")
        if h.type == p.BYE:
            self.state = CLOSED
            self.command_torque, self.command_seq = 0.0, 0
            return "bye"
        self.state = ACTIVE
        self.command_torque, self.command_seq, self.command_time = d.body.torque, h.sequence, d.body.sim_time
        self.last_applied_ns = now_ns
        return "command"

    def _drop(self, reason: str) -> str:
        self.counters.drop(reason)
        self.last_drop = reason
        return "dropped"

    def _hello(self, d: p.Datagram, now_ns: int) -> str:
        h = d.header
        nonce = h.session
        if self.state == PENDING and nonce == self.hello_nonce:      # a retransmission of the pending one
            verdict = self.window.verdict(h.sequence)
            if verdict:
                return self._drop(verdict)
            self.window.accept(h.sequence)
            self._answer(h, now_ns, "welcome")
            return "retry"
        if nonce in self.recent_hellos:
            return self._drop("replayed")
        self.recent_hellos.append(nonce)
        if (self.state == ACTIVE and self.fault == p.FAULT_NONE
                and now_ns - self.last_applied_ns <= self.watchdog_ns):
            self._busy = (nonce, (h.sequence, h.time_ns, now_ns))     # the active session's ack stays
            self._reply = "busy"
            return "busy"
        self._answer(h, now_ns, "welcome")
        if d.body.flags & p.HELLO_RESET_FAULT and not self.sample_status & p.STATUS_LIMIT:
            self.fault, self.fault_time_ns = p.FAULT_NONE, 0
        self.state = PENDING
        self.session = self._new_session_id()
        self.session_start_ns = now_ns
        self.hello_nonce = nonce
        self.window = SequenceWindow(h.sequence)
        self.command_torque, self.command_seq = 0.0, 0
        return "session"

    def _answer(self, h: p.Header, now_ns: int, kind: str) -> None:
        self._ack = (h.sequence, h.time_ns, now_ns)
        self._reply = kind

    # -- replying --------------------------------------------------------------------------------------
    def reply(self) -> bytes:
        """The answer to the datagram last accepted: WELCOME to a HELLO, REPORT otherwise."""
        if self._reply == "report":
            return self.report()
        return self._welcome(busy=self._reply == "busy")

    def report(self) -> bytes:
        """A REPORT of the latest sample, the status, the fault and the counters (also unsolicited,
        when a fault latches)."""
        now = self._count_sent()
        return self._encode(p.Report(**self._report_fields(now, self._ack)), self.session, now)

    def _welcome(self, busy: bool) -> bytes:
        now = self._count_sent()
        nonce, ack = self._busy if busy else (self.hello_nonce, self._ack)
        fields = self._report_fields(now, ack)
        if busy:
            fields["status"] = (fields["status"] & ~p.STATUS_ACTIVE) | p.STATUS_BUSY
        body = p.Welcome(nonce, self.tick_ns, self.watchdog_ns // 1000, p.Report(**fields))
        return self._encode(body, 0 if busy else self.session, now)

    def _count_sent(self) -> int:
        """Number the datagram about to be built (its counters include it); the clock for its header."""
        self.sequence += 1
        self.counters.sent += 1
        return self.clock()

    def _encode(self, body, session: int, now: int) -> bytes:
        return p.encode(self.key, body, session=session, sequence=self.sequence, time_ns=now)

    def _report_fields(self, now: int, ack) -> dict:
        seq, ack_time, received = ack
        status = self.sample_status
        if self.state == ACTIVE:
            status |= p.STATUS_ACTIVE
        if self.state == CLOSED:
            status |= p.STATUS_CLOSED
        if self.fault:
            status |= p.STATUS_FAULT
        return dict(ack_seq=seq, ack_time_ns=ack_time, dwell_ns=max(0, now - received) if seq else 0,
                    sample_age_ns=max(0, now - self.sample_taken_ns), sample_time_ns=self.sample_time_ns,
                    status=status, fault=self.fault, fault_time_ns=self.fault_time_ns,
                    hub_angle=self.sample[0], hub_rate=self.sample[1], tip_deflection=self.sample[2],
                    tip_arc=self.sample[3], applied_torque=self.sample[4], counters=self.counters.as_tuple())
