"""A monitoring session built from a checkpoint alone: source, encoder, scorer, alarm, output.

The checkpoint names its feature extractor (as for ``timid predict``), carries
the prompts and the alarm's settings chosen on validation videos after training
(:mod:`timid.monitor.validation`); a checkpoint without them (written before
they were stored) gets :data:`~timid.monitor.alarm.DEFAULT_SETTINGS`, said in
:attr:`Session.notes`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from timid.errors import TimidError
from timid.monitor.alarm import DEFAULT_SETTINGS, Alarm
from timid.monitor.encoder import SegmentEncoder
from timid.monitor.scoring import SCORERS
from timid.monitor.sources import open_source
from timid.monitor.stream import EventLog, SegmentEvent, Summary, monitor


@dataclass
class Session:
    source: Any
    encoder: SegmentEncoder
    scorer: Any
    alarm: Alarm
    fps: float
    notes: tuple[str, ...] = ()

    def run(self, jsonl: str | os.PathLike | None = None, quiet: bool = False,
            echo=print) -> Summary:
        """Monitor to the end, printing a line per segment (unless ``quiet``) and each change."""
        log = EventLog(jsonl) if jsonl else None
        for note in self.notes:
            echo(note, flush=True)

        def report(event: SegmentEvent) -> None:
            if not quiet:
                echo(event.line(), flush=True)
            if event.change:
                echo(event.change_line(), flush=True)
            if log:
                log.write(event.to_json())

        try:
            summary = monitor(self.source, self.encoder, self.scorer, self.alarm, self.fps,
                              report, self.source.name)
        finally:
            self.source.close()
        if log:
            log.write(summary.to_json())
            log.close()
        return summary


def alarm_for(module, **given: float | int | None) -> tuple[Alarm, tuple[str, ...]]:
    """The checkpoint's alarm with the settings in ``given`` that are not ``None`` replacing its
    own (``threshold``, ``hysteresis``, ``rise``, ``fall``), and a note when it has none."""
    stored = module.alarm or {}
    settings = DEFAULT_SETTINGS | {k: v for k, v in stored.items() if k in DEFAULT_SETTINGS}
    settings |= {k: v for k, v in given.items() if v is not None}
    notes = ()
    if not stored and given.get("threshold") is None:
        notes = (f"note: the checkpoint holds no alarm chosen on validation; using threshold "
                 f"{DEFAULT_SETTINGS['threshold']}",)
    return Alarm(**settings), notes


def open_session(ckpt: str | os.PathLike, task: str | None, source: str, *, mode: str = "causal",
                 threshold: float | None = None, hysteresis: float | None = None,
                 fall: int | None = None, fps: float | None = None, size: str | None = None,
                 pixel_format: str = "rgb24", **source_options: Any) -> Session:
    """Everything ``timid monitor`` needs, checked before the first frame is read.

    ``mode``: a key of :data:`~timid.monitor.scoring.SCORERS`. The alarm is the
    checkpoint's; ``threshold``, ``hysteresis`` and ``fall`` replace its settings when given.
    """
    from timid.engine import load, scoring_task
    from timid.features.backbones import backbone_from_metadata

    if mode not in SCORERS:
        raise TimidError(f"unknown mode {mode!r} (choose from: {', '.join(SCORERS)})")
    module = load(ckpt, task=task)
    task = scoring_task(module, ckpt, task)
    meta = module.feature_meta
    if module.inputs != "features" or not meta.get("backbone"):
        raise TimidError(f"{ckpt}: the checkpoint does not name its feature backbone")
    scorer = SCORERS[mode](module, task)
    encoder = SegmentEncoder(backbone_from_metadata(meta))
    alarm, notes = alarm_for(module, threshold=threshold, hysteresis=hysteresis, fall=fall)
    frames = open_source(source, fps=fps, size=size, pixel_format=pixel_format, **source_options)
    rate = frames.fps or meta.get("fps")
    if not rate:
        frames.close()
        raise TimidError(f"{frames.name}: the source reports no frame rate; pass --fps")
    return Session(frames, encoder, scorer, alarm, float(rate), notes)
