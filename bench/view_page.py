"""view-page: holds crane-view's page open in headless Chromium, as an operator's browser does, for
the soak (scripts/soak), so that crane-view's resident set is measured doing its real work (every
frame encoded and pushed to a page). Waits for crane-sim run's line `crane-view: open http://… in a
browser` in LOG, opens that address, and keeps the page until SIGTERM (or --max-s); then prints

    view-page: frames_drawn=N seconds=S

and exits 1 when the page drew no frame. Every wait is bounded.

    /usr/bin/python3 bench/view_page.py LOG [--wait-s 240] [--max-s 14400]
"""
import argparse
import os
import re
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from view_bench import browser, frames_drawn  # noqa: E402  (the bench's own page driver)

ADDRESS = re.compile(r"crane-view: open (http://\S+) in a browser")


def wait_for_address(log, wait_s, stop):
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not stop:
        try:
            with open(log, encoding="utf-8", errors="replace") as f:
                match = ADDRESS.search(f.read())
        except FileNotFoundError:
            match = None
        if match:
            return match.group(1)
        time.sleep(0.2)
    raise SystemExit(f"view-page: {log}: no 'crane-view: open http://… in a browser' "
                     + ("before SIGTERM" if stop else f"within {wait_s:g} s"))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", help="crane-sim run's output, which names crane-view's address")
    parser.add_argument("--wait-s", type=float, default=240.0, help="how long to wait for the address")
    parser.add_argument("--max-s", type=float, default=14400.0, help="the longest the page stays open")
    args = parser.parse_args()
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    address = wait_for_address(args.log, args.wait_s, stop)
    driver = browser(address)
    start = time.monotonic()
    try:
        while not stop and time.monotonic() - start < args.max_s:
            time.sleep(0.5)
        drawn = frames_drawn(driver)
    finally:
        driver.quit()
    print(f"view-page: frames_drawn={drawn} seconds={time.monotonic() - start:.0f}",
          flush=True)
    if drawn == 0:
        raise SystemExit("view-page: the page drew no frame")


if __name__ == "__main__":
    main()
