"""Progress that fits where it goes: a tqdm bar on a terminal, plain lines everywhere else.

CI logs, journald and nohup files keep every carriage return a bar writes, so off a terminal the
same progress is a line now and then: ``LABEL: 120/1000 img, 2.31 img/s, 52 s`` every
``every_s`` seconds and once at the end.
"""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: int, *, label: str, unit: str, initial: int = 0, stream=None,
                 every_s: float = 30.0, terminal: bool | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.total, self.label, self.unit, self.every_s = total, label, unit, every_s
        self.done = initial
        self.initial = initial
        self.start = self.last = time.monotonic()
        if terminal is None:
            terminal = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.bar = None
        if terminal:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit=unit, dynamic_ncols=True, file=self.stream)

    def update(self, n: int = 1, **postfix) -> None:
        self.done += n
        if self.bar is not None:
            if postfix:
                self.bar.set_postfix(**postfix)
            self.bar.update(n)
            return
        now = time.monotonic()
        if now - self.last >= self.every_s:
            self.last = now
            self._line(now, postfix)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            return
        self._line(time.monotonic(), {})

    def _line(self, now: float, postfix: dict) -> None:
        elapsed = now - self.start
        rate = (self.done - self.initial) / elapsed if elapsed > 0 else 0.0
        extra = "".join(f", {k} {v}" for k, v in postfix.items())
        print(f"{self.label}: {self.done}/{self.total} {self.unit}, {rate:.2f} {self.unit}/s, {elapsed:.0f} s{extra}",
              file=self.stream, flush=True)
