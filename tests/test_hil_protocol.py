"""The rig link in Python: the shared vectors, the sequence window, keys, and both ends on loopback.

The C pair runs the same vectors in test_hil_c.py.
"""
from __future__ import annotations

import hashlib
import hmac
import random
import socket
import time

import pytest

import hil_make_vectors
import hil_vectors
from hil_harness import StoppableThread
from smsi.fmus.hil import protocol as p
from smsi.fmus.hil.adapter import LinkError, RigClient
from smsi.fmus.hil.keys import KeyReferenceError, resolve_key, shown
from smsi.fmus.hil.rig_link import RigLink
from smsi.fmus.hil.window import WINDOW, SequenceWindow
from smsi.orchestrate.secrets import shown_parameters, shown_sets


def test_vectors_file_is_what_the_generator_writes():
    assert hil_vectors.VECTORS.read_text() == hil_make_vectors.main(), \
        "tests/fixtures/hil_vectors.txt is stale: run python tests/hil_make_vectors.py"


def test_digest_vectors_fips_180_4_and_rfc_4231():
    n = 0
    for kind, *rest in hil_vectors.blocks():
        if kind == "sha256":
            msg, digest = rest[0]
            assert hashlib.sha256(hil_vectors.unhex(msg)).hexdigest() == digest
        elif kind == "sha256_repeat":
            byte, count, digest = rest[0]
            assert hashlib.sha256(bytes.fromhex(byte) * int(count)).hexdigest() == digest
        elif kind == "hmac":
            key, msg, digest, size = rest[0]
            tag = hmac.new(hil_vectors.unhex(key), hil_vectors.unhex(msg), hashlib.sha256).hexdigest()
            assert tag[:2 * int(size)] == digest
        elif kind == "hkdf":
            ikm, salt, info, size, okm = rest[0]
            assert p.hkdf(*map(hil_vectors.unhex, (ikm, salt, info)), int(size)).hex() == okm
        elif kind == "keys":
            key, na, nr, hello, adapter, rig = rest[0]
            key = hil_vectors.unhex(key)
            assert p.hello_key(key).hex() == hello
            assert p.session_keys(key, int(na), int(nr)) == p.SessionKeys(bytes.fromhex(adapter), bytes.fromhex(rig))
        else:
            continue
        n += 1
    assert n == 21        # 4 NIST messages, 4 repeats, RFC 4231 cases 1-7, RFC 5869 cases 1-3, 3 key schedules


def test_codec_vectors_decode_to_their_fields_and_encode_back():
    cases = [(name, lines) for kind, name, lines in (b for b in hil_vectors.blocks() if len(b) == 3)
             if kind == "case"]
    results = {dict((t[0], t[1:]) for t in lines)["result"][0] for _, lines in cases}
    assert {"ok", "truncated", "malformed", "unsigned", "bad_tag"} == results   # every decode outcome
    problems = [msg for name, lines in cases for msg in hil_vectors.run_case(name, lines)]
    assert problems == []


def test_rig_link_scripts():
    scripts = [(name, lines) for kind, name, lines in (b for b in hil_vectors.blocks() if len(b) == 3)
               if kind == "script"]
    assert len(scripts) == 7
    problems = [msg for name, lines in scripts for msg in hil_vectors.run_script(name, lines)]
    assert problems == []


def test_every_drop_reason_occurs_in_the_vectors():
    text = hil_vectors.VECTORS.read_text()
    for reason in p.DROP_REASONS:
        assert f" {reason}" in text, reason


def test_sequence_window_against_a_set_of_everything_seen():
    """Random arrivals (duplicates, reordering, very old ones) against an independent model."""
    rng = random.Random(4)
    w = SequenceWindow(10)
    accepted = {10}
    for _ in range(20000):
        newest = max(accepted)
        seq = max(1, newest + rng.randint(-80, 3))
        verdict = w.verdict(seq)
        if seq > newest:
            expected = None
        elif newest - seq >= WINDOW:
            expected = "replayed"
        elif seq in accepted:
            expected = "duplicate"
        else:
            expected = "out_of_order"
        assert verdict == expected, (seq, newest)
        if verdict is None:
            assert w.accept(seq) == seq - newest - 1
            accepted.add(seq)


def test_keys_from_environment_file_or_text(tmp_path, monkeypatch):
    monkeypatch.setenv("SMSI_TEST_KEY", "from env, 16 bytes")
    assert resolve_key("env:SMSI_TEST_KEY") == b"from env, 16 bytes"
    f = tmp_path / "key"
    f.write_bytes(b"from file, 16 bytes\n")
    f.chmod(0o600)
    assert resolve_key(f"file:{f}") == b"from file, 16 bytes"
    assert resolve_key("plain text key, long") == b"plain text key, long" and resolve_key("") == b""
    monkeypatch.delenv("SMSI_TEST_KEY")
    with pytest.raises(KeyReferenceError, match="environment variable 'SMSI_TEST_KEY' is not set"):
        resolve_key("env:SMSI_TEST_KEY")
    with pytest.raises(KeyReferenceError, match="cannot read it"):
        resolve_key(f"file:{tmp_path / 'missing'}")
    assert shown("plain") == "<secret>" and shown("env:X") == "env:X" and shown("") == ""


def test_a_key_shorter_than_16_bytes_is_refused_without_showing_it(tmp_path, monkeypatch):
    monkeypatch.setenv("SMSI_TEST_KEY", "short-env-key")
    f = tmp_path / "key"
    f.write_bytes(b"short-file-key\n")
    f.chmod(0o600)
    for text, named in (("env:SMSI_TEST_KEY", "env:SMSI_TEST_KEY"), (f"file:{f}", f"file:{f}"),
                        ("short-text-key", "(the key given as text)")):
        with pytest.raises(KeyReferenceError) as e:
            resolve_key(text)
        message = str(e.value)
        assert f"key {named}:" in message and "at least 16" in message
        assert "short-" not in message.replace(str(f), "")          # never the key itself
    assert len(resolve_key("exactly sixteen!")) == 16


@pytest.mark.parametrize("mode, refused", [(0o600, False), (0o400, False), (0o640, True), (0o604, True),
                                           (0o644, True), (0o620, True), (0o660, True)])
def test_a_key_file_group_or_others_may_access_is_refused(tmp_path, mode, refused):
    """As ssh refuses a private key file others may read: any group or other permission bit."""
    f = tmp_path / "key"
    f.write_bytes(b"a key of more than 16 bytes\n")
    f.chmod(mode)
    if not refused:
        assert resolve_key(f"file:{f}") == b"a key of more than 16 bytes"
        return
    with pytest.raises(KeyReferenceError) as e:
        resolve_key(f"file:{f}")
    assert f"mode {mode:04o}" in str(e.value) and f"chmod 600 {f}" in str(e.value)
    assert "more than 16" not in str(e.value)


def test_a_literal_key_is_never_recorded():
    assert shown_parameters({"plant.key": "s3cret", "plant.port": 5, "x.api_key": "k", "plant.host": "h"}) == \
        {"plant.key": "<secret>", "plant.port": 5, "x.api_key": "<secret>", "plant.host": "h"}
    assert shown_sets(["plant.key=s3cret", "plant.key=env:K", "plant.port=5"]) == \
        ["plant.key=<secret>", "plant.key=env:K", "plant.port=5"]


# ---- both ends on loopback, in process -------------------------------------------------------------

class LoopRig(StoppableThread):
    """A RigLink behind a socket, answering at once (no plant): enough for the adapter's side."""

    def __init__(self, key: bytes, watchdog_ns: int = 50_000_000, answer=True, max_age_ns: int | None = None):
        super().__init__()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.port = self.sock.getsockname()[1]
        self.link = RigLink(key, tick_ns=1_000_000, watchdog_ns=watchdog_ns,
                            max_age_ns=max_age_ns or watchdog_ns // 2)     # generous: threads on a loaded machine
        self.answer = answer
        self.peer = None

    def poll(self) -> bool:
        """The watchdog; a fault it latches is reported to the peer at once, as the emulator does."""
        latched = self.link.poll(time.monotonic_ns())
        if latched:
            self.sock.sendto(self.link.report(), self.peer)
        return latched

    def run(self):
        while not self._halt.is_set():
            try:
                data, address = self.sock.recvfrom(p.MAX_DATAGRAM)
            except socket.timeout:
                continue
            now = time.monotonic_ns()
            self.link.set_sample(0, now, 0.25, 0.5, 0.001, 0.126, self.link.torque)
            if self.link.receive(data, now) != "dropped" and self.answer:
                self.peer = address
                self.sock.sendto(self.link.reply(), address)

    def release(self):
        self.sock.close()


def test_adapter_exchanges_with_a_rig_link():
    with LoopRig(b"k") as rig:
        c = RigClient("127.0.0.1", rig.port, b"k", timeout=0.2, max_missed=2)
        c.connect()
        assert c.rig_watchdog_ns == 50_000_000 and c.rig_tick_ns == 1_000_000
        assert c.exchange(3.5, 0.0, 0.001)
        assert rig.link.torque == 3.5 and c.measurement.hub_angle == 0.25
        assert 0 < c.rtt_s < 0.2 and c.age_s() >= 0
        c.close()
        time.sleep(0.05)
        assert rig.link.state == "closed" and rig.link.torque == 0.0
        assert c.counters.sent == 4 and c.counters.received == 4 and c.counters.dropped == 0   # HELLO START CMD BYE


def test_adapter_bridges_missed_replies_then_fails_in_one_line():
    with LoopRig(b"k") as rig:
        c = RigClient("127.0.0.1", rig.port, b"k", timeout=0.01, max_missed=2)
        c.connect()
        assert c.exchange(1.0, 0.0, 0.001)
        rig.answer = False
        assert not c.exchange(1.0, 0.001, 0.001) and not c.exchange(1.0, 0.002, 0.001)
        assert c.measurement.hub_angle == 0.25                  # held
        with pytest.raises(LinkError) as e:
            c.exchange(1.0, 0.003, 0.001)
        assert "no valid reply to 3 commands in a row" in str(e.value) and "\n" not in str(e.value)
        assert c.counters.lost == 3


def test_adapter_refuses_a_wrong_key_and_a_busy_rig():
    with LoopRig(b"right") as rig:
        with pytest.raises(LinkError, match="no session after .* HELLOs .*same key"):
            RigClient("127.0.0.1", rig.port, b"wrong", timeout=0.01, max_missed=1).connect()
        assert rig.link.counters.bad_tag >= 1
        first = RigClient("127.0.0.1", rig.port, b"right", timeout=0.2, max_missed=1)
        first.connect()
        first.exchange(1.0, 0.0, 0.001)
        with pytest.raises(LinkError, match="busy with another session"):
            RigClient("127.0.0.1", rig.port, b"right", timeout=0.2, max_missed=1).connect()
        first.close()


def test_adapter_reports_a_latched_fault_and_a_reset_clears_it():
    with LoopRig(b"k", watchdog_ns=20_000_000) as rig:
        c = RigClient("127.0.0.1", rig.port, b"k", timeout=0.2, max_missed=1)
        c.connect()
        c.exchange(1.0, 0.0, 0.001)
        time.sleep(0.05)
        assert rig.poll()                                       # the watchdog latches and says so
        with pytest.raises(LinkError, match=r"reported a fault: watchdog .*latched at rig time"):
            c.exchange(1.0, 0.001, 0.001)
        with pytest.raises(LinkError, match="has a latched fault: watchdog.*reset_fault=true"):
            RigClient("127.0.0.1", rig.port, b"k", timeout=0.2, max_missed=1).connect()
        again = RigClient("127.0.0.1", rig.port, b"k", timeout=0.2, max_missed=1, reset_fault=True)
        again.connect()
        assert again.exchange(2.0, 0.0, 0.001) and rig.link.torque == 2.0


def test_adapter_refuses_to_run_ahead_of_the_wall_clock():
    with LoopRig(b"k") as rig:
        c = RigClient("127.0.0.1", rig.port, b"k", timeout=0.2, max_missed=1)
        c.connect()
        with pytest.raises(LinkError, match="runs .* ahead of the wall clock.*--realtime"):
            for k in range(1000):
                c.exchange(0.0, k * 0.01, 0.01)        # 10 ms steps, sent as fast as they are answered
        assert k < 100          # 0.1 s ahead after about 11 exchanges, or more on a loaded machine


def test_adapter_refuses_a_step_longer_than_the_watchdog():
    with LoopRig(b"k") as rig:
        c = RigClient("127.0.0.1", rig.port, b"k", timeout=0.2, max_missed=1)
        c.connect()
        with pytest.raises(LinkError, match="step 0.1 s is longer than the rig's watchdog 0.05 s"):
            c.exchange(0.0, 0.0, 0.1)


def test_a_slow_handshake_costs_one_late_command_then_the_session_recovers():
    """A loaded adapter sent its START 100 ms after the WELCOME (the handshake's offset bound is 100 ms
    loose) and its first command 10 ms after the START's REPORT (the tightest bound that command's echo
    gives): it looks 10 ms old, late (not applied, answered with STATUS_LATE). That REPORT's time
    stamp, echoed by the next command sent 1 ms later, tightens the bound: applied."""
    ms = 1_000_000
    clock = _FakeClock(10_000 * ms)
    key = b"a key of at least 16 bytes"
    rig = RigLink(key, tick_ns=ms, watchdog_ns=50 * ms, max_age_ns=5 * ms, clock=clock, new_nonce=lambda: 77)
    na, off = 42, 3_000 * ms                                     # the adapter's clock: rig clock - 3 s
    hello = p.encode(p.hello_key(key), p.Hello(), session=na, sequence=1, time_ns=clock.now - off)
    assert rig.receive(hello, clock.now) == "welcome"
    welcome = p.decode(p.session_keys(key, na, 77).rig, rig.reply())
    keys = p.session_keys(key, na, 77)
    clock.now += 100 * ms                                        # the START leaves 100 ms later
    start = p.encode(keys.adapter, p.Start(welcome.header.time_ns), session=77, sequence=2, time_ns=clock.now - off)
    assert rig.receive(start, clock.now) == "session"
    report = p.decode(keys.rig, rig.reply())
    clock.now += 10 * ms
    first = p.encode(keys.adapter, p.Command(report.header.time_ns, 5.0, 0.0, 0.001), session=77, sequence=3,
                     time_ns=clock.now - off)
    assert rig.receive(first, clock.now + 100_000) == "late" and rig.torque == 0.0
    late = p.decode(keys.rig, rig.reply())
    assert late.body.status & p.STATUS_LATE and late.body.ack_seq == 3
    clock.now += ms
    second = p.encode(keys.adapter, p.Command(late.header.time_ns, 6.0, 0.001, 0.001), session=77, sequence=4,
                      time_ns=clock.now - off)
    assert rig.receive(second, clock.now + 100_000) == "command" and rig.torque == 6.0
    assert rig.command_age_ns <= 1_200_000                      # an upper bound: 0.1 ms transit + 1 ms echo gap
    assert rig.counters.late == 1


class _FakeClock:
    def __init__(self, now):
        self.now = now

    def __call__(self):
        return self.now
