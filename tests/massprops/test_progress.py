"""Progress on stderr: plain lines (count, rate, time left) off a terminal, a bar on one,
nothing with quiet."""

import io

from massprops.progress import Progress, format_duration


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_plain_lines_say_done_rate_and_time_left_at_most_every_interval():
    stream, clock = io.StringIO(), Clock()
    progress = Progress("robustness", "jobs", stream=stream, interval=10.0, clock=clock, bar=False)
    progress(0, 10)
    for done, now in ((1, 2.0), (2, 4.0), (3, 12.0), (4, 13.0)):
        clock.now = now
        progress(done, 10, f"job {done}")
    clock.now = 20.0
    progress(10, 10, "job 10")
    lines = stream.getvalue().splitlines()
    assert lines[0] == "robustness: 0/10 jobs (0 %)"
    # 3 jobs in 12 s: 0.25 jobs/s, 7 left: 28 s
    assert lines[1] == "robustness: 3/10 jobs (30 %), 0.25 jobs/s, 28 s left; last: job 3"
    assert lines[2].startswith("robustness: 10/10 jobs (100 %), 0.5 jobs/s, done in 20 s")
    assert len(lines) == 3


def test_quiet_prints_nothing_and_notes_are_lines_of_their_own():
    stream = io.StringIO()
    quiet = Progress("sweep", "trials", quiet=True, stream=stream, bar=False)
    quiet(0, 2)
    quiet.note("starting")
    assert stream.getvalue() == ""
    talking = Progress("sweep", "trials", stream=stream, bar=False)
    talking.note("starting Ray")
    assert stream.getvalue() == "sweep: starting Ray\n"


def test_a_terminal_gets_a_bar():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    with Progress("evaluate", "policies", stream=stream) as progress:
        progress(0, 4)
        progress(4, 4, "triple")
    text = stream.getvalue()
    assert "evaluate" in text and "4/4" in text and "triple" in text and "\r" in text


def test_durations_read_naturally():
    assert format_duration(42.4) == "42 s"
    assert format_duration(185) == "3 min 05 s"
    assert format_duration(7620) == "2 h 07 min"


def test_a_time_limit_shortens_the_time_left_and_says_so():
    stream, clock = io.StringIO(), Clock()
    progress = Progress("train", "steps", stream=stream, clock=clock, bar=False, time_limit=60.0)
    progress(0, 1000)
    clock.now = 10.0
    # 10 steps/s: 990 steps would take 99 s, but the limit stops the run 50 s from now
    assert (
        progress.line(100, 1000)
        == "train: 100/1,000 steps (10 %), 10 steps/s, 50 s left (time limit)"
    )
    progress.time_limit = 200.0
    assert progress.line(100, 1000).endswith(", 1 min 30 s left")
