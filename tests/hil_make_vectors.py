"""Writes tests/fixtures/hil_vectors.txt: the rig link's fixed test vectors (python tests/hil_make_vectors.py).

The datagrams are assembled here byte by byte from the README's tables with struct and hmac, not
with fmus/hil/protocol.py, so the file checks the implementations (Python and C) against the
specification rather than against themselves. tests/test_hil_protocol.py checks that the committed
file is what this writes, and both sides run every case and script in it.

File format (one statement per line, tokens separated by spaces, '#' starts a comment):
  sha256 MSG_HEX DIGEST_HEX                        FIPS 180-4 examples
  sha256_repeat BYTE_HEX COUNT DIGEST_HEX          BYTE repeated COUNT times
  hmac KEY_HEX MSG_HEX DIGEST_HEX BYTES            RFC 4231 (BYTES: compare the first BYTES of the tag)
  case NAME / key HEX|- / bytes HEX / result ok|REASON / header TYPE SESSION SEQ TIME LEN /
      field NAME VALUE... / end                     decode BYTES with KEY ('-' = empty); ok cases also
                                                    re-encode to the same bytes
  script NAME / key / rig TICK_NS WATCHDOG_NS / session_ids ID... / sample TIME TAKEN A R D ARC U STATUS /
      recv NOW HEX ACTION [REASON] / reply NOW TYPE SESSION ACK_SEQ STATUS FAULT /
      report NOW TYPE SESSION ACK_SEQ STATUS FAULT / poll NOW 0|1 / latch NOW CODE / torque VALUE /
      counters C0..C11 / end                        the rig's link, step by step
Numbers are decimal; Reals are written with Python's repr (shortest round trip; C reads them with strtod).
"""
from __future__ import annotations

import hashlib
import hmac
import struct
from pathlib import Path

OUT = Path(__file__).resolve().parent / "fixtures" / "hil_vectors.txt"

HELLO, WELCOME, COMMAND, REPORT, BYE = 1, 2, 3, 4, 5
SIGNED = 1
KEY = b"rig link test key"


def header(mtype, session, seq, time_ns, length, *, magic=b"SMSI", version=1, flags=SIGNED, r1=0, r2=0):
    # offset 0 magic[4], 4 version u8, 5 type u8, 6 flags u8, 7 reserved u8, 8 session u64,
    # 16 sequence u64, 24 time_ns u64, 32 payload_length u16, 34 reserved u16
    return (magic + bytes([version, mtype, flags, r1]) + struct.pack("<QQQ", session, seq, time_ns)
            + struct.pack("<HH", length, r2))


def signed(data: bytes, key: bytes = KEY) -> bytes:
    return data + hmac.new(key, data, hashlib.sha256).digest()


def hello_payload(flags=0, reserved=0):
    return struct.pack("<II", flags, reserved)


def command_payload(echo, torque, sim_time, step):
    return struct.pack("<Q", echo) + struct.pack("<ddd", torque, sim_time, step)


def report_payload(ack_seq, ack_time, dwell, age, sample_time, status, fault, fault_time, values, counters):
    return (struct.pack("<QQIIQIIQ", ack_seq, ack_time, dwell, age, sample_time, status, fault, fault_time)
            + struct.pack("<5d", *values) + struct.pack("<12I", *counters))


def welcome_payload(nonce, tick_ns, watchdog_us, report):
    return struct.pack("<QII", nonce, tick_ns, watchdog_us) + report


def datagram(mtype, session, seq, time_ns, payload, key=KEY):
    return signed(header(mtype, session, seq, time_ns, len(payload)) + payload, key)


def hexs(b: bytes) -> str:
    return b.hex() if b else "-"


class Writer:
    def __init__(self):
        self.lines: list[str] = []

    def add(self, *tokens):
        self.lines.append(" ".join(str(t) for t in tokens))

    def comment(self, text):
        self.lines.append(f"# {text}")

    def case(self, name, data, result, key=KEY, head=None, fields=()):
        self.add("case", name)
        self.add("key", hexs(key))
        self.add("bytes", hexs(data))
        self.add("result", result)
        if head:
            self.add("header", *head)
        for name_, *values in fields:
            self.add("field", name_, *(repr(v) if isinstance(v, float) else v for v in values))
        self.add("end")
        self.lines.append("")


def digests(w: Writer) -> None:
    w.comment("SHA-256: FIPS 180-4 / NIST CSRC examples")
    for msg in (b"abc", b"", b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq",
                b"abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopqklmnopqr"
                b"lmnopqrsmnopqrstnopqrstu"):
        w.add("sha256", hexs(msg), hashlib.sha256(msg).hexdigest())
    w.add("sha256_repeat", "61", 1000000, hashlib.sha256(b"a" * 1000000).hexdigest())
    w.add("sha256_repeat", "00", 64, hashlib.sha256(bytes(64)).hexdigest())       # one block exactly
    w.add("sha256_repeat", "00", 55, hashlib.sha256(bytes(55)).hexdigest())       # padding edge
    w.add("sha256_repeat", "00", 56, hashlib.sha256(bytes(56)).hexdigest())
    w.comment("HMAC-SHA256: RFC 4231 test cases 1-7 (case 5 compares 16 bytes)")
    rfc = [
        (b"\x0b" * 20, b"Hi There", "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7", 32),
        (b"Jefe", b"what do ya want for nothing?",
         "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843", 32),
        (b"\xaa" * 20, b"\xdd" * 50, "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe", 32),
        (bytes(range(1, 26)), b"\xcd" * 50,
         "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b", 32),
        (b"\x0c" * 20, b"Test With Truncation", "a3b6167473100ee06e0c796c2955552b", 16),
        (b"\xaa" * 131, b"Test Using Larger Than Block-Size Key - Hash Key First",
         "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54", 32),
        (b"\xaa" * 131, b"This is a test using a larger than block-size key and a larger than block-size data. "
                        b"The key needs to be hashed before being used by the HMAC algorithm.",
         "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2", 32),
    ]
    for key, msg, digest, n in rfc:
        w.add("hmac", hexs(key), hexs(msg), digest, n)
    w.lines.append("")


def codec(w: Writer) -> None:
    w.comment("codec: one valid datagram of each type, then every way to be dropped by decode")
    s, t = 0x0123456789ABCDEF, 1_000_000_123
    hello = datagram(HELLO, 0x1111222233334444, 1, t, hello_payload(1))
    w.case("hello", hello, "ok", head=(HELLO, 0x1111222233334444, 1, t, 8), fields=[("flags", 1)])
    cmd = datagram(COMMAND, s, 7, t + 5, command_payload(t - 400, 123.25, 0.005, 0.001))
    w.case("command", cmd, "ok", head=(COMMAND, s, 7, t + 5, 32),
           fields=[("echo_time_ns", t - 400), ("torque", 123.25), ("sim_time", 0.005), ("step", 0.001)])
    counters = tuple(range(100, 112))
    values = (1.5707963267948966, -0.25, 0.012345678901234568, 0.7977423, 655.0)
    rep = report_payload(7, t + 5, 1500, 250000, 5_000_000, 0x09, 0, 0, values, counters)
    w.case("report", datagram(REPORT, s, 9, t + 9, rep), "ok", head=(REPORT, s, 9, t + 9, 136),
           fields=[("ack_seq", 7), ("ack_time_ns", t + 5), ("dwell_ns", 1500), ("sample_age_ns", 250000),
                   ("sample_time_ns", 5_000_000), ("status", 9), ("fault", 0), ("fault_time_ns", 0),
                   ("hub_angle", values[0]), ("hub_rate", values[1]), ("tip_deflection", values[2]),
                   ("tip_arc", values[3]), ("applied_torque", values[4]), ("counters", *counters)])
    wrep = report_payload(1, t, 800, 100, 0, 0x02, 1, t - 77, (0.0, 0.0, 0.0, 0.0, 0.0), (1,) * 12)
    w.case("welcome", datagram(WELCOME, s, 1, t + 2, welcome_payload(0x1111222233334444, 1_000_000, 50_000, wrep)),
           "ok", head=(WELCOME, s, 1, t + 2, 152),
           fields=[("hello_nonce", 0x1111222233334444), ("tick_ns", 1_000_000), ("watchdog_us", 50_000),
                   ("ack_seq", 1), ("status", 2), ("fault", 1), ("fault_time_ns", t - 77), ("counters", *(1,) * 12)])
    w.case("bye", datagram(BYE, s, 12, t + 20, b""), "ok", head=(BYE, s, 12, t + 20, 0))
    w.case("empty_key", datagram(BYE, s, 13, t, b"", key=b""), "ok", key=b"", head=(BYE, s, 13, t, 0))
    w.case("long_key_hashed", datagram(BYE, s, 14, t, b"", key=b"k" * 100), "ok", key=b"k" * 100,
           head=(BYE, s, 14, t, 0))

    # truncations
    w.case("truncated_empty", b"", "truncated")
    w.case("truncated_header", cmd[:35], "truncated")
    w.case("truncated_payload", cmd[:36 + 10], "truncated")
    w.case("truncated_tag", cmd[:-1], "truncated")
    w.case("truncated_no_tag_but_signed", cmd[:36 + 32], "truncated")
    # malformed framing (checked before the tag, on the header only)
    w.case("bad_magic", b"SMSJ" + cmd[4:], "malformed")
    w.case("bad_version", signed(header(COMMAND, s, 7, t, 32, version=2) + command_payload(0, 1.0, 0.0, 0.001)),
           "malformed")
    w.case("unknown_flag", signed(header(COMMAND, s, 7, t, 32, flags=SIGNED | 4) + command_payload(0, 1.0, 0.0, 0.001)),
           "malformed")
    w.case("reserved_byte_7", signed(header(COMMAND, s, 7, t, 32, r1=1) + command_payload(0, 1.0, 0.0, 0.001)),
           "malformed")
    w.case("reserved_bytes_34", signed(header(COMMAND, s, 7, t, 32, r2=256) + command_payload(0, 1.0, 0.0, 0.001)),
           "malformed")
    w.case("trailing_byte", cmd + b"\x00", "malformed")
    # unsigned
    w.case("unsigned", header(COMMAND, s, 7, t, 32, flags=0) + command_payload(0, 999.0, 0.0, 0.001), "unsigned")
    w.case("unsigned_with_tag", signed(header(COMMAND, s, 7, t, 32, flags=0) + command_payload(0, 999.0, 0.0, 0.001)),
           "unsigned")
    # bad tags
    flipped = bytearray(cmd)
    flipped[-1] ^= 0x01
    w.case("bad_tag_bit", bytes(flipped), "bad_tag")
    forged = bytearray(cmd)
    forged[36 + 8] ^= 0x80                     # the torque's first byte: a forged torque
    w.case("forged_torque", bytes(forged), "bad_tag")
    w.case("wrong_key", datagram(COMMAND, s, 7, t, command_payload(0, 1.0, 0.0, 0.001), key=b"other key"), "bad_tag")
    w.case("signed_with_key_checked_without", cmd, "bad_tag", key=b"")
    # malformed content of an authentic datagram
    w.case("unknown_type", datagram(9, s, 7, t, b"\x00" * 4), "malformed")
    w.case("hello_wrong_length", datagram(HELLO, s, 1, t, hello_payload() + b"\x00" * 4), "malformed")
    w.case("bye_with_payload", datagram(BYE, s, 1, t, b"\x00"), "malformed")
    w.case("hello_reserved", datagram(HELLO, s, 1, t, hello_payload(0, 5)), "malformed")
    w.case("command_nan", datagram(COMMAND, s, 7, t, command_payload(0, float("nan"), 0.0, 0.001)), "malformed")
    w.case("command_inf_step", datagram(COMMAND, s, 7, t, command_payload(0, 1.0, 0.0, float("inf"))), "malformed")
    w.case("report_inf", datagram(REPORT, s, 9, t, report_payload(7, t, 0, 0, 0, 0, 0, 0,
                                                                 (float("inf"), 0.0, 0.0, 0.0, 0.0), (0,) * 12)),
           "malformed")


def scripts(w: Writer) -> None:
    ms = 1_000_000
    k, tick, wd = KEY, ms, 50 * ms
    nonce, sid = 0xA1A2A3A4A5A6A7A8, 0x5E5510AA5E5510AA
    t0 = 10_000 * ms

    def hello_dg(seq, time_ns, flags=0, n=nonce):
        return hexs(datagram(HELLO, n, seq, time_ns, hello_payload(flags)))

    def cmd_dg(seq, time_ns, echo, torque, session=sid):
        return hexs(datagram(COMMAND, session, seq, time_ns, command_payload(echo, torque, 0.0, 0.001)))

    def begin(name, ids=(sid,)):
        w.add("script", name)
        w.add("key", hexs(k))
        w.add("rig", tick, wd)
        w.add("session_ids", *ids)
        w.add("sample", 0, t0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)

    # 1. a session and what the sequence window and the echo make of commands
    w.comment("script 1: session, commands, duplicate, out of order, replayed, wrong session, late")
    begin("session_and_commands")
    w.add("recv", t0 + 10, hello_dg(1, 5), "session")
    w.add("reply", t0 + 20, WELCOME, sid, 1, 0, 0)          # WELCOME sent at t0 + 20
    w.add("torque", 0.0)
    w.add("recv", t0 + ms, cmd_dg(2, 100, t0 + 20, 10.5), "command")
    w.add("torque", 10.5)
    w.add("reply", t0 + ms + 30, REPORT, sid, 2, 1, 0)      # ACTIVE
    w.add("recv", t0 + ms + 40, cmd_dg(2, 100, t0 + 20, 10.5), "dropped", "duplicate")
    w.add("recv", t0 + 2 * ms, cmd_dg(4, 300, t0 + ms + 30, 11.0), "command")   # 3 skipped: lost 1
    w.add("recv", t0 + 2 * ms + 10, cmd_dg(3, 200, t0 + ms + 30, 666.0), "dropped", "out_of_order")
    w.add("torque", 11.0)
    w.add("recv", t0 + 3 * ms, cmd_dg(100, 400, t0 + 2 * ms, 12.0), "command")  # 5..99 skipped: lost 95
    w.add("recv", t0 + 3 * ms + 10, cmd_dg(36, 150, t0 + ms, 666.0), "dropped", "replayed")   # 100 - 36 = 64
    w.add("recv", t0 + 3 * ms + 20, cmd_dg(37, 150, t0 + ms, 666.0), "dropped", "out_of_order")
    w.add("recv", t0 + 3 * ms + 30, cmd_dg(101, 500, t0 + 2 * ms, 666.0, session=sid ^ 1), "dropped", "wrong_session")
    w.add("recv", t0 + 60 * ms, cmd_dg(101, 600, t0 + 5 * ms, 666.0), "dropped", "late")   # echo 55 ms old
    w.add("recv", t0 + 60 * ms + 1, cmd_dg(101, 600, t0 + 70 * ms, 666.0), "dropped", "malformed")  # echo from the future
    w.add("torque", 12.0)
    w.add("recv", t0 + 61 * ms, "534d5349", "dropped", "truncated")
    w.add("counters", 2, 12, 96, 1, 1, 0, 0, 1, 1, 1, 2, 1)
    w.add("end")
    w.lines.append("")

    # 2. the watchdog latches; only a HELLO with the reset flag clears it
    sid2 = 0x0BADC0DE0BADC0DE
    w.comment("script 2: the watchdog latches, a late command does not restart it, only an explicit reset clears it")
    begin("watchdog_latches", ids=(sid, sid2, sid2 + 1))
    w.add("recv", t0, hello_dg(1, 5), "session")
    w.add("reply", t0, WELCOME, sid, 1, 0, 0)
    w.add("recv", t0 + ms, cmd_dg(2, 100, t0, 5.0), "command")
    w.add("poll", t0 + ms + wd, 0)                       # exactly the watchdog time: not yet
    w.add("poll", t0 + ms + wd + 1, 1)                   # latched
    w.add("poll", t0 + ms + wd + 2, 0)                   # latched once
    w.add("torque", 0.0)
    w.add("report", t0 + ms + wd + 3, REPORT, sid, 2, 3, 1)   # ACTIVE | FAULT, watchdog
    w.add("recv", t0 + ms + wd + 4, cmd_dg(3, 200, t0 + ms + wd + 3, 7.0), "command")   # accepted, not applied
    w.add("torque", 0.0)
    w.add("reply", t0 + ms + wd + 5, REPORT, sid, 3, 3, 1)
    w.add("recv", t0 + 200 * ms, hello_dg(4, 300, 0, n=nonce + 1), "session")       # new session, no reset
    w.add("reply", t0 + 200 * ms, WELCOME, sid2, 4, 2, 1)                          # FAULT still latched
    w.add("recv", t0 + 201 * ms, cmd_dg(5, 400, t0 + 200 * ms, 8.0, session=sid2), "command")
    w.add("torque", 0.0)
    w.add("recv", t0 + 300 * ms, hello_dg(6, 500, 1, n=nonce + 2), "session")       # HELLO_RESET_FAULT
    w.add("reply", t0 + 300 * ms, WELCOME, sid2 + 1, 6, 0, 0)
    w.add("recv", t0 + 301 * ms, cmd_dg(7, 600, t0 + 300 * ms, 9.0, session=sid2 + 1), "command")
    w.add("torque", 9.0)
    w.add("end")
    w.lines.append("")

    # 3. busy, replayed HELLO, retransmitted HELLO
    w.comment("script 3: a HELLO while a session is active is answered BUSY; a replayed one is dropped; a "
              "retransmitted pending one gets the same session")
    begin("busy_replay_retry", ids=(sid, sid2))
    w.add("recv", t0, hello_dg(1, 5), "session")
    w.add("reply", t0, WELCOME, sid, 1, 0, 0)
    w.add("recv", t0 + 10, hello_dg(2, 6), "retry")                      # same nonce, newer sequence
    w.add("reply", t0 + 11, WELCOME, sid, 2, 0, 0)
    w.add("recv", t0 + 12, hello_dg(2, 6), "dropped", "duplicate")
    w.add("recv", t0 + ms, cmd_dg(3, 100, t0 + 11, 1.0), "command")
    w.add("recv", t0 + 2 * ms, hello_dg(1, 7, 0, n=nonce + 9), "busy")    # another adapter
    w.add("reply", t0 + 2 * ms, WELCOME, 0, 1, 0x10, 0)                  # BUSY, no session
    w.add("torque", 1.0)
    w.add("recv", t0 + 3 * ms, hello_dg(1, 5), "dropped", "replayed")     # the first HELLO again
    w.add("recv", t0 + 4 * ms, cmd_dg(4, 200, t0 + 11, 2.0), "command")   # the session goes on
    w.add("reply", t0 + 4 * ms, REPORT, sid, 4, 1, 0)
    w.add("poll", t0 + 200 * ms - 1, 1)                                   # the old one went quiet
    w.add("recv", t0 + 200 * ms, hello_dg(1, 8, 0, n=nonce + 10), "session")
    w.add("reply", t0 + 200 * ms, WELCOME, sid2, 1, 2, 1)                 # its watchdog fault shows
    w.add("end")
    w.lines.append("")

    # 4. BYE
    w.comment("script 4: BYE ends the session: torque zero, no fault, later commands are of no session")
    begin("bye")
    w.add("recv", t0, hello_dg(1, 5), "session")
    w.add("reply", t0, WELCOME, sid, 1, 0, 0)
    w.add("recv", t0 + ms, cmd_dg(2, 100, t0, 3.0), "command")
    w.add("recv", t0 + 2 * ms, hexs(datagram(BYE, sid, 3, 200, b"")), "bye")
    w.add("torque", 0.0)
    w.add("reply", t0 + 2 * ms, REPORT, sid, 3, 0x20, 0)
    w.add("poll", t0 + 500 * ms, 0)
    w.add("recv", t0 + 3 * ms, cmd_dg(4, 300, t0 + 2 * ms, 4.0), "dropped", "wrong_session")
    w.add("torque", 0.0)
    w.add("end")
    w.lines.append("")

    # 5. limit switch
    w.comment("script 5: a latched limit fault is not cleared while the switch is pressed")
    begin("limit_switch", ids=(sid, sid2, sid2 + 1))
    w.add("recv", t0, hello_dg(1, 5), "session")
    w.add("reply", t0, WELCOME, sid, 1, 0, 0)
    w.add("recv", t0 + ms, cmd_dg(2, 100, t0, 900.0), "command")
    w.add("sample", 2 * ms, t0 + 2 * ms, 2.01, 1.0, 0.0, 1.005, 900.0, 4)   # LIMIT pressed
    w.add("latch", t0 + 2 * ms, 2)
    w.add("torque", 0.0)
    w.add("report", t0 + 2 * ms, REPORT, sid, 2, 1 | 2 | 4, 2)
    w.add("recv", t0 + 100 * ms, hello_dg(3, 6, 1, n=nonce + 1), "session")   # reset asked, switch pressed
    w.add("reply", t0 + 100 * ms, WELCOME, sid2, 3, 2 | 4, 2)
    w.add("sample", 0, t0 + 150 * ms, 1.9, 0.0, 0.0, 0.95, 0.0, 0)             # arm moved back
    w.add("recv", t0 + 200 * ms, hello_dg(4, 7, 1, n=nonce + 2), "session")
    w.add("reply", t0 + 200 * ms, WELCOME, sid2 + 1, 4, 0, 0)
    w.add("end")
    w.lines.append("")


def main() -> str:
    w = Writer()
    w.comment("smsi rig link, protocol version 1: fixed test vectors (written by tests/hil_make_vectors.py;")
    w.comment("format in its docstring). Checked by the Python side (tests/test_hil_protocol.py) and the C side")
    w.comment("(tests/c/hil_vectors.c, compiled by tests/test_hil_c.py).")
    w.lines.append("")
    digests(w)
    codec(w)
    scripts(w)
    return "\n".join(w.lines).rstrip() + "\n"


if __name__ == "__main__":
    OUT.write_text(main())
    print(f"wrote {OUT}")
