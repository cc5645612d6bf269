"""A robot's own drives labelled by time span (``data=recordings data.labels=<csv>``): a CSV of
``recording,start_s,end_s,category[,set]`` (paths relative to the CSV; times in seconds from
the recording's first rotation) or ``recording,start_stamp,end_stamp,category[,set]`` (the
rotations' own time stamps). Every ``every_n``-th rotation inside a span is a scan of its
category; a rotation outside every span is skipped and counted. A span's set defaults to
``<recording>#<span>``; folds are by set, so a fold tests on whole spans."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import CATEGORIES
from ..core.errors import ConfigError, DatasetError
from .labels import csv_rows

RELATIVE, ABSOLUTE = ("start_s", "end_s"), ("start_stamp", "end_stamp")


@dataclass(frozen=True)
class Span:
    recording: Path  # resolved
    start: float
    end: float
    category: str
    set_name: str
    line: int  # in the CSV, for the refusals that need the recording read
    absolute: bool  # start / end are time stamps, not seconds from the first rotation

    def holds(self, t: float) -> bool:
        return self.start <= t < self.end


def read_span_labels(path: str | Path) -> list[Span]:
    """The spans of a labels CSV, each checked: the recording exists, the category is ours,
    start < end, and no two spans of a recording overlap; a bad row is refused in one line
    naming the CSV's line."""
    path = Path(path)
    fields, rows = csv_rows(path, "data.labels")
    times = RELATIVE if set(RELATIVE) <= set(fields) else ABSOLUTE if set(ABSOLUTE) <= set(fields) else None
    if "recording" not in fields or "category" not in fields or times is None:
        raise ConfigError(f"{path}: a span labels CSV needs the columns recording,start_s,end_s,"
                          f"category[,set] (or start_stamp,end_stamp; found {','.join(fields) or 'nothing'})")
    spans: list[Span] = []
    for line, row in rows:
        where = f"{path}:{line}"
        recording = path.parent / row["recording"]
        if not recording.exists():
            raise DatasetError(f"{where}: recording {row['recording']} not found "
                               "(paths are relative to the CSV)")
        try:
            start, end = float(row[times[0]]), float(row[times[1]])
        except ValueError:
            raise ConfigError(f"{where}: {times[0]}, {times[1]} must be numbers of seconds") from None
        if not start < end:
            raise ConfigError(f"{where}: the span ends ({end:g}) before it starts ({start:g})")
        n = sum(1 for s in spans if s.recording == recording.resolve())
        name = row.get("set") or f"{row['recording']}#{n}"
        span = Span(recording.resolve(), start, end, row["category"], name, line, times is ABSOLUTE)
        for other in spans:
            if other.recording == span.recording and other.start < span.end and span.start < other.end:
                raise ConfigError(f"{where}: overlaps the span of line {other.line} "
                                  f"({other.start:g}-{other.end:g} s) in {row['recording']}")
        spans.append(span)
    if not spans:
        raise ConfigError(f"{path}: no spans")
    return spans


def set_indices(spans: list[Span]) -> list[int]:
    """Each span's set index within its category: distinct set names in the order the CSV
    first names them (fold k tests on set k of every category that has one)."""
    names: dict[str, list[str]] = {c: [] for c in CATEGORIES}
    out = []
    for s in spans:
        if s.set_name not in names[s.category]:
            names[s.category].append(s.set_name)
        out.append(names[s.category].index(s.set_name))
    return out


class SpanClock:
    """One recording's rotations against its spans, as they are read: which span each rotation
    falls in (every ``every_n``-th inside a span kept), how many each span gave, how many fell
    outside every span; :meth:`check` refuses a span that lies beyond the recording."""

    def __init__(self, spans: list[Span], recording: Path, every_n: int = 1):
        self.spans = {i: s for i, s in enumerate(spans) if s.recording == Path(recording).resolve()}
        self.recording, self.every_n = Path(recording), int(every_n)
        self.seen = {i: 0 for i in self.spans}  # rotations inside each span
        self.kept = {i: 0 for i in self.spans}
        self.outside = 0
        self.t0: float | None = None
        self.last = 0.0

    def assign(self, stamp: float) -> int | None:
        """The span (index into the CSV's spans) that keeps this rotation, or None."""
        self.t0 = stamp if self.t0 is None else self.t0
        self.last = stamp - self.t0
        for i, span in self.spans.items():
            if span.holds(stamp if span.absolute else stamp - self.t0):
                self.seen[i] += 1
                if (self.seen[i] - 1) % self.every_n:
                    return None
                self.kept[i] += 1
                return i
        self.outside += 1
        return None

    def check(self, labels: Path) -> None:
        for i, span in self.spans.items():
            if not self.seen[i]:
                when = f"{span.start:g}-{span.end:g}" + (" (time stamps)" if span.absolute else " s")
                raise DatasetError(
                    f"{labels}:{span.line}: the span {when} holds no rotation of "
                    f"{self.recording.name}, whose rotations run 0-{self.last:.3f} s from its first"
                    + (f" (stamp {self.t0:.3f})" if span.absolute and self.t0 is not None else ""))
