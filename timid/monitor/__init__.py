"""Online mistake monitoring: frames from a live source, one scored event per 16-frame segment.

:mod:`~timid.monitor.sources` yields decoded frames (a video file, a camera, raw
frames on stdin); :mod:`~timid.monitor.encoder` turns them into segment vectors
the moment a segment completes, without re-encoding the past;
:mod:`~timid.monitor.scoring` gives each new segment its mistake probability
from the past and present only; :mod:`~timid.monitor.alarm` raises and clears
the alarm with hysteresis, :mod:`~timid.monitor.validation` chooses its threshold on
validation videos and stores it in the checkpoint; :mod:`~timid.monitor.stream` runs
the loop and reports events and a summary.
"""
