"""A dependency-free progress line for long continuation runs and sweeps."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Single-line progress display on a terminal (plain lines otherwise).

    Parameters
    ----------
    total : int or None
        Expected number of items (None when unknown, e.g. adaptive steps).
    label : str
        Prefix of the line.
    enabled : bool
        Nothing is printed when False.
    stream : file, optional
        Defaults to ``sys.stderr``.
    """

    def __init__(self, total: int | None, label: str, enabled: bool = True,
                 stream: TextIO | None = None) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = stream or sys.stderr
        self.done = self.failed = 0
        self._started = time.perf_counter()
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, ok: bool, detail: str = "") -> None:
        """Count one finished item and redraw the line."""
        self.done += 1
        self.failed += 0 if ok else 1
        if not self.enabled:
            return
        rate = self.done / max(time.perf_counter() - self._started, 1e-9)
        total = f"/{self.total}" if self.total else ""
        line = (f"{self.label}: {self.done}{total} done, {self.failed} failed, "
                f"{rate:.1f}/s {detail}")
        if self._tty:
            self.stream.write("\r" + line.ljust(100))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the progress line."""
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()
