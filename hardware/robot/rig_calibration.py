"""Guided calibrations of the rig (paper Sec. 4.1 - 4.2) and the e-stop command.

- :func:`calibrate_servos` (``bcfrepl rig calibrate servos``, on the Pi with the daemon
  stopped): torque off; per joint, the user holds that joint straight (the zero offset is
  read), then bends it so the tail goes to the robot's left (the sign of the change gives
  the direction); limits are +-``limit_rad``. Writes the servo calibration TOML the daemon's
  ``[servos] calibration`` names. PWM servos have no read-back: their file is written with
  zero offsets and directions +1, to be edited by eye.
- :func:`calibrate_load_cell` (``bcfrepl rig calibrate load-cell``): per axis, for each known
  mass, the user hangs it on the cable over the pulley in +x (then +y) and the mean raw
  reading over ``seconds`` is taken; a least-squares line gives N per unit and zero
  (:func:`hardware.robot.sensors.fit_calibration`) with its residual.
- :func:`send_estop`: one ``estop`` (or ``release``) message to the daemon.

Prompts go through ``ask`` (``input`` by default), so the tests drive them.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .config import Section, read_toml


def calibrate_servos(daemon_config, out, limit_rad: float = 0.6, ask=None, settle_s: float = 0.2) -> Path:
    ask = ask or input
    from .robotd import load_daemon_config
    from .servos import (
        DynamixelDriver,
        JointCalibration,
        ServoCalibration,
        default_calibration,
        save_calibration,
    )

    if not (0 < limit_rad < 3.0):
        raise ValueError(f"--limit must be in (0, 3) rad, got {limit_rad}")
    cfg = load_daemon_config(daemon_config)
    s = Section(cfg.doc, "servos")
    kind = s.str("kind", "dynamixel", ("dynamixel", "pca9685"))
    n = int(s.num("n_joints", 4, 1, 16, integer=True))
    if kind == "pca9685":
        cal = default_calibration("pca9685", n, limit_rad)
        return save_calibration(cal, out)
    ids = [int(i) for i in s.list("ids", list(range(1, n + 1)))]
    drv = DynamixelDriver(
        s.str("port"),
        int(s.num("baud", 1_000_000, 9600, 4_500_000, integer=True)),
        ServoCalibration("dynamixel", [JointCalibration(i) for i in ids]),
    )
    joints = []
    try:
        drv.torque(False)
        for k, i in enumerate(ids):
            ask(f"joint {k + 1} (ID {i}): hold it straight, then press Enter ")
            time.sleep(settle_s)
            zero = drv.read_position_servo_rad(i)
            ask(f"joint {k + 1} (ID {i}): bend it so the tail points to the robot's LEFT (~30 deg), press Enter ")
            time.sleep(settle_s)
            moved = drv.read_position_servo_rad(i) - zero
            if abs(moved) < 0.05:
                raise RuntimeError(f"joint {k + 1} (ID {i}) moved only {moved:+.3f} rad: bend it further and retry")
            joints.append(JointCalibration(i, float(zero), 1 if moved > 0 else -1, -limit_rad, limit_rad))
            print(f"  joint {k + 1}: zero {zero:+.4f} rad, direction {joints[-1].direction:+d}")
    finally:
        drv.close()
    return save_calibration(ServoCalibration("dynamixel", joints), out)


def calibrate_load_cell(rig_config, out, weights_kg, seconds: float = 2.0, ask=None) -> Path:
    ask = ask or input
    from .sensors import (
        DaqmxReader,
        SerialLogger,
        fit_calibration,
        save_load_cell_calibration,
    )

    doc = read_toml(rig_config)
    lc = Section(doc, "load_cell")
    kind = lc.str("kind", "none", ("none", "serial", "daqmx", "robotd"))
    if kind == "serial":
        reader = SerialLogger(lc.str("port"), int(lc.num("baud", 115200, 1200, 4e6)), lc.num("rate_hz", 500.0, 1, 1e5))
    elif kind == "daqmx":
        reader = DaqmxReader(lc.str("channels", "Dev1/ai0:1"), lc.num("rate_hz", 1000.0, 1, 1e6))
    else:
        raise ValueError(
            f"{doc['_path']}: [load_cell] kind {kind!r}: calibrate 'serial' or 'daqmx' readers here "
            f"(HX711 on the robot: run this on the Pi with a serial-free config)"
        )
    raw = {0: [], 1: []}
    try:
        for ax, name in ((0, "+x (forward)"), (1, "+y (left)")):
            for w in weights_kg:
                ask(f"axis {name}: hang {w:g} kg (0 = nothing) and let it settle, then press Enter ")
                time.sleep(min(0.5, seconds / 4))  # what the recorder buffered before the load settled
                reader.take()
                time.sleep(seconds)
                b = reader.take()
                if not len(b.raw):
                    raise RuntimeError(f"no load-cell sample in {seconds} s (check the port and the recorder)")
                raw[ax].append(float(b.raw[:, ax].mean()))
    finally:
        reader.close()
    cal = fit_calibration(raw, weights_kg, source=f"{kind} {lc.t.get('port', lc.t.get('channels', ''))}")
    print(f"  N per unit {cal.n_per_unit}, zero {cal.zero_raw}, fit residual {np.round(cal.residual_N, 5).tolist()} N")
    return save_load_cell_calibration(cal, out)


def send_estop(rig_config, release: bool = False, timeout_s: float = 2.0) -> dict:
    import zmq

    from . import protocol as P
    from .keys import load_key

    doc = read_toml(rig_config)
    link = Section(doc, "link")
    spub, _ = load_key(link.path("server_public_key"), False)
    cpub, csec = load_key(link.path("client_secret_key"), True)
    ctx = zmq.Context()
    s = ctx.socket(zmq.DEALER)
    s.curve_serverkey, s.curve_publickey, s.curve_secretkey = spub, cpub, csec
    s.setsockopt(zmq.LINGER, 0)
    s.setsockopt(zmq.SNDTIMEO, int(timeout_s * 1000))
    s.connect(link.str("endpoint"))
    seq = int(time.time() * 1e6)
    try:
        try:
            s.send(
                P.encode(
                    {"v": P.VERSION, "type": "release" if release else "estop", "seq": seq, "t_s": time.monotonic()}
                )
            )
        except zmq.Again:
            raise RuntimeError(f"cannot reach {link.str('endpoint')} (daemon down or key not allowed)") from None
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if s.poll(int((t_end - time.monotonic()) * 1000) + 1):
                m = P.decode(s.recv(), P.ROBOT_TYPES, 1 << 20)
                if m["type"] == "reply" and m.get("ref") == seq:
                    return m
        raise RuntimeError(f"no reply from {link.str('endpoint')} within {timeout_s} s")
    finally:
        s.close(0)
        ctx.destroy(linger=0)


def main(argv=None) -> int:
    """``python -m hardware.robot.rig_calibration servos --config robotd.toml --out cal.toml``: on the Pi,
    without the suite."""
    import argparse
    import sys

    from .config import ConfigError
    from .servos import ServoFault

    ap = argparse.ArgumentParser(prog="python -m hardware.robot.rig_calibration")
    sub = ap.add_subparsers(dest="what", required=True)
    s = sub.add_parser("servos")
    s.add_argument("--config", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--limit", type=float, default=0.6)
    a = ap.parse_args(argv)
    try:
        print(f"wrote {calibrate_servos(a.config, a.out, a.limit)}")
    except (ConfigError, ValueError, RuntimeError, ServoFault) as e:
        print(f"calibrate servos: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
