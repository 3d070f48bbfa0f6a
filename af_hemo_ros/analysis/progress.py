"""A tiny dependency-free progress bar on stderr.

On a terminal it redraws one line (``\\r``); otherwise (log file, CI) it prints a plain line
at most every 10 % so logs stay short.
"""
from __future__ import annotations

import sys
import time


class ProgressBar:
    def __init__(self, total: int, label: str = '', unit: str = 'beats', stream=None, width: int = 30):
        self.total = max(int(total), 1)
        self.label, self.unit, self.width = label, unit, width
        self.stream = sys.stderr if stream is None else stream
        self.done = 0
        self._t0 = time.perf_counter()
        self._tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._last_decile = -1
        self._closed = False

    def update(self, n: int = 1, note: str = '') -> None:
        self.done = min(self.done + int(n), self.total)
        self._draw(note)

    def _draw(self, note: str = '') -> None:
        frac = self.done / self.total
        elapsed = time.perf_counter() - self._t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float('nan')
        filled = int(round(frac * self.width))
        bar = '#' * filled + '-' * (self.width - filled)
        text = (f'{self.label} [{bar}] {100 * frac:5.1f}% {self.done}/{self.total} {self.unit} '
                f'{elapsed:5.1f}s' + (f' eta {eta:4.0f}s' if self.done < self.total and rate > 0 else '')
                + (f' {note}' if note else ''))
        if self._tty:
            self.stream.write('\r' + text.ljust(100)[:max(len(text), 100)])
            self.stream.flush()
        else:
            decile = int(frac * 10)
            if decile != self._last_decile:
                self._last_decile = decile
                self.stream.write(text + '\n')
                self.stream.flush()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._tty:
            self.stream.write('\n')
            self.stream.flush()

    def __enter__(self):
        self._draw()
        return self

    def __exit__(self, *exc):
        self.close()
