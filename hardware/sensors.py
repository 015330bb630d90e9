"""The rig's sensors (paper Sec. 4.2, eq. 11): load-cell readers and the power sensor.

Load cell (two force axes, Fx and Fy in the mount frame; Fz is not measured), three readers,
each giving blocks of raw samples with the device's own timestamps:

- :class:`HX711Pair`: two HX711 amplifiers (one per axis) on the Pi's GPIO sharing one
  clock line, bit-banged through a small pin interface (:class:`GpiodPins` on the Pi,
  :class:`hardware.fakes.FakeHX711Pins` in tests); 24-bit two's complement, channel
  A, gain 128; 10 or 80 Hz by the chip's RATE pin;
- :class:`SerialLogger`: a data recorder streaming ASCII lines ``t_ms,raw_x,raw_y`` over
  a serial port (``pyserial``): its clock in ms, one line per sample;
- :class:`DaqmxReader`: an NI DAQ (``nidaqmx``), two voltage channels on a hardware
  sample clock (needs NI's driver; constructing it without one fails with one line).

:class:`LoadCellCalibration` turns raw units into newtons (slope per axis from known
weights, :func:`fit_calibration`; zero from the tare) and lives in a TOML file.

Power: :class:`INA219` / :class:`INA226` on the servo rail (I2C, ``smbus2``): bus voltage
and shunt current, so P_in of eq. 11 (CoT, CoTu) is measured.
"""

from __future__ import annotations

import math
import threading
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np


class SensorFault(RuntimeError):
    """A sensor stopped answering or reports nonsense."""


# ---------------------------------------------------------------- load-cell calibration
@dataclass
class LoadCellCalibration:
    """raw -> N per axis: F = (raw - zero_raw) * n_per_unit. ``zero_raw`` is replaced by each tare."""

    n_per_unit: list = field(default_factory=lambda: [1.0, 1.0])  #: newtons per raw unit, x and y
    zero_raw: list = field(default_factory=lambda: [0.0, 0.0])  #: raw reading with no load
    source: str = ""  #: which reader the calibration was made on
    weights_kg: list = field(default_factory=list)  #: the known masses used
    residual_N: list = field(default_factory=list)  #: rms residual of the linear fit per axis
    date: str = ""

    def force_N(self, raw: np.ndarray) -> np.ndarray:
        raw = np.asarray(raw, float).reshape(-1, 2)
        F = np.zeros((len(raw), 3))
        F[:, :2] = (raw - np.asarray(self.zero_raw, float)) * np.asarray(self.n_per_unit, float)
        return F


G_M_S2 = 9.80665


def fit_calibration(raw_by_axis: dict, weights_kg, source: str = "") -> LoadCellCalibration:
    """Least-squares line raw = zero + F / slope through the readings with known weights.

    ``raw_by_axis``: {0: [mean raw at weights_kg[0], ...], 1: [...]} (axis x = 0, y = 1);
    the first weight is usually 0. Raises ValueError for fewer than two distinct weights or
    a reading that does not change with the load.
    """
    w = np.asarray(weights_kg, float)
    if len(np.unique(w)) < 2:
        raise ValueError("load-cell calibration: need at least two different weights")
    F = w * G_M_S2
    slopes, zeros, res = [], [], []
    for ax in (0, 1):
        r = np.asarray(raw_by_axis[ax], float)
        if len(r) != len(w):
            raise ValueError(f"load-cell calibration: axis {'xy'[ax]} has {len(r)} readings for {len(w)} weights")
        A = np.stack([F, np.ones_like(F)], 1)
        (k, z), *_ = np.linalg.lstsq(A, r, rcond=None)  # raw = k F + z
        if not math.isfinite(k) or abs(k) < 1e-12:
            raise ValueError(f"load-cell calibration: axis {'xy'[ax]} does not respond to the load")
        slopes.append(float(1.0 / k))
        zeros.append(float(z))
        res.append(float(np.sqrt(np.mean(((r - z) / k - F) ** 2))))
    return LoadCellCalibration(slopes, zeros, source, [float(x) for x in w], res, time.strftime("%Y-%m-%d"))


def save_load_cell_calibration(cal: LoadCellCalibration, path) -> Path:
    import tomli_w

    path = Path(path)
    path.write_text(
        "# load-cell calibration, written by `bcfrepl rig calibrate load-cell`\n" + tomli_w.dumps(asdict(cal))
    )
    return path


def load_load_cell_calibration(path) -> LoadCellCalibration:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
        cal = LoadCellCalibration(**doc)
    except OSError as e:
        raise ValueError(f"load-cell calibration {path}: cannot read ({e.strerror})") from None
    except (tomllib.TOMLDecodeError, TypeError) as e:
        raise ValueError(f"load-cell calibration {path}: {e}") from None
    if len(cal.n_per_unit) != 2 or len(cal.zero_raw) != 2 or not all(map(math.isfinite, cal.n_per_unit)):
        raise ValueError(f"load-cell calibration {path}: n_per_unit and zero_raw need two finite numbers")
    return cal


# ---------------------------------------------------------------- raw readers
@dataclass
class RawBlock:
    """Raw load-cell samples: device time (s, the reader's clock), arrival (s, time.monotonic), raw (n, 2)."""

    device_t_s: np.ndarray
    arrival_s: np.ndarray
    raw: np.ndarray


def _empty_block() -> RawBlock:
    return RawBlock(np.zeros(0), np.zeros(0), np.zeros((0, 2)))


class _Buffered:
    """A reader thread appends samples; ``take()`` returns those since the last call."""

    rate_hz: float = 0.0

    def _init_buffer(self):
        self._lock = threading.Lock()
        self._rows: list = []
        self._stop = threading.Event()
        self.errors = 0  #: malformed lines / failed reads (counted, skipped)
        self.last_arrival_s = None

    def _push(self, t_dev, raw):
        now = time.monotonic()
        with self._lock:
            self._rows.append((t_dev, now, raw[0], raw[1]))
            self.last_arrival_s = now

    def take(self) -> RawBlock:
        with self._lock:
            rows, self._rows = self._rows, []
        if not rows:
            return _empty_block()
        a = np.array(rows, float)
        return RawBlock(a[:, 0], a[:, 1], a[:, 2:4])

    def close(self):
        self._stop.set()
        t = getattr(self, "_thread", None)
        if t is not None:
            t.join(timeout=2)


class SerialLogger(_Buffered):
    """A serial data recorder streaming ``t_ms,raw_x,raw_y`` lines (pyserial)."""

    def __init__(self, port: str, baud: int = 115200, rate_hz: float = 500.0):
        import serial

        try:
            self.ser = serial.Serial(port, int(baud), timeout=0.05)
            self.ser.reset_input_buffer()  # old lines in the recorder's buffer are not this trial's
        except (serial.SerialException, OSError, ValueError) as e:
            raise SensorFault(f"load cell: cannot open serial port {port}: {e}") from None
        self.rate_hz = float(rate_hz)
        self._init_buffer()
        self._thread = threading.Thread(target=self._run, name="serial-logger", daemon=True)
        self._thread.start()

    def _run(self):
        buf, synced = b"", False
        while not self._stop.is_set():
            try:
                chunk = self.ser.read(max(1, self.ser.in_waiting))  # what is there (or wait for 1 byte)
            except Exception:
                self.errors += 1
                time.sleep(0.05)
                continue
            if not chunk:
                continue
            buf += chunk
            *lines, buf = buf.split(b"\n")
            if lines and not synced:  # the port was opened mid-line: the first fragment is not a sample
                lines, synced = lines[1:], True
            if len(buf) > 256:  # no newline in a long stretch: garbage
                buf, self.errors = b"", self.errors + 1
            for ln in lines:
                parts = ln.strip().split(b",")
                try:
                    t_ms, x, y = (float(p) for p in parts)
                    if not all(map(math.isfinite, (t_ms, x, y))):
                        raise ValueError
                except ValueError:
                    self.errors += 1
                    continue
                self._push(t_ms / 1000.0, (x, y))

    def close(self):
        super().close()
        try:
            self.ser.close()
        except Exception:
            pass


class DaqmxReader(_Buffered):
    """An NI DAQ's two analog inputs (V) on its sample clock, through ``nidaqmx``."""

    def __init__(self, channels: str = "Dev1/ai0:1", rate_hz: float = 1000.0, task_factory=None):
        try:
            if task_factory is None:
                import nidaqmx
                from nidaqmx.constants import AcquisitionType

                task = nidaqmx.Task()
                task.ai_channels.add_ai_voltage_chan(channels)
                task.timing.cfg_samp_clk_timing(
                    float(rate_hz), sample_mode=AcquisitionType.CONTINUOUS, samps_per_chan=int(rate_hz * 10)
                )
                task.start()
            else:
                task = task_factory()
        except Exception as e:  # DaqNotFoundError, DaqError, ...: no driver or no device
            raise SensorFault(
                f"load cell: NI-DAQmx {channels}: {str(e).splitlines()[0] if str(e) else type(e).__name__}"
            ) from None
        self.task, self.rate_hz = task, float(rate_hz)
        self._n = 0
        self._init_buffer()
        self._thread = threading.Thread(target=self._run, name="daqmx", daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                data = np.asarray(self.task.read(number_of_samples_per_channel=-1), float)  # READ_ALL_AVAILABLE
            except Exception:
                self.errors += 1
                time.sleep(0.05)
                continue
            if data.ndim == 2 and data.shape[1]:
                for k in range(data.shape[1]):  # the sample clock is the device time
                    self._push(self._n / self.rate_hz, (data[0, k], data[1, k]))
                    self._n += 1
            time.sleep(0.01)

    def close(self):
        super().close()
        try:
            self.task.close()
        except Exception:
            pass


# ---------------------------------------------------------------- HX711 on GPIO
class GpiodPins:
    """GPIO lines through libgpiod v2 (``python3-libgpiod`` on Raspberry Pi OS): the real pins."""

    def __init__(self, chip: str, outputs: list[int], inputs: list[int]):
        try:
            import gpiod
            from gpiod.line import Direction, Value
        except ImportError:
            raise SensorFault("hx711: the gpiod module (apt install python3-libgpiod) is missing") from None
        self._V = Value
        cfg = {o: gpiod.LineSettings(direction=Direction.OUTPUT, output_value=Value.INACTIVE) for o in outputs}
        cfg.update({i: gpiod.LineSettings(direction=Direction.INPUT) for i in inputs})
        self.req = gpiod.request_lines(chip, consumer="bcfrepl-robotd", config=cfg)

    def write(self, pin: int, level: int) -> None:
        self.req.set_value(pin, self._V.ACTIVE if level else self._V.INACTIVE)

    def read(self, pin: int) -> int:
        return 1 if self.req.get_value(pin) == self._V.ACTIVE else 0

    def close(self):
        self.req.release()


class HX711Pair:
    """Two HX711 chips (Fx, Fy) with a shared clock line: both 24-bit words read in one pass."""

    GAIN_PULSES = {128: 1, 64: 3, 32: 2}  #: extra clock pulses after the 24 data bits

    def __init__(self, pins, sck: int, dout: tuple[int, int], gain: int = 128, rate_hz: float = 80.0):
        if gain not in self.GAIN_PULSES:
            raise ValueError(f"hx711: gain must be 128, 64 or 32, got {gain}")
        self.pins, self.sck, self.dout, self.gain, self.rate_hz = pins, sck, tuple(dout), gain, float(rate_hz)
        self.pins.write(self.sck, 0)

    def ready(self) -> bool:
        return all(self.pins.read(d) == 0 for d in self.dout)

    def read_raw(self, timeout_s: float = 0.5) -> tuple[int, int]:
        """Wait for both chips to be ready (DOUT low), clock out one sample of each."""
        t_end = time.monotonic() + timeout_s
        while not self.ready():
            if time.monotonic() > t_end:
                raise SensorFault("hx711: no conversion ready (check DOUT/SCK wiring and power)")
            time.sleep(0.0005)
        vals = [0, 0]
        for _ in range(24):
            self.pins.write(self.sck, 1)
            for i, d in enumerate(self.dout):
                vals[i] = (vals[i] << 1) | self.pins.read(d)
            self.pins.write(self.sck, 0)
        for _ in range(self.GAIN_PULSES[self.gain]):
            self.pins.write(self.sck, 1)
            self.pins.write(self.sck, 0)
        return tuple(v - (1 << 24) if v & 0x800000 else v for v in vals)


# ---------------------------------------------------------------- power sensors (I2C)
def _swap16(v: int) -> int:
    return ((v & 0xFF) << 8) | (v >> 8)


class INA219:
    """TI INA219 current/voltage monitor on the servo rail (I2C, big-endian registers)."""

    CONFIG, SHUNT, BUS = 0x00, 0x01, 0x02
    SHUNT_LSB_V, BUS_LSB_V = 10e-6, 4e-3
    CONFIG_VALUE = 0x399F  #: 32 V range, +-320 mV shunt, 12-bit, continuous shunt + bus

    def __init__(self, bus, address: int = 0x40, shunt_ohm: float = 0.1):
        if not (shunt_ohm > 0 and math.isfinite(shunt_ohm)):
            raise ValueError(f"ina219: shunt_ohm must be > 0, got {shunt_ohm}")
        self.bus, self.address, self.shunt_ohm = bus, int(address), float(shunt_ohm)
        try:
            self.bus.write_word_data(self.address, self.CONFIG, _swap16(self.CONFIG_VALUE))
            cfg = _swap16(self.bus.read_word_data(self.address, self.CONFIG))
        except OSError as e:
            raise SensorFault(f"{type(self).__name__.lower()} at 0x{self.address:02x}: {e}") from None
        if cfg != self.CONFIG_VALUE:
            raise SensorFault(
                f"{type(self).__name__.lower()} at 0x{self.address:02x}: config reads 0x{cfg:04x}, "
                f"wrote 0x{self.CONFIG_VALUE:04x} (wrong device at that address?)"
            )

    def _reg(self, r: int) -> int:
        return _swap16(self.bus.read_word_data(self.address, r))

    def bus_voltage_V(self) -> float:
        return (self._reg(self.BUS) >> 3) * self.BUS_LSB_V

    def read(self) -> tuple[float, float]:
        """(voltage_V, current_A) now; SensorFault if the chip does not answer."""
        try:
            shunt = self._reg(self.SHUNT)
            v = self.bus_voltage_V()
        except OSError as e:
            raise SensorFault(f"{type(self).__name__.lower()} at 0x{self.address:02x}: {e}") from None
        shunt = shunt - 0x10000 if shunt & 0x8000 else shunt
        return v, shunt * self.SHUNT_LSB_V / self.shunt_ohm


class INA226(INA219):
    """TI INA226: same idea, 2.5 uV shunt LSB, 1.25 mV bus LSB, ID registers."""

    SHUNT_LSB_V, BUS_LSB_V = 2.5e-6, 1.25e-3
    CONFIG_VALUE = 0x4127  #: averages 1, 1.1 ms conversions, continuous shunt + bus
    MANUFACTURER, DIE = 0xFE, 0xFF

    def __init__(self, bus, address: int = 0x40, shunt_ohm: float = 0.01):
        super().__init__(bus, address, shunt_ohm)
        if self._reg(self.MANUFACTURER) != 0x5449:
            raise SensorFault(f"ina226 at 0x{self.address:02x}: manufacturer id is not TI (0x5449)")

    def bus_voltage_V(self) -> float:
        return self._reg(self.BUS) * self.BUS_LSB_V


def open_smbus(bus: int):
    import smbus2

    try:
        return smbus2.SMBus(int(bus))
    except OSError as e:
        raise SensorFault(f"i2c bus {bus}: {e.strerror} (enable I2C: raspi-config nonint do_i2c 0)") from None
