#!/usr/bin/env python3
"""Plays the simulator against saa-fc-emu over SLCAN, with python-can.

Everything protocol-specific here is written from docs/hil-protocol.md alone
(header and payload layouts, the CAN identifier plan, tail bytes, CRC-16 of
multi-frame transfers); python-can's slcan interface carries the frames.

usage: slcan_peer.py PTY_PATH
prints one JSON line: what the board answered.
"""
import json
import struct
import sys
import time

import can

SIM_NODE = 1


def crc16_ccitt_false(data):
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


PRIORITY = {0x01: 4, 0x02: 4, 0x03: 4, 0x04: 4, 0x10: 2, 0x11: 3, 0x12: 3, 0x13: 3, 0x14: 3, 0x20: 1, 0x30: 1, 0x31: 5, 0x40: 2, 0x50: 6}
LENGTH = {0x02: 24, 0x30: 64, 0x31: 64, 0x50: 24}


def packet(kind, seq, t_ns, payload):
    return struct.pack("<BBHIQ", kind, 1, 0, seq, t_ns) + payload


def frames(pkt, transfer_id):
    kind = pkt[0]
    can_id = (PRIORITY[kind] << 26) | (kind << 18) | (SIM_NODE << 11)
    if len(pkt) <= 7:
        return [can.Message(arbitration_id=can_id, is_extended_id=True, data=pkt + bytes([0xC0 | transfer_id]))]
    stream = struct.pack("<H", crc16_ccitt_false(pkt)) + pkt
    chunks = [stream[i:i + 7] for i in range(0, len(stream), 7)]
    out = []
    for i, chunk in enumerate(chunks):
        tail = transfer_id | (0x80 if i == 0 else 0) | (0x40 if i == len(chunks) - 1 else 0) | (0x20 if i % 2 else 0)
        out.append(can.Message(arbitration_id=can_id, is_extended_id=True, data=chunk + bytes([tail])))
    return out


class Reassembler:
    def __init__(self):
        self.inflight = {}

    def push(self, msg):
        data = bytes(msg.data)
        tail, body = data[-1], data[:-1]
        kind = (msg.arbitration_id >> 18) & 0xFF
        sot, eot = tail & 0x80, tail & 0x40
        if sot and eot:
            return body
        if sot:
            self.inflight[kind] = bytearray(body)
            return None
        buf = self.inflight.get(kind)
        if buf is None:
            return None
        buf += body
        if not eot:
            return None
        del self.inflight[kind]
        crc, pkt = struct.unpack("<H", buf[:2])[0], bytes(buf[2:2 + LENGTH.get(kind, len(buf) - 2)])
        if crc != crc16_ccitt_false(pkt):
            raise SystemExit(f"CRC mismatch on a type 0x{kind:02x} transfer")
        return pkt


def main(path):
    bus = can.Bus(interface="slcan", channel=path, bitrate=1000000)
    tid = {}
    seq = [0]

    def send(kind, t_ns, payload):
        seq[0] += 1
        pkt = packet(kind, seq[0], t_ns, payload)
        t = tid.get(kind, 0)
        tid[kind] = (t + 1) % 32
        for m in frames(pkt, t):
            bus.send(m)
        return seq[0]

    rx = Reassembler()

    def receive(kind, timeout=3.0):
        deadline = time.time() + timeout
        while time.time() < deadline:
            msg = bus.recv(timeout=0.2)
            if msg is None or not msg.is_extended_id:
                continue
            pkt = rx.push(msg)
            if pkt and pkt[0] == kind:
                return pkt
        raise SystemExit(f"no packet of type 0x{kind:02x} from the board")

    result = {}
    # Hello: version 1, simulator, lockstep, 120 Hz, session 77.
    send(0x01, 0, struct.pack("<BBBBHHI", 1, 0, 1, 0, 120, 0, 77))
    ack = receive(0x02)
    kind, version, _, _, _ = struct.unpack("<BBHIQ", ack[:16])
    proto, accepted, _, board_id = struct.unpack("<BBHI", ack[16:24])
    result["hello_ack"] = {"header_version": version, "protocol_version": proto, "accepted": accepted, "board_id": board_id}
    # Engage at a trim of throttle 0.5, then 20 steps of level-flight sensors and a Sync each.
    send(0x03, 0, struct.pack("<8f", 0, 0, 0, 0.5, 0, 0, 0, 0))
    answers = []
    for k in range(20):
        t_ns = k * 8_333_333
        send(0x10, t_ns, struct.pack("<6f", 0.0, 0.0, 0.0, 0.0, 0.0, -9.81))
        send(0x11, t_ns, struct.pack("<3f", 20.6, 1.6, 43.4))
        send(0x12, t_ns, struct.pack("<2f", 89875.0, 281.65))
        send(0x13, t_ns, struct.pack("<f", 520.0))
        sync_seq = send(0x20, t_ns, struct.pack("<QII", k, 8_333_333, 0))
        act = receive(0x30)
        ack_seq, _, board_time_ns = struct.unpack("<IIQ", act[16:32])
        channels = struct.unpack("<8f", act[32:64])
        answers.append({"sync_seq": sync_seq, "ack_seq": ack_seq, "board_time_ns": board_time_ns, "throttle": channels[3]})
    result["steps"] = answers
    # Bye: the board closes the line as soon as it has it, so the flush of
    # our last frame (or the adapter's close command) may meet a hung-up pty.
    try:
        send(0x04, 0, bytes(8))
        bus.shutdown()
    except can.CanOperationError:
        pass
    print(json.dumps(result))


if __name__ == "__main__":
    main(sys.argv[1])
