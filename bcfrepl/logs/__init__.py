"""Trial logs (MCAP): the crash-safe writer, the readers and the topic schemas (paper Sec. 4-6).

:mod:`~bcfrepl.logs.mcap_io` (writer, readers to numpy arrays / pandas frames),
:mod:`~bcfrepl.logs.schemas` (the topics' JSON schemas), :mod:`~bcfrepl.logs.cli`
(``bcfrepl log``). Imports mcap, numpy and pandas
and of bcfrepl only :mod:`bcfrepl.errors`
(the writer's benchmark runs beside the twin's, :mod:`bcfrepl.rig.bench`). Never mujoco or torch itself,
never torch through what it imports.
"""

from .mcap_io import LogError, TrialLog, TrialWriter, read_log  # noqa: F401
