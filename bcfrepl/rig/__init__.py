"""The experiment rig (paper Sec. 4 - 6): device interfaces, the simulated twin, trials, analysis."""
