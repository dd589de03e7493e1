"""Progress of long work (evaluate, sweep, soak).

On a terminal: a tqdm bar. Anywhere else (a CI log, ``> file 2>&1``) a bar's carriage returns are
noise and tqdm's default hides it, so a 12-minute run would say nothing until it ends: instead a
line on stderr at most every ``every_s`` (a minute by default) and one when the work ends, with the
count, the time so far and the time left at the rate so far. ``enabled=False`` is silent.

    with bar(total=600, desc="evaluate", unit="flight", enabled=progress) as b:
        b.update(12)
"""
from __future__ import annotations

import sys
import time


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600} h {s % 3600 // 60} min" if s >= 3600 else f"{s // 60} min {s % 60} s" if s >= 60 else f"{s} s"


class LineProgress:
    """The tqdm calls the project uses (update, close, a context manager), as plain lines."""

    def __init__(self, total: int, desc: str, unit: str, every_s: float = 60.0, initial: int = 0,
                 stream=None, clock=time.monotonic) -> None:
        self.total, self.desc, self.unit, self.every = total, desc, unit, every_s
        self.n = self.start_n = initial
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.t0 = self.last = clock()
        self.printed_n = None
        self.closed = False

    def update(self, n: int = 1) -> None:
        self.n += n
        now = self.clock()
        if now - self.last >= self.every:
            self._line(now)

    def _line(self, now: float, done: bool = False) -> None:
        spent, did = now - self.t0, self.n - self.start_n
        pct = f" ({100 * self.n / self.total:.0f} %)" if self.total else ""
        text = f"{self.desc}: {self.n}/{self.total} {self.unit}s{pct} in {_duration(spent)}"
        if not done and did > 0 and self.total:
            text += f", about {_duration(spent / did * (self.total - self.n))} left"
        print(text, file=self.stream, flush=True)
        self.last, self.printed_n = now, self.n

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self.printed_n != self.n:
                self._line(self.clock(), done=True)

    def __enter__(self) -> "LineProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def bar(total: int, desc: str, unit: str, enabled: bool = True, every_s: float = 60.0, initial: int = 0,
        mininterval: float = 0.5, stream=None):
    """A tqdm bar on a terminal, a LineProgress elsewhere, a disabled bar when not ``enabled``."""
    from tqdm import tqdm
    stream = stream if stream is not None else sys.stderr
    if not enabled:
        return tqdm(total=total, disable=True)
    if getattr(stream, "isatty", lambda: False)():
        return tqdm(total=total, desc=desc, unit=unit, initial=initial, mininterval=mininterval, file=stream)
    return LineProgress(total, desc, unit, every_s, initial, stream)
