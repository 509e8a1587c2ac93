"""Whether a weakly supervised run's evidence carries the mistake: its sufficiency on validation.

A run that learnt the mistake from video labels may flag the mistake's segments, or the
segments after them (a temporal model that remembers the mistake can blame any later
moment: the video label cannot tell the two apart). Playing the flagged segments alone can:
:func:`evidence_sufficiency` is the share of the mistake videos (by their video label) whose
flagged segments, played alone in their order, are still scored a mistake. It needs no frame
label, so training may choose by it (``restarts``, :func:`timid.engine.train`), and among runs
as sufficient, by the smaller share of each mistake video they flag (:func:`flagged_share`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

FLAGGED = 0.5  # a segment is flagged at or above this probability


def evidence_sufficiency(module, videos: list, probabilities: list[np.ndarray]) -> float:
    """The share of the mistake videos whose flagged segments (some segment at or above
    :data:`FLAGGED`), played alone in their order, are still scored a mistake; a video with
    nothing flagged counts as not sufficient. ``videos`` are loaded items
    (:class:`timid.data.LoadedVideo`), ``probabilities`` their segment scores."""
    read = []
    for video, scores in zip(videos, probabilities):
        if not video.label:
            continue
        kept = np.flatnonzero(np.asarray(scores) >= FLAGGED)
        features = video.features
        clip = features[:, kept] if features.ndim == 3 else features[kept]
        read.append(bool(len(kept)) and bool(
            module.score_video(dataclasses.replace(video, features=clip)).max() >= FLAGGED))
    if not read:
        raise ValueError("no mistake video to read the evidence of")
    return float(np.mean(read))


def flagged_share(videos: list, probabilities: list[np.ndarray]) -> float:
    """The mean share of a mistake video's segments flagged (at or above :data:`FLAGGED`): of
    two runs whose evidence is as sufficient, the one that blames less of each video says more
    precisely when the mistake is (video labels only)."""
    shares = [float(np.mean(np.asarray(scores) >= FLAGGED))
              for video, scores in zip(videos, probabilities) if video.label]
    if not shares:
        raise ValueError("no mistake video to read the evidence of")
    return float(np.mean(shares))
