"""Emulated devices of the rig, for tests and for trying the suite without a robot (paper Sec. 4).

Each emulator speaks the real device's protocol, so the real drivers run unchanged:

- :class:`DynamixelBusEmulator`: Dynamixel Protocol 2.0 servos on a pseudo-terminal:
  packets with header, byte stuffing and CRC-16, status replies, PING / READ / WRITE /
  SYNC READ / SYNC WRITE / REBOOT, the X-series control-table addresses
  :mod:`hardware.robot.servos` uses; each servo's position follows its goal as a first-order
  system (time constant ``tau_s``) with a speed limit. ``dynamixel-sdk`` opens the pty's
  device name like a USB adapter;
- :class:`NatNetServerEmulator`: a NatNet 3.1 server on loopback UDP streaming the head's
  rigid body (in Motive's y-up frame);
- :class:`SerialLoggerEmulator`: a load-cell data recorder on a pty writing ``t_ms,raw_x,raw_y``;
- (the I2C and GPIO fakes, :class:`hardware.robot.fakes.FakeSMBus` and ``FakeHX711Pins``, live in
  :mod:`hardware.robot.fakes`: the daemon itself runs on them);
- :class:`PhysicalWorld`: what the emulated load cell and cameras measure: a MuJoCo
  simulation of the robot (:class:`bcfrepl.sim.BatchSim`, the suite's physics core) fed, chunk
  by chunk, with the angles the emulated servos actually reach, on the mount or free in the
  pool. Its robot is a **hidden parameter set** (:data:`HIDDEN_PARAMS`: a fin, a head mass and
  fluid coefficients of the elongated-body family, inside the model-selection bounds and away
  from the suite's default), which lives in this process alone: no log, configuration or file
  of the site holds it, so ``bcfrepl rig fit`` has to find it from the measurements. The
  sensors add a per-session load-cell bias and white noise, mocap noise, latency and dropped
  camera frames (:class:`WorldNoise`);
- :class:`ToyWorld`: a kinematic toy driven by the servo angles (no physics), kept for the
  device tests that need only a signal;
- :class:`EmulatedSite`: all of the above plus ``bcfrepl-robotd`` as a subprocess, and the
  laptop configuration that points at them.

The devices live in :mod:`hardware.laptop.emulated_devices`, the worlds in
:mod:`hardware.laptop.emulated_world`; this module holds the site and its command line
(``python -m hardware.laptop.emulators``) and re-exports their names.
"""

from __future__ import annotations

import os
import queue
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from .emulated_devices import (
    DynamixelBusEmulator,
    NatNetServerEmulator,
    SerialLoggerEmulator,
    crc16,
    make_packet,
    stuff,
    unstuff,
)
from .emulated_world import HIDDEN_PARAMS, PhysicalWorld, ToyWorld, WorldNoise, hidden_params

__all__ = [
    "DynamixelBusEmulator",
    "EmulatedSite",
    "HIDDEN_PARAMS",
    "NatNetServerEmulator",
    "PhysicalWorld",
    "SerialLoggerEmulator",
    "ToyWorld",
    "WorldNoise",
    "crc16",
    "hidden_params",
    "main",
    "make_packet",
    "stuff",
    "unstuff",
]


# ---------------------------------------------------------------- the whole site
def _die_with_parent():
    """Linux: the child gets SIGTERM when the process that started it dies (no orphans left running)."""
    import ctypes
    import signal

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class EmulatedSite:
    """Emulators + ``bcfrepl-robotd`` (subprocess) + the laptop's config, in ``workdir``.

    ``start()`` returns the path of the laptop configuration (``rig.toml``) a trial uses
    (``bcfrepl rig run ... --backend hardware --config workdir/rig.toml``); ``stop()`` ends it all,
    and with ``remove_dir`` also deletes ``workdir`` (a temporary one: keys and configs only).
    """

    def __init__(
        self,
        workdir,
        mount: str = "thrust",
        loop_hz: float = 100.0,
        load_cell: str = "serial",
        seed: int = 0,
        watchdog_s: float = 0.2,
        in_process: bool = True,
        heartbeat_s: float = 0.5,
        gait_ramp_s: float = 0.5,
        world: str = "physics",
        head: str = "big",
        remove_dir: bool = False,
        linger_s: float | None = None,
        log_path: str | os.PathLike | None = None,
        hidden: str | os.PathLike | None = None,
    ):
        self.dir = Path(workdir)
        self.remove_dir = remove_dir
        self.mount, self.loop_hz, self.load_cell, self.seed = mount, loop_hz, load_cell, seed
        self.watchdog_s = watchdog_s
        self.heartbeat_s, self.gait_ramp_s = heartbeat_s, gait_ramp_s
        self.world_kind, self.head = world, head
        self.proc = None
        self.echo = None  #: a callable that also gets each of the daemon's log lines (the hosted site's own log)
        self.daemon_log: list = []
        self.bus = self.world = self.natnet = self.logger = None
        self.in_process = in_process
        self.host = None
        #: hosted apart (``in_process=False``), the site outlives its laptop as a robot does: when the
        #: process that started it dies (killed, crashed) the daemon keeps running for this long,
        #: enough for its heartbeat watchdog and the gait's ramp out, then the site stops
        self.linger_s = heartbeat_s + gait_ramp_s + 2.0 if linger_s is None else float(linger_s)
        self.log_path = None if log_path is None else Path(log_path)  #: hosted: the site's log is also appended here
        #: a parameter file of the robot's true set instead of :data:`HIDDEN_PARAMS` (a fit study's
        #: hidden draw); only the emulator reads it
        self.hidden = None if hidden is None else Path(hidden)

    def start(self, timeout_s: float = 30.0) -> Path:
        if not self.in_process:  # the emulators in their own process (no GIL shared with the caller)
            return self._start_host(timeout_s)
        from ..robot.keys import generate_keys

        self.dir.mkdir(parents=True, exist_ok=True)
        keys = generate_keys(self.dir / "keys", quiet=True)
        self.bus = DynamixelBusEmulator()
        if self.world_kind == "physics":
            truth = None
            if self.hidden is not None:
                from bcfrepl.params import load_params

                truth = load_params(self.hidden)
            self.world = PhysicalWorld(self.bus, self.mount, self.head, seed=self.seed, params=truth)
            self.natnet = NatNetServerEmulator(
                self.world,
                latency_s=self.world.lag_s + self.world.chunk_s + 0.005,  # the world runs behind the wall clock
                dropout=self.world.noise.mocap_dropout,
                seed=self.seed + 1,
            )
        else:
            self.world = ToyWorld(self.bus, self.mount, seed=self.seed)
            self.natnet = NatNetServerEmulator(self.world)
        if self.load_cell == "serial":
            self.logger = SerialLoggerEmulator(self.world)
        with socket.socket() as s:  # a free loopback port for the daemon
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        self.endpoint = f"tcp://127.0.0.1:{port}"
        dcfg = self.dir / "robotd.toml"
        dcfg.write_text(f"""# generated by hardware.laptop.emulators.EmulatedSite
[daemon]
bind = "{self.endpoint}"
loop_hz = {self.loop_hz}
watchdog_s = {self.watchdog_s}
heartbeat_s = {self.heartbeat_s}
gait_ramp_s = {self.gait_ramp_s}
server_secret_key = "{keys["server_secret"]}"
authorized_keys = "{keys["authorized"]}"

# the emulated bus is a Python thread of a process that also steps the physics, on a machine that
# may be loaded: a few late status packets in a row are not a servo fault here (the robot's own
# robotd.example.toml keeps 3)
fault_after_bus_errors = 20

[servos]
kind = "dynamixel"
port = "{self.bus.port}"
baud = 1000000
latency_timer_ms = 100  # the emulator is a Python thread on a shared machine, not an FTDI chip

[power]
kind = "ina219"
i2c_bus = "emulated"
""")
        lc = ""
        if self.load_cell == "serial":
            (self.dir / "load_cell_calibration.toml").write_text(
                f"n_per_unit = [{self.logger.n_per_unit[0]}, {self.logger.n_per_unit[1]}]\n"
                f'zero_raw = [{self.logger.zero_raw[0]}, {self.logger.zero_raw[1]}]\nsource = "emulator"\n'
            )
            lc = f"""
[load_cell]
kind = "serial"
port = "{self.logger.port}"
baud = 115200
rate_hz = {self.logger.rate_hz}
timeout_s = 1.0
calibration = "load_cell_calibration.toml"
"""
        rcfg = self.dir / "rig.toml"
        rcfg.write_text(f"""# generated by hardware.laptop.emulators.EmulatedSite: the laptop side, at the emulators
[link]
# the laptop-side timeouts are relaxed for emulators sharing a loaded machine (the real robot's
# rig.example.toml keeps 0.3 s); the daemon's watchdog stays at {self.watchdog_s} s
link_timeout_s = 1.0
endpoint = "{self.endpoint}"
server_public_key = "{keys["server_public"]}"
client_secret_key = "{keys["client_secret"]}"
{lc}
[mocap]
kind = "natnet"
server = "127.0.0.1"
command_port = {self.natnet.port}
rigid_body_id = 1
up_axis = "y"
rate_hz = {self.natnet.rate_hz}
timeout_s = 1.0
""")
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hardware.robot.robotd", "--config", str(dcfg)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=root,
            preexec_fn=_die_with_parent,
        )
        t_end = time.monotonic() + timeout_s
        while True:
            line = self.proc.stdout.readline()
            if line:
                self.daemon_log.append(line.rstrip())
            if line.startswith("READY"):
                break
            if (not line and self.proc.poll() is not None) or time.monotonic() > t_end:
                self.stop()
                raise RuntimeError("emulated robotd did not start: " + " | ".join(self.daemon_log[-5:]))
        threading.Thread(target=self._pump, daemon=True, name="robotd-log").start()
        return rcfg

    def _start_host(self, timeout_s):
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.host = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hardware.laptop.emulators",
                "--dir",
                str(self.dir),
                "--mount",
                self.mount,
                "--loop-hz",
                str(self.loop_hz),
                "--seed",
                str(self.seed),
                "--world",
                self.world_kind,
                "--head",
                self.head,
                "--heartbeat-s",
                str(self.heartbeat_s),
                "--gait-ramp-s",
                str(self.gait_ramp_s),
                "--watchdog-s",
                str(self.watchdog_s),
                "--linger-s",
                str(self.linger_s),
                "--parent-pid",
                str(os.getpid()),
            ]
            + (["--remove-dir"] if self.remove_dir else [])
            + (["--log", str(self.log_path)] if self.log_path else [])
            + (["--hidden", str(self.hidden)] if self.hidden else []),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=root,
            start_new_session=True,  # a Ctrl-C or kill of the laptop's process group does not reach the robot
        )
        t_end = time.monotonic() + timeout_s
        said: queue.Queue = queue.Queue()  # the site's lines, read by one thread for the site's life

        def read_site():
            for x in self.host.stdout:
                said.put(x)
            said.put("")

        threading.Thread(target=read_site, daemon=True, name="site-stdout").start()
        lines = []
        while True:
            try:  # a timeout, not a blocking readline: a site that never says SITE must not hang the laptop
                line = said.get(timeout=max(0.01, t_end - time.monotonic()))
            except queue.Empty:
                line = None
            if line and line.startswith("SITE "):
                break
            if line:
                lines.append(line.rstrip())
            if line is None or (not line and self.host.poll() is not None) or time.monotonic() > t_end:
                self.stop()
                raise RuntimeError("emulated site did not start: " + " | ".join(lines[-5:]))
        self.proc = None

        def keep_log():
            while line := said.get():
                self.daemon_log.append(line.rstrip())

        threading.Thread(target=keep_log, daemon=True, name="site-log").start()
        return Path(line.split(" ", 1)[1].strip())

    def reset_world(self) -> None:
        """Put the robot back at the start, straight and at rest (between trials, as the operator does)."""
        if self.host is not None and self.host.poll() is None:
            self.host.stdin.write("reset\n")
            self.host.stdin.flush()
        elif self.world is not None and hasattr(self.world, "reset"):
            self.world.reset()

    def _pump(self):
        for line in self.proc.stdout:
            self.daemon_log.append(line.rstrip())
            if self.echo is not None:
                self.echo(line.rstrip())

    def stop(self) -> None:
        if self.host is not None and self.host.poll() is None:
            self.host.terminate()
            try:
                self.host.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.host.kill()
                self.host.wait()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for d in (self.natnet, self.logger, self.world if hasattr(self.world, "close") else None, self.bus):
            if d is not None:
                d.close()
        self.natnet = self.logger = self.bus = None
        if self.remove_dir:
            shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()


def main(argv=None) -> int:
    """``python -m hardware.laptop.emulators --dir D``: host an EmulatedSite until SIGTERM;
    prints ``SITE <rig.toml>``."""
    import argparse
    import signal

    ap = argparse.ArgumentParser(prog="python -m hardware.laptop.emulators")
    ap.add_argument("--dir", required=True)
    ap.add_argument("--mount", default="thrust", choices=("thrust", "swim"))
    ap.add_argument("--loop-hz", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--world", default="physics", choices=("physics", "toy"))
    ap.add_argument("--head", default="big", choices=("big", "small"))
    ap.add_argument("--heartbeat-s", type=float, default=0.5)
    ap.add_argument("--gait-ramp-s", type=float, default=0.5)
    ap.add_argument("--watchdog-s", type=float, default=0.2)
    ap.add_argument("--linger-s", type=float, default=3.0, help="how long the site outlives --parent-pid")
    ap.add_argument("--parent-pid", type=int, default=0, help="the laptop's process (0: none watched)")
    ap.add_argument("--remove-dir", action="store_true", help="delete --dir when the site stops")
    ap.add_argument("--log", default=None, help="also append the site's log (the daemon's lines) to this file")
    ap.add_argument("--hidden", default=None, help="the robot's true parameter file (default: HIDDEN_PARAMS)")
    a = ap.parse_args(argv)
    log_file = open(a.log, "a", buffering=1) if a.log else None  # noqa: SIM115  (open for the site's life)

    said = threading.Lock()  # the daemon's log thread and the main thread both say lines

    def say(line: str) -> None:
        """One log line: to the file first (it outlives the laptop), then to stdout while the laptop
        reads it; whole lines under a lock (print writes a line and its end apart, so two threads
        could glue a daemon line to the 'SITE' line the laptop waits for)."""
        with said:
            if log_file is not None:
                log_file.write(f"{time.monotonic():.4f} {line}\n")
            try:
                sys.stdout.write(line + "\n")
                sys.stdout.flush()
            except (BrokenPipeError, OSError):
                pass  # the laptop is gone; the robot carries on

    site = EmulatedSite(
        a.dir,
        a.mount,
        a.loop_hz,
        seed=a.seed,
        world=a.world,
        head=a.head,
        watchdog_s=a.watchdog_s,
        heartbeat_s=a.heartbeat_s,
        gait_ramp_s=a.gait_ramp_s,
        remove_dir=a.remove_dir,
        hidden=a.hidden,
    )
    site.echo = say
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    cfg = site.start()
    say(f"SITE {cfg}")

    def commands():  # one word a line on stdin: "reset" puts the robot back at the start
        for line in sys.stdin:
            if line.strip() == "reset" and site.world is not None and hasattr(site.world, "reset"):
                site.world.reset()

    threading.Thread(target=commands, daemon=True, name="site-commands").start()
    t_gone = None
    try:
        while not stop.wait(0.05):
            if site.proc.poll() is not None:
                say("robotd exited: " + " | ".join(site.daemon_log[-3:]))
                return 1
            if a.parent_pid and t_gone is None and os.getppid() != a.parent_pid:
                t_gone = time.monotonic()  # the laptop died: the robot runs on, as a real one does
                say(f"site: laptop process {a.parent_pid} gone; the site stops in {a.linger_s:g} s")
            if t_gone is not None and time.monotonic() - t_gone > a.linger_s:
                break
    finally:
        site.stop()
        say("site: stopped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
