"""Progress off a terminal is plain lines, never carriage returns."""

import io

from cranepick_model.progress import Progress


def test_plain_lines_off_a_terminal():
    stream = io.StringIO()
    bar = Progress(3, label="evaluate", unit="img", stream=stream, every_s=0.0)
    for _ in range(3):
        bar.update(loss="0.5")
    bar.close()
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 4
    assert lines[0].startswith("evaluate: 1/3 img, ") and lines[0].endswith(", loss 0.5")
    assert lines[-1].startswith("evaluate: 3/3 img, ")


def test_quiet_between_periods_and_resumed_counts():
    stream = io.StringIO()
    bar = Progress(100, label="train", unit="it", initial=40, stream=stream, every_s=3600.0)
    for _ in range(10):
        bar.update()
    bar.close()
    assert stream.getvalue().splitlines() == [stream.getvalue().splitlines()[0]]
    assert stream.getvalue().startswith("train: 50/100 it, ")


def test_a_terminal_gets_the_bar():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    bar = Progress(2, label="x", unit="img", stream=stream)
    bar.update()
    bar.update()
    bar.close()
    assert "\r" in stream.getvalue()
