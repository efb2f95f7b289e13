"""Which authentic datagrams a receiver applies: the sequence window and the drop counters.

A datagram that decodes (protocol.decode: framing and tag) is applied only if it also belongs to the
receiver's session (else `wrong_session`) and its sequence number is new:

    seq >  newest accepted                        new: accepted (the gap, if any, counts as `lost`)
    seq == a number accepted in the last 64       `duplicate`
    seq <= newest, not accepted, within 64        `out_of_order`: it arrived after a newer one, and an
                                                  older torque or measurement is never applied after a
                                                  newer one
    seq <= newest - 64                            `replayed`: too old to be anything but a replay

(The RFC 4303 anti-replay window, with the reasons told apart.) Lateness (`late`) is decided by each
side from an echo of its own clock, never from the peer's (adapter.py, rig_link.py).
"""
from __future__ import annotations

from .protocol import COUNTER_NAMES, DROP_REASONS

WINDOW = 64
_MASK = (1 << WINDOW) - 1


class SequenceWindow:
    """The sequence numbers accepted from one sender in one session."""

    __slots__ = ("newest", "seen")

    def __init__(self, newest: int):
        self.newest = newest          # the handshake datagram's sequence number
        self.seen = 1                 # bit d: newest - d was accepted

    def verdict(self, seq: int) -> str | None:
        """None if `seq` is new, else the drop reason (see the module docstring)."""
        if seq > self.newest:
            return None
        d = self.newest - seq
        if d >= WINDOW:
            return "replayed"
        return "duplicate" if (self.seen >> d) & 1 else "out_of_order"

    def accept(self, seq: int) -> int:
        """Record `seq` as accepted (a verdict of None); returns how many numbers it skipped (lost)."""
        if seq > self.newest:
            shift = seq - self.newest
            self.seen = ((self.seen << shift) | 1) & _MASK if shift < WINDOW else 1
            skipped = shift - 1
            self.newest = seq
            return skipped
        self.seen |= 1 << (self.newest - seq)
        return 0


class Counters:
    """Datagrams sent, received (all that reached the socket), lost, and dropped by reason."""

    __slots__ = COUNTER_NAMES

    def __init__(self):
        for name in COUNTER_NAMES:
            setattr(self, name, 0)

    def drop(self, reason: str) -> None:
        setattr(self, reason, getattr(self, reason) + 1)

    @property
    def dropped(self) -> int:
        return sum(getattr(self, r) for r in DROP_REASONS)

    def as_tuple(self) -> tuple[int, ...]:
        return tuple(getattr(self, n) for n in COUNTER_NAMES)

    def as_dict(self) -> dict:
        """{'sent', 'received', 'lost', 'dropped': {reason: n}} (what summary.json shows)."""
        return counter_dict_of(self.as_tuple())


def counter_dict_of(values) -> dict:
    """The summary form of counters given in COUNTER_NAMES order (e.g. a REPORT's)."""
    v = dict(zip(COUNTER_NAMES, (int(x) for x in values)))
    return {"sent": v["sent"], "received": v["received"], "lost": v["lost"],
            "dropped": {r: v[r] for r in DROP_REASONS}}


SIDES = ("adapter", "rig")


def counter_output(side: str, name: str) -> str:
    """The hil FMU's output carrying one counter of one side: 'adapter_sent', 'rig_bad_tag', ..."""
    return f"{side}_{name}"
