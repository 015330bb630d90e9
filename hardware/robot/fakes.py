"""I2C and GPIO fakes the daemon can run on: ``bus = "emulated"`` and ``chip = "emulated"`` in robotd.toml.

- :class:`FakeSMBus`: an ``smbus2.SMBus`` stand-in with one device's registers (INA219 / INA226
  power monitors, PCA9685 PWM), behind the interface :mod:`hardware.robot.sensors` and
  :mod:`hardware.robot.servos` use;
- :class:`FakeHX711Pins`: two HX711 chips at the pin level (DOUT low when a conversion is
  ready, bits on SCK pulses), behind :class:`hardware.robot.sensors.HX711Pair`'s pin interface.

Robot side (``hardware.robot.robotd`` imports it): numpy only, none of the laptop's emulators
(:mod:`hardware.laptop.emulators`, whose physical world runs MuJoCo).
"""

from __future__ import annotations

import time

import numpy as np


class FakeSMBus:
    """An smbus2.SMBus stand-in holding one device's registers (INA219 / INA226 / PCA9685)."""

    def __init__(self, kind: str, current_fn=None, battery_V: float = 7.4, shunt_ohm: float = 0.1):
        self.kind = kind
        self.regs: dict = {}
        self.writes: list = []
        self.current_fn = current_fn or (lambda: 0.6)
        self.battery_V, self.shunt_ohm = battery_V, shunt_ohm
        self.fail = False  #: set: every access raises OSError (a lost bus)

    @classmethod
    def for_device(cls, kind, driver=None):
        if kind in ("ina219", "ina226"):

            def current():  # the Pi and the servos' own reported draw (electronics 0.6 A, a toy)
                st = getattr(driver, "last_state", None)
                return 0.6 + (float(np.nansum(np.abs(st.current_A))) if st is not None else 0.0)

            return cls(kind, current, shunt_ohm=0.1 if kind == "ina219" else 0.01)
        return cls(kind)

    @staticmethod
    def _be(v):
        return ((v & 0xFF) << 8) | ((v >> 8) & 0xFF)

    def write_word_data(self, addr, reg, value):
        if self.fail:
            raise OSError(121, "Remote I/O error")
        self.regs[reg] = self._be(value)

    def read_word_data(self, addr, reg):
        if self.fail:
            raise OSError(121, "Remote I/O error")
        i = self.current_fn()
        if self.kind == "ina219":
            if reg == 0x01:
                return self._be(int(round(i * self.shunt_ohm / 10e-6)) & 0xFFFF)
            if reg == 0x02:
                return self._be((int(round((self.battery_V - 0.05 * i) / 4e-3)) << 3) & 0xFFFF)
        if self.kind == "ina226":
            if reg == 0x01:
                return self._be(int(round(i * self.shunt_ohm / 2.5e-6)) & 0xFFFF)
            if reg == 0x02:
                return self._be(int(round((self.battery_V - 0.05 * i) / 1.25e-3)) & 0xFFFF)
            if reg == 0xFE:
                return self._be(0x5449)
        return self._be(self.regs.get(reg, 0))

    def write_byte_data(self, addr, reg, value):
        if self.fail:
            raise OSError(121, "Remote I/O error")
        self.regs[reg] = value
        self.writes.append((reg, [value]))

    def write_i2c_block_data(self, addr, reg, data):
        if self.fail:
            raise OSError(121, "Remote I/O error")
        for k, b in enumerate(data):
            self.regs[reg + k] = b
        self.writes.append((reg, list(data)))

    def pca9685_pulse_us(self, channel: int, pwm_hz: float = 50.0) -> float:
        r = 0x06 + 4 * channel
        off = self.regs.get(r + 2, 0) | (self.regs.get(r + 3, 0) & 0x0F) << 8
        return off / 4096 / pwm_hz * 1e6

    def close(self):
        pass


class FakeHX711Pins:
    """Two HX711 chips at the pin level: DOUT low when a conversion is ready, bits on SCK pulses."""

    def __init__(self, sck: int, dout, rate_hz: float = 80.0, value_fn=None, seed: int = 0):
        self.sck, self.dout = sck, list(dout)
        self.period_s = 1.0 / rate_hz
        rng = np.random.default_rng(seed)
        self.value_fn = value_fn or (lambda t: (int(120_000 + rng.normal(0, 30)), int(-40_000 + rng.normal(0, 30))))
        self._level = 0
        self._pulses = 0
        self._word = None
        self._bits = [1, 1]
        self._ready_at = time.monotonic() + self.period_s
        self.samples = 0

    def write(self, pin: int, level: int) -> None:
        if pin != self.sck:
            return
        rising = level and not self._level
        self._level = level
        if not rising:
            return
        if self._word is None:
            if time.monotonic() < self._ready_at:
                return
            self._word = [v & 0xFFFFFF for v in self.value_fn(time.monotonic())]
            self._pulses = 0
        if self._pulses < 24:
            self._bits = [(w >> (23 - self._pulses)) & 1 for w in self._word]
        else:
            self._bits = [1, 1]
        self._pulses += 1
        if self._pulses >= 25:  # gain 128: one extra pulse ends the transfer
            self._word = None
            self._ready_at = time.monotonic() + self.period_s
            self.samples += 1

    def read(self, pin: int) -> int:
        i = self.dout.index(pin)
        if self._word is not None:
            return self._bits[i]
        return 0 if time.monotonic() >= self._ready_at else 1

    def close(self):
        pass
