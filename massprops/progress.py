"""Progress of a long command on stderr: what is done, the rate and the time left.

The libraries (`agents`, `massprops.reproduce`) report progress through a plain callback,
``progress(done, total, label)`` (``done`` of ``total`` units finished, ``label`` naming the
last one), and never print it themselves; a command hands them a `Progress`:

- on a terminal, with tqdm installed (the ``[train]`` extra), a tqdm bar;
- elsewhere (a log file, a pipe, CI, or no tqdm), plain lines: the first call, then at most
  one line every ``interval`` seconds when something finished, and the last one::

      robustness: 12/60 jobs (20 %), 0.21 jobs/s, 3 min 48 s left; last: triple in flight

- with ``quiet``, nothing.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import IO

ProgressCallback = Callable[[int, int, str], None]
"""``progress(done, total, label)``: what the libraries call as their work advances."""


def format_duration(seconds: float) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"2 h 07 min"``."""
    seconds = max(float(seconds), 0.0)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def _tqdm():
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm


class Progress:
    """A command's progress on stderr (see the module docstring); call it as the libraries'
    ``progress(done, total, label)`` callback, and `note` a stage that has no count.

    Args:
        title: what is running (``"robustness"``), the start of every line.
        unit: what is counted (``"jobs"``, ``"policies"``, ``"steps"``).
        quiet: print nothing.
        stream: where to print (default: stderr).
        interval: at most one plain line every this many seconds (the first and the last
            always print).
        bar: a tqdm bar (True), plain lines (False), or a bar if ``stream`` is a terminal and
            tqdm is installed (None).
        clock: the time source, s (monotonic; tests pass their own).
        time_limit: the work stops after this many seconds from the first call whatever is
            left (a training's wall-time limit): the time left is then the sooner of the two,
            and says so.
    """

    def __init__(
        self,
        title: str,
        unit: str = "jobs",
        *,
        quiet: bool = False,
        stream: IO[str] | None = None,
        interval: float = 10.0,
        bar: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
        time_limit: float | None = None,
    ):
        self.title = title
        self.unit = unit
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.interval = interval
        self.clock = clock
        self.time_limit = time_limit
        tqdm = _tqdm()
        if bar is None:
            isatty = getattr(self.stream, "isatty", None)
            bar = bool(isatty is not None and isatty()) and tqdm is not None
        self._tqdm = tqdm if bar and tqdm is not None else None
        self._bar = None
        self._start: tuple[float, int] | None = None  # (time, done) of the first call
        self._last_line: float | None = None
        self._last_done = -1

    # ------------------------------------------------------------------ reporting
    def __call__(self, done: int, total: int, label: str = "") -> None:
        """``done`` of ``total`` finished; ``label`` names the last one (or what runs)."""
        if self.quiet:
            return
        now = self.clock()
        if self._start is None:
            self._start = (now, done)
        if self._tqdm is not None:
            self._update_bar(done, total, label)
            return
        first = self._last_line is None
        finished = done >= total
        due = self._last_line is not None and now - self._last_line >= self.interval
        if first or (finished and done != self._last_done) or (due and done != self._last_done):
            print(self.line(done, total, label, now), file=self.stream, flush=True)
            self._last_line = now
            self._last_done = done

    def note(self, text: str) -> None:
        """A stage without a count (``"optimizing the openloop plan"``), on a line of its own."""
        if self.quiet:
            return
        if self._bar is not None:
            self._tqdm.write(f"{self.title}: {text}", file=self.stream)
        else:
            print(f"{self.title}: {text}", file=self.stream, flush=True)

    def line(self, done: int, total: int, label: str = "", now: float | None = None) -> str:
        """The plain line: done/total (percent), the rate, the time left, the last label."""
        now = self.clock() if now is None else now
        text = f"{self.title}: {done:,}/{total:,} {self.unit}"
        if total > 0:
            text += f" ({100 * done / total:.0f} %)"
        start_time, start_done = self._start if self._start is not None else (now, done)
        elapsed, advanced = now - start_time, done - start_done
        if elapsed > 0 and advanced > 0:
            rate = advanced / elapsed
            text += f", {_rate(rate)} {self.unit}/s"
            if done < total:
                left = (total - done) / rate
                if self.time_limit is not None and self.time_limit - elapsed < left:
                    left = self.time_limit - elapsed
                    text += f", {format_duration(left)} left (time limit)"
                else:
                    text += f", {format_duration(left)} left"
        if done >= total and elapsed > 0:
            text += f", done in {format_duration(elapsed)}"
        if label:
            text += f"; last: {label}"
        return text

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ helpers
    def _update_bar(self, done: int, total: int, label: str) -> None:
        if self._bar is None:
            self._bar = self._tqdm(
                total=total,
                initial=done,
                desc=self.title,
                unit=f" {self.unit}",
                file=self.stream,
                dynamic_ncols=True,
                leave=True,
            )
        if total != self._bar.total:
            self._bar.total = total
        self._bar.n = done
        if label:
            self._bar.set_postfix_str(label, refresh=False)
        self._bar.refresh()


def _rate(rate: float) -> str:
    if rate >= 100:
        return f"{rate:,.0f}"
    return f"{rate:.3g}"
