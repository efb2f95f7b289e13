"""Reads tests/fixtures/hil_vectors.txt (format: tests/hil_make_vectors.py) and runs it against the Python side.

The C side reads the same file in tests/c/hil_vectors.c; both report a failure as 'NAME: what'.
"""
from __future__ import annotations

from pathlib import Path

from smsi.fmus.hil import protocol as p
from smsi.fmus.hil.rig_link import RigLink

VECTORS = Path(__file__).resolve().parent / "fixtures" / "hil_vectors.txt"


def statements(path=VECTORS):
    for line in Path(path).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            yield line.split()


def unhex(token: str) -> bytes:
    return b"" if token == "-" else bytes.fromhex(token)


def blocks(path=VECTORS):
    """('sha256' | 'sha256_repeat' | 'hmac' | 'hkdf' | 'keys', tokens) lines and ('case' | 'script', name,
    [tokens...])."""
    current = None
    for t in statements(path):
        if t[0] in ("case", "script"):
            current = (t[0], t[1], [])
        elif t[0] == "end":
            yield current
            current = None
        elif current is not None:
            current[2].append(t)
        else:
            yield (t[0], t[1:])


def _value(datagram, name):
    if name == "counters":
        return datagram.body.counters
    return getattr(datagram.body, name)


def run_case(name, lines) -> list[str]:
    """Problems with one codec case (empty: it passes)."""
    spec = {t[0]: t[1:] for t in lines if t[0] != "field"}
    fields = [t[1:] for t in lines if t[0] == "field"]
    key, data, want = unhex(spec["key"][0]), unhex(spec["bytes"][0]), spec["result"][0]
    try:
        d = p.decode(key, data)
        got = "ok"
    except p.Dropped as e:
        d, got = None, e.reason
    if got != want:
        return [f"{name}: decoded {got}, expected {want}"]
    if d is None:
        return []
    problems = []
    h = d.header
    head = tuple(int(x) for x in spec["header"])
    if (h.type, h.session, h.sequence, h.time_ns, h.payload_length) != head:
        problems.append(f"{name}: header {h}, expected {head}")
    for f in fields:
        value = _value(d, f[0])
        expected = tuple(int(x) for x in f[1:]) if f[0] == "counters" else (
            float(f[1]) if isinstance(value, float) else int(f[1]))
        if value != expected:
            problems.append(f"{name}: field {f[0]} = {value!r}, expected {expected!r}")
    again = p.encode(key, d.body, session=h.session, sequence=h.sequence, time_ns=h.time_ns)
    if again != data:
        problems.append(f"{name}: re-encoding gives other bytes")
    return problems


class _Clock:
    now = 0

    def __call__(self):
        return self.now


def run_script(name, lines) -> list[str]:
    """Problems with one rig script (empty: it passes)."""
    clock = _Clock()
    link = None
    key = b""
    nonces: list[int] = []
    hello_of: dict[int, int] = {}        # rig nonce -> the adapter nonce its WELCOME answered
    problems = []
    for n, t in enumerate(lines, 1):
        where = f"{name} step {n} ({t[0]})"
        op = t[0]
        if op == "key":
            key = unhex(t[1])
        elif op == "nonces":
            nonces = [int(x) for x in t[1:]]
        elif op == "rig":
            link = RigLink(key, tick_ns=int(t[1]), watchdog_ns=int(t[2]), max_age_ns=int(t[3]), clock=clock,
                           new_nonce=lambda: nonces.pop(0), fault=int(t[4]))
        elif op == "sample":
            link.set_sample(int(t[1]), int(t[2]), *(float(x) for x in t[3:8]), int(t[8]))
        elif op == "recv":
            clock.now = int(t[1])
            action = link.receive(unhex(t[2]), clock.now)
            want = t[3]
            if action != want or (want == "dropped" and link.last_drop != t[4]):
                problems.append(f"{where}: {action} {link.last_drop if action == 'dropped' else ''}, "
                                f"expected {' '.join(t[3:])}")
        elif op in ("reply", "report"):
            clock.now = int(t[1])
            data = link.reply() if op == "reply" else link.report()
            want = tuple(int(x) for x in t[2:7])
            h = p.peek(data)
            if h.type == p.WELCOME:
                hello_of[h.session] = want[2]
            keys = p.session_keys(key, hello_of.get(h.session, 0), h.session)
            try:
                d = p.decode(keys.rig, data)
            except p.Dropped as e:
                problems.append(f"{where}: the reply does not decode with the session's rig key ({e})")
                continue
            x = d.body.hello_nonce if d.type == p.WELCOME else d.body.ack_seq
            got = (d.type, d.header.session, x, d.body.status, d.body.fault)
            if got != want:
                problems.append(f"{where}: (type, session, x, status, fault) {got}, expected {want}")
            if d.header.time_ns != clock.now or (d.type == p.REPORT and d.body.counters != link.counters.as_tuple()):
                problems.append(f"{where}: header time or counters wrong")
        elif op == "poll":
            got = int(link.poll(int(t[1])))
            if got != int(t[2]):
                problems.append(f"{where}: poll gave {got}, expected {t[2]}")
        elif op == "latch":
            link.latch(int(t[2]), int(t[1]))
        elif op == "torque":
            if link.torque != float(t[1]):
                problems.append(f"{where}: torque {link.torque!r}, expected {t[1]}")
        elif op == "counters":
            want = tuple(int(x) for x in t[1:])
            if link.counters.as_tuple() != want:
                problems.append(f"{where}: counters {link.counters.as_tuple()}, expected {want}")
        else:
            problems.append(f"{where}: unknown statement")
    return problems
