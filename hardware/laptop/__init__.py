"""The laptop side of the rig (paper Sec. 4.1 - 4.2): the rig backend, NatNet, the emulators, the measurements.

:mod:`~hardware.laptop.backends` builds a :class:`bcfrepl.rig.devices.Rig` from a TOML
configuration (servos and power through the robot's daemon, load cell, motion capture through
:mod:`~hardware.laptop.natnet`, clock alignment); :mod:`~hardware.laptop.emulators` stands in
for every device in tests, its physical world through bcfrepl.sim (MuJoCo);
:mod:`~hardware.laptop.measurements` writes the measured blocks of hardware/README.md.

Importing this package registers the rig's ``hardware`` backend with
:mod:`bcfrepl.rig.registry` (the registration point, declared in tests/test_architecture.py):
bcfrepl.rig never imports this package; the command line (:mod:`bcfrepl.rig.cli`), the
notebooks and the tests import it before a trial on ``--backend hardware``.
"""

from bcfrepl.rig.registry import register

from ..robot.config import ConfigError
from .backends import make_rig

register("hardware", make_rig, config_error=ConfigError, provider=__name__)
