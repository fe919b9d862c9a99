"""crane-view's page in headless Chromium against a live cell on loopback (issue 20).

    /usr/bin/python3 tests/view/view_page_test.py BIN_DIR OUT_DIR

A crane-sim world (camera and PLC), graspd (recording every reply), crane-view and a
crane-sequencer picking two logs, all on loopback DDS domain 191. Chromium (Debian's chromium and
chromium-driver, through python3-selenium) shows the page; the test samples what the page has
drawn (written to <body data-…> by view/page/app.js) and checks it against the sources
themselves, not against crane-view:
  - the grasps drawn for a reply equal the candidates in graspd's own record of that reply
    (matched by the frame stamp);
  - the chosen grasp drawn is the one the sequencer says it chose for a reply with that many
    candidates (its log's `detect: OK: N candidates, chose K`);
  - the crane drawn moves while the crane does;
  - a reload draws the live picture again; the daemon refuses traversal, POST, an oversized
    header and what is not HTTP, and serves the page while a slow client dawdles;
  - frozen (SIGSTOP) for 3 s mid-run, crane-view holds nothing up: the run ends normally, and the
    page draws again after SIGCONT.
A screenshot of the page is kept in OUT_DIR/crane-view.png.
"""
import glob
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import unittest
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = OUT = None
LOOPBACK = "file://" + os.path.join(ROOT, "deploy/cyclonedds/loopback.xml")
DOMAIN = 191
CONFIG = os.path.join(ROOT, "deploy/config")


def env():
    return dict(os.environ, CYCLONEDDS_URI=LOOPBACK)


class Process:
    """A child with its output in a file; stopped by its PID."""

    def __init__(self, name, args, tmp):
        self.name = name
        self.path = os.path.join(tmp, name + ".log")
        self.log = open(self.path, "w")
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT, env=env(), cwd=ROOT)

    def text(self):
        with open(self.path) as f:
            return f.read()

    def wait_for(self, pattern, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            match = re.search(pattern, self.text())
            if match:
                return match
            if self.proc.poll() is not None:
                raise AssertionError(f"{self.name} ended ({self.proc.returncode}) before '{pattern}':\n{self.text()[-3000:]}")
            time.sleep(0.1)
        raise AssertionError(f"{self.name}: no '{pattern}' within {timeout} s:\n{self.text()[-3000:]}")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=15)
        self.log.close()


def chromium():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000",
                 "--disable-dev-shm-usage", "--no-first-run", "--disable-extensions",
                 "--disable-background-networking", "--disable-component-update"):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)


def localhost_resolves():
    """chromedriver reaches Chromium, and selenium reaches chromedriver, by the name localhost; a
    system without it (a bare chroot has no /etc/hosts) cannot drive a browser at all."""
    try:
        socket.getaddrinfo("localhost", 80)
        return True
    except OSError as e:
        print(f"view.page: 'localhost' does not resolve here ({e}): Chromium cannot be driven; skipped",
              file=sys.stderr)
        return False


@unittest.skipUnless(shutil.which("chromedriver") and os.path.exists("/usr/bin/chromium"),
                     "needs Debian's chromium and chromium-driver (scripts/bootstrap installs them)")
@unittest.skipUnless(localhost_resolves(), "needs the name localhost (/etc/hosts) for chromedriver")
class PageTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="crane-view-page.")
        self.procs = []
        self.driver = None

    def tearDown(self):
        if self.driver is not None:
            self.driver.quit()
        for p in reversed(self.procs):
            p.stop()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def start(self, name, args):
        p = Process(name, args, self.tmp)
        self.procs.append(p)
        return p

    def test_page_draws_what_graspd_replied_and_the_sequencer_chose(self):
        records = os.path.join(self.tmp, "records")
        world = self.start("world", [
            os.path.join(BIN, "crane-sim"), "world", "--config", f"{CONFIG}/crane.yaml",
            "--camera", f"{CONFIG}/camera.yaml", "--sequencer", f"{CONFIG}/sequencer.yaml",
            "--seed", "7", "--logs", "4", "--speed", "10", "--port", "0", "--domain", str(DOMAIN),
            "--frame-rate", "0.5"])
        port = int(world.wait_for(r"ready port=(\d+)", 60).group(1))
        graspd = self.start("graspd", [
            os.path.join(BIN, "graspd"), "--config", f"{CONFIG}/graspd.yaml", "--domain", str(DOMAIN),
            "--source", "dds", "--model", os.path.join(ROOT, "model/weights/default"), "--record", records])
        view = self.start("view", [
            os.path.join(BIN, "crane-view"), "--config", f"{CONFIG}/view.yaml", "--domain", str(DOMAIN),
            "--port", "0"])
        address = view.wait_for(r"serving (http://127\.0\.0\.1:\d+/)", 30).group(1)
        graspd.wait_for(r"ready:", 120)

        self.driver = chromium()
        self.driver.set_page_load_timeout(30)
        self.driver.get(address)
        body = lambda name: self.driver.execute_script(f"return document.body.dataset.{name} || ''")
        deadline = time.monotonic() + 30
        while body("connected") != "true" and time.monotonic() < deadline:
            time.sleep(0.2)
        self.assertEqual(body("connected"), "true", "the page never connected its WebSocket")

        time.sleep(3)  # the world's frames reach graspd before the first request
        sequencer = self.start("sequencer", [
            os.path.join(BIN, "crane-sequencer"), "--config", f"{CONFIG}/sequencer.yaml",
            "--crane", f"{CONFIG}/crane.yaml", "--plc", f"127.0.0.1:{port}", "--domain", str(DOMAIN),
            "--speed", "10", "--run-id", "view-test", "--max-attempts", "2",
            "--report", os.path.join(self.tmp, "sequencer.json")])

        samples = []
        stalled = None  # (frames drawn before, graspd replies before) once crane-view was stopped
        deadline = time.monotonic() + 240
        while sequencer.proc.poll() is None and time.monotonic() < deadline:
            # Once the page shows a reply, crane-view is frozen (SIGSTOP) for 3 s: the cell must go
            # on without it (nothing waits for a monitor), and the page must come back after.
            if stalled is None and samples and samples[-1]["seq"]:
                replies_before = graspd.text().count(": OK, ") + graspd.text().count(": NO_GRASP, ")
                os.kill(view.proc.pid, signal.SIGSTOP)
                time.sleep(3)
                replies_during = graspd.text().count(": OK, ") + graspd.text().count(": NO_GRASP, ")
                os.kill(view.proc.pid, signal.SIGCONT)
                stalled = (int(samples[-1]["frames"]), replies_before, replies_during)
            sample = self.driver.execute_script(
                "const d = document.body.dataset; return {seq: d.replySeq || '', stamp: d.replyFrameStamp || '',"
                " drawn: d.graspsDrawn || '', chosen: d.chosen === undefined ? '' : d.chosen,"
                " slew: d.slew || '', z: d.grappleZ || '', frames: d.framesDrawn || '0'}")
            samples.append(sample)
            time.sleep(0.25)
        self.assertIsNotNone(sequencer.proc.poll(), "the sequencer did not end within 240 s")
        self.assertEqual(sequencer.proc.returncode, 0, f"the run did not end normally:\n{sequencer.text()[-2000:]}")
        self.assertIsNotNone(stalled, "the page never showed a reply, so crane-view was never stalled")
        self.assertGreater(int(samples[-1]["frames"]), stalled[0], "the page did not come back after the stall")
        self.driver.save_screenshot(os.path.join(OUT, "crane-view.png"))

        # A reload gets the live picture again (a fresh socket, the newest frame and state).
        self.driver.refresh()
        deadline = time.monotonic() + 30
        while (body("connected") != "true" or not body("framesDrawn")) and time.monotonic() < deadline:
            time.sleep(0.2)
        self.assertEqual(body("connected"), "true", "the reloaded page never connected")
        self.assertTrue(body("framesDrawn"), "the reloaded page drew no frame")

        # The daemon itself refuses bad requests cleanly and goes on serving the page.
        host, port_text = address[len("http://"):].rstrip("/").split(":")
        def raw(data, read=True):
            with socket.create_connection((host, int(port_text)), timeout=10) as sock:
                sock.sendall(data)
                return sock.recv(200).decode(errors="replace") if read else ""
        self.assertTrue(raw(b"GET /../../etc/passwd HTTP/1.1\r\nHost: x\r\n\r\n").startswith("HTTP/1.1 404"))
        self.assertTrue(raw(b"POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 1\r\n\r\nx").startswith("HTTP/1.1 405"))
        self.assertTrue(raw(b"GET / HTTP/1.1\r\nX: " + b"a" * 20000 + b"\r\n\r\n").startswith("HTTP/1.1 431"))
        self.assertTrue(raw(b"\x16\x03\x01 not http\r\n\r\n").startswith("HTTP/1.1 400"))
        slow = socket.create_connection((host, int(port_text)), timeout=10)
        slow.sendall(b"GET / HTTP/1.1\r\n")  # and nothing more
        with urllib.request.urlopen(address, timeout=10) as f:
            self.assertEqual(f.status, 200, "a slow client held the page up")
        slow.close()

        # 1. The grasps drawn for a reply are graspd's own candidates for that frame.
        recorded = {}
        for path in glob.glob(os.path.join(records, "request-*.json")):
            with open(path) as f:
                reply = json.load(f)
            recorded[round(reply["frame_stamp_s"], 3)] = len(reply["candidates"])
        drawn = {}
        for s in samples:
            if s["stamp"] and s["drawn"]:
                drawn[round(float(s["stamp"]), 3)] = int(s["drawn"])
        self.assertTrue(drawn, f"the page drew no reply; samples: {samples[-3:]}")
        for stamp, count in drawn.items():
            self.assertIn(stamp, recorded, f"the page drew a reply for frame {stamp} graspd never recorded")
            self.assertEqual(count, recorded[stamp], f"frame {stamp}: {count} grasps drawn, graspd replied {recorded[stamp]}")

        # 1b. And in the page's own units: the newest reply's rectangles as crane-view serves them
        # (/state.json: pixels and degrees, what app.js draws) are graspd's record of that frame.
        with urllib.request.urlopen(address + "state.json", timeout=10) as f:
            served = json.load(f)["detection"]
        for path in glob.glob(os.path.join(records, "request-*.json")):
            with open(path) as f:
                reply = json.load(f)
            if abs(reply["frame_stamp_s"] - served["frame_stamp_s"]) < 1e-6:
                self.assertEqual(len(reply["candidates"]), len(served["candidates"]))
                for mine, theirs in zip(served["candidates"], reply["candidates"]):
                    for key, other in (("x", "x_px"), ("y", "y_px"), ("w", "w_px"), ("h", "h_px"),
                                       ("theta_deg", "theta_deg")):
                        self.assertAlmostEqual(mine[key], theirs["rect"][other], places=3, msg=key)
                break
        else:
            self.fail(f"no graspd record for the served reply's frame {served['frame_stamp_s']}")

        # 2. The chosen grasp is the one the sequencer chose in a detection of that many candidates.
        said = [(int(n), int(k)) for n, k in
                re.findall(r"detect: OK: (\d+) candidates, chose (\d+)", sequencer.text())]
        self.assertTrue(said, f"the sequencer chose nothing:\n{sequencer.text()[-2000:]}")
        shown = {(int(s["drawn"]), int(s["chosen"])) for s in samples if s["chosen"] != "" and s["drawn"]}
        self.assertTrue(shown, "the page never drew a chosen grasp")
        for pair in shown:
            self.assertIn(pair, said, f"the page drew (candidates, chosen) {pair}; the sequencer said {said}")

        # 3. The crane drawn moves when the crane does.
        slews = [float(s["slew"]) for s in samples if s["slew"]]
        zs = [float(s["z"]) for s in samples if s["z"]]
        self.assertTrue(slews, "the page never drew the crane")
        self.assertGreater(max(slews) - min(slews) + max(zs) - min(zs), 0.1, "the crane drawn never moved")
        self.assertGreater(int(samples[-1]["frames"]), 3, "the page drew fewer than 4 camera frames")
        print(f"view_page_test: {len(samples)} samples, replies drawn {len(drawn)}, chosen {sorted(shown)}, "
              f"slew {min(slews):.2f}..{max(slews):.2f} rad, frames {samples[-1]['frames']}, graspd replies "
              f"{stalled[1]} -> {stalled[2]} while crane-view was stopped; "
              f"screenshot {os.path.join(OUT, 'crane-view.png')}", file=sys.stderr)


if __name__ == "__main__":
    BIN, OUT = sys.argv[1], sys.argv[2]
    os.makedirs(OUT, exist_ok=True)
    unittest.main(argv=sys.argv[:1], verbosity=2)
