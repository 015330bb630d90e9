"""Footage with known truth, drawn independently of the analysis (the generators: numpy and OpenCV only).

``pool_swimmer``, ``pool_scene``, ``pool_render``, ``pool_sets``: overhead pool footage of
fish and robot-like chains (public face :mod:`bcfrepl.video.fishgen`); ``larva``: larvae and
fish as labs film them (small grey frames, high-speed rates, bouts with rests, C-starts and
turns).
"""
