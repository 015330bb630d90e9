"""The four position servos of the BCFbot (paper Sec. 4.1), on the robot's Raspberry Pi.

Two drivers with one small interface (:class:`ServoDriver`: ``write_goal_rad``,
``read_state``, ``torque``, ``close``), in joint radians, head to tail:

- :class:`DynamixelDriver`: Dynamixel X-series servos on Protocol 2.0 through
  ``dynamixel-sdk``: one Sync Write of ``Goal_Position`` per tick, one Sync Read of the
  block ``Present_Current .. Present_Temperature`` (addresses 126 - 146) per tick, and
  ``Hardware_Error_Status`` (70) every ``error_check_every`` ticks. A bus timeout or a
  hardware error raises :class:`ServoFault`.
- :class:`PCA9685Driver`: hobby PWM servos on a PCA9685 board on the Pi's I2C bus
  (``smbus2``). PWM servos report nothing back: ``read_state`` returns the pulse last
  commanded (``feedback = "commanded"`` in the daemon's hello reply).

Per joint a :class:`JointCalibration` (bus ID or PWM channel, zero offset, direction,
limits) maps joint radians to the servo's units; the calibration file is TOML
(:func:`save_calibration` / :func:`load_calibration`), written by
``bcfrepl rig calibrate servos``.
"""

from __future__ import annotations

import math
import time
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

# Dynamixel X-series control table (XL430 / XM430 / XC330 e-Manual), Protocol 2.0
ADDR = {
    "Model_Number": (0, 2),
    "Operating_Mode": (11, 1),
    "Torque_Enable": (64, 1),
    "Hardware_Error_Status": (70, 1),
    "Profile_Velocity": (112, 4),
    "Goal_Position": (116, 4),
    "Present_Current": (126, 2),
    "Present_Velocity": (128, 4),
    "Present_Position": (132, 4),
    "Present_Input_Voltage": (144, 2),
    "Present_Temperature": (146, 1),
}
STATE_START, STATE_LEN = 126, 21  #: the block read every tick: Present_Current .. Present_Temperature
TICKS_PER_REV = 4096
RAD_PER_TICK = 2 * math.pi / TICKS_PER_REV
CENTER_TICK = 2048
CURRENT_A_PER_UNIT = 0.00269  #: X-series Present_Current unit (2.69 mA)
VOLTAGE_V_PER_UNIT = 0.1
VELOCITY_RAD_S_PER_UNIT = 0.229 * 2 * math.pi / 60  #: 0.229 rpm
#: direct reads that must all show a hardware error before it stops the robot (see read_state)
HW_ERROR_CONFIRM_READS = 2
HW_ERRORS = {0: "input voltage", 2: "overheating", 3: "motor encoder", 4: "electrical shock", 5: "overload"}


class ServoFault(RuntimeError):
    """The servo bus failed (timeout, CRC, a hardware error bit): the daemon goes to 'fault'."""


@dataclass
class JointCalibration:
    """One joint: its servo (bus ID or PWM channel), where straight is, which way is positive."""

    id: int  #: Dynamixel ID (1 - 252) or PCA9685 channel (0 - 15)
    zero_offset_rad: float = 0.0  #: servo angle (from its centre) at which the joint is straight
    direction: int = 1  #: +1 or -1: sign from joint angle (positive = tail to the left) to servo angle
    min_rad: float = -0.6  #: joint limits (targets are clamped to them on the robot)
    max_rad: float = 0.6

    def validate(self, where: str) -> None:
        if self.direction not in (1, -1):
            raise ValueError(f"{where}: direction must be 1 or -1, got {self.direction!r}")
        if not (math.isfinite(self.min_rad) and math.isfinite(self.max_rad) and self.min_rad < 0 < self.max_rad):
            raise ValueError(f"{where}: need min_rad < 0 < max_rad, got {self.min_rad}, {self.max_rad}")
        if not math.isfinite(self.zero_offset_rad) or abs(self.zero_offset_rad) > math.pi:
            raise ValueError(f"{where}: zero_offset_rad must be within +-pi, got {self.zero_offset_rad}")

    def to_servo_rad(self, joint_rad):
        return self.zero_offset_rad + self.direction * np.asarray(joint_rad, float)

    def to_joint_rad(self, servo_rad):
        return self.direction * (np.asarray(servo_rad, float) - self.zero_offset_rad)


@dataclass
class ServoCalibration:
    kind: str  #: "dynamixel" | "pca9685"
    joints: list  #: JointCalibration per joint, head to tail

    @property
    def min_rad(self) -> np.ndarray:
        return np.array([j.min_rad for j in self.joints])

    @property
    def max_rad(self) -> np.ndarray:
        return np.array([j.max_rad for j in self.joints])


def save_calibration(cal: ServoCalibration, path) -> Path:
    import tomli_w

    path = Path(path)
    doc = {"kind": cal.kind, "joint": [asdict(j) for j in cal.joints]}
    path.write_text("# servo calibration, written by `bcfrepl rig calibrate servos`\n" + tomli_w.dumps(doc))
    return path


def load_calibration(path) -> ServoCalibration:
    """Read a calibration TOML; ValueError with one line for a bad file."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as e:
        raise ValueError(f"servo calibration {path}: cannot read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"servo calibration {path}: not valid TOML ({e})") from None
    kind = doc.get("kind")
    if kind not in ("dynamixel", "pca9685"):
        raise ValueError(f"servo calibration {path}: kind must be 'dynamixel' or 'pca9685', got {kind!r}")
    joints = []
    for i, j in enumerate(doc.get("joint", [])):
        try:
            jc = JointCalibration(**j)
        except TypeError as e:
            raise ValueError(f"servo calibration {path}: joint {i + 1}: {e}") from None
        jc.validate(f"servo calibration {path}: joint {i + 1}")
        joints.append(jc)
    if not joints:
        raise ValueError(f"servo calibration {path}: no [[joint]] entries")
    ids = [j.id for j in joints]
    if len(set(ids)) != len(ids):
        raise ValueError(f"servo calibration {path}: duplicate ids {ids}")
    return ServoCalibration(kind, joints)


def default_calibration(kind: str = "dynamixel", n: int = 4, limit_rad: float = 0.6) -> ServoCalibration:
    first = 1 if kind == "dynamixel" else 0
    return ServoCalibration(kind, [JointCalibration(first + i, 0.0, 1, -limit_rad, limit_rad) for i in range(n)])


@dataclass
class ServoState:
    """What the servos report in one read: joint radians and electrical values per joint."""

    angles_rad: np.ndarray
    velocity_rad_s: np.ndarray
    current_A: np.ndarray
    voltage_V: np.ndarray
    temperature_C: np.ndarray


class ServoDriver:
    n_joints: int
    feedback: str = "measured"  #: "measured" (read back from the servos) | "commanded" (PWM)
    last_state = None  #: the last ServoState read

    def write_goal_rad(self, joint_rad: np.ndarray) -> None: ...

    def read_state(self) -> ServoState: ...

    def torque(self, on: bool) -> None: ...

    def close(self) -> None: ...


def _signed(v: int, bits: int) -> int:
    return v - (1 << bits) if v >= 1 << (bits - 1) else v


def _waiting_port_handler():
    import select

    import dynamixel_sdk as sdk

    class WaitingPortHandler(sdk.PortHandler):
        """The SDK's port, but a read with nothing pending waits up to 1 ms on the fd instead of
        returning at once: the SDK's reply loop then sleeps in select() instead of spinning a
        core (on the Pi 4 and on a shared test machine alike). Packets and timeouts unchanged."""

        def readPort(self, length):
            if self.ser.in_waiting == 0:
                select.select([self.ser.fileno()], [], [], 0.001)
            return super().readPort(length)

    return WaitingPortHandler


def _WaitingPortHandler(port):  # noqa: N802 (a class made on first use: dynamixel_sdk imports lazily)
    global _WPH
    if "_WPH" not in globals():
        _WPH = _waiting_port_handler()
    return _WPH(port)


class DynamixelDriver(ServoDriver):
    """Dynamixel X-series on Protocol 2.0 (``dynamixel-sdk``), sync write + sync read."""

    def __init__(
        self, port: str, baud: int, cal: ServoCalibration, error_check_every: int = 10, latency_timer_ms: float = 16.0
    ):
        import dynamixel_sdk as sdk
        import dynamixel_sdk.port_handler as _ph

        # the SDK's reply timeout is 2 x LATENCY_TIMER + 2 ms + the bytes' time: match it to the
        # USB adapter's latency timer (FTDI default 16 ms; `echo 1 > .../latency_timer` allows 1)
        _ph.LATENCY_TIMER = float(latency_timer_ms)
        self.sdk, self.cal = sdk, cal
        self.n_joints = len(cal.joints)
        self.ids = [j.id for j in cal.joints]
        self.port = _WaitingPortHandler(port)
        try:
            ok = self.port.openPort() and self.port.setBaudRate(int(baud))
        except Exception as e:  # pyserial raises SerialException (an OSError) for a missing port
            raise ServoFault(f"dynamixel: cannot open {port}: {e}") from None
        if not ok:
            raise ServoFault(f"dynamixel: cannot open {port} at {baud} baud")
        self.ph = sdk.PacketHandler(2.0)
        a, n = ADDR["Goal_Position"]
        self.writer = sdk.GroupSyncWrite(self.port, self.ph, a, n)
        self.reader = sdk.GroupSyncRead(self.port, self.ph, STATE_START, STATE_LEN)
        self.err_reader = sdk.GroupSyncRead(self.port, self.ph, *ADDR["Hardware_Error_Status"])
        for i in self.ids:
            self.reader.addParam(i)
            self.err_reader.addParam(i)
        self.error_check_every, self._ticks = max(1, int(error_check_every)), 0
        for i in self.ids:
            model, res, err = self.ph.read2ByteTxRx(self.port, i, ADDR["Model_Number"][0])
            if res != sdk.COMM_SUCCESS:
                raise ServoFault(f"dynamixel: no reply from ID {i} on {port} ({self.ph.getTxRxResult(res)})")

    def _check(self, res, what: str) -> None:
        if res != self.sdk.COMM_SUCCESS:
            raise ServoFault(f"dynamixel {what}: {self.ph.getTxRxResult(res)}")

    def torque(self, on: bool) -> None:
        self._flush()
        for i in self.ids:
            res, err = self.ph.write1ByteTxRx(self.port, i, ADDR["Torque_Enable"][0], 1 if on else 0)
            self._check(res, f"torque ID {i}")

    def write_goal_rad(self, joint_rad) -> None:
        self.writer.clearParam()
        for jc, q in zip(self.cal.joints, np.asarray(joint_rad, float)):
            tick = int(round(CENTER_TICK + float(jc.to_servo_rad(q)) / RAD_PER_TICK))
            tick = min(max(tick, 0), TICKS_PER_REV - 1)
            self.writer.addParam(jc.id, list(int(tick).to_bytes(4, "little")))
        self._check(self.writer.txPacket(), "sync write Goal_Position")

    def _flush(self) -> None:
        """Drop stale input (a reply that came after its timeout must not answer the next request)."""
        try:
            self.port.ser.reset_input_buffer()
        except Exception:
            pass

    def read_state(self) -> ServoState:
        self._flush()
        self._check(self.reader.txRxPacket(), "sync read")
        g = self.reader.getData
        raw = {
            k: np.array([g(i, *ADDR[k]) for i in self.ids], dtype=np.int64)
            for k in (
                "Present_Current",
                "Present_Velocity",
                "Present_Position",
                "Present_Input_Voltage",
                "Present_Temperature",
            )
        }
        pos_servo = (raw["Present_Position"].astype(float) - CENTER_TICK) * RAD_PER_TICK
        ang = np.array([jc.to_joint_rad(p) for jc, p in zip(self.cal.joints, pos_servo)])
        vel = np.array([_signed(int(v), 32) for v in raw["Present_Velocity"]]) * VELOCITY_RAD_S_PER_UNIT
        vel = vel * np.array([jc.direction for jc in self.cal.joints])
        cur = np.array([_signed(int(v), 16) for v in raw["Present_Current"]]) * CURRENT_A_PER_UNIT
        self._ticks += 1
        if self._ticks % self.error_check_every == 0:
            self._flush()
            self._check(self.err_reader.txRxPacket(), "sync read Hardware_Error_Status")
            for i in self.ids:
                e = self.err_reader.getData(i, *ADDR["Hardware_Error_Status"])
                # confirm with direct reads before calling it a hardware error: a servo latches the
                # error until it is rebooted, so a real one reads the same every time, while a late
                # reply to an earlier request (it came after its timeout and after the flush) does not
                for _ in range(HW_ERROR_CONFIRM_READS if e else 0):
                    time.sleep(0.002)
                    self._flush()
                    e, res, _ = self.ph.read1ByteTxRx(self.port, i, ADDR["Hardware_Error_Status"][0])
                    self._check(res, f"read Hardware_Error_Status ID {i}")
                    if not e:
                        break
                if e:
                    bits = [name for b, name in HW_ERRORS.items() if e >> b & 1]
                    raise ServoFault(f"dynamixel ID {i}: hardware error {', '.join(bits) or hex(e)}")
        self.last_state = ServoState(
            ang, vel, cur, raw["Present_Input_Voltage"] * VOLTAGE_V_PER_UNIT, raw["Present_Temperature"].astype(float)
        )
        return self.last_state

    def read_position_servo_rad(self, dxl_id: int) -> float:
        """One servo's present angle from its centre (servo frame; used by the calibration)."""
        v, res, err = self.ph.read4ByteTxRx(self.port, dxl_id, ADDR["Present_Position"][0])
        self._check(res, f"read ID {dxl_id}")
        return (_signed(v, 32) - CENTER_TICK) * RAD_PER_TICK

    def close(self) -> None:
        try:
            self.port.closePort()
        except Exception:
            pass


class PCA9685Driver(ServoDriver):
    """Hobby servos on a PCA9685 16-channel PWM board (I2C, ``smbus2``); no read-back."""

    MODE1, PRESCALE, LED0_ON_L = 0x00, 0xFE, 0x06
    OSC_HZ = 25_000_000

    feedback = "commanded"

    def __init__(
        self,
        bus,
        address: int,
        cal: ServoCalibration,
        pwm_hz: float = 50.0,
        center_us: float = 1500.0,
        us_per_rad: float = 2000.0 / math.pi,
    ):
        self.bus, self.address, self.cal = bus, int(address), cal
        self.n_joints = len(cal.joints)
        self.pwm_hz, self.center_us, self.us_per_rad = float(pwm_hz), float(center_us), float(us_per_rad)
        self.prescale = int(round(self.OSC_HZ / (4096 * self.pwm_hz))) - 1
        try:
            self.bus.write_byte_data(self.address, self.MODE1, 0x10)  # sleep (to set the prescaler)
            self.bus.write_byte_data(self.address, self.PRESCALE, self.prescale)
            self.bus.write_byte_data(self.address, self.MODE1, 0x20)  # wake, auto-increment
        except OSError as e:
            raise ServoFault(f"pca9685 at 0x{self.address:02x}: {e}") from None
        self._goal = np.zeros(self.n_joints)

    def counts(self, joint_rad) -> list[int]:
        out = []
        for jc, q in zip(self.cal.joints, np.asarray(joint_rad, float)):
            us = self.center_us + self.us_per_rad * float(jc.to_servo_rad(q))
            out.append(int(round(us * 1e-6 * self.pwm_hz * 4096)))
        return out

    def write_goal_rad(self, joint_rad) -> None:
        try:
            for jc, off in zip(self.cal.joints, self.counts(joint_rad)):
                self.bus.write_i2c_block_data(
                    self.address, self.LED0_ON_L + 4 * jc.id, [0, 0, off & 0xFF, (off >> 8) & 0x0F]
                )
        except OSError as e:
            raise ServoFault(f"pca9685 at 0x{self.address:02x}: {e}") from None
        self._goal = np.asarray(joint_rad, float).copy()

    def read_state(self) -> ServoState:
        z = np.full(self.n_joints, np.nan)
        return ServoState(self._goal.copy(), z, z, z, z)

    def torque(self, on: bool) -> None:
        if not on:  # full-off bit on every channel: the servos go limp
            for jc in self.cal.joints:
                self.bus.write_i2c_block_data(self.address, self.LED0_ON_L + 4 * jc.id, [0, 0, 0, 0x10])

    def close(self) -> None:
        close = getattr(self.bus, "close", None)
        if close:
            close()
