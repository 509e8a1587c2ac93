"""The monitoring loop: frames in, one event per segment, the alarm's changes, a summary.

A segment's latency runs from the moment the frame that completes it leaves
the source to the moment its event is ready (embedding what remains, scoring,
the alarm). The loop ends at the end of the stream, on Ctrl-C, or when the
source breaks, always with a :class:`Summary`; events already reported stay
reported (:class:`EventLog` flushes each JSON line as it is written). A broken
source gives the summary the exit status of its error (2: a bad stream, 1: the
machine's), so that it never reads as success.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np

from timid.errors import EXIT_ENVIRONMENT, TimidError
from timid.monitor.alarm import Alarm
from timid.monitor.encoder import SegmentEncoder


@dataclass(frozen=True)
class SegmentEvent:
    segment: int
    start_s: float
    end_s: float
    probability: float
    alarm: bool  # the state after this segment
    change: str | None  # "raised" or "cleared" when this segment changed the state
    latency_ms: float

    def line(self) -> str:
        return (f"{self.start_s:8.2f}-{self.end_s:8.2f} s  segment {self.segment:5d}  "
                f"p={self.probability:.3f}  {'ALARM' if self.alarm else 'ok'}")

    def change_line(self) -> str | None:
        if self.change is None:
            return None
        word = "ALARM raised" if self.change == "raised" else "alarm cleared"
        return f"{word} at {self.start_s:.2f} s (segment {self.segment}, p={self.probability:.3f})"

    def to_json(self) -> dict:
        return {"event": "segment"} | asdict(self)


@dataclass
class Summary:
    source: str
    ended: str = "end of stream"
    frames: int = 0
    segments: int = 0
    seconds: float = 0.0
    alarms: int = 0
    first_alarm_s: float | None = None
    latencies_ms: list[float] = field(default_factory=list)
    exit_code: int = 0  # non-zero when the source broke

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    def latency_percentile(self, q: float) -> float | None:
        return float(np.percentile(self.latencies_ms, q)) if self.latencies_ms else None

    def line(self) -> str:
        first = "no alarm" if self.first_alarm_s is None else \
            f"{self.alarms} alarm(s), first at {self.first_alarm_s:.2f} s"
        latency = "" if not self.latencies_ms else (
            f", latency p50 {self.latency_percentile(50):.1f} ms "
            f"p99 {self.latency_percentile(99):.1f} ms")
        return (f"{self.source}: {self.ended}; {self.frames} frames, {self.segments} segments in "
                f"{self.seconds:.1f} s ({self.frames_per_second:.0f} frames/s{latency}); {first}")

    def to_json(self) -> dict:
        return {"event": "summary", "source": self.source, "ended": self.ended,
                "frames": self.frames, "segments": self.segments, "seconds": self.seconds,
                "frames_per_second": self.frames_per_second, "alarms": self.alarms,
                "first_alarm_s": self.first_alarm_s,
                "latency_p50_ms": self.latency_percentile(50),
                "latency_p99_ms": self.latency_percentile(99)}


class EventLog:
    """JSON lines, one per event, flushed as written so an interrupted run keeps them."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.file = self.path.open("w", encoding="utf-8")
        except OSError as err:
            raise TimidError(f"{self.path}: cannot write the event log ({err.strerror})") from None

    def write(self, record: dict) -> None:
        self.file.write(json.dumps(record) + "\n")
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def monitor(source: Iterable[np.ndarray], encoder: SegmentEncoder, scorer, alarm: Alarm,
            fps: float, on_event: Callable[[SegmentEvent], None] = lambda event: None,
            name: str = "source") -> Summary:
    """Run the stream to its end (or Ctrl-C, or a break); ``on_event`` sees each segment."""
    summary = Summary(name)
    length = encoder.length
    start = time.perf_counter()

    def emit(vector: np.ndarray, completed: float) -> None:
        probability = scorer.push(vector)
        change = alarm.update(probability)
        index = summary.segments
        event = SegmentEvent(index, index * length / fps,
                             min((index + 1) * length, summary.frames) / fps, probability,
                             alarm.active, change, 1000 * (time.perf_counter() - completed))
        summary.segments += 1
        summary.latencies_ms.append(event.latency_ms)
        if change == "raised":
            summary.alarms += 1
            if summary.first_alarm_s is None:
                summary.first_alarm_s = event.start_s
        on_event(event)

    try:
        for frame in source:
            arrived = time.perf_counter()
            summary.frames += 1
            vector = encoder.push(frame)
            if vector is not None:
                emit(vector, arrived)
        vector = encoder.finish()
        if vector is not None:
            emit(vector, time.perf_counter())
    except KeyboardInterrupt:
        summary.ended = "interrupted"
    except (TimidError, OSError, cv2.error) as err:
        summary.ended = f"source broke: {err}"
        summary.exit_code = getattr(err, "exit_code", EXIT_ENVIRONMENT)
    summary.seconds = time.perf_counter() - start
    return summary

