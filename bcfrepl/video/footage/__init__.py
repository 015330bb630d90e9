"""Footage with known truth, drawn independently of the analysis (the generators).

:mod:`bcfrepl.video.footage.larva`: larvae and fish as labs film them (small grey frames,
high-speed rates, bouts with rests, C-starts and turns). The overhead pool generator is
:mod:`bcfrepl.video.fishgen`.
"""
