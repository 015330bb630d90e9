"""The hardware drivers against the emulators and fakes: Dynamixel Protocol 2.0 on a pty,
PCA9685 / INA219 / INA226 on a fake I2C bus, HX711 at the pin level, the serial load-cell logger,
NatNet over loopback UDP, calibration files, clock alignment, configuration errors."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from hardware.laptop import natnet
from hardware.laptop.emulators import (
    DynamixelBusEmulator,
    NatNetServerEmulator,
    SerialLoggerEmulator,
    ToyWorld,
    crc16,
    make_packet,
    stuff,
    unstuff,
)
from hardware.robot.clock import EnvelopeAligner, RoundTripAligner
from hardware.robot.config import ConfigError, check_bind
from hardware.robot.fakes import FakeHX711Pins, FakeSMBus
from hardware.robot.sensors import (
    INA219,
    INA226,
    DaqmxReader,
    HX711Pair,
    LoadCellCalibration,
    SensorFault,
    SerialLogger,
    fit_calibration,
    load_load_cell_calibration,
    save_load_cell_calibration,
)
from hardware.robot.servos import (
    DynamixelDriver,
    JointCalibration,
    PCA9685Driver,
    ServoCalibration,
    ServoFault,
    default_calibration,
    load_calibration,
    save_calibration,
)


@pytest.fixture
def bus():
    emu = DynamixelBusEmulator(tau_s=0.02)
    yield emu
    emu.close()


def test_crc_and_stuffing_match_the_sdk():
    import dynamixel_sdk as sdk

    ph = sdk.PacketHandler(2.0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        data = bytes(rng.integers(0, 256, int(rng.integers(1, 40))))
        assert crc16(data) == ph.updateCRC(0, list(data), len(data))
    body = b"\x03\x74\x00\xff\xff\xfd\x01"
    assert stuff(body) == b"\x03\x74\x00\xff\xff\xfd\xfd\x01" and unstuff(stuff(body)) == body
    # a status packet the SDK's own parser accepts
    pkt = make_packet(1, 0x55, b"\xff\xff\xfd\x00", 0)
    assert b"\xff\xff\xfd\xfd" in pkt[7:] and crc16(pkt[:-2]) == int.from_bytes(pkt[-2:], "little")


def test_dynamixel_driver_follows_goal_through_the_sdk(bus):
    cal = ServoCalibration(
        "dynamixel",
        [JointCalibration(1, 0.1, 1), JointCalibration(2, 0.0, -1), JointCalibration(3), JointCalibration(4)],
    )
    d = DynamixelDriver(bus.port, 1_000_000, cal, latency_timer_ms=40)
    d.torque(True)
    goal = np.array([0.3, -0.2, 0.1, 0.5])
    d.write_goal_rad(goal)
    st0 = d.read_state()
    time.sleep(0.15)  # 7 time constants
    d.write_goal_rad(goal)
    st = d.read_state()
    assert np.abs(st.angles_rad - goal).max() < 2 * 2 * math.pi / 4096  # within 2 ticks
    assert np.abs(st0.angles_rad - goal).max() > 0.05  # it was still moving (first-order, not a jump)
    # the calibration maps joint to servo frame: zero offset and direction
    servo = bus.positions_rad()
    assert servo[0] == pytest.approx(0.1 + 0.3, abs=2e-3) and servo[1] == pytest.approx(0.2, abs=2e-3)
    assert np.allclose(st.voltage_V, 12.0) and np.all(st.current_A > 0)
    assert bus.packets["crc_error"] == 0 and bus.packets["ok"] > 8
    d.close()


def test_dynamixel_hardware_error_and_missing_servo_raise(bus):
    d = DynamixelDriver(bus.port, 1_000_000, default_calibration(), error_check_every=1, latency_timer_ms=40)
    d.read_state()
    bus.inject_error(3, bit=5)
    with pytest.raises(ServoFault, match="ID 3: hardware error overload"):
        d.read_state()
    d.close()
    cal = ServoCalibration("dynamixel", [JointCalibration(i) for i in (1, 2, 3, 9)])
    with pytest.raises(ServoFault, match="no reply from ID 9"):
        DynamixelDriver(bus.port, 1_000_000, cal, latency_timer_ms=5)
    with pytest.raises(ServoFault, match="cannot open /dev/nonexistent"):
        DynamixelDriver("/dev/nonexistent", 1_000_000, default_calibration())


def test_calibration_files_round_trip_and_bad_files(tmp_path):
    cal = ServoCalibration("dynamixel", [JointCalibration(1, 0.05, -1, -0.5, 0.6), JointCalibration(2)])
    p = save_calibration(cal, tmp_path / "c.toml")
    back = load_calibration(p)
    assert back.joints[0] == cal.joints[0] and back.kind == "dynamixel"
    (tmp_path / "bad.toml").write_text('kind = "dynamixel"\n[[joint]]\nid = 1\ndirection = 2\n')
    with pytest.raises(ValueError, match="direction must be 1 or -1"):
        load_calibration(tmp_path / "bad.toml")
    (tmp_path / "dup.toml").write_text('kind = "dynamixel"\n[[joint]]\nid = 1\n[[joint]]\nid = 1\n')
    with pytest.raises(ValueError, match="duplicate ids"):
        load_calibration(tmp_path / "dup.toml")
    with pytest.raises(ValueError, match="not valid TOML"):
        (tmp_path / "x.toml").write_text("kind = [")
        load_calibration(tmp_path / "x.toml")


def test_pca9685_pulses():
    fb = FakeSMBus("pca9685")
    cal = ServoCalibration("pca9685", [JointCalibration(0), JointCalibration(5, 0.0, -1)])
    d = PCA9685Driver(fb, 0x40, cal, pwm_hz=50.0)
    assert d.prescale == 121 and fb.regs[0xFE] == 121  # 25 MHz / (4096 x 50 Hz) - 1
    d.write_goal_rad([0.0, math.pi / 4])
    assert fb.pca9685_pulse_us(0) == pytest.approx(1500, abs=6)
    assert fb.pca9685_pulse_us(5) == pytest.approx(1500 - 500, abs=6)  # direction -1, 2000 us per pi rad
    assert np.allclose(d.read_state().angles_rad, [0.0, math.pi / 4]) and d.feedback == "commanded"


def test_ina219_ina226_read_the_rail():
    for cls, kind in ((INA219, "ina219"), (INA226, "ina226")):
        fb = FakeSMBus(kind, current_fn=lambda: 2.5, shunt_ohm=0.1 if kind == "ina219" else 0.01)
        s = cls(fb, 0x40, 0.1 if kind == "ina219" else 0.01)
        v, i = s.read()
        assert i == pytest.approx(2.5, rel=1e-3) and v == pytest.approx(7.4 - 0.05 * 2.5, abs=5e-3)
        fb.fail = True
        with pytest.raises(SensorFault, match="Remote I/O"):
            s.read()
    wrong = FakeSMBus("pca9685")
    with pytest.raises(SensorFault, match="manufacturer id"):
        INA226(wrong, 0x40)


def test_hx711_pair_reads_24_bit_twos_complement():
    vals = iter([(123456, -98765), (-1, 8388607), (-8388608, 0)])
    pins = FakeHX711Pins(5, (6, 13), rate_hz=400.0, value_fn=lambda t: next(vals))
    hx = HX711Pair(pins, 5, (6, 13))
    assert hx.read_raw() == (123456, -98765)
    assert hx.read_raw() == (-1, 8388607)
    assert hx.read_raw() == (-8388608, 0)
    with pytest.raises(ValueError, match="gain"):
        HX711Pair(pins, 5, (6, 13), gain=100)


def test_load_cell_fit_and_file(tmp_path):
    w = [0.0, 0.1, 0.2, 0.5]
    F = np.array(w) * 9.80665
    raw = {0: list(1000 + F / 2e-4), 1: list(-300 - F / 1e-4)}
    cal = fit_calibration(raw, w, "test")
    assert cal.n_per_unit[0] == pytest.approx(2e-4) and cal.n_per_unit[1] == pytest.approx(-1e-4)
    assert cal.zero_raw[0] == pytest.approx(1000) and max(cal.residual_N) < 1e-9
    back = load_load_cell_calibration(save_load_cell_calibration(cal, tmp_path / "lc.toml"))
    assert np.allclose(back.force_N([[1000 + 9.80665 / 2e-4, -300]]), [[9.80665, 0, 0]])
    with pytest.raises(ValueError, match="two different weights"):
        fit_calibration(raw, [0.1] * 4)


def test_serial_logger_on_a_pty(bus):
    world = ToyWorld(bus, "thrust")
    emu = SerialLoggerEmulator(world, rate_hz=500.0)
    emu.extra_N = np.array([1.0, -0.5])
    r = SerialLogger(emu.port, rate_hz=500.0)
    time.sleep(0.6)
    b = r.take()
    errors = r.errors
    r.close()
    emu.close()
    assert 150 < len(b.raw) <= 320  # 500 Hz over ~0.6 s (a loaded machine delays some)
    cal = LoadCellCalibration(list(emu.n_per_unit), list(emu.zero_raw))
    F = cal.force_N(b.raw)
    assert np.allclose(F[:, :2].mean(0), [1.0, -0.5], atol=0.02)  # servos at rest: only the hung load
    assert np.allclose(np.diff(b.device_t_s), 0.002) and errors == 0


def test_daqmx_without_driver_is_one_line_and_reads_a_task():
    try:
        DaqmxReader("Dev9/ai0:1", 100.0)
        pytest.fail("no NI-DAQmx device here, construction must fail")
    except SensorFault as e:
        assert str(e).startswith("load cell: NI-DAQmx Dev9/ai0:1") and "\n" not in str(e)

    class Task:
        n = 0

        def read(self, number_of_samples_per_channel):
            self.n += 1
            return [[0.1, 0.2], [1.0, 2.0]] if self.n < 3 else [[], []]

        def close(self):
            pass

    r = DaqmxReader("Dev1/ai0:1", 1000.0, task_factory=Task)
    time.sleep(0.1)
    b = r.take()
    r.close()
    assert np.allclose(b.raw, [[0.1, 1.0], [0.2, 2.0], [0.1, 1.0], [0.2, 2.0]])
    assert np.allclose(b.device_t_s, [0, 0.001, 0.002, 0.003])


def test_natnet_client_and_server_on_loopback(bus):
    world = ToyWorld(bus, "swim", start_xy_m=(1.0, 2.0))
    world.yaw = 0.5
    srv = NatNetServerEmulator(world, rate_hz=100.0)
    c = natnet.NatNetClient("127.0.0.1", srv.port, rigid_body_id=1)
    time.sleep(0.4)
    ts, arr, p, q = c.take()
    c.close()
    srv.close()
    assert c.version[:2] == (3, 1) and c.app == "Motive"
    assert 20 < len(ts) <= 45 and np.all(np.diff(ts) > 0)
    # Motive's y-up frame: pool (x, y, z) = (x, -z, y)
    assert np.allclose(p[0], [1.0, 0.03, -2.0], atol=1e-6)
    from bcfrepl.rig.devices import quat_xyzw_to_yaw
    from hardware.laptop.backends import NatNetMocap

    pp, qq = NatNetMocap(c, None, 100.0, "y")._to_pool(p[:1], q[:1])
    assert np.allclose(pp, [[1.0, 2.0, 0.03]], atol=1e-6) and quat_xyzw_to_yaw(qq)[0] == pytest.approx(0.5, abs=1e-6)


def test_natnet_frames_of_version_4_1_parse():
    pl = natnet.pack_frame(7, [(3, (1, 2, 3), (0, 0, 0, 1), True), (4, (0, 0, 0), (0, 0, 0, 1), False)], 12.5, (4, 1))
    f = natnet.parse_frame(pl[4:], (4, 1))
    assert f["frame"] == 7 and f["timestamp_s"] == 12.5 and f["bodies"][0][:2] == (3, (1.0, 2.0, 3.0))
    assert f["bodies"][1][3] is False
    with pytest.raises(ValueError, match="malformed"):
        natnet.parse_frame(pl[4:20], (4, 1))


def test_clock_alignment_methods():
    rng = np.random.default_rng(1)
    dev = np.arange(0, 5, 0.01)
    true_off = 100.0
    arr = dev + true_off + 0.002 + rng.exponential(0.003, len(dev))  # transport: 2 ms + jitter
    a = EnvelopeAligner("x")
    a.update(dev, arr)
    assert a.offset_s == pytest.approx(true_off + 0.002, abs=2e-4)
    rep = a.report()
    assert 0.001 < rep["residual_median_s"] < 0.004 and abs(rep.get("drift_ppm", 0)) < 200
    r = RoundTripAligner("robot")
    for rtt in (0.01, 0.002, 0.005):
        r.add(10.0, 50.0 + 10.0 + rtt / 2, 10.0 + rtt)
    assert r.offset_s == pytest.approx(50.0) and r.report()["residual_s"] == pytest.approx(0.001)


def test_bind_must_name_one_interface():
    assert check_bind("tcp://192.168.50.2:5555", False, "x")
    for bad, msg in (
        ("tcp://*:5555", "every interface"),
        ("tcp://0.0.0.0:5555", "every interface"),
        ("tcp://eth0:5555", "not an IP address"),
        ("ipc:///tmp/x", "expected tcp://"),
    ):
        with pytest.raises(ConfigError, match=msg):
            check_bind(bad, False, "x")
