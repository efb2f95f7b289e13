"""The rig's end of the link: the challenge handshake, which commands it applies, the latching watchdog.

The Python twin of fmus/hil/c/smsi_rig_link.c (same rules, same vectors): no sockets and no clock of
its own; the caller (the rig emulator, or a firmware's main loop) passes datagrams in, asks for the
reply, calls poll() every tick and applies `torque`.

Handshake (protocol version 2). Nothing a replay can produce completes it:
  HELLO (nonce Na, tagged with the hello key)  ->  WELCOME (the rig's fresh random nonce Nr, tagged
  with the rig key of (Na, Nr)): a challenge, no session yet; at most PENDING_MAX are remembered, each
  for PENDING_NS  ->  START (session field Nr, tagged with the adapter key of (Na, Nr), echoing the
  WELCOME's time stamp): only this grants the session (action "session": home the rig). Only a START
  can carry the fault reset, and only a START that answers a challenge of this run of the rig can be
  authentic, so a recorded HELLO or START never clears a fault, however often it is replayed.
A HELLO is answered by a WELCOME of the same size (never larger: no reflection gain), BUSY while
another session is live (a command applied within the watchdog time, no fault latched); a START
arriving while another session is live gets a REPORT with BUSY. A retransmitted START of the current
session (no command yet) is answered again ("retry").

Commands. A COMMAND is applied only if it is of the current session, new in the sequence window
(window.py), and not `late`: its age on the rig's clock is at most `max_age`. The age is its send time
(the header's, the adapter's clock) mapped to the rig's clock by the offset the handshake measured:
the START was sent after the WELCOME, so offset >= WELCOME time - START time, a lower bound, which
makes the estimated age an upper bound of the true one (over by at most the handshake's round trip).
Every command tightens the bound the same way (echo - send time), and an old bound is lowered by
DRIFT_PPM of the time since, for clocks that run apart. A command also counts as late if the rig
datagram it echoes is older than the watchdog time (an adapter that heard nothing for that long).
A late command is never applied, but (authentic and new in the window) it is answered by a REPORT
with STATUS_LATE: the adapter counts a miss and echoes the fresh time stamp, which tightens the bound,
so a session whose handshake happened to be slow (a loose bound) recovers.
A BYE ends the session: torque zero, watchdog disarmed, no fault.

Watchdog. Once a session has applied a command, poll(now) latches FAULT_WATCHDOG when no command was
applied for the watchdog time: torque zero, and it stays zero whatever arrives later, until a START
with START_RESET_FAULT clears it (not while a limit switch is pressed). latch() is how the caller
latches its own faults (limit switch, shutdown). What persists: the caller keeps `fault` across its
own restarts (the emulator in its latch file) and passes it back to the constructor.
"""
from __future__ import annotations

import secrets
import time
from dataclasses import dataclass

from . import protocol as p
from .window import Counters, SequenceWindow

IDLE, ACTIVE, CLOSED = "idle", "active", "closed"
PENDING_MAX = 4                       # challenges remembered at once (the oldest is forgotten first)
PENDING_NS = 2_000_000_000            # how long a challenge can be answered by a START
DRIFT_PPM = 100                       # how fast the two clocks may run apart (crystals: tens of ppm)


@dataclass
class _Challenge:
    adapter_nonce: int
    rig_nonce: int
    keys: p.SessionKeys
    welcome_ns: int                   # the WELCOME's header time (the START must echo it)


class RigLink:
    """The rig's link state; see the module docstring."""

    def __init__(self, key: bytes, *, tick_ns: int, watchdog_ns: int, max_age_ns: int, clock=time.monotonic_ns,
                 new_nonce=None, fault: int = p.FAULT_NONE):
        if not 0 < max_age_ns < watchdog_ns:
            raise ValueError(f"max_age {max_age_ns} ns must be positive and shorter than the watchdog "
                             f"{watchdog_ns} ns")
        self.key = key
        self.hello_key = p.hello_key(key)
        self.tick_ns = int(tick_ns)
        self.watchdog_ns = int(watchdog_ns)
        self.max_age_ns = int(max_age_ns)
        self.clock = clock
        self._new_nonce = new_nonce or (lambda: secrets.randbits(64))
        self.counters = Counters()
        self.state = IDLE
        self.session = 0                 # the granted session's Nr (0: none yet)
        self.keys: p.SessionKeys | None = None
        self.session_start_ns = 0        # clock at the START: rig time 0 of the session
        self.window: SequenceWindow | None = None
        self.pending: list[_Challenge] = []
        self.sequence = 0                # of the rig's own datagrams, never reset
        self.command_torque = 0.0
        self.command_seq = 0             # sequence of the command being applied (0: none)
        self.command_time = 0.0          # its sim_time (for the rig's trace)
        self.command_age_ns = 0          # its age when applied, as the rig estimated it (an upper bound)
        self.armed = False               # a command of this session was applied: the watchdog runs
        self.last_applied_ns = 0         # clock when a command was last applied (the watchdog's)
        self._age = 0
        self._offset = (0, 0)            # (lower bound of rig clock - adapter clock, clock when measured)
        self.fault = int(fault)
        self.fault_time_ns = 0           # the rig's clock when it latched (0: restored from an earlier run)
        self.last_drop = ""              # reason of the last dropped datagram
        self._ack = (0, 0, 0)            # (seq, header time, clock at receipt) of the datagram to answer
        self._reply = None               # what reply() builds: ('welcome', challenge, busy), ('report', busy)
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
        if (self.state == ACTIVE and self.armed and self.fault == p.FAULT_NONE
                and now_ns - self.last_applied_ns > self.watchdog_ns):
            return self.latch(p.FAULT_WATCHDOG, now_ns)
        return False

    def latch(self, code: int, now_ns: int) -> bool:
        """Latch a fault (the first one stays): torque zero until an explicit reset. True if it latched
        now, False if a fault was latched already."""
        if self.fault != p.FAULT_NONE:
            return False
        self.fault, self.fault_time_ns = code, int(now_ns)
        return True

    def busy(self, now_ns: int) -> bool:
        """True while a session is live: it applied a command within the watchdog time and no fault is
        latched. (A granted session with no command yet can be taken over, but only by a START: only a
        holder of the key.)"""
        return (self.state == ACTIVE and self.armed and self.fault == p.FAULT_NONE
                and now_ns - self.last_applied_ns <= self.watchdog_ns)

    # -- receiving -------------------------------------------------------------------------------------
    def receive(self, data: bytes, now_ns: int) -> str:
        """Screen one datagram; the action: 'dropped' (see last_drop), 'welcome' (a challenge), 'busy',
        'session' (granted: home the rig, set the sample, then reply), 'retry', 'command', 'late' (a
        command of the session too old to apply: counted as late, answered), 'bye' (reply to each but
        'dropped')."""
        self.counters.received += 1
        try:
            h = p.peek(data)
        except p.Dropped as e:
            return self._drop(e.reason)
        if h.type not in p.FROM_ADAPTER:
            return self._drop("malformed")
        if h.type == p.HELLO:
            return self._hello(data, now_ns)
        if h.type == p.START and not (self.state == ACTIVE and h.session == self.session):
            return self._start(data, h, now_ns)
        if self.state != ACTIVE or h.session != self.session:
            return self._drop("wrong_session")
        try:
            d = p.decode(self.keys.adapter, data)
        except p.Dropped as e:
            return self._drop(e.reason)
        if d.type == p.START and self.armed:          # the session is under way: a START is stale
            return self._drop("replayed")
        verdict = self.window.verdict(h.sequence)
        if verdict:
            return self._drop(verdict)
        late = False
        if d.type == p.COMMAND:
            why = self._stale(d, now_ns)
            if why == "late":
                late = True
            elif why:
                return self._drop(why)
        self.counters.lost += self.window.accept(h.sequence)
        self._answer(h, now_ns)
        self._reply = ("report", late)
        if late:                                       # counted, answered with STATUS_LATE, not applied
            self._drop("late")
            return "late"
        if d.type == p.START:
            return "retry"
        if d.type == p.BYE:
            self.state = CLOSED
            self.command_torque, self.command_seq = 0.0, 0
            return "bye"
        self.command_torque, self.command_seq, self.command_time = d.body.torque, h.sequence, d.body.sim_time
        self.command_age_ns = self._age
        self.last_applied_ns = now_ns
        self.armed = True
        return "command"

    def _stale(self, d: p.Datagram, now_ns: int) -> str:
        """'' if the command is fresh enough to apply, else the drop reason ('late' or 'malformed')."""
        echo, sent = d.body.echo_time_ns, d.header.time_ns
        if echo > now_ns or echo < self.session_start_ns:
            return "malformed"
        bound, measured = self._offset
        bound -= (now_ns - measured) * DRIFT_PPM // 1_000_000       # clocks may have run apart since
        if echo - sent > bound:                                     # this command proves a tighter one
            bound = echo - sent
            self._offset = (bound, now_ns)
        age = now_ns - (sent + bound)
        self._age = age
        if age < 0:
            return "malformed"                                      # sent after it arrived: impossible
        if age > self.max_age_ns or now_ns - echo > self.watchdog_ns:
            return "late"
        return ""

    def _drop(self, reason: str) -> str:
        self.counters.drop(reason)
        self.last_drop = reason
        return "dropped"

    def _hello(self, data: bytes, now_ns: int) -> str:
        try:
            d = p.decode(self.hello_key, data)
        except p.Dropped as e:
            return self._drop(e.reason)
        rig_nonce = 0
        while not rig_nonce:                           # never a session id of 0
            rig_nonce = self._new_nonce()
        c = _Challenge(d.header.session, rig_nonce, p.session_keys(self.key, d.header.session, rig_nonce), 0)
        busy = self.busy(now_ns)
        self._reply = ("welcome", c, busy)
        if busy:
            return "busy"
        self.pending = [x for x in self.pending if now_ns - x.welcome_ns <= PENDING_NS][-(PENDING_MAX - 1):]
        self.pending.append(c)
        c.welcome_ns = now_ns                          # provisional: reply() sets the WELCOME's own stamp
        return "welcome"

    def _start(self, data: bytes, h: p.Header, now_ns: int) -> str:
        c = next((x for x in self.pending if x.rig_nonce == h.session), None)
        if c is None or now_ns - c.welcome_ns > PENDING_NS:
            return self._drop("wrong_session")
        try:
            d = p.decode(c.keys.adapter, data)
        except p.Dropped as e:
            return self._drop(e.reason)
        if d.body.echo_time_ns != c.welcome_ns:
            return self._drop("malformed")
        self.pending.remove(c)
        if self.busy(now_ns):                          # the live session's own ack stays as it is
            self._reply = ("report_busy", c, (h.sequence, h.time_ns, now_ns))
            return "busy"
        self._answer(h, now_ns)
        if d.body.flags & p.START_RESET_FAULT and not self.sample_status & p.STATUS_LIMIT:
            self.fault, self.fault_time_ns = p.FAULT_NONE, 0
        self.pending.clear()
        self.state = ACTIVE
        self.session, self.keys = c.rig_nonce, c.keys
        self.session_start_ns = now_ns
        self.window = SequenceWindow(h.sequence)
        self._offset = (c.welcome_ns - h.time_ns, now_ns)
        self.command_torque, self.command_seq, self.armed = 0.0, 0, False
        self._reply = ("report", False)
        return "session"

    def _answer(self, h: p.Header, now_ns: int) -> None:
        self._ack = (h.sequence, h.time_ns, now_ns)

    # -- replying --------------------------------------------------------------------------------------
    def reply(self) -> bytes:
        """The answer to the datagram last screened: WELCOME to a HELLO, REPORT otherwise."""
        kind = self._reply
        if kind[0] == "welcome":
            return self._welcome(kind[1], kind[2])
        if kind[0] == "report_busy":
            c = kind[1]
            now = self._count_sent()
            fields = self._report_fields(now, kind[2])
            fields["status"] = (fields["status"] & ~p.STATUS_ACTIVE) | p.STATUS_BUSY
            return p.encode(c.keys.rig, p.Report(**fields), session=c.rig_nonce, sequence=self.sequence,
                            time_ns=now)
        return self.report(late=kind[1])

    def report(self, late: bool = False) -> bytes:
        """A REPORT of the latest sample, the status, the fault and the counters (also unsolicited,
        when a fault latches); of the current session, b"" if none was ever granted. `late`: it
        answers a command dropped as late (STATUS_LATE)."""
        if self.keys is None:
            return b""                                 # no session was ever granted: nobody to tell
        now = self._count_sent()
        fields = self._report_fields(now, self._ack)
        if late:
            fields["status"] |= p.STATUS_LATE
        return p.encode(self.keys.rig, p.Report(**fields), session=self.session, sequence=self.sequence, time_ns=now)

    def _welcome(self, c: _Challenge, busy: bool) -> bytes:
        now = self._count_sent()
        c.welcome_ns = now
        status = (self.sample_status & p.STATUS_LIMIT) | (p.STATUS_FAULT if self.fault else 0) | \
            (p.STATUS_BUSY if busy else 0)
        body = p.Welcome(c.adapter_nonce, self.tick_ns, self.watchdog_ns // 1000, self.max_age_ns // 1000, status,
                         self.fault, self.fault_time_ns)
        return p.encode(c.keys.rig, body, session=c.rig_nonce, sequence=self.sequence, time_ns=now)

    def _count_sent(self) -> int:
        """Number the datagram about to be built (its counters include it); the clock for its header."""
        self.sequence += 1
        self.counters.sent += 1
        return self.clock()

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
