#!/usr/bin/env python3
"""Checks the simulated head against the X-series e-manual (XM430-W350) and the Protocol 2.0
page, with ROBOTIS's official Python SDK (PyPI dynamixel-sdk 4.1.0) as the client, as a robot
builder's own tools would talk to it. Prints one JSON object per check:
{"name", "section", "ok", "detail"}; tests/sim.rs runs it against `nod sim` (real-time clock)
and requires every check to pass.

    .venv/bin/python tests/sdk/emanual_checks.py /dev/pts/N

Sections cited are those of emanual.robotis.com: docs/en/dxl/x/xm430-w350/ ("control table"
entries by name and address) and docs/en/dxl/protocol2/ (instructions, the status packet's
error table). The checks change the servos' settings; they run in this order, the last ones
leaving the bus with two servos on one ID.
"""
import json
import sys
import time

from dynamixel_sdk import (COMM_SUCCESS, GroupBulkRead, GroupSyncRead, PacketHandler,
                           PortHandler)

YAW, PITCH, ROLL = 1, 2, 3
RESULT_FAIL, DATA_RANGE, DATA_LENGTH, DATA_LIMIT, ACCESS = 1, 4, 5, 6, 7
A = {"homing": 20, "mode": 11, "torque": 64, "srl": 68, "vel_i": 76, "vel_p": 78,
     "pos_d": 80, "pos_i": 82, "ff2": 88, "ff1": 90, "watchdog": 98, "goal_pwm": 100,
     "goal_current": 102, "goal_velocity": 104, "goal": 116, "tick": 120, "present_pwm": 124,
     "present": 132, "temperature": 146, "ind_addr1": 168, "ind_data1": 224,
     "ind_addr29": 578}

port, ph = None, PacketHandler(2.0)
results = []


def check(name, section, ok, detail):
    results.append({"name": name, "section": section, "ok": bool(ok), "detail": detail})


def u32(v):
    return v & 0xFFFFFFFF


def s16(v):
    return v - 0x10000 if v >= 0x8000 else v


def s32(v):
    return v - 0x100000000 if v >= 0x80000000 else v


def retried(call):
    """`call()` again (up to 3 tries) while the bus itself failed (a timeout on a loaded
    machine), as a robot builder's tool would; a servo's error code is an answer, not retried."""
    for attempt in range(3):
        if attempt:
            # A late reply to the failed try must not pass for this one's.
            time.sleep(0.05)
            port.clearPort()
        out = list(call())
        result = out[-2] if len(out) == 3 else out[0]
        if result == COMM_SUCCESS:
            break
    return out


def w1(i, a, v):
    return retried(lambda: ph.write1ByteTxRx(port, i, a, v))


def w2(i, a, v):
    return retried(lambda: ph.write2ByteTxRx(port, i, a, v & 0xFFFF))


def w4(i, a, v):
    return retried(lambda: ph.write4ByteTxRx(port, i, a, u32(v)))


def r1(i, a):
    return retried(lambda: ph.read1ByteTxRx(port, i, a))


def r2(i, a):
    return retried(lambda: ph.read2ByteTxRx(port, i, a))


def r4(i, a):
    v, result, error = retried(lambda: ph.read4ByteTxRx(port, i, a))
    return [s32(v), result, error]


def defaults():
    got = {k: r2(YAW, A[k]) for k in ["vel_i", "vel_p", "pos_d", "pos_i", "ff2", "ff1"]}
    want = {"vel_i": 1920, "vel_p": 100, "pos_d": 0, "pos_i": 0, "ff2": 0, "ff1": 0}
    check("gain_defaults", "Velocity I Gain (76), Velocity P Gain (78), Position D/I Gain "
          "(80, 82), Feedforward 2nd/1st Gain (88, 90)",
          all(got[k] == [want[k], 0, 0] for k in want), got)
    ind = [r2(YAW, A["ind_addr1"]), r2(YAW, A["ind_addr29"])]
    check("indirect_address_defaults", "Indirect Address 1 (168) = 224, Indirect Address 29 "
          "(578) = 634", ind == [[224, 0, 0], [634, 0, 0]], ind)


def goals_and_their_limits():
    pwm = [w2(YAW, A["goal_pwm"], 300), r2(YAW, A["goal_pwm"]), w2(YAW, A["goal_pwm"], 886),
           w2(YAW, A["goal_pwm"], -886)]
    check("goal_pwm", "Goal PWM (100): -PWM Limit(36) ~ PWM Limit(36); beyond it a data limit "
          "error (Protocol 2.0, Status Packet: 0x06)",
          pwm == [[0, 0], [300, 0, 0], [0, DATA_LIMIT], [0, DATA_LIMIT]], pwm)
    cur = [w2(YAW, A["goal_current"], 1193), w2(YAW, A["goal_current"], 1194)]
    check("goal_current", "Goal Current (102): -Current Limit(38) ~ Current Limit(38)",
          cur == [[0, 0], [0, DATA_LIMIT]], cur)
    vel = [w4(YAW, A["goal_velocity"], 200), w4(YAW, A["goal_velocity"], 201),
           w4(YAW, A["goal_velocity"], -201), w4(YAW, A["goal_velocity"], 0)]
    check("goal_velocity", "Goal Velocity (104): -Velocity Limit(44) ~ Velocity Limit(44) "
          "(XM430-W350 default 200)",
          vel == [[0, 0], [0, DATA_LIMIT], [0, DATA_LIMIT], [0, 0]], vel)
    pos = [w4(YAW, A["goal"], 4095), w4(YAW, A["goal"], 4096), w4(YAW, A["goal"], -1)]
    check("goal_position_limits", "Goal Position (116): Min Position Limit(52) ~ Max Position "
          "Limit(48) in Position Control Mode", pos == [[0, 0], [0, DATA_LIMIT], [0, DATA_LIMIT]],
          pos)


def operating_modes():
    got = [w1(YAW, A["mode"], m) for m in [2, 6, 16, 0, 1, 5, 3]]
    want = [[0, DATA_RANGE], [0, DATA_RANGE]] + [[0, 0]] * 5
    check("operating_mode_values", "Operating Mode (11): 0, 1, 3, 4, 5, 16 only; any other "
          "value is out of range (0x04)", got == want, got)
    ext = [w1(YAW, A["mode"], 4), w4(YAW, A["goal"], 100_000), w4(YAW, A["goal"], -1_048_575),
           w4(YAW, A["goal"], 1_048_576), w1(YAW, A["mode"], 3), w4(YAW, A["goal"], 2048)]
    check("extended_position_mode", "Operating Mode (11) 4, Goal Position (116): "
          "-1,048,575 ~ 1,048,575, position limits unused",
          ext == [[0, 0], [0, 0], [0, 0], [0, DATA_RANGE], [0, 0], [0, 0]], ext)


def error_codes():
    got = {"part_of_an_entry": w1(YAW, 117, 1), "undefined_address": w1(YAW, 150, 1),
           "read_only": w4(YAW, A["present"], 0), "read_past_the_table": r1(YAW, 662)[1:]}
    want = {"part_of_an_entry": [0, DATA_LENGTH], "undefined_address": [0, ACCESS],
            "read_only": [0, ACCESS], "read_past_the_table": [0, ACCESS]}
    check("error_codes", "Protocol 2.0, Status Packet: 0x05 writing part of an item, 0x07 "
          "read-only or undefined address", got == want, got)


def indirect():
    setup = [w2(YAW, A["ind_addr1"] + 2 * k, A["present"] + k) for k in range(4)]
    setup += [w2(YAW, A["ind_addr1"] + 8 + 2 * k, A["goal"] + k) for k in range(4)]
    via, direct = r4(YAW, A["ind_data1"]), r4(YAW, A["present"])
    write = [w4(YAW, A["ind_data1"] + 4, 2100), r4(YAW, A["goal"]),
             w4(YAW, A["ind_data1"] + 4, 5000), w2(YAW, A["ind_addr1"], 40)]
    ok = (all(s == [0, 0] for s in setup) and via[1:] == [0, 0] and via[0] == direct[0]
          and write == [[0, 0], [2100, 0, 0], [0, DATA_LIMIT], [0, DATA_RANGE]])
    check("indirect_address_and_data", "Indirect Address (168), Indirect Data (224): data n "
          "reads and writes the address in address n (64 ~ 661), with that item's limits",
          ok, {"setup": setup, "via": via, "direct": direct, "write": write})


def realtime_tick():
    t0 = r2(YAW, A["tick"])
    time.sleep(0.25)
    t1 = r2(YAW, A["tick"])
    dt = (t1[0] - t0[0]) % 32768
    check("realtime_tick", "Realtime Tick (120): milliseconds, 0 ~ 32,767",
          t0[1:] == [0, 0] and 200 <= dt <= 450, {"t0": t0, "t1": t1, "dt_ms": dt})


def present_pwm():
    on = w1(PITCH, A["torque"], 1)
    time.sleep(0.3)
    pwm = r2(PITCH, A["present_pwm"])
    off = w1(PITCH, A["torque"], 0)
    check("present_pwm", "Present PWM (124): the drive's duty cycle; holding the head's pitch "
          "against gravity takes some", on == [0, 0] and pwm[1:] == [0, 0] and s16(pwm[0]) != 0
          and off == [0, 0], {"pwm": s16(pwm[0]), "on": on, "off": off})


def bus_watchdog():
    steps = [w1(ROLL, A["torque"], 1), w1(ROLL, A["watchdog"], 1)]
    time.sleep(0.2)  # silence to servo 3: more than 1 x 20 ms
    fired = r1(ROLL, A["watchdog"])
    locked = [w2(ROLL, A["goal_pwm"], 10), w2(ROLL, A["goal_current"], 10),
              w4(ROLL, A["goal_velocity"], 10), w4(ROLL, A["goal"], 2048)]
    rearm = [w1(ROLL, A["watchdog"], 0), w4(ROLL, A["goal"], r4(ROLL, A["present"])[0]),
             w1(ROLL, A["torque"], 0)]
    check("bus_watchdog_locks_every_goal", "Bus Watchdog (98): once it fires (-1), Goal PWM, "
          "Goal Current, Goal Velocity and Goal Position writes get a range error until 0 "
          "is written", steps == [[0, 0], [0, 0]] and fired == [255, 0, 0]
          and locked == [[0, DATA_RANGE]] * 4 and rearm == [[0, 0]] * 3,
          {"fired": fired, "locked": locked, "rearm": rearm})


def status_return_level():
    # Answered by the level in force when it arrives: this write by 2, the one back by 0.
    to_zero = w1(ROLL, A["srl"], 0)
    sync = GroupSyncRead(port, ph, A["present"], 4)
    sync.addParam(ROLL)
    sync_result = sync.txRxPacket()
    read_result = ph.read1ByteTxRx(port, ROLL, A["torque"])[1]
    ping_result = retried(lambda: ph.ping(port, ROLL))[1]
    ph.write1ByteTxOnly(port, ROLL, A["srl"], 2)
    # Anything still in flight from the unanswered requests' retries is not the read-back.
    time.sleep(0.05)
    port.clearPort()
    back = r1(ROLL, A["srl"])
    check("status_return_level_0", "Status Return Level (68) 0: only PING is answered (no "
          "reply to Read or Sync Read)", sync_result != COMM_SUCCESS
          and read_result != COMM_SUCCESS and ping_result == COMM_SUCCESS and back == [2, 0, 0]
          and to_zero == [0, 0],
          {"to_zero": to_zero, "sync_read": sync_result, "read": read_result,
           "ping": ping_result, "back": back})


def fast_bulk_read():
    bulk = GroupBulkRead(port, ph)
    bulk.addParam(YAW, A["present"], 4)
    bulk.addParam(ROLL, A["temperature"], 1)
    result = bulk.fastBulkRead()
    yaw = s32(bulk.getData(YAW, A["present"], 4)) if result == COMM_SUCCESS else None
    temp = bulk.getData(ROLL, A["temperature"], 1) if result == COMM_SUCCESS else None
    direct = r4(YAW, A["present"])[0]
    check("fast_bulk_read", "Protocol 2.0, Fast Bulk Read (0x9A): one joined status packet",
          result == COMM_SUCCESS and abs(yaw - direct) <= 2 and temp == 30,
          {"result": result, "yaw": yaw, "direct": direct, "temperature": temp})


def clear_multi_turn():
    homing = w4(YAW, A["homing"], 8192)
    time.sleep(0.05)  # the next control cycles refresh Present Position
    before = [homing, r4(YAW, A["present"])]
    cleared = list(ph.clearMultiTurn(port, YAW))
    after = r4(YAW, A["present"])
    ok = (before[0] == [0, 0] and before[1][0] >= 8192 and cleared == [0, 0]
          and 0 <= after[0] <= 4095 and abs(after[0] - before[1][0] % 4096) <= 2)
    check("clear_multi_turn", "Protocol 2.0, Clear (0x10) option 0x01: Present Position back "
          "within one turn (0 ~ 4,095); Homing Offset (20) adds to Present Position", ok,
          {"before": before, "clear": cleared, "after": after})


def reboot():
    w4(YAW, A["homing"], 0)
    rebooted = list(ph.reboot(port, YAW))
    during = ph.ping(port, YAW)[1]
    time.sleep(0.7)
    after = retried(lambda: ph.ping(port, YAW))[1]
    present = r4(YAW, A["present"])
    check("reboot_takes_its_boot_time", "Protocol 2.0, Reboot (0x08): the servo answers, then "
          "restarts and is silent until it has booted; Present Position comes back within one "
          "turn", rebooted == [0, 0] and during != COMM_SUCCESS and after == COMM_SUCCESS
          and abs(present[0] - 2048) < 100,
          {"reboot": rebooted, "ping_during": during, "ping_after": after, "present": present})


def factory_reset_and_duplicate_ids():
    ph.factoryReset(port, 0xFE, 0xFF)
    pings = [retried(lambda i=i: ph.ping(port, i))[1] for i in [YAW, PITCH, ROLL]]
    check("broadcast_factory_reset_all_is_ignored", "Protocol 2.0, Factory Reset (0x06): with "
          "the broadcast ID and option 0xFF it is not executed", pings == [COMM_SUCCESS] * 3,
          pings)
    reset = list(ph.factoryReset(port, ROLL, 0xFF))  # ID 3 becomes ID 1
    ping1 = ph.ping(port, YAW)[1]
    ping3 = ph.ping(port, ROLL)[1]
    check("duplicate_ids_collide", "Two servos with one ID answer at once and garble each "
          "other (e-manual, ID (7): IDs must be unique on a bus)", reset == [0, 0]
          and ping1 != COMM_SUCCESS and ping3 != COMM_SUCCESS,
          {"reset": reset, "ping_1": ping1, "ping_3": ping3})


def main(path):
    global port
    port = PortHandler(path)
    if not port.openPort() or not port.setBaudRate(1_000_000):
        raise SystemExit(f"cannot open {path}")
    for step in [defaults, goals_and_their_limits, operating_modes, error_codes, indirect,
                 realtime_tick, present_pwm, bus_watchdog, status_return_level,
                 fast_bulk_read, clear_multi_turn, reboot, factory_reset_and_duplicate_ids]:
        step()
    port.closePort()
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main(sys.argv[1])
