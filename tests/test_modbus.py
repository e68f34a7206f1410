"""ModbusValves and check_valves against a real pymodbus TCP server on 127.0.0.1."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest
from modbus_server import TerminalServer

from pcc_pin.errors import HardwareError, NonFiniteError, ParameterError
from pcc_pin.hardware.valves import ModbusValves, check_valves

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

TIMEOUT = 0.3  # [s] client timeout used throughout
# [s] scheduling slack on top of it, for a loaded machine: the bounds still tell our timeout
# from pymodbus' own (3 s, 3 retries: 9 s and more) and from a hang; the times themselves:
# scripts/fault_campaign.py prints each fault's time to stop
MARGIN = 5.0


@pytest.fixture
def server() -> Iterator[TerminalServer]:
    srv = TerminalServer()
    yield srv
    srv.stop()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_contiguous_map_writes_mbar_in_order(server: TerminalServer) -> None:
    rng = np.random.default_rng(0)
    commands = [rng.uniform(0, 2, 12).round(4) for _ in range(5)]
    with ModbusValves("127.0.0.1", server.port, timeout=TIMEOUT) as v:
        assert v.contiguous
        for c in commands:
            v.send(c)
            np.testing.assert_allclose(v.read_back(), np.rint(c * 1000) / 1000, atol=0)
    assert [w[0] for w in server.writes] == [16] * 6  # one request per command, + the vent
    assert [w[1] for w in server.writes] == [0] * 6
    for w, c in zip(server.writes, commands):
        assert w[2] == [int(round(x * 1000)) for x in c]
    assert server.writes[-1][2] == [0] * 12
    assert server.registers[:12] == [0] * 12


def test_scattered_map_writes_each_register_in_chamber_order(server: TerminalServer) -> None:
    regs = [40, 3, 17, 8]
    with ModbusValves("127.0.0.1", server.port, n_chambers=4, register_map=regs,
                      timeout=TIMEOUT) as v:
        assert not v.contiguous
        v.send([0.25, 1.5, 0.001, 2.0])
        assert server.writes == [(6, 40, [250]), (6, 3, [1500]), (6, 17, [1]), (6, 8, [2000])]
        np.testing.assert_allclose(v.read_back(), [0.25, 1.5, 0.001, 2.0])
        assert [server.registers[r] for r in regs] == [250, 1500, 1, 2000]
    assert server.writes[-4:] == [(6, r, [0]) for r in regs]


def test_little_endian_registers(server: TerminalServer) -> None:
    with ModbusValves("127.0.0.1", server.port, n_chambers=2, byte_order="little",
                      timeout=TIMEOUT) as v:
        v.send([1.0, 0.5])  # 1000 = 0x03E8 -> 0xE803, 500 = 0x01F4 -> 0xF401
        assert server.writes[0][2] == [0xE803, 0xF401]
        np.testing.assert_allclose(v.read_back(), [1.0, 0.5])


def test_bad_commands_never_reach_the_wire(server: TerminalServer) -> None:
    with ModbusValves("127.0.0.1", server.port, n_chambers=4, timeout=TIMEOUT) as v:
        v.send([0.1, 0.2, 0.3, 0.4])
        before = list(server.writes)
        with pytest.raises(NonFiniteError):
            v.send([0.1, np.nan, 0.3, 0.4])
        with pytest.raises(ParameterError):
            v.send([0.1, 2.1, 0.3, 0.4])
        with pytest.raises(ParameterError):
            v.send([0.1, -0.5, 0.3, 0.4])
        assert server.writes == before
        np.testing.assert_allclose(v.read_back(), [0.1, 0.2, 0.3, 0.4])


def test_stopped_server_raises_hardware_error_within_timeout(server: TerminalServer) -> None:
    v = ModbusValves("127.0.0.1", server.port, timeout=TIMEOUT)
    v.send(np.full(12, 0.2))
    server.stop()
    for _ in range(2):  # the dropped connection, then the refused reconnection
        t0 = time.monotonic()
        with pytest.raises(HardwareError, match="Modbus/TCP 127.0.0.1"):
            v.send(np.full(12, 0.3))
        assert time.monotonic() - t0 < TIMEOUT + MARGIN
    t0 = time.monotonic()
    with pytest.raises(HardwareError):
        v.close()  # the vent cannot get through; the socket is released anyway
    assert time.monotonic() - t0 < TIMEOUT + MARGIN
    assert v.closed


def test_silent_terminal_times_out() -> None:
    """A peer that accepts the connection and never answers: bounded by the timeout."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    try:
        v = ModbusValves("127.0.0.1", listener.getsockname()[1], n_chambers=2, timeout=TIMEOUT)
        t0 = time.monotonic()
        with pytest.raises(HardwareError, match="failed"):
            v.send([0.5, 0.5])
        assert time.monotonic() - t0 < TIMEOUT + MARGIN
        with pytest.raises(HardwareError):
            v.close()
    finally:
        listener.close()


def test_no_terminal_fails_fast() -> None:
    t0 = time.monotonic()
    with pytest.raises(HardwareError, match="cannot connect"):
        ModbusValves("127.0.0.1", _free_port(), timeout=TIMEOUT)
    assert time.monotonic() - t0 < TIMEOUT + MARGIN


def test_modbus_exception_response_is_a_hardware_error(server: TerminalServer) -> None:
    with pytest.raises(HardwareError, match="exception code 2"):
        with ModbusValves("127.0.0.1", server.port, n_chambers=2, register_map=[100, 101],
                          timeout=TIMEOUT) as v:
            v.send([0.1, 0.1])


@pytest.mark.parametrize("kwargs, match", [
    ({"register_map": [0, 1, 2]}, "register_map"),
    ({"register_map": [0, 1, 1, 2]}, "repeated"),
    ({"register_map": [0, 1, 2, 70000]}, "register_map"),
    ({"scale": 0.0}, "scale"),
    ({"p_max": 100.0}, "16-bit"),
    ({"byte_order": "middle"}, "byte_order"),
    ({"timeout": 0.0}, "timeout"),
    ({"unit_id": 300}, "unit_id"),
])
def test_bad_modbus_settings(kwargs: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        ModbusValves("127.0.0.1", 1, n_chambers=4, **kwargs)


def test_check_valves_ramps_each_valve_and_vents(server: TerminalServer) -> None:
    lines: list[str] = []
    report = check_valves("127.0.0.1", server.port, n_chambers=4, ramp_to_bar=0.3,
                          ramp_time=0.1, rate_hz=40, progress=lines.append, timeout=TIMEOUT,
                          sleep=lambda s: None)
    assert report["ok"] and report["vented"]
    assert report["initial_bar"] == [0.0] * 4 and report["final_bar"] == [0.0] * 4
    writes = [w[2] for w in server.writes]
    assert all(w[0] == 16 for w in server.writes)
    ramp = [0, 150, 300, 150, 0]  # 0.1 s at 40 Hz: 4 steps up and down, both ends at 0
    for j in range(4):
        block = np.array(writes[5 * j:5 * j + 5])
        assert block[:, j].tolist() == ramp
        assert np.all(np.delete(block, j, axis=1) == 0), "one valve at a time"
    assert writes[20:] == [[0] * 4]  # the final vent (close() does not repeat it)
    assert server.registers[:4] == [0] * 4
    assert [v["peak_read_bar"] for v in report["valves"]] == [0.3] * 4
    assert [v["register"] for v in report["valves"]] == [0, 1, 2, 3]
    assert any("valve 4/4" in line for line in lines)


def test_check_valves_vents_when_the_terminal_refuses(server: TerminalServer) -> None:
    """The terminal starts refusing set-points during valve 2: the check raises, vents (the
    terminal still accepts zeros) and attaches what it had read."""
    def progress(line: str) -> None:
        if line.startswith("valve 2/"):
            server.refuse_nonzero = True

    with pytest.raises(HardwareError, match="exception code") as info:
        check_valves("127.0.0.1", server.port, n_chambers=3, ramp_time=0.1, rate_hz=40,
                     progress=progress, timeout=TIMEOUT, sleep=lambda s: None)
    report = info.value.report  # type: ignore[attr-defined]
    assert [v["chamber"] for v in report["valves"]] == [0]
    assert server.writes[-1][2] == [0, 0, 0]
    assert server.registers[:3] == [0, 0, 0]


def test_check_valves_never_hangs_when_the_terminal_dies(server: TerminalServer) -> None:
    lines: list[str] = []

    def progress(line: str) -> None:
        lines.append(line)
        if line.startswith("valve 2/"):
            server.stop()

    t0 = time.monotonic()
    with pytest.raises(HardwareError):
        check_valves("127.0.0.1", server.port, n_chambers=3, ramp_time=0.1, rate_hz=40,
                     progress=progress, timeout=TIMEOUT, sleep=lambda s: None)
    assert time.monotonic() - t0 < 3 * TIMEOUT + MARGIN
    assert any(line.startswith("could not vent") for line in lines)


def test_one_owner_per_terminal(server: TerminalServer) -> None:
    """A second backend on the same terminal (same host:port:unit, however the host is
    spelled) is refused before it connects; another unit is another lock; closing (or dying)
    releases it."""
    from pcc_pin.hardware.lock import TerminalLock

    with ModbusValves("127.0.0.1", server.port, n_chambers=2, timeout=TIMEOUT) as first:
        first.send([0.2, 0.3])
        for host in ("127.0.0.1", "localhost"):
            with pytest.raises(HardwareError, match=r"is in use by another pcc-pin process "
                               rf"\(pid {os.getpid()}, lock .*\): one owner per terminal$"):
                ModbusValves(host, server.port, n_chambers=2, timeout=TIMEOUT)
        assert server.writes == [(16, 0, [200, 300])]  # nothing from the refused ones
        TerminalLock("127.0.0.1", server.port, 2).release()  # unit 2: free
    with ModbusValves("127.0.0.1", server.port, n_chambers=2, timeout=TIMEOUT):
        pass  # released by close()


def test_watchdog_writes_and_heartbeat_reach_the_terminal_first(server: TerminalServer
                                                                  ) -> None:
    """The terminal's own watchdog is armed before any set-point; the heartbeat register
    counts every command (vents included)."""
    with ModbusValves("127.0.0.1", server.port, n_chambers=2, timeout=TIMEOUT,
                      watchdog_writes=[(40, 250), (41, 1)], heartbeat_register=42) as v:
        assert server.writes == [(6, 40, [250]), (6, 41, [1])]
        v.send([0.1, 0.2])
        v.send([0.3, 0.4])
    assert server.writes[2:] == [(16, 0, [100, 200]), (6, 42, [1]), (16, 0, [300, 400]),
                                 (6, 42, [2]), (16, 0, [0, 0]), (6, 42, [3])]


def _foreign_write(port: int, address: int, value: int) -> None:
    from pymodbus.client import ModbusTcpClient

    other = ModbusTcpClient("127.0.0.1", port=port, timeout=TIMEOUT)
    assert other.connect()
    other.write_register(address, value)
    other.close()


def test_read_back_detects_a_foreign_writer(server: TerminalServer) -> None:
    """With read_back_every = 3 the registers are read back before commands 4, 7, 10: they
    must hold this process's last command. A foreign value overwritten in time is no alarm; one
    still there is (HardwareError naming the register, the command not sent)."""
    with ModbusValves("127.0.0.1", server.port, n_chambers=2, timeout=TIMEOUT,
                      read_back_every=3) as v:
        for _ in range(4):
            v.send([0.1, 0.2])  # 1..4
        _foreign_write(server.port, 1, 1500)  # another client: 1.5 bar on chamber 1
        for _ in range(5):
            v.send([0.1, 0.2])  # 5 overwrites it; 7's read-back sees ours; 8, 9
        _foreign_write(server.port, 1, 1500)
        n = len(server.writes)
        with pytest.raises(HardwareError, match=r"another client is writing to the terminal: "
                           r"register 1 holds 1\.5 bar, this process wrote 0\.2 bar$"):
            v.send([0.1, 0.2])  # 10: read back first
        assert len(server.writes) == n  # 10 was not sent
    assert server.writes[-1] == (16, 0, [0, 0])  # vented on close


def test_check_valves_arguments() -> None:
    with pytest.raises(ParameterError, match="ramp_to_bar"):
        check_valves("127.0.0.1", 1, ramp_to_bar=2.5, progress=None)
    with pytest.raises(ParameterError, match="rate_hz"):
        check_valves("127.0.0.1", 1, rate_hz=0, progress=None)
