"""Trial logs (MCAP): the crash-safe writer, the readers and the topic schemas (paper Sec. 4-6)."""

from .mcap_io import LogError, TrialLog, TrialWriter, read_log  # noqa: F401
