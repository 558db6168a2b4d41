"""The bench link, in one process: the virtual lab's Modbus and OPC UA servers
against the clients the controller uses (pymodbus, asyncua), the bench file's
refusals, the rules for faulty readings, the fallback plan and the safe state.
Every server listens on 127.0.0.1 on a port the OS hands out."""

from __future__ import annotations

import json
import math
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pymodbus.client import ModbusTcpClient

from controller.decision import Decision
from cosim.bench.bank import Bank, Fault, Faults
from cosim.bench.faults import Judge, plan_step
from cosim.bench.lab import serving as lab_serving
from cosim.bench.modbus_server import NOT_IMPLEMENTED, ModbusServer, served_words
from cosim.bench.opcua_server import OpcUaServer
from cosim.bench.safe import safe_inputs
from cosim.config import ExperimentConfig
from cosim.engine.schema import RunSchema
from cosim.errors import ConfigError
from microgrid import paper
from plant.bench import Bench, BenchError
from plant.link import LinkError, Reading
from plant.modbus import ModbusLink, blocks, runs
from plant.opcua import OpcUaLink
from plant.signalmap import Register, needs

ROOT = Path(__file__).resolve().parents[1]
PAPER_BENCH = ROOT / "examples" / "bench" / "paper.toml"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serving(make):
    """The server ``make()`` gives, running in its own event loop thread."""
    return lab_serving(make())


def bench(**link) -> Bench:
    return Bench.load(PAPER_BENCH, paper(), **link)


def bank_of(b: Bench, faults: Faults | None = None) -> Bank:
    values = {}
    for name, n in needs(paper()).items():
        if name in b.map.registers:
            values[name] = 0.5 * (max(n.lo, -1.0) + min(n.hi, 2.0))
    return Bank(values, faults)


# -- the Modbus server against pymodbus' client ---------------------------------------------
def test_modbus_reads_and_writes_round_trip_through_the_map():
    port = free_port()
    b = bench(port=port)
    bank = bank_of(b)
    bank.publish({"x_B": 0.2345, "p_F": -1.234, "mu": -0.37, "t": 123456.7}, 10.0)
    with serving(lambda: ModbusServer(bank, b.map, "127.0.0.1", port)):
        link = ModbusLink(b.map, "127.0.0.1", port, timeout=2)
        got = link.read(("x_B", "p_F", "mu", "t", "u_F", "delta_F"))
        # the decoded value is the bank's, to the register's step (half of it: rounding)
        for name, want in (("x_B", 0.2345), ("p_F", -1.234), ("mu", -0.37), ("t", 123456.7)):
            step = b.map.registers[name].scale
            assert abs(got[name].value - want) <= 0.5 * step + 1e-12, name
            assert got[name].raw == b.map.registers[name].encode(want)
        link.write({"u_F": 1.2345, "chi_B": 3.1415, "delta_F": 0.0, "step": 7.0})
        vals = bank.get(("u_F", "chi_B", "delta_F", "step"))
        assert vals["u_F"] == pytest.approx(1.234, abs=1e-12)   # 1234 * 0.001
        assert vals["chi_B"] == pytest.approx(3.142, abs=1e-12)  # 1571 * 0.002
        assert vals["delta_F"] == 0.0 and vals["step"] == 7.0
        back = link.read(("u_F", "chi_B", "delta_F"))
        assert back["u_F"].value == vals["u_F"] and back["delta_F"].value == 0.0
        link.close()


def test_modbus_refuses_what_a_device_refuses():
    port = free_port()
    b = bench(port=port)
    bank = bank_of(b)
    with serving(lambda: ModbusServer(bank, b.map, "127.0.0.1", port)):
        c = ModbusTcpClient("127.0.0.1", port=port, timeout=2, retries=0)
        assert c.connect()
        # no signal at holding register 150: a write there is an illegal data address
        r = c.write_register(150, 1, device_id=1)
        assert r.isError() and r.exception_code == 2
        # half of the 32-bit step counter (holding 105-106)
        r = c.write_register(106, 1, device_id=1)
        assert r.isError() and r.exception_code == 2
        # unmapped addresses read as 0 between mapped ones
        r = c.read_input_registers(0, count=20, device_id=1)
        assert not r.isError() and r.registers[10:] == [0] * 10
        c.close()
        # an unknown function code: illegal function (01), over a raw socket
        with socket.create_connection(("127.0.0.1", port), timeout=2) as s:
            s.sendall(struct.pack(">HHHBB", 1, 0, 2, 1, 0x41))
            reply = s.recv(64)
        assert reply[7:] == bytes([0x41 | 0x80, 1])


def test_a_value_a_register_cannot_hold_is_served_as_a_device_does():
    r = Register("p_F", 0, "input", "int16", 0.001)
    assert r.decode(served_words(r, 1e9)) == pytest.approx(32.767)   # saturated
    assert r.decode(served_words(r, -1e9)) == pytest.approx(-32.768)
    assert served_words(r, math.nan) == NOT_IMPLEMENTED["int16"]
    u = Register("x_B", 0, "input", "uint16", 1e-4)
    assert served_words(u, math.nan) == (0xFFFF,)
    f = Register("w_L", 0, "input", "float32")
    assert math.isnan(f.decode(served_words(f, math.nan)))


def test_reads_are_grouped_and_writes_touch_only_mapped_registers():
    b = bench()
    regs = list(b.map.registers.values())
    inputs = [r for r in regs if r.kind == "input"]
    # the paper's measurements (input registers 0-7) are one request
    assert len(blocks(inputs, 125)) == 1
    holding = [r for r in regs if r.kind == "holding"]
    assert [[r.address for r in run] for run in runs(holding)] == [[100, 101, 102, 103, 104,
                                                                    105]]
    spread = [Register("a", 0, "input", "uint16"), Register("b", 40, "input", "uint16"),
              Register("c", 200, "input", "uint16")]
    assert [(a, n) for a, n, _ in blocks(spread, 125)] == [(0, 1), (40, 1), (200, 1)]
    near = [Register("a", 0, "input", "uint16"), Register("b", 10, "input", "int32")]
    assert [(a, n) for a, n, _ in blocks(near, 125)] == [(0, 12)]


def test_a_dropped_request_is_a_timeout_and_the_link_recovers():
    port = free_port()
    b = bench(port=port)
    faults = Faults((Fault("drop", 0.0, 100.0, (), 1.0),))
    bank = bank_of(b, faults)
    with serving(lambda: ModbusServer(bank, b.map, "127.0.0.1", port)):
        link = ModbusLink(b.map, "127.0.0.1", port, timeout=0.2)
        t0 = time.monotonic()
        with pytest.raises(LinkError, match="read input"):
            link.read(("x_B",))
        assert time.monotonic() - t0 < 2.0
        bank.publish({}, 200.0)   # the fault's window is over
        assert link.read(("x_B",))["x_B"].finite
        link.close()


# -- OPC UA ---------------------------------------------------------------------------------
def test_opcua_carries_doubles_bit_for_bit_with_their_timestamps():
    port = free_port()
    b = bench(protocol="opcua", port=port)
    faults = Faults((Fault("ignore_write", 0.0, 1e9, ("chi_B",)),))
    bank = bank_of(b, faults)
    x = 0.1 + 0.2   # 0.30000000000000004: no register would keep it
    bank.publish({"x_B": x}, 5.0)
    writable = [n for n, w in needs(paper()).items() if w.access == "write"]
    with serving(lambda: OpcUaServer(bank, b.map, "127.0.0.1", port, writable)):
        link = OpcUaLink(b.map, f"opc.tcp://127.0.0.1:{port}/droopmpc/", timeout=5)
        got = link.read(("x_B", "p_F"))
        assert got["x_B"].value == x
        assert got["x_B"].source == pytest.approx(bank.stamps["x_B"], abs=1e-3)
        link.write({"u_F": 1 / 3, "chi_B": 2.0})
        assert bank.get(("u_F",))["u_F"] == 1 / 3
        back = link.read(("u_F", "chi_B"))
        assert back["u_F"].value == 1 / 3
        # the write the lab ignores reads back as what the plant holds
        assert back["chi_B"].value == bank.get(("chi_B",))["chi_B"] != 2.0
        link.close()


def test_an_opcua_link_to_nothing_fails_in_one_line():
    b = bench(protocol="opcua", port=free_port())
    link = b.open()
    with pytest.raises(LinkError, match="cannot connect"):
        link.read(("x_B",))
    link.close()


# -- the bench file -------------------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ('[link]\nprotocol = "profibus"\n', "protocol = 'profibus' must be one of modbus, opcua"),
    ("[link]\nport = 70000\n", r"port = 70000 must be an integer in \[1, 65535\]"),
    ("[link]\ntimeout_s = 0\n", r"timeout_s = 0 must be a number in \[0.001, 60\]"),
    ("[serve]\ndeadline = 1.5\n", r"deadline = 1.5 must be a number in \[0.01, 0.9\]"),
    ("[serve]\nsped = 2\n", "unknown key.* sped; allowed: speed"),
    ("[serve]\nspeed = true\n", "speed = True must be a number"),
])
def test_a_bad_bench_file_is_refused_in_one_line(tmp_path, text, message):
    f = tmp_path / "bench.toml"
    f.write_text(text + PAPER_BENCH.read_text())
    with pytest.raises(BenchError, match=message) as err:
        Bench.load(f, paper())
    assert "\n" not in str(err.value) and str(f) in str(err.value)


def test_a_bad_fault_file_is_refused_in_one_line(tmp_path):
    f = tmp_path / "faults.toml"
    for text, message in (('[[fault]]\nkind = "gremlin"\n', "kind = 'gremlin' must be one of"),
                          ('[[fault]]\nkind = "nan"\nsignals = ["x_Q"]\n',
                           "x_Q is not a signal"),
                          ('[[fault]]\nkind = "drop"\nvalue = 2\n', r"must be in \[0, 1\]"),
                          ('[[fault]]\nkind = "nan"\nfrom_s = 5\nto_s = 5\n',
                           "must be below to_s")):
        f.write_text(text)
        with pytest.raises(ConfigError, match=message):
            Faults.load(f, ("x_B", "p_F"))


# -- the rules for readings -----------------------------------------------------------------
def test_each_faulty_reading_gets_its_verdict():
    b = bench()
    j = Judge(b, needs(paper()), interval=1800.0, soc_rate={"x_B": 0.6})
    now = time.time()
    ok = {"x_B": Reading(0.5, now, None, (5000,)), "p_F": Reading(0.3, now, None, (300,))}
    assert {n: v.kind for n, v in j.all(ok, 0.0).items()} == {"x_B": "ok", "p_F": "ok"}
    assert j.one("p_F", Reading(math.nan, now, None), now).kind == "no_value"
    assert j.one("x_B", Reading(6.5535, now, None, (0xFFFF,)), now).kind == "no_value"
    assert j.one("x_B", Reading(3.5, now, None, (35000,)), now).kind == "out_of_range"
    old = now - b.serve.max_age_s - 1
    assert j.one("x_B", Reading(0.5, now, old), now).kind == "stale"
    # a jump of the SoC beyond what one interval allows is refused once (a garbled
    # word); the true value after it is consistent with the last accepted one
    assert j.one("x_B", Reading(1.5, now, None), now, 1800.0).kind == "implausible"
    assert j.one("x_B", Reading(0.9, now, None), now, 3600.0).kind == "ok"
    # a jump that persists (a bench reset) is followed at the next reading
    j1 = Judge(b, needs(paper()), interval=1800.0, soc_rate={"x_B": 0.6})
    j1.all({"x_B": Reading(0.5, now, None)}, 0.0)
    assert j1.one("x_B", Reading(2.5, now, None), now, 1800.0).kind == "implausible"
    assert j1.one("x_B", Reading(2.55, now, None), now, 3600.0).kind == "ok"
    # after a long outage the allowance grows with the plant time between readings
    j2 = Judge(b, needs(paper()), interval=1800.0, soc_rate={"x_B": 0.6})
    j2.all({"x_B": Reading(0.5, now, None)}, 0.0)
    assert j2.one("x_B", Reading(2.0, now, None), now, 3 * 1800.0).kind == "ok"
    # a read-back within one register step is the value written
    assert j.same("u_F", 0.5566, 0.557) and not j.same("u_F", 0.5566, 0.559)
    assert not j.same("u_F", 0.5, math.nan)


def _plan(J=6) -> Decision:
    tr = {"u_F": np.linspace(0.5, 1.0, J), "u_B": np.linspace(0.1, -0.1, J),
          "u_PV": np.full(J, 2.0), "delta_F": np.array([1, 1, 1, 0, 0, 0]),
          "chi_F": np.full(J, 0.314), "chi_B": np.full(J, 3.141)}
    return Decision(u={"F": 0.5, "B": 0.1}, u_PV=2.0, delta={"F": 1},
                    chi={"F": 0.314, "B": 3.141}, objective=1.0, status="optimal", gap=0.0,
                    solve_time=0.1, path="optimal", trajectories=tr)


def test_a_step_without_a_decision_takes_the_plans_next_step_then_the_safe_state():
    cfg = ExperimentConfig()
    schema, safe = RunSchema.of(cfg.topology), safe_inputs(cfg.topology, cfg.microgrid)
    plan = _plan()
    for age in range(1, 6):
        d = plan_step(plan, age, schema, safe, cfg.microgrid)
        assert d.path == "shifted"
        assert d.u_PV == 2.0 and d.chi == {"F": 0.314, "B": 3.141}
        assert d.delta["F"] == plan.trajectories["delta_F"][age]
        # an FC the plan switches off gets no setpoint, as in a solved step
        want_u = plan.trajectories["u_F"][age] if d.delta["F"] else 0.0
        assert d.u["F"] == want_u and d.u["B"] == plan.trajectories["u_B"][age]
    for last, age in ((plan, 6), (plan, 9), (None, 1)):
        d = plan_step(last, age, schema, safe, cfg.microgrid)
        assert d.path == "heuristic" and d.inputs() == {
            "u_F": 0.2, "u_B": 0.0, "u_PV": cfg.microgrid.p_PV_max, "delta_F": 1,
            "chi_F": cfg.microgrid.chi_fixed, "chi_B": cfg.microgrid.chi_fixed}


def test_the_safe_state_gives_every_unit_a_setpoint_within_its_range():
    cfg = ExperimentConfig.from_toml(ROOT / "examples" / "four_units.toml")
    safe = safe_inputs(cfg.topology, cfg.microgrid)
    want = {n for n, w in needs(cfg.topology).items() if w.access == "write" and w.required}
    assert set(safe) == want
    for n, v in safe.items():
        w = needs(cfg.topology)[n]
        assert w.lo <= v <= w.hi, n


# -- one served step against a link that misbehaves on cue -----------------------------------
class FakeLink:
    """A link to a plant that holds ``values``; ``fail_writes`` writes raise, then
    writes land (a link lost during a write and restored); ``hold_writes`` names
    signals whose writes the plant does not apply."""

    protocol, address = "fake", "fake://"

    def __init__(self, values, fail_writes=0, hold_writes=(), fail_reads=0):
        self.values, self.fail_writes, self.hold = dict(values), fail_writes, set(hold_writes)
        self.fail_reads = fail_reads
        self.writes: list[dict] = []

    def read(self, names):
        if self.fail_reads > 0:
            self.fail_reads -= 1
            raise LinkError("fake://: read: timed out")
        now = time.time()
        return {n: Reading(self.values[n], now, None) for n in names}

    def write(self, values):
        if self.fail_writes > 0:
            self.fail_writes -= 1
            raise LinkError("fake://: write: connection reset")
        self.writes.append(dict(values))
        self.values.update({n: v for n, v in values.items() if n not in self.hold})

    def close(self):
        pass


def _server(tmp_path, speed=1800.0, **serve):
    from dataclasses import replace

    from cosim.bench.serve import Server

    cfg = ExperimentConfig().with_hours(2)
    b = bench()
    b = replace(b, serve=replace(b.serve, speed=speed, **serve))
    s = Server(cfg, "adaptive", b, tmp_path / "served", quiet=True)
    s._events, s.delta_prev, s.last_plan, s.plan_age, s.last_written = [], {"F": 1}, None, 0, None
    import concurrent.futures

    s.pool = concurrent.futures.ThreadPoolExecutor(1)
    (tmp_path / "served").mkdir()
    values = {"p_F": 0.5, "p_B": 0.1, "x_B": 0.3, "mu": 0.0, "w_PV": 0.0, "w_L": 0.8, "t": 0.0,
              "u_F": 0.2, "u_B": 0.0, "u_PV": 4.0, "delta_F": 1.0, "chi_F": 0.5, "chi_B": 0.5,
              "step": 0.0}
    return s, values


def test_a_solve_past_its_deadline_is_replaced_by_the_plan_or_the_safe_state(tmp_path):
    # 1 % of an interval at 1e5x: 0.18 ms of wall time, which no solve fits in
    s, values = _server(tmp_path, speed=1e5, deadline=0.01)
    link = FakeLink(values)
    s.step(link, 0, 0.0, time.monotonic())
    kinds = [e["kind"] for e in s._events]
    assert kinds == ["deadline", "fallback"]
    # no plan yet: the safe state is what was written, and committed
    assert link.writes == [{"u_F": 0.2, "u_B": 0.0, "u_PV": 4.0, "chi_F": 0.5, "chi_B": 0.5},
                           {"delta_F": 1}, {"step": 1.0}]
    s.pool.shutdown()


def test_a_write_lost_and_restored_within_the_deadline_lands_once(tmp_path):
    s, values = _server(tmp_path, deadline=0.9)
    link = FakeLink(values, fail_writes=2)
    s.step(link, 0, 0.0, time.monotonic())
    assert [e["kind"] for e in s._events] == []       # retried until it landed
    assert len(link.writes) == 3 and link.writes[2] == {"step": 1.0}
    assert link.values["u_F"] == link.writes[0]["u_F"]
    s.pool.shutdown()


def test_a_write_the_plant_does_not_apply_is_a_readback_mismatch(tmp_path):
    s, values = _server(tmp_path, deadline=0.9)
    link = FakeLink(values, hold_writes=("chi_B",))
    s.step(link, 0, 0.0, time.monotonic())
    (e,) = s._events
    assert e["kind"] == "readback" and e["detail"].startswith("chi_B wrote")
    s.pool.shutdown()


def test_writes_are_ordered_so_no_unit_passes_through_an_invalid_state(tmp_path):
    """An FC switched off gets its bit before its setpoint of 0 (on, at 0, it would
    sit below p_min); one switched on gets its setpoint before its bit."""
    s, _ = _server(tmp_path)
    s.delta_prev = {"F": 1}
    off = s._in_order({"u_F": 0.0, "chi_F": 0.0, "delta_F": 0, "u_B": 0.5})
    assert off == [{"delta_F": 0}, {"u_F": 0.0, "chi_F": 0.0, "u_B": 0.5}]
    s.delta_prev = {"F": 0}
    on = s._in_order({"u_F": 1.2, "chi_F": 0.3, "delta_F": 1, "u_B": 0.5})
    assert on == [{"u_F": 1.2, "chi_F": 0.3, "u_B": 0.5}, {"delta_F": 1}]
    s.pool.shutdown()


def test_measurements_missing_past_the_deadline_give_the_plans_next_step(tmp_path):
    s, values = _server(tmp_path, deadline=0.9)
    link = FakeLink(values)
    s.step(link, 0, 0.0, time.monotonic())           # a solved step: the plan
    plan = s.last_plan
    assert plan.path == "optimal"
    link.fail_reads = 10**6                           # nothing answers any more
    s.deadline_wall = 0.05
    link.writes.clear()
    s.step(link, 1, 1800.0, time.monotonic())
    kinds = [e["kind"] for e in s._events]
    assert kinds[:2] == ["missing", "fallback"]
    # the plan's step 1, written (writes still land), then the read-back is missing
    assert link.writes[0]["u_B"] == plan.trajectories["u_B"][1]
    s.pool.shutdown()


def test_a_plant_restarted_behind_the_controller_gets_the_lost_step_again(tmp_path):
    """The plant's clock goes back (a lab restarted from its last checkpoint): the
    controller steps nothing twice, and at the boundary of the step it last wrote
    it writes that step again, with its commit."""
    s, values = _server(tmp_path)
    link = FakeLink(values)
    inputs = {"u_F": 0.7, "u_B": -0.2, "u_PV": 1.0, "delta_F": 1, "chi_F": 0.314,
              "chi_B": 3.141}
    s.last_written = (3, inputs)
    reported: set = set()
    link.values["t"] = 4 * 1800.0          # at boundary 4, which the controller awaits
    assert s._plant_time(link, 4, reported) == 7200.0
    assert link.writes == []
    link.values["t"] = 3 * 1800.0 + 20.0   # restarted from boundary 3
    assert s._plant_time(link, 4, reported) == 5420.0
    kinds = [e["kind"] for e in s._events]
    assert kinds == ["clock_back", "recommit"]
    assert link.writes == [{**inputs, "step": 4.0}]
    # once per outage: the next reading writes nothing more
    link.values["t"] = 5430.0
    s._plant_time(link, 4, reported)
    assert len(link.writes) == 1
    s.pool.shutdown()


def test_without_a_plant_clock_the_controller_steps_on_its_own_wall_clock(tmp_path,
                                                                         monkeypatch):
    """A bench whose map has neither ``t`` nor ``step`` (most devices): the served
    run steps at its own boundaries, from its first start, and completes."""
    from cosim.bench.serve import serve

    text = PAPER_BENCH.read_text()
    cut = text.index("# The plant's clock and the controller's commit counter")
    f = tmp_path / "no_clock.toml"
    f.write_text("[serve]\nspeed = 3600.0\ndeadline = 0.9\n" + text[:cut])
    b = Bench.load(f, paper())
    assert not b.map.has("t") and not b.map.has("step")
    values = {"p_F": 0.5, "p_B": 0.1, "x_B": 0.3, "mu": 0.0, "w_PV": 0.0, "w_L": 0.8,
              "u_F": 0.2, "u_B": 0.0, "u_PV": 4.0, "delta_F": 1.0, "chi_F": 0.5, "chi_B": 0.5}
    link = FakeLink(values)
    monkeypatch.setattr(Bench, "open", lambda self: link)
    t0 = time.monotonic()
    serve(ExperimentConfig().with_hours(1.5), "adaptive", b, tmp_path / "served", quiet=True)
    wall = time.monotonic() - t0
    steps = pd.read_csv(tmp_path / "served" / "steps.csv")
    assert list(steps["k"]) == [0, 1, 2] and set(steps["path"]) == {"optimal"}
    # the third boundary is 2 intervals = 1 s of wall time after the first
    assert 1.0 <= wall < 10.0
    # every step wrote its decision, in the safe order, and nothing else
    assert len(link.writes) == 3 * 2 and all("step" not in w for w in link.writes)
    m = json.loads((tmp_path / "served" / "metrics.json").read_text())
    assert m["faults"] == {} and m["steps"] == m["intervals"] == 3


def test_intervals_that_passed_without_the_controller_are_missed_not_stepped(tmp_path,
                                                                            monkeypatch):
    """The plant is already in the run's last interval when the controller starts:
    the intervals before are recorded as missed, and only the last is stepped."""
    from cosim.bench.serve import serve

    f = tmp_path / "bench.toml"
    f.write_text("[serve]\ndeadline = 0.9\n" + PAPER_BENCH.read_text())
    b = Bench.load(f, paper())
    values = {"p_F": 0.5, "p_B": 0.1, "x_B": 0.3, "mu": 0.0, "w_PV": 0.0, "w_L": 0.8,
              "t": 2 * 1800.0 + 5.0, "u_F": 0.2, "u_B": 0.0, "u_PV": 4.0, "delta_F": 1.0,
              "chi_F": 0.5, "chi_B": 0.5, "step": 0.0}
    monkeypatch.setattr(Bench, "open", lambda self: FakeLink(values))
    serve(ExperimentConfig().with_hours(1.5), "adaptive", b, tmp_path / "served", quiet=True)
    steps = pd.read_csv(tmp_path / "served" / "steps.csv")
    assert list(steps["k"]) == [2]
    events = pd.read_csv(tmp_path / "served" / "events.csv")
    assert list(events["kind"]) == ["missed"] and "intervals 0..1" in events["detail"][0]
    m = json.loads((tmp_path / "served" / "metrics.json").read_text())
    assert (m["intervals"], m["steps"], m["faults"]) == (3, 1, {"missed": 1})


def test_a_hold_without_a_step_counter_in_the_map_is_refused_in_one_line(tmp_path):
    """The lab's hold waits for the controller's commit counter; a map without one
    cannot hold, and says so before the lab starts."""
    from cosim.bench.lab import Lab

    text = PAPER_BENCH.read_text()
    f = tmp_path / "no_clock.toml"
    f.write_text(text[:text.index("# The plant's clock and the controller's commit counter")])
    b = Bench.load(f, paper())
    for kw in ({"hold": 1.0}, {"hold": 0.0, "start_wait": 5.0}):
        with pytest.raises(ConfigError, match="maps no signal 'step'") as err:
            Lab(ExperimentConfig(), b, speed=1800.0, out=str(tmp_path / "lab"), **kw)
        assert "\n" not in str(err.value)
    assert not (tmp_path / "lab").exists()
    # the link study's labs wait for their controllers' first step: refused alike
    from cli_inprocess import droopmpc

    res = droopmpc("link-study", "--bench", str(f), "--out", str(tmp_path / "study"),
                   "--quick")
    assert res.returncode == 2 and "the map has no signal 'step'" in res.stderr
    assert not (tmp_path / "study").exists()
