"""Progress lines on stderr for long runs (silenced with --quiet)."""

from __future__ import annotations

import sys
import time


class Progress:
    """Reports 'label: done/total unit (rate/s)' at most every ``every`` seconds."""

    def __init__(self, label: str, total: int, unit: str = "samples", quiet: bool = False,
                 every: float = 0.5):
        self.label, self.total, self.unit, self.quiet, self.every = label, total, unit, quiet, every
        self.start = self.last = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.ended = False   # the last line (done = total) is printed once, by the first call

    def update(self, done: int, extra: str = "") -> None:
        now = time.perf_counter()
        if self.quiet or (now - self.last < self.every and done < self.total) or self.ended:
            return
        self.ended = done >= self.total
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        shown = f"{rate:,.0f}" if rate >= 10 else f"{rate:.2g}"
        msg = f"{self.label}: {done}/{self.total} {self.unit} ({shown}/s){extra}"
        end = "\r" if self.tty and done < self.total else "\n"
        print(msg.ljust(70), end=end, file=sys.stderr, flush=True)

    def note(self, message: str) -> None:
        if not self.quiet:
            print(f"{self.label}: {message}", file=sys.stderr, flush=True)
