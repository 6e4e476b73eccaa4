#!/usr/bin/env python3
"""Drives a Dynamixel bus with ROBOTIS's official Python SDK (PyPI dynamixel-sdk 4.1.0) and
prints what it saw as JSON, for tests/sdk.rs to check against the simulated head.

    .venv/bin/python tests/sdk/sdk_session.py /dev/pts/N

Known SDK quirks, handled here rather than hidden:
- it accepts only a fixed list of baud rates: 1 000 000 is on it;
- GroupSyncRead drops replies that come out of ID order: the IDs are added in the order the
  simulated bus answers (the order listed);
- it busy-polls with a timeout of byte time x length + 34 ms; a lockstep simulator answers
  well inside that.
"""
import json
import sys

from dynamixel_sdk import (COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler,
                           PortHandler)

IDS = [2, 1, 3]  # pitch, yaw, roll in the default robot.toml
ADDR_RDT, ADDR_HOMING, ADDR_TORQUE, ADDR_GOAL, ADDR_PRESENT = 9, 20, 64, 116, 132


def main(path):
    port, ph = PortHandler(path), PacketHandler(2.0)
    if not port.openPort() or not port.setBaudRate(1_000_000):
        raise SystemExit(f"cannot open {path}")
    out = {}

    out["ping"] = {}
    for i in IDS:
        model, result, error = ph.ping(port, i)
        out["ping"][str(i)] = [model, result, error]
    found, result = ph.broadcastPing(port)
    out["broadcast_ping"] = sorted(found.keys()) if result == COMM_SUCCESS else result

    # Plain write and read-back of an EEPROM byte (torque is off).
    out["rdt_write"] = ph.write1ByteTxRx(port, 1, ADDR_RDT, 0)
    out["rdt_read"] = ph.read1ByteTxRx(port, 1, ADDR_RDT)

    # Homing Offset -1 followed by Moving Threshold 253: the payload holds FF FF FF FF FD,
    # which must be byte-stuffed both ways.
    payload = [0xFF, 0xFF, 0xFF, 0xFF, 0xFD, 0x00, 0x00, 0x00]
    out["stuffed_write"] = ph.writeTxRx(port, 3, ADDR_HOMING, 8, payload)
    data, result, error = ph.readTxRx(port, 3, ADDR_HOMING, 8)
    out["stuffed_read"] = [list(data), result, error]

    for i in IDS:
        ph.write1ByteTxRx(port, i, ADDR_TORQUE, 1)
    # EEPROM with torque on: the servo answers with an access error (7).
    out["eeprom_torque_on"] = ph.write1ByteTxRx(port, 1, ADDR_RDT, 10)

    goal = {2: 2048 + 114, 1: 2048 - 228, 3: 2048 - 57}
    sync_write = GroupSyncWrite(port, ph, ADDR_GOAL, 4)
    for i in IDS:
        sync_write.addParam(i, list(goal[i].to_bytes(4, "little")))
    sync_read = GroupSyncRead(port, ph, ADDR_PRESENT, 4)
    for i in IDS:
        sync_read.addParam(i)
    failures = 0
    for _ in range(100):
        failures += sync_write.txPacket() != COMM_SUCCESS
        failures += sync_read.txRxPacket() != COMM_SUCCESS
    out["sync_failures"] = failures
    out["goal"] = {str(i): goal[i] for i in IDS}
    out["sync_read"] = {str(i): sync_read.getData(i, ADDR_PRESENT, 4) for i in IDS}
    out["fast_sync_read_result"] = sync_read.fastSyncRead()
    out["fast_sync_read"] = {str(i): sync_read.getData(i, ADDR_PRESENT, 4) for i in IDS}
    port.closePort()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
