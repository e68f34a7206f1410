"""A bus of Dynamixel X-series servos on a pseudo-terminal, speaking protocol 2.0 (the
tests' witness for :mod:`pcc_pin.hardware.motors.dynamixel`; written from ROBOTIS's protocol
2.0 e-manual, independently of the SDK: its own CRC, byte stuffing and control table).

Run in its own process::

    python tests/dynamixel_emulator.py --ids 1,2,3 --port-file PORT --log LOG.jsonl
        [--stall-after N]

It opens a pty, writes the slave's path to ``PORT`` and serves until killed. Every accepted
write (WRITE and SYNC_WRITE) is one JSON line ``{"t", "id", "addr", "size", "value"}`` in
``LOG`` (flushed at once: the witness survives any way the client stops); a refused one is
logged with ``"refused"`` (its error code). ``--stall-after N``: after N instruction packets
it reads and drops everything (a bus that stopped answering).

Servo model: torque on -> the present position is the goal; a goal outside the EEPROM
limits [52, 48] is refused (data limit error, 0x06), an EEPROM write (address < 64) with the
torque on is refused (access error, 0x07). Present current: 100 units while the torque is on.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import tty

HEADER = b"\xff\xff\xfd\x00"
PING, READ, WRITE, SYNC_READ, SYNC_WRITE, STATUS = 0x01, 0x02, 0x03, 0x82, 0x83, 0x55
BROADCAST = 0xFE
SIZES = {11: 1, 48: 4, 52: 4, 64: 1, 116: 4, 126: 2, 132: 4}  # the emulated fields [bytes]


def crc16(data: bytes) -> int:
    """CRC-16 of protocol 2.0: polynomial 0x8005, initial 0, not reflected (bit by bit)."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def stuff(payload: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD in the payload (the header excluded)."""
    out = bytearray()
    for b in payload:
        out.append(b)
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes) -> bytes:
    out = bytearray()
    i = 0
    while i < len(payload):
        out.append(payload[i])
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd" and i + 1 < len(payload) \
                and payload[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


def packet(dxl_id: int, body: bytes) -> bytes:
    """A whole packet: header, id, length, the (stuffed) body, CRC."""
    body = stuff(body)
    head = HEADER + bytes([dxl_id]) + (len(body) + 2).to_bytes(2, "little")
    raw = head + body
    return raw + crc16(raw).to_bytes(2, "little")


class Servo:
    def __init__(self) -> None:
        self.table = bytearray(256)
        self.set(11, 3)
        self.set(48, 4095)
        self.set(52, 0)
        self.set(132, 2048)
        self.set(116, 2048)

    def get(self, addr: int, size: int | None = None) -> int:
        size = size or SIZES[addr]
        return int.from_bytes(self.table[addr:addr + size], "little",
                              signed=addr in (126, 132))

    def set(self, addr: int, value: int) -> None:
        size = SIZES[addr]
        self.table[addr:addr + size] = (value & ((1 << 8 * size) - 1)).to_bytes(size, "little")

    def write(self, addr: int, data: bytes) -> int:
        """Write ``data`` at ``addr``; the error code (0: accepted)."""
        if addr not in SIZES or SIZES[addr] != len(data):
            return 0x04
        value = int.from_bytes(data, "little", signed=addr == 116)
        if addr < 64 and self.get(64):
            return 0x07
        if addr == 116 and not self.get(52) <= value <= self.get(48):
            return 0x06
        self.set(addr, value)
        if self.get(64):
            self.set(132, self.get(116))
        self.set(126, 100 if self.get(64) else 0)
        return 0


class Bus:
    def __init__(self, ids: list[int], log_path: str, stall_after: int | None) -> None:
        self.servos = {i: Servo() for i in ids}
        self.log = open(log_path, "a", buffering=1)
        self.stall_after, self.packets = stall_after, 0

    def note(self, dxl_id: int, addr: int, data: bytes, error: int) -> None:
        entry = {"t": time.time(), "id": dxl_id, "addr": addr, "size": len(data),
                 "value": int.from_bytes(data, "little", signed=addr in (116, 132))}
        if error:
            entry["refused"] = error
        self.log.write(json.dumps(entry) + "\n")

    def status(self, dxl_id: int, error: int = 0, params: bytes = b"") -> bytes:
        return packet(dxl_id, bytes([STATUS, error]) + params)

    def handle(self, dxl_id: int, inst: int, p: bytes) -> bytes:
        self.packets += 1
        if self.stall_after is not None and self.packets > self.stall_after:
            return b""
        targets = list(self.servos) if dxl_id == BROADCAST else \
            [dxl_id] if dxl_id in self.servos else []
        out = b""
        if inst == PING:
            for i in targets:
                out += self.status(i, 0, (1020).to_bytes(2, "little") + b"\x2d")
        elif inst == READ and dxl_id in self.servos:
            addr, size = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
            out = self.status(dxl_id, 0, bytes(self.servos[dxl_id].table[addr:addr + size]))
        elif inst == WRITE:
            addr, data = int.from_bytes(p[:2], "little"), p[2:]
            for i in targets:
                err = self.servos[i].write(addr, data)
                self.note(i, addr, data, err)
                if dxl_id != BROADCAST:
                    out = self.status(i, err)
        elif inst == SYNC_WRITE:
            addr, size = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
            for k in range(4, len(p), size + 1):
                i, data = p[k], p[k + 1:k + 1 + size]
                if i in self.servos:
                    self.note(i, addr, data, self.servos[i].write(addr, data))
        elif inst == SYNC_READ:
            addr, size = int.from_bytes(p[:2], "little"), int.from_bytes(p[2:4], "little")
            for i in p[4:]:
                if i in self.servos:
                    out += self.status(i, 0, bytes(self.servos[i].table[addr:addr + size]))
        return out


def serve(bus: Bus, fd: int) -> None:
    buf = bytearray()
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # no client at the moment: wait for the next
            time.sleep(0.005)
            continue
        buf += chunk
        while True:
            start = buf.find(HEADER)
            if start < 0:
                del buf[:-3]
                break
            del buf[:start]
            if len(buf) < 7:
                break
            length = int.from_bytes(buf[5:7], "little")
            if len(buf) < 7 + length:
                break
            raw, rest = bytes(buf[:7 + length]), buf[7 + length:]
            buf = bytearray(rest)
            if crc16(raw[:-2]) != int.from_bytes(raw[-2:], "little"):
                continue  # a corrupt packet gets no answer
            body = unstuff(raw[7:-2])
            reply = bus.handle(raw[4], body[0], body[1:])
            if reply:
                os.write(fd, reply)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ids", required=True)
    ap.add_argument("--port-file", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--stall-after", type=int, default=None)
    a = ap.parse_args()
    master, slave = os.openpty()
    tty.setraw(slave)
    bus = Bus([int(x) for x in a.ids.split(",")], a.log, a.stall_after)
    name = os.ttyname(slave)
    with open(a.port_file + ".tmp", "w") as f:
        f.write(name)
    os.replace(a.port_file + ".tmp", a.port_file)  # the slave stays open here: no EIO
    serve(bus, master)


if __name__ == "__main__":
    main()
