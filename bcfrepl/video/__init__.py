"""Video analysis of overhead pool footage (paper Sec. 4.2, 5.1 - 5.2, Fig. 5b, 6a - b, 10).

What it is for: footage of a swimmer seen from above (our robot, another robot, a fish) ->
a :class:`bcfrepl.analysis.kinematics.Midline` in the pool frame -> tail-beat frequency,
speed, heading, fin-track and body wavelengths and amplitude, computed by the same functions
the simulation uses; and the footage with known truth that checks it.

The modules:

``analyze``          :func:`~bcfrepl.video.analyze.analyze_video` and its options
                     (``AnalyzeOptions``): a clip -> its metrics, in named steps.
``source``           the clip's frames and their times (any frame rate to 10,000 fps).
``body``             the Midline's points: the body mode, the head and the heading.
``metrics``          ``midline_metrics`` (shared with the synthetic ground truth), the cycle
                     confidence, the points cleaned in time.
``bouts``            the tail angle per frame, bouts (rest vs swimming) and bends (C-starts).
``report``           the result's other keys, the nulls with their reasons, the JSON view.
``track``            finds the swimmer in each frame: head, fin tip, centre line, width
                     profile, sized to the swimmer learned from the clip.
``midline``          one frame's centre line: refined, its far end on the outline, or traced
                     from a thin swimmer's head.
``markers``          marker colours and ``parse_markers``.
``background``       the background model learned from the clip (chroma or luma, drift, ROI,
                     the swimmer's size).
``pool_homography``  pixel -> pool-frame cm: a scale, four points (pool corners), a
                     checkerboard or ArUco (the ``Calibration`` homography).
``containers``       the clip writer (PyAV, fragmented MP4 / MJPEG) and where a cut file ends.
``synth``            overhead footage rendered from the simulation (MuJoCo), with a pool's
                     nuisances and its ground truth.
``footage``          the independent generators: the pool's swimmers (``fishgen`` is their
                     public face) and larvae as labs film them (``footage.larva``), drawn with
                     OpenCV, truth from their equations (the analysis checked on footage it
                     was not built from).
``accuracy``, ``larva_accuracy``  the accuracy of the analysis on the generators and the scene
                     sets, the docs' generated tables.
``real``, ``real_sources``  real footage: the published clips, fetched, and our numbers
                     beside the published ones.
``bench``            the throughput benchmark called by ``make bench`` (and its docs block).
``cli``              ``bcfrepl video analyze | compare | synth | accuracy | scenes | real``.

What it may import: numpy, scipy, OpenCV, PyAV, tqdm (MuJoCo in ``synth`` only) and, of the
project, :mod:`bcfrepl.analysis.kinematics`, ``paper``, ``params``, ``model``, ``sim``,
``gaits``, ``errors``, ``paths``, ``blocks`` and the command-line helpers. It must not import
torch or :mod:`bcfrepl.rl` (``tests/test_architecture.py`` checks torch stays under
``bcfrepl/rl``); the generators of ``footage`` import nothing of the project (numpy and OpenCV
only: their truth is their own).
"""
