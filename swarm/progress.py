"""Progress for long commands: a tqdm bar on a terminal, plain periodic lines otherwise.

A `\\r`-redrawn line is right on a terminal and wrong in a log file (it joins
into one long line), so where stderr is not a terminal we print a whole
line at most every PROGRESS_LINE_PERIOD seconds, and the last one always.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any

from agents.const import PROGRESS_LINE_PERIOD


class Progress:
    def __init__(self, total: float, unit: str, desc: str = "", stream: IO[str] | None = None,
                 period: float = PROGRESS_LINE_PERIOD) -> None:
        self.stream = stream or sys.stderr
        self.total, self.unit, self.desc, self.period = total, unit, desc, period
        self._bar: Any = None
        self._last = -float("inf")
        self._done = 0.0
        if self.stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, desc=desc or None, file=self.stream, dynamic_ncols=True,
                             bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} {unit} [{elapsed}<{remaining}]{postfix}")

    def update(self, done: float, note: str = "", final: bool = False) -> None:
        """`done` so far (not an increment); `note` is shown beside it."""
        self._done = done
        if self._bar is not None:
            self._bar.n = done
            self._bar.set_postfix_str(note, refresh=False)
            self._bar.refresh()
            return
        now = time.monotonic()
        if final or now - self._last >= self.period:
            self._last = now
            head = f"{self.desc}: " if self.desc else ""
            self.stream.write(f"{head}{done:.4g}/{self.total:.4g} {self.unit}" + (f"  {note}" if note else "") + "\n")
            self.stream.flush()

    def close(self, note: str = "", done: float | None = None) -> None:
        self._done = self._done if done is None else done
        if self._bar is not None:
            self._bar.n = self._done
            self._bar.set_postfix_str(note, refresh=True)
            self._bar.close()
        else:
            self.update(self._done, note, final=True)
