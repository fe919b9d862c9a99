"""view-bench: what crane-view costs (issue 20): its CPU at 10 camera frames a second with a page
open, and what it adds to graspd's latency. Prints figures; never passes or fails on them.

    /usr/bin/python3 bench/view_bench.py [--bin build/bin] [--seconds 30] [--rounds 2]

1. CPU: a crane-sim world publishing 10 frames/s (--frame-rate 1 at --speed 10; --ideal-camera
   where the stereo camera cannot render that fast), crane-view, and the page open in headless
   Chromium; crane-view's user+system time from /proc/PID/stat over --seconds, as a share of one
   core, and the frames the page drew meanwhile; how long after a frame's stamp (its exposure, on
   the camera's wall clock: includes the render) and after crane-view took it from DDS the page
   had drawn it, p50/p95 of the last 100 (the page measures them: app.js, class Delays).
2. Latency: `detect-bench --frames 12` (dds frame source: each frame published, then requested)
   in rounds, without and then with crane-view and a page on the same domain; its e2e and
   dds_overhead p50s. crane-view reads every frame and reply detect-bench's graspd sees; the page
   measures how long after crane-view took a reply it had drawn its grasps.
Ends with:
  view-bench: cpu_percent_one_core=C page_frames_per_s=F camera_frames_per_s=W stamp_to_page_p50_ms=…
              view_frame_to_page_p50_ms=…
  view-bench: round R without: e2e_p50_ms=… dds_overhead_p50_ms=… with: e2e_p50_ms=… dds_overhead_p50_ms=…
              view_reply_to_page_p50_ms=…
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(ROOT, "deploy/config")
ENV = dict(os.environ, CYCLONEDDS_URI="file://" + os.path.join(ROOT, "deploy/cyclonedds/loopback.xml"))
WORLD_DOMAIN = 192
BENCH_DOMAIN = 194  # detect-bench uses it, and ddsperf the next one


def start(args, log):
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=ENV, cwd=ROOT)


def wait_for(path, pattern, proc, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with open(path) as f:
            match = re.search(pattern, f.read())
        if match:
            return match
        if proc.poll() is not None:
            raise SystemExit(f"view-bench: {path}: ended before '{pattern}'")
        time.sleep(0.1)
    raise SystemExit(f"view-bench: {path}: no '{pattern}' within {timeout} s")


def stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def browser(address):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000",
                 "--disable-dev-shm-usage", "--no-first-run"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    driver.get(address)
    return driver


def page_delays(driver, name):
    """p50 and p95 (ms) of what the page measured as `name` (app.js, class Delays)."""
    return driver.execute_script(f"return [document.body.dataset.{name}P50Ms, document.body.dataset.{name}P95Ms]")


def frames_drawn(driver):
    return int(driver.execute_script("return document.body.dataset.framesDrawn || '0'"))


class View:
    """crane-view on `domain` with the page open."""

    def __init__(self, bin_dir, domain, tmp, name):
        self.log_path = os.path.join(tmp, name + ".log")
        self.log = open(self.log_path, "w")
        self.proc = start([os.path.join(bin_dir, "crane-view"), "--config", f"{CONFIG}/view.yaml",
                           "--domain", str(domain), "--port", "0"], self.log)
        address = wait_for(self.log_path, r"serving (http://\S+)", self.proc, 30).group(1)
        self.driver = browser(address)

    def close(self):
        self.driver.quit()
        stop(self.proc)
        self.log.close()


def detect_bench(bin_dir, tmp, name):
    out = subprocess.run([os.path.join(bin_dir, "detect-bench"), "--model",
                          os.path.join(ROOT, "model/weights/default"), "--frames", "12",
                          "--domain", str(BENCH_DOMAIN)],
                         capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=900)
    with open(os.path.join(tmp, name + ".log"), "w") as f:
        f.write(out.stdout + out.stderr)
    line = re.search(r"^detect-bench: .*$", out.stdout, re.M)
    if not line:
        raise SystemExit(f"view-bench: detect-bench gave no summary:\n{out.stdout[-2000:]}{out.stderr[-2000:]}")
    figures = dict(re.findall(r"(\w+)=(\S+)", line.group(0)))
    return figures["e2e_p50_ms"], figures["dds_overhead_p50_ms"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin", default=os.path.join(ROOT, "build/bin"))
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--frame-rate", type=float, default=1.0,
                        help="camera frames per simulated second at speed 10 (raise it a little where "
                             "the world's clock runs slower than 10x on a busy machine)")
    parser.add_argument("--ideal-camera", action="store_true",
                        help="the world renders exact depth (cheaper: the camera reaches 10 frames/s "
                             "on a small machine; crane-view's work per frame is the same)")
    args = parser.parse_args()
    tmp = tempfile.mkdtemp(prefix="view-bench.")
    try:
        # 1. CPU at 10 frames/s with a page open.
        world_log = open(os.path.join(tmp, "world.log"), "w")
        world = start([os.path.join(args.bin, "crane-sim"), "world", "--config", f"{CONFIG}/crane.yaml",
                       "--camera", f"{CONFIG}/camera.yaml", "--sequencer", f"{CONFIG}/sequencer.yaml",
                       "--seed", "7", "--logs", "6", "--speed", "10", "--port", "0",
                       "--domain", str(WORLD_DOMAIN), "--frame-rate", str(args.frame_rate)]
                      + (["--ideal-camera"] if args.ideal_camera else []), world_log)
        try:
            wait_for(os.path.join(tmp, "world.log"), r"ready port=", world, 60)
            world_ready = time.monotonic()
            view = View(args.bin, WORLD_DOMAIN, tmp, "view-cpu")
            try:
                time.sleep(3)  # discovery, the first frames, the page's first draw
                cpu0, drawn0, t0 = cpu_seconds(view.proc.pid), frames_drawn(view.driver), time.monotonic()
                time.sleep(args.seconds)
                cpu1, drawn1, t1 = cpu_seconds(view.proc.pid), frames_drawn(view.driver), time.monotonic()
                delays = page_delays(view.driver, "frameDelay") + page_delays(view.driver, "viewFrameDelay")
            finally:
                view.close()
                with open(view.log_path) as f:
                    stopping = re.search(r"stopping after .*", f.read())
                print("view-bench: crane-view " + (stopping.group(0) if stopping else "gave no stopping line"),
                      flush=True)
        finally:
            stop(world)
            world_stopped = time.monotonic()
            world_log.close()
        # What the camera managed (it renders on the same cores): its frames over its life.
        with open(os.path.join(tmp, "world.log")) as f:
            frames = re.search(r"stopped \(\w+\) t=\S+ frames=(\d+)", f.read())
        world_rate = int(frames.group(1)) / (world_stopped - world_ready) if frames else float("nan")
        print(f"view-bench: cpu_percent_one_core={100 * (cpu1 - cpu0) / (t1 - t0):.1f} "
              f"page_frames_per_s={(drawn1 - drawn0) / (t1 - t0):.1f} "
              f"camera_frames_per_s={world_rate:.1f} stamp_to_page_p50_ms={delays[0]} "
              f"stamp_to_page_p95_ms={delays[1]} view_frame_to_page_p50_ms={delays[2]} "
              f"view_frame_to_page_p95_ms={delays[3]}", flush=True)

        # 2. graspd's latency without and with crane-view (and a page) on its domain.
        for r in range(1, args.rounds + 1):
            without = detect_bench(args.bin, tmp, f"detect-without-{r}")
            view = View(args.bin, BENCH_DOMAIN, tmp, f"view-{r}")
            try:
                with_view = detect_bench(args.bin, tmp, f"detect-with-{r}")
                reply = page_delays(view.driver, "viewReplyDelay")
            finally:
                view.close()
            print(f"view-bench: round {r} without: e2e_p50_ms={without[0]} dds_overhead_p50_ms={without[1]} "
                  f"with: e2e_p50_ms={with_view[0]} dds_overhead_p50_ms={with_view[1]} "
                  f"view_reply_to_page_p50_ms={reply[0]} view_reply_to_page_p95_ms={reply[1]}", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
