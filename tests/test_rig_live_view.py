"""`smsi rig --live` (orchestrate/rig/live_view.py): the rig's own view to a real Foxglove client while
a HIL run drives it. Its /rig messages are the rig's --trace rows at the same tick, bit for bit; its
counters move with the session; a watchdog fault (the run killed mid-session) is a /log message."""
from __future__ import annotations

import csv
import json
import signal
import socket
import subprocess
import time

import hil_harness as h
from live_client import Client

from smsi.fmus.hil import protocol as p
from smsi.orchestrate.rig.live_view import RIG_FIELDS
from smsi.orchestrate.sinks.live_sink import RIG_LAYOUT


def start_rig(tmp_path, *options):
    trace = tmp_path / "trace.csv"
    # its own latch file: the default one (per user and address) may hold an earlier rig's fault
    proc = subprocess.Popen(h.smsi_cmd("rig", "--port", 0, "--key", h.KEY, "--trace", trace, "--live", "0",
                                       "--latch-file", tmp_path / "rig.latch", *options),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=h._realtime_priority)          # as the HIL tests run the rig
    listening, live = proc.stdout.readline(), proc.stdout.readline()
    assert "listening on" in listening and "live view on ws://127.0.0.1:" in live, (listening, live)
    assert f"layout: {RIG_LAYOUT}" in live
    udp_port = int(listening.split("listening on ")[1].split()[0].rsplit(":", 1)[1])
    ws_port = int(live.split("ws://127.0.0.1:")[1].split()[0])
    return proc, trace, udp_port, ws_port


def stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        return proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()


def wait_for(predicate, timeout=60.0, what="condition"):
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.01)


def test_rig_live_view_mirrors_the_trace_and_reports_a_watchdog_fault(fmu_dir, tmp_path):
    proc, trace_path, udp_port, ws_port = start_rig(tmp_path)
    run = None
    try:
        with Client(ws_port) as client:
            client.wait_subscribed()
            assert set(client.channels) == {"/rig", "/rig/counters", "/log"}
            rig_schema = json.loads(client.channels["/rig"]["schema"])
            assert list(rig_schema["properties"]) == list(RIG_FIELDS)
            assert rig_schema["properties"]["hub_angle"]["unit"] == "rad"
            assert rig_schema["properties"]["torque_applied"]["unit"] == "1"
            assert client.channels["/log"]["schemaName"] == "foxglove.Log"
            # a HIL run drives the rig; once its commands are applied, it dies without saying goodbye
            args = ["run", "smsi", "--out", tmp_path / "run", "--stop-time", 5.0,
                    *h.hil_args(fmu_dir, udp_port, timeout=0.02, max_missed=10)]
            run = subprocess.Popen(h.smsi_cmd(*args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                   env=h.env_for(fmu_dir), preexec_fn=h._realtime_priority)
            wait_for(lambda: any(m["watchdog_armed"] == 1 for _, m in client.decoded("/rig")[-5:]), 120,
                     "the run's commands to be applied")
            armed_at = len(client.messages)
            wait_for(lambda: len(client.messages) > armed_at + 20, 30, "more messages")
            run.kill()
            run.wait(20)
            wait_for(lambda: client.decoded("/log"), 30, "the watchdog fault on /log")
            wait_for(lambda: any(m["fault"] == p.FAULT_WATCHDOG for _, m in client.decoded("/rig")), 30,
                     "the fault on /rig")
    finally:
        if run is not None and run.poll() is None:
            run.kill()
            run.wait()
        out, err = stop(proc)
    assert client.error is None
    (_, log), = client.decoded("/log")
    assert log["level"] == 4 and log["name"] == "rig" and log["message"].startswith("fault latched: watchdog")
    assert "fault latched: watchdog" in err                     # as the rig says it on stderr
    with open(trace_path, newline="") as f:
        rows = {(int(r["session"]), r["rig_time"]): r for r in csv.DictReader(f)}
    compared = armed = 0
    for _, m in client.decoded("/rig"):
        row = rows[(m["session"], repr(m["rig_time"]))]       # the trace's row of that tick
        for name in RIG_FIELDS:
            if name == "watchdog_armed":
                assert m[name] == int(int(row["command_seq"]) > 0 and int(row["fault"]) == 0), (m, row)
            elif name in ("session", "status", "fault"):
                assert m[name] == int(row[name]), (name, m, row)
            else:
                assert repr(float(m[name])) == row[name], (name, m, row)
        compared += 1
        armed += m["watchdog_armed"]
    assert compared >= 40 and armed >= 1              # (how many ticks the run kept armed depends on the load)
    counters = [m for _, m in client.decoded("/rig/counters")]
    assert counters[-1]["received"] > counters[0]["received"] and counters[-1]["sent"] > 0
    # the rig's process left nothing: its live port is closed
    try:
        socket.create_connection(("127.0.0.1", ws_port), timeout=2).close()
        raise AssertionError("the live view's port is still open after the rig stopped")
    except ConnectionRefusedError:
        pass


def test_rig_live_port_in_use_is_one_line_before_the_rig_binds(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run(h.smsi_cmd("rig", "--port", 0, "--live", port, "--events", tmp_path / "e.jsonl"),
                              capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0] == (f"smsi: error: --live 127.0.0.1:{port}: cannot serve the live view "
                                            f"there: address already in use")
    assert not (tmp_path / "e.jsonl").exists()


def test_the_rig_layout_plots_only_what_the_rig_serves():
    layout = json.loads(RIG_LAYOUT.read_text())
    fields = {"/rig": set(RIG_FIELDS), "/rig/counters": set(p.COUNTER_NAMES)}

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])
    paths = [s["value"] for cfg in layout["configById"].values() for s in cfg.get("paths", [])]
    assert {"/rig.torque_applied", "/rig.measured_hub_angle", "/rig.watchdog_armed"} <= set(paths)
    for path in paths:
        topic, _, field = path.rpartition(".")
        assert field in fields[topic], path
    assert layout["configById"]["Log!rigfaults"]["topicToRender"] == "/log"
