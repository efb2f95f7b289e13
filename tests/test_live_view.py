"""`smsi run --live` (sinks/live_sink.py): a real Foxglove WebSocket client (tests/live_client.py) on
loopback, port 0 everywhere. What the live view must show is what results.mcap holds: the same
channels (topics; the MCAP's CDR channels' IDL fields, types, units and descriptions as the live JSON
schemas' properties, its JSON channels byte for byte) and, at each time it publishes, the same values
(the MCAP's CDR decoded by tests/mcap_messages.py's own reader, compared exactly, types included).
Clients that leave, never read, or come two at a time never stop or slow the run; a port in use is one
line before anything runs; nothing is left behind (threads, sockets, fds). The compiled tick loop feeds
the view from its row blocks (LiveSink.write_rows) on the same points."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import hil_harness as h
from live_client import Client
from mcap_messages import decode, idl_fields, idl_notes

sys.path.insert(0, str(Path(__file__).resolve().parent / "fixtures"))

from toyfmus import toy_system  # noqa: E402

from smsi.orchestrate.cli_types import live_address  # noqa: E402
from smsi.orchestrate.errors import SimulationError  # noqa: E402
from smsi.orchestrate.realtime import RealtimePacer  # noqa: E402
from smsi.orchestrate.run import run  # noqa: E402
from smsi.orchestrate.sinks.live_sink import LAYOUT, LiveServer, is_loopback_host  # noqa: E402


def mcap_channels_and_messages(path):
    """({topic: (schema name, schema text, schema encoding, message encoding)},
    {(topic, log time): the message decoded to {field: value}})."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].data.decode(),
                              summary.schemas[c.schema_id].encoding, c.message_encoding)
                    for c in summary.channels.values()}
        messages = {(ch.topic, m.log_time): decode(schema, ch, m.data) for schema, ch, m in reader.iter_messages()}
    return channels, messages


def assert_same_fields(topic: str, live_schema: str, mcap: tuple) -> None:
    """The live channel's JSON schema describes the MCAP channel's fields: for a CDR channel, its IDL's
    fields in order, double as number and long as integer, the same units and descriptions; a JSON
    channel's schema is the same text."""
    name, text, schema_encoding, message_encoding = mcap
    if message_encoding == "json":
        assert (schema_encoding, live_schema) == ("jsonschema", text), topic
        return
    assert (name, schema_encoding, message_encoding) == (f"smsi::{topic}", "omgidl", "cdr"), topic
    props = json.loads(live_schema)["properties"]
    fields = idl_fields(text)
    assert list(props) == [n for n, _, _ in fields], topic
    notes = idl_notes(text)
    for field, kind, unit in fields:
        assert props[field]["type"] == {"double": "number", "long": "integer"}[kind], (topic, field)
        assert props[field].get("unit") == unit, (topic, field)
        assert " ".join(props[field].get("description", "").split()) == notes.get(field, ""), (topic, field)


def assert_live_equals_mcap(client: Client, mcap_path: Path, stride_ns: int) -> int:
    """Every advertised channel is the MCAP's (plus /log, which the MCAP has only after a fault): the
    same topic, schema name smsi.<topic> (JSON) for smsi::<topic> (IDL), the same fields, types,
    units; every message received has exactly the MCAP's values (and value types) on that topic at
    that time, on the decimation grid. Returns how many messages were compared."""
    channels, messages = mcap_channels_and_messages(mcap_path)
    advertised = {t: (c["schemaName"], c["schema"], c["encoding"]) for t, c in client.channels.items()}
    assert set(advertised) == set(channels) | {"/log"}
    for topic, mcap in channels.items():
        name, schema, encoding = advertised[topic]
        assert encoding == "json", topic
        assert name == (mcap[0] if mcap[3] == "json" else f"smsi.{topic}"), topic
        assert_same_fields(topic, schema, mcap)
    assert advertised["/log"][0] == "foxglove.Log"
    compared = 0
    for topic, log_time, payload in client.messages:
        if topic == "/log":
            continue
        assert log_time % stride_ns == 0, (topic, log_time)
        live, logged = json.loads(payload), messages[(topic, log_time)]
        assert live == logged, (topic, log_time)
        assert [type(v) for v in live.values()] == [type(v) for v in logged.values()], (topic, log_time)
        compared += 1
    return compared


# --- the command line --------------------------------------------------------------------------------

def test_live_address_parsing():
    assert live_address("8765") == ("127.0.0.1", 8765)
    assert live_address("0") == ("127.0.0.1", 0)
    assert live_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert live_address("[::1]:9000") == ("::1", 9000)
    for bad in ("x", "::1:9000", ":9000", "70000", "-1"):
        with pytest.raises(Exception):
            live_address(bad)
    assert is_loopback_host("127.0.0.1") and is_loopback_host("::1") and is_loopback_host("localhost")
    assert not is_loopback_host("0.0.0.0") and not is_loopback_host("192.0.2.1") and not is_loopback_host("host")


def test_a_non_loopback_address_is_served_only_with_a_warning(monkeypatch, capsys):
    """Not bound for real (the test must not open a socket beyond loopback): the server is a stand-in."""
    from smsi.orchestrate import cli_run
    from smsi.orchestrate.sinks import live_sink

    class Standin:
        where = staticmethod(LiveServer.where)

        def __init__(self, host, port, name):
            self.host, self.port, self.url = host, 4321, f"ws://{host}:4321"
    monkeypatch.setattr(live_sink, "LiveServer", Standin)
    server = cli_run.start_live(("0.0.0.0", 0), "run")
    assert capsys.readouterr() == ("", "")          # bound; the line comes once the system is read
    cli_run.live_banner(server, "run", LAYOUT)
    out, err = capsys.readouterr()
    assert out == (f"smsi run: live view on ws://0.0.0.0:4321 (Foxglove: Open connection, Foxglove WebSocket; "
                   f"layout: {LAYOUT})\n")
    assert err.startswith("smsi: warning: --live 0.0.0.0:4321 is not a loopback address")
    assert len(err.splitlines()) == 1
    cli_run.live_banner(cli_run.start_live(("127.0.0.1", 0), "run"), "run", LAYOUT)
    assert capsys.readouterr().err == ""


def test_cli_run_live_serves_the_mcap_channels_with_equal_values(fmu_dir, tmp_path):
    """A real-time run of the paper's scenario; the client connects when the CLI prints the port."""
    out = tmp_path / "out"
    args = ["run", "smsi", "--out", out, "--stop-time", 2.0, "--realtime", "--live", "0"]
    with h.popen_smsi(args, h.env_for(fmu_dir)) as proc:
        line = proc.stdout.readline()
        assert line.startswith("smsi run: live view on ws://127.0.0.1:"), line
        port = int(line.split("ws://127.0.0.1:")[1].split()[0])
        assert port > 0
        with Client(port) as client:
            client.wait_subscribed()
            rest, err = proc.communicate(timeout=120)
            client.wait_closed()                        # the run's end closes the server
        assert proc.returncode == 0, err
    assert err == ""                                # no status line on a pipe, nothing from the SDK
    assert client.error is None and client.closed_by_server
    assert client.server_info["name"] == "smsi run"
    compared = assert_live_equals_mcap(client, out / "results.mcap", stride_ns=20_000_000)
    topics = {t for t, _, _ in client.messages}
    assert {"plant", "controller", "shaper", "command", "/timing"} <= topics
    # decimated to 50 Hz of a 1 kHz loop: about 2 s x 50 per channel once subscribed, never every point
    per_channel = [sum(1 for t, _, _ in client.messages if t == topic) for topic in topics]
    assert max(per_channel) <= 101 and min(per_channel) >= 20, per_channel
    assert compared >= 5 * 20
    # the units the viewer shows are the model descriptions' (the MCAP's: compared above)
    plant = json.loads(client.channels["plant"]["schema"])
    assert plant["properties"]["hub_angle"]["unit"] == "rad" and plant["properties"]["tip_arc"]["unit"] == "m"
    # the shipped layout plots only what the run serves: every path is a topic's field
    layout = json.loads(LAYOUT.read_text())
    assert str(LAYOUT) in line
    paths = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    assert {"plant.hub_angle", "plant.tip_deflection", "controller.torque", "plant.tip_arc",
            "/timing.lateness"} <= set(paths)
    for path in paths:
        topic, _, field = path.rpartition(".")
        assert field in json.loads(client.channels[topic]["schema"])["properties"], path
    assert layout["configById"]["Log!faults"]["topicToRender"] == "/log"


def _layout_paths(layout: dict) -> list[str]:
    """Every message path a layout plots: its panels' paths and custom x axes."""
    paths = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    return paths + [cfg["xAxisPath"]["value"] for cfg in layout["configById"].values() if "xAxisPath" in cfg]


def test_an_arm_run_opens_the_arm_layout_which_plots_only_what_it_serves(fmu_dir, tmp_path):
    """The two-link arm's live view: the line names arm-live-view.json (both joints' hub angles with
    their references, tip deflections, control inputs, the tip path y against x, timing and faults), and
    every path in it is a field of a channel the arm run serves."""
    from smsi.orchestrate.sinks.live_sink import ARM_LAYOUT
    args = ["run", "arm-smsi", "--native", "--out", tmp_path / "out", "--stop-time", 1.0, "--realtime",
            "--live", "0"]
    with h.popen_smsi(args, h.env_for(fmu_dir)) as proc:
        line = proc.stdout.readline()
        assert line.endswith(f"layout: {ARM_LAYOUT})\n"), line
        port = int(line.split("ws://127.0.0.1:")[1].split()[0])
        with Client(port) as client:
            client.wait_subscribed()
            rest, err = proc.communicate(timeout=120)
            client.wait_closed()
    assert proc.returncode == 0, err
    layout = json.loads(ARM_LAYOUT.read_text())
    paths = _layout_paths(layout)
    assert {"plant.hub_angle1", "plant.hub_angle2", "shaper1.reference", "shaper2.reference",
            "plant.tip_deflection1", "plant.tip_deflection2", "controller.torque1", "controller.torque2",
            "plant.tip_x", "plant.tip_y", "/timing.lateness"} <= set(paths)
    for path in paths:
        topic, _, field = path.rpartition(".")
        assert field in json.loads(client.channels[topic]["schema"])["properties"], path
    tip_path = layout["configById"]["Plot!armtippath"]
    assert tip_path["xAxisVal"] == "custom" and tip_path["xAxisPath"] == {"value": "plant.tip_x", "enabled": True}

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


def test_the_layout_follows_the_systems_connectors(fmu_dir):
    from smsi.orchestrate.fmu_store import open_system
    from smsi.orchestrate.sinks.live_sink import ARM_LAYOUT, layout_for
    for scenario, layout in (("arm-smsi", ARM_LAYOUT), ("arm-sm", ARM_LAYOUT), ("smsi", LAYOUT), ("sm", LAYOUT)):
        with open_system(scenario, [fmu_dir]) as system:
            assert layout_for(system) == layout, scenario


def test_a_port_in_use_fails_before_the_run_with_one_line(fmu_dir, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = tmp_path / "out"
        done = h.run_smsi(["run", "smsi", "--out", out, "--stop-time", 0.1, "--live", port], h.env_for(fmu_dir))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"smsi: error: --live 127.0.0.1:{port}: cannot serve"), done.stderr
    assert "in use" in lines[0]
    assert done.stdout == "" and not out.exists()                  # nothing written, nothing half-done


def test_live_needs_logging_and_the_rate_needs_live(fmu_dir, tmp_path):
    env = h.env_for(fmu_dir)
    for args, needle in ((["--live", "0", "--no-log"], "--live needs the run's channels"),
                         (["--live-rate", "10"], "--live-rate needs --live"),
                         (["--live", "0", "--live-rate", "0"], "argument --live-rate: must be positive")):
        done = h.run_smsi(["run", "smsi", "--out", tmp_path / "o", "--stop-time", 0.1, *args], env)
        assert done.returncode == 2 and needle in done.stderr and len(done.stderr.splitlines()) == 1, done.stderr
        assert not (tmp_path / "o").exists()


# --- in-process: clients that leave, never read, come in twos; what is left behind ----------------

def _tcp_inodes() -> set[str]:
    inodes = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            with open(name) as f:
                inodes |= {line.split()[9] for line in f.readlines()[1:]}
        except OSError:
            pass
    return inodes


def _process_state():
    """(threads, open fds, fds that are TCP sockets) of this process."""
    fds = {}
    for fd in os.listdir("/proc/self/fd"):
        try:
            fds[fd] = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            pass
    tcp = _tcp_inodes()
    sockets = {fd for fd, link in fds.items() if link.startswith("socket:[") and link[8:-1] in tcp}
    return len(os.listdir("/proc/self/task")), len(fds), sockets


@pytest.fixture
def warm_sdk():
    """The SDK starts one I/O runtime (threads, fds) with its first server, for the process's life: start
    and stop one first, so what a test measures after is what its own server left."""
    server = LiveServer("127.0.0.1", 0)
    server.start([])
    server.close()


def _toy_live_run(tmp_path, server):
    """1.5 s of a 1 kHz toy loop, in real time."""
    system = toy_system("chain", step=0.001, stop_time=1.5)
    return run(system, tmp_path / "out", pacer=RealtimePacer(1.0), live=server, plots=False)


@pytest.mark.slow    # fast siblings: test_a_failing_publisher_stops_the_view_not_the_caller, test_cli_run_live_serves_...
def test_clients_that_leave_or_never_read_do_not_stop_the_run(tmp_path, warm_sdk):
    threads0, fds0, tcp0 = _process_state()
    server = LiveServer("127.0.0.1", 0)
    try:
        reader = Client(server.port)
        second = Client(server.port)
        stalled = Client(server.port, read=False)
        leaver = Client(server.port)
        done = {}

        def leave_mid_run():
            leaver.wait_messages(10)
            leaver.close()
            done["left_at"] = len(reader.messages)
        t = threading.Thread(target=leave_mid_run)
        t.start()
        result = _toy_live_run(tmp_path, server)
        t.join(30)
    finally:
        server.close()
    for c in (reader, second):
        c.wait_closed()
    for c in (reader, second, stalled):          # the stalled one never reads: it cannot see the close
        c.close()
    assert result.summary["steps"] == 1500 and "error" not in result.summary
    assert result.summary["timing"]["points"] == 1501
    assert done["left_at"] < len(reader.messages)                  # the others went on after it left
    for c in (reader, second):
        assert c.error is None and c.closed_by_server
        # 76 points x 3 channels at most; a client subscribing late on a loaded machine sees fewer
        assert assert_live_equals_mcap(c, tmp_path / "out" / "results.mcap", stride_ns=20_000_000) >= 3 * 25
    # the two reading clients saw the same messages once both were subscribed
    common = set(m[:2] for m in reader.messages) & set(m[:2] for m in second.messages)
    assert len(common) >= 3 * 25
    assert len(stalled.messages) < len(reader.messages)
    # nothing left behind: the server's socket and every connection closed, no thread more than before
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", server.port), timeout=2).close()
    deadline = time.monotonic() + 10
    while True:
        threads, fds, tcp = _process_state()
        if (threads, fds, tcp) == (threads0, fds0, tcp0) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert (threads, fds, tcp) == (threads0, fds0, tcp0)


def test_a_fault_is_a_log_message_live_and_in_the_mcap(tmp_path, warm_sdk):
    with LiveServer("127.0.0.1", 0) as server, Client(server.port) as client:
        system = toy_system("chain", step=0.01, stop_time=1.0, src__fail_at=0.5)
        with pytest.raises(SimulationError, match="fmi2Discard in doStep at t=0.5 s") as e:
            run(system, tmp_path / "out", pacer=RealtimePacer(1.0), live=server, plots=False,
                live_rate=100.0)
        client.wait_messages(1 + 3 * 10)
        deadline = time.monotonic() + 10
        while not client.decoded("/log") and time.monotonic() < deadline:
            time.sleep(0.01)
    (log_time, log), = client.decoded("/log")
    assert log["level"] == 4 and log["message"] == str(e.value) and log["name"] == "run"
    assert log_time == 500_000_000 and log["timestamp"] == {"sec": 0, "nsec": 500_000_000}
    _, messages = mcap_channels_and_messages(tmp_path / "out" / "results.mcap")
    live_log = next(p for t, _, p in client.messages if t == "/log")
    assert messages[("/log", 500_000_000)] == json.loads(live_log)
    assert assert_live_equals_mcap(client, tmp_path / "out" / "results.mcap", stride_ns=10_000_000) >= 3 * 10


def test_rate_sets_the_stride_on_simulated_time(tmp_path, warm_sdk):
    """--live-rate 10 on a 1 ms loop: every 100th point (0, 0.1 s, ...), whatever the wall clock does."""
    with LiveServer("127.0.0.1", 0) as server, Client(server.port, topics={"src"}) as client:
        system = toy_system("chain", step=0.001, stop_time=1.0)
        run(system, tmp_path / "out", pacer=RealtimePacer(1.0), live=server, plots=False, live_rate=10.0)
        client.wait_messages(5)
    times = [t for t, _ in client.decoded("src")]
    assert times and all(t % 100_000_000 == 0 for t in times)
    assert len(times) == len(set(times)) and 5 <= len(times) <= 11


def test_the_layout_opens_on_the_papers_four_panels_timing_and_faults():
    """Foxglove's 'Import from file' format: a mosaic tree of panel ids, each configured in configById."""
    layout = json.loads(LAYOUT.read_text())

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    placed = leaves(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"]) and len(placed) == len(set(placed)) == 6
    titles = [layout["configById"][p]["foxglovePanelTitle"] for p in placed]
    assert titles[:4] == ["Hub angle (rad)", "Tip deflection (m)", "Control input u", "Tip arc (m)"]
    assert titles[4].startswith("Timing") and titles[5] == "Faults"


def test_a_failing_publisher_stops_the_view_not_the_caller(capsys):
    from smsi.orchestrate.sinks.live_sink import Publisher
    seen = []

    def publish(item):
        if item == 2:
            raise ValueError("no such channel")
        seen.append(item)
    pub = Publisher(publish)
    for k in range(5):
        assert pub.submit(k)
    pub.close()
    assert seen == [0, 1] and isinstance(pub.error, ValueError)
    assert capsys.readouterr().err == ("smsi: warning: the live view stopped publishing: ValueError: "
                                       "no such channel\n")
    assert not any(t.name == "smsi-live-view" for t in threading.enumerate())


def test_a_hil_run_serves_the_links_datagram_counters_as_the_mcap_has_them(fmu_dir, tmp_path):
    """`--replace plant=hil.fmu` against `smsi rig`: the plant channel carries both sides' counters."""
    out = tmp_path / "out"
    # real-time priority where the tests may, as the HIL tests run (a loaded machine stalls the loop
    # past the rig's watchdog otherwise: hil_harness.RT_PRIORITY), and the 200 ms watchdog the HIL tests
    # whose subject is not the watchdog take: under the developer's loop (two workers) a 50 ms one
    # latched once at t = 0.033 s
    with h.Rig(tmp_path, "--watchdog", 200, realtime=True) as rig:
        args = ["run", "smsi", "--out", out, "--stop-time", 1.5, "--live", "0",
                *h.hil_args(fmu_dir, rig.port, timeout=0.02, max_missed=10)]
        proc = subprocess.Popen(h.smsi_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=h.env_for(fmu_dir), preexec_fn=h._realtime_priority)
        try:
            line = proc.stdout.readline()
            port = int(line.split("ws://127.0.0.1:")[1].split()[0])
            with Client(port, topics={"plant", "/timing"}) as client:
                client.wait_subscribed()
                _, err = proc.communicate(timeout=180)
                client.wait_closed()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 0, err
    plant = json.loads(client.channels["plant"]["schema"])["properties"]
    for side in ("adapter", "rig"):
        for name in ("sent", "received", "lost", "bad_tag", "late"):
            assert plant[f"{side}_{name}"]["type"] == "integer"
    _, messages = mcap_channels_and_messages(out / "results.mcap")
    received = client.decoded("plant")
    assert len(received) >= 20
    for log_time, payload in received:
        assert messages[("plant", log_time)] == payload
    assert received[-1][1]["adapter_sent"] > received[0][1]["adapter_sent"] > 0


# --- the compiled tick loop (compiled_loop.py) feeds the live view from its row blocks -------------

def test_a_compiled_real_time_run_serves_the_live_view_with_the_mcaps_values(fmu_dir, tmp_path, warm_sdk):
    """The native set under --realtime runs the C loop (loop "c", paced in C) and its rows
    reach the live view through LiveSink.write_rows: every message the MCAP's values at its time."""
    from smsi.orchestrate.native import with_native
    with LiveServer("127.0.0.1", 0) as server, Client(server.port) as client:
        result = run("smsi", tmp_path / "out", fmu_dirs=[fmu_dir], replace=with_native("smsi", fmu_dir=fmu_dir),
                     stop_time=1.5, pacer=RealtimePacer(1.0), live=server, plots=False, progress=False)
        client.wait_messages(5 * 20)
    assert result.summary["loop"] == "c" and "loop_note" not in result.summary
    assert {"plant", "controller", "shaper", "command", "/timing"} <= {t for t, _, _ in client.messages}
    # 76 points x 5 channels at most; a client subscribing late on a loaded machine sees fewer
    assert assert_live_equals_mcap(client, tmp_path / "out" / "results.mcap", stride_ns=20_000_000) >= 5 * 20


class _StubChannel:
    def __init__(self, topic):
        self.topic, self.logged = topic, []

    def has_sinks(self):
        return True

    def log(self, data, log_time):
        self.logged.append((log_time, json.loads(data)))


class _StubServer:
    """LiveServer's start() without a socket: channels that record what is logged."""
    def start(self, specs):
        self.channels = [_StubChannel(s.topic) for s in specs]
        return self.channels


def _stub_live_run(feed, n_points: int, min_gap: float | None):
    from smsi.orchestrate.sinks.live_sink import LiveSink
    meta = {"base_step": 0.001, "outputs": {"a": ["x", "k"], "b": ["y"]},
            "output_types": {"a": ["Real", "Integer"], "b": ["Real"]}}
    server = _StubServer()
    sink = LiveSink(server, rate=50.0)
    sink.open(None, meta)
    if min_gap is not None:
        sink._min_gap = min_gap
    rng = np.random.default_rng(7)
    times = np.arange(n_points) * 0.001
    rows = np.column_stack([rng.standard_normal(n_points), rng.integers(-5, 5, n_points),
                            rng.standard_normal(n_points)])
    feed(sink, times, rows)
    sink.close()
    return {ch.topic: ch.logged for ch in server.channels}


def _per_point(sink, times, rows):
    for t, r in zip(times, rows):
        sink.write(float(t), {"a": [float(r[0]), int(r[1])], "b": [float(r[2])]})


def _in_blocks(sizes):
    def feed(sink, times, rows):
        at = 0
        for size in sizes:
            sink.write_rows(times[at:at + size], rows[at:at + size], np.array([False, True, False]))
            at += size
        assert at == len(times)
    return feed


def test_row_blocks_are_decimated_on_the_same_points_as_single_points():
    """With the wall-clock rule off, blocks of any size (the compiled loop's chunks) publish exactly the
    points, values and value types write() per point publishes: every 20th of 1 kHz, from the first."""
    n = 4096 + 1000 + 1 + 37 + 19
    one = _stub_live_run(_per_point, n, min_gap=0.0)
    for sizes in ([4096, 1000, 1, 37, 19], [1] * n, [n], [19, 20, 21, 4096, 997]):
        assert _stub_live_run(_in_blocks(sizes), n, min_gap=0.0) == one, sizes
    times = [t for t, _ in one["a"]]
    assert times == [k * 20_000_000 for k in range(len(times))] and len(times) == (n + 19) // 20
    assert all(type(m["k"]) is int and type(m["x"]) is float for _, m in one["a"])


def test_an_unpaced_block_sends_what_the_wall_clock_allows_spread_over_the_block():
    """A 4096-row block arriving at once publishes one due point the first time, then as many as whole
    half periods passed since the last one sent, spread over the block, never more than it has."""
    import smsi.orchestrate.sinks.live_sink as live_sink
    clock = iter([1.0, 1.005, 1.0955, 200.0])          # s; min gap at 50 Hz: 0.01 s
    real = live_sink._monotonic
    live_sink._monotonic = lambda: next(clock)
    try:
        got = _stub_live_run(_in_blocks([4096, 4096, 4096, 4096]), 4 * 4096, min_gap=None)
    finally:
        live_sink._monotonic = real
    times = [t // 1_000_000 for t, _ in got["a"]]       # ms
    first, rest = times[:1], times[1:]
    assert first == [4080]                              # the last due point of the first block
    # block 2 (5 ms later): none; block 3 (95 ms after the last sent): 9, evenly spread, its last included
    third = [t for t in rest if 8192 <= t < 3 * 4096]
    assert len(third) == 9 and third[-1] == 12280 and all(t % 20 == 0 for t in third)
    assert not [t for t in rest if 4096 <= t < 8192]
    fourth = [t for t in rest if t >= 3 * 4096]
    assert fourth == list(range(12300, 4 * 4096, 20))   # 100 s later: every due point of the block
    assert got["b"] and [t for t, _ in got["b"]] == [t for t, _ in got["a"]]
