"""What limits the BCFbot's speed (paper Sec. 4.1, 5.1, 6.1, 6.3; notebook 06_4): studies over the fluid models.

:mod:`~bcfrepl.speed_limits.diagnostics` reads, from any midline time series, head recoil, the
fin edge's lateral velocity and slope, slip, Lighthill's mean thrust, the zero-thrust speed and
the thrust-drag balance; :mod:`~bcfrepl.speed_limits.study` runs the factor study (each factor
alone and combined); :mod:`~bcfrepl.speed_limits.bench` times the reactive-force plugin against
the quasi-steady model (``make bench``). The fluid physics itself is :mod:`bcfrepl.fluid`, below
the model; this package sits above the gaits, the replication and the model selection it uses.
"""
