"""The crane cell as separate hosts: network namespaces joined by a bridge (issue 19; docs/reliability.md).

    /usr/bin/python3 tests/system/multihost_test.py BIN_DIR [-k PATTERN]

Four namespaces, made and removed by this test: `lan` holds a bridge (the crane-LAN switch);
`world` (crane-sim world: the ceiling camera on DDS and the crane's PLC on Modbus/TCP), `graspd`
and `seq` (crane-sequencer, and graspctl as an operator) each hang on it by a veth pair, with
private addresses that Cell assigns and that exist only inside these namespaces. The PLC cable is a
veth pair of its own between `seq` and `world` (a /30 of its own), as a PLC sits on its own cable,
not on the LAN.
DDS runs the shipped crane-LAN profile (deploy/cyclonedds/crane-lan.xml: unicast discovery to the
listed peers, no multicast) with lan0 as the interface, under DDS Security with a site PKI made by
cranepick-pki; graspd and crane-sequencer refuse that profile without it.

Faults come from `ip link set down` (this kernel has no netem). Every child runs under a timeout
and is ended by its PID; every wait is bounded. Needs root (namespaces); skips, and says so,
without it.
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PKI = os.path.join(REPO, "deploy", "security", "cranepick-pki")
CONFIG = os.path.join(REPO, "deploy", "config")
BIN = None  # set by main
DOMAIN = 190           # inside the namespaces; 190-199 belong to these tests
PLC_PORT = 5020
HOSTS = ("world", "graspd", "seq")
SPEED = 10.0


def sh(*args, timeout=30):
    done = subprocess.run(list(args), capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise AssertionError(f"{' '.join(args)} failed ({done.returncode}): {done.stderr.strip()}")
    return done.stdout


class Cell:
    """The namespaces, links and addresses; `remove()` deletes every namespace (and so every veth)."""

    def __init__(self):
        tag = f"cpk{os.getpid() % 100000}"
        self.ns = {role: f"{tag}-{role}" for role in ("lan", *HOSTS)}
        self.lan = {}  # host -> its address on the bridge, given inside its namespace below
        self.plc = {}  # host -> its address on the PLC cable, likewise
        self.made = []
        try:
            for name in self.ns.values():
                sh("ip", "netns", "add", name)
                self.made.append(name)
                sh("ip", "-n", name, "link", "set", "lo", "up")
            lan = self.ns["lan"]
            sh("ip", "-n", lan, "link", "add", "br0", "type", "bridge")
            sh("ip", "-n", lan, "link", "set", "br0", "up")
            # Addresses exist only inside these namespaces: a /24 on the bridge, a /30 on the cable.
            for i, host in enumerate(HOSTS):
                ns = self.ns[host]
                sh("ip", "-n", ns, "link", "add", "lan0", "type", "veth", "peer", "name", f"p-{host}", "netns", lan)
                sh("ip", "-n", lan, "link", "set", f"p-{host}", "master", "br0", "up")
                self.lan[host] = f"10.79.0.{i + 1}"
                sh("ip", "-n", ns, "addr", "add", f"{self.lan[host]}/24", "dev", "lan0")
                sh("ip", "-n", ns, "link", "set", "lan0", "up")
            sh("ip", "-n", self.ns["world"], "link", "add", "plc0", "type", "veth", "peer", "name", "plc0",
               "netns", self.ns["seq"])
            for i, host in enumerate(("world", "seq")):
                self.plc[host] = f"10.79.1.{i + 1}"
                sh("ip", "-n", self.ns[host], "addr", "add", f"{self.plc[host]}/30", "dev", "plc0")
                sh("ip", "-n", self.ns[host], "link", "set", "plc0", "up")
        except Exception:
            self.remove()
            raise

    def link(self, host, device, up):
        sh("ip", "-n", self.ns[host], "link", "set", device, "up" if up else "down")

    def remove(self):
        for name in reversed(self.made):
            subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=30)
        self.made = []


def lan_profile(tmp, lan):
    """deploy/cyclonedds/crane-lan.xml as an integrator edits it for this cell: lan0, its peers."""
    with open(os.path.join(REPO, "deploy", "cyclonedds", "crane-lan.xml"), encoding="utf-8") as f:
        xml = f.read()
    xml = xml.replace('<NetworkInterface name="eth1" multicast="false"/>', '<NetworkInterface name="lan0" multicast="false"/>')
    peers = "\n".join(f'        <Peer address="{a}"/>' for a in lan.values())
    xml = re.sub(r"<Peers>.*?</Peers>", f"<Peers>\n{peers}\n      </Peers>", xml, flags=re.S)
    assert "lan0" in xml and lan["graspd"] in xml, "crane-lan.xml changed: update this test"
    path = os.path.join(tmp, "crane-lan.xml")
    with open(path, "w", encoding="utf-8") as f:
        f.write(xml)
    return "file://" + path


class Child:
    """A program in a namespace, its output in a file, ended by its PID."""

    def __init__(self, cell, host, name, args, tmp, uri):
        self.name = name
        self.log_path = os.path.join(tmp, f"{name}.log")
        self.log = open(self.log_path, "w", encoding="utf-8")
        self.proc = subprocess.Popen(["ip", "netns", "exec", cell.ns[host], *args], stdout=self.log,
                                     stderr=subprocess.STDOUT, env=dict(os.environ, CYCLONEDDS_URI=uri))

    def text(self):
        with open(self.log_path, encoding="utf-8", errors="replace") as f:
            return f.read()

    def wait_for(self, pattern, timeout):
        """The first match of `pattern` in the log; AssertionError after `timeout` or an exit."""
        end = time.time() + timeout
        while time.time() < end:
            m = re.search(pattern, self.text())
            if m:
                return m
            if self.proc.poll() is not None:
                raise AssertionError(f"{self.name} exited {self.proc.returncode} before '{pattern}':\n{self.text()[-3000:]}")
            time.sleep(0.05)
        raise AssertionError(f"{self.name}: no '{pattern}' within {timeout} s:\n{self.text()[-3000:]}")

    def wait(self, timeout):
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"{self.name} did not end within {timeout} s:\n{self.text()[-3000:]}")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self.log.close()


def world_events(text):
    return [dict(re.findall(r"(\w+)=(\"[^\"]*\"|\S+)", line)) for line in text.splitlines() if "world-event" in line]


def can_make_namespaces():
    """Whether `ip netns` works here: root alone is not enough in a chroot, where ip cannot
    make / a slave mount (the fresh-Debian check runs there)."""
    if os.geteuid() != 0 or not shutil.which("ip"):
        return False
    probe = f"cpk-probe-{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode == 0:
        # Entering one is what fails in a chroot (ip's "mount --make-rslave /"), not making it.
        made = subprocess.run(["ip", "-n", probe, "link", "set", "lo", "up"], capture_output=True,
                              text=True)
    subprocess.run(["ip", "netns", "delete", probe], capture_output=True, text=True)
    if made.returncode != 0:
        print(f"multihost: network namespaces unavailable here ({made.stderr.strip()}): skipped",
              file=sys.stderr)
    return made.returncode == 0


@unittest.skipUnless(can_make_namespaces(), "needs root, ip(8) and working network namespaces")
class MultiHost(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="cranepick-multihost-")
        cls.site = os.path.join(cls.tmp, "site")
        sh(PKI, "init", cls.site, "--site", "multihost test cell", timeout=60)
        for name, role in (("world", "world"), ("graspd", "graspd"), ("sequencer", "sequencer"), ("op", "operator")):
            sh(PKI, "enrol", cls.site, name, role, timeout=60)
        cls.cell = Cell()
        cls.uri = lan_profile(cls.tmp, cls.cell.lan)
        cls.plc_address = cls.cell.plc["world"]

    @classmethod
    def tearDownClass(cls):
        cls.cell.remove()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def identity(self, name):
        return ["--dds-security", os.path.join(self.site, "participants", name)]

    def start(self, host, name, args, tmp):
        child = Child(self.cell, host, name, args, tmp, self.uri)
        self.addCleanup(child.stop)
        return child

    def start_graspd(self, tmp):
        graspd = self.start("graspd", "graspd", [os.path.join(BIN, "graspd"), "--config", os.path.join(CONFIG, "graspd.yaml"),
                                                 "--source", "dds", "--domain", str(DOMAIN), *self.identity("graspd")], tmp)
        graspd.wait_for(r"ready:", 120)
        return graspd

    def start_world(self, tmp, seed, logs):
        world = self.start("world", "world", [os.path.join(BIN, "crane-sim"), "world", "--seed", str(seed), "--logs", str(logs),
                                              "--speed", str(SPEED), "--listen", self.plc_address, "--port", str(PLC_PORT),
                                              "--domain", str(DOMAIN), "--frame-rate", "2",
                                              "--config", os.path.join(CONFIG, "crane.yaml"),
                                              "--camera", os.path.join(CONFIG, "camera.yaml"),
                                              "--sequencer", os.path.join(CONFIG, "sequencer.yaml"),
                                              *self.identity("world")], tmp)
        world.wait_for(r"ready port=", 60)
        return world

    def start_sequencer(self, tmp, report):
        return self.start("seq", "sequencer", [os.path.join(BIN, "crane-sequencer"), "--config", os.path.join(CONFIG, "sequencer.yaml"),
                                               "--crane", os.path.join(CONFIG, "crane.yaml"), "--plc", f"{self.plc_address}:{PLC_PORT}",
                                               "--domain", str(DOMAIN), "--speed", str(SPEED), "--run-id", "multihost",
                                               "--report", report, *self.identity("sequencer")], tmp)

    def scratch(self):
        tmp = tempfile.mkdtemp(prefix="run-", dir=self.tmp)
        return tmp

    def test_closed_loop_across_hosts_picks_the_pile(self):
        """Item 2: camera/world, graspd and crane-sequencer on three hosts of the crane LAN, the PLC
        on its cable; the loop runs as it does on loopback."""
        tmp = self.scratch()
        graspd = self.start_graspd(tmp)
        world = self.start_world(tmp, seed=7, logs=3)
        time.sleep(3)  # the camera's first frames reach graspd over the bridge
        sequencer = self.start_sequencer(tmp, os.path.join(tmp, "report.json"))
        code = sequencer.wait(420)
        time.sleep(0.5)
        world.stop()
        events = world_events(world.text())
        delivered = [e for e in events if e.get("kind") == "release" and e.get("place") == "container"]
        print(f"multihost: closed loop: sequencer exit {code}; {len(delivered)} of 3 logs in the container; "
              f"{sequencer.text().strip().splitlines()[-1]}", file=sys.stderr)
        self.assertEqual(code, 0, sequencer.text()[-3000:])
        self.assertGreaterEqual(len(delivered), 1, world.text()[-3000:])
        for log, name in ((graspd, "graspd"), (sequencer, "sequencer"), (world, "world")):
            self.assertIn(f"DDS Security on: identity O=multihost test cell,CN={name}", log.text())
        self.assertIn(f"PLC {self.plc_address}:{PLC_PORT}", sequencer.text())

    def test_dds_link_to_graspd_cut_and_restored_discovery_recovers(self):
        """A long-lived client (graspctl watch, the sequencer's DetectClient) on `seq` while graspd's
        LAN link goes down: shorter than the participant lease (10 s), then longer. Replies stop,
        every request is answered or times out (none hangs), and replies come back; the time from
        link up to the first reply is the recovery figure."""
        tmp = self.scratch()
        graspd = self.start_graspd(tmp)
        world = self.start_world(tmp, seed=8, logs=2)
        watch = self.start("seq", "watch", [os.path.join(BIN, "graspctl"), "watch", "--count", "0", "--interval-ms", "250",
                                            "--timeout-ms", "1500", "--domain", str(DOMAIN), *self.identity("op")], tmp)
        watch.wait_for(r"seq=\d+ (OK|NO_GRASP)", 90)
        figures = {}
        for label, down_s in (("short", 4.0), ("long", 15.0)):
            start = time.monotonic()
            self.cell.link("graspd", "lan0", False)
            time.sleep(down_s)
            self.cell.link("graspd", "lan0", True)
            up = time.monotonic()
            # the first reply after the link came back
            seen = len(watch.text().splitlines())
            end = up + 90
            recovered = None
            while time.monotonic() < end and recovered is None:
                lines = watch.text().splitlines()[seen:]
                if any(re.search(r" (OK|NO_GRASP|ERROR) ", line) for line in lines):
                    recovered = time.monotonic() - up
                time.sleep(0.05)
            self.assertIsNotNone(recovered, f"{label} cut: no reply within 90 s of the link coming back:\n{watch.text()[-2000:]}")
            figures[label] = (down_s, recovered)
            del start
        timeouts = watch.text().count(" TIMEOUT ")
        print("multihost: dds link cut: " + ", ".join(f"{k} {d:.0f} s down -> first reply {r:.2f} s after link up"
                                                    for k, (d, r) in figures.items()) +
              f"; {timeouts} requests timed out meanwhile", file=sys.stderr)
        self.assertGreater(timeouts, 0, "the cut did not stop the replies")
        self.assertTrue(graspd.proc.poll() is None and world.proc.poll() is None)

    def test_graspd_killed_while_its_pipeline_runs_the_run_completes_without_a_double_pick(self):
        """graspd SIGKILLed while its worker thread is on a core (a request in the pipeline), then
        started again: the sequencer's request times out, is retried, the run goes on to its end,
        and no attempt is picked twice."""
        tmp = self.scratch()
        graspd = self.start_graspd(tmp)
        world = self.start_world(tmp, seed=10, logs=3)
        time.sleep(3)
        sequencer = self.start_sequencer(tmp, os.path.join(tmp, "report.json"))
        world.wait_for(r"world-event kind=release", 300)  # one pick done: kill during a later detection
        worker = None
        for tid in os.listdir(f"/proc/{graspd.proc.pid}/task"):
            with open(f"/proc/{graspd.proc.pid}/task/{tid}/comm", encoding="utf-8") as f:
                if f.read().strip() == "graspd-worker":
                    worker = tid
        self.assertIsNotNone(worker, "graspd has no thread named graspd-worker")

        def cpu_ticks():
            with open(f"/proc/{graspd.proc.pid}/task/{worker}/stat", encoding="utf-8") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            return int(fields[11]) + int(fields[12])  # utime + stime

        before = cpu_ticks()
        end = time.monotonic() + 120
        while time.monotonic() < end and cpu_ticks() == before:
            time.sleep(0.005)
        self.assertNotEqual(cpu_ticks(), before, "graspd's worker never ran")
        graspd.proc.kill()
        graspd.proc.wait(timeout=10)
        replies_before = len(re.findall(r"seq=\d+: (OK|NO_GRASP|ERROR)", graspd.text()))
        killed = time.monotonic()
        graspd = self.start_graspd(tmp)
        restarted = time.monotonic() - killed
        code = sequencer.wait(420)
        time.sleep(0.5)
        world.stop()
        events = world_events(world.text())
        grasps = [e["attempt"] for e in events if e.get("kind") == "grasp"]
        delivered = [e for e in events if e.get("kind") == "release" and e.get("place") == "container"]
        text = sequencer.text()
        print(f"multihost: graspd killed in its pipeline after {replies_before} replies, ready again after "
              f"{restarted:.1f} s; sequencer exit {code}; {len(delivered)} of 3 logs in the container; "
              f"{text.strip().splitlines()[-1]}", file=sys.stderr)
        self.assertEqual(code, 0, text[-3000:])
        self.assertEqual(len(grasps), len(set(grasps)), f"an attempt grasped twice: {grasps}")
        self.assertRegex(text, r"detect: request 1 failed: .*; retrying", "the killed graspd's request was not retried")
        with open(os.path.join(tmp, "report.json"), encoding="utf-8") as f:
            report = json.load(f)
        self.assertTrue(any(d["requests"] > 1 for d in report["detections"]), report["detections"])
        self.assertGreaterEqual(len(delivered), 2, world.text()[-3000:])

    def fault_mid_motion(self, seed, label, begin, finish):
        """Runs a pile until the crane carries a log, calls `begin(world)`, and `finish(world)` a
        second later; returns (sequencer text, exit code, seconds until the sequencer said so,
        releases outside the container after the fault)."""
        tmp = self.scratch()
        self.start_graspd(tmp)
        world = self.start_world(tmp, seed=seed, logs=3)
        time.sleep(3)
        sequencer = self.start_sequencer(tmp, os.path.join(tmp, "report.json"))
        world.wait_for(r"world-event kind=grasp .*outcome=held", 240)
        time.sleep(0.5)  # lifting and swinging towards the container
        held_events = len(world_events(world.text()))
        lines_before = len(sequencer.text().splitlines())
        cut = time.monotonic()
        begin(world)
        noticed = None
        while time.monotonic() - cut < 10 and noticed is None:
            if "PLC link lost" in "\n".join(sequencer.text().splitlines()[lines_before:]):
                noticed = time.monotonic() - cut
            time.sleep(0.01)
        time.sleep(max(0.0, 1.0 - (time.monotonic() - cut)))
        finish(world)
        code = sequencer.wait(120)
        time.sleep(0.5)
        world.stop()
        after = world_events(world.text())[held_events:]
        dropped = [e for e in after if e.get("kind") == "release" and e.get("place") != "container"]
        text = sequencer.text()
        print(f"multihost: {label}: sequencer said 'PLC link lost' after "
              f"{noticed if noticed is None else round(noticed, 3)} s (its log, polled every 10 ms); exit {code}; "
              f"{text.strip().splitlines()[-1]}; " +
              "; ".join(line for line in text.splitlines() if "safe stop" in line), file=sys.stderr)
        self.assertIsNotNone(noticed, text[-3000:])
        self.assertIn("safe stop", text)
        self.assertEqual(dropped, [], world.text()[-3000:])
        self.assertRegex(text, r"end=(plc_unavailable|motion_failed)")
        return text

    def test_plc_cable_pulled_mid_motion_holds_the_crane_and_loses_no_log(self):
        """The PLC cable pulled while the crane carries a log (the peer silent, no FIN: a half-open
        connection from the client's side), put back a second later: the PLC's watchdog holds the
        crane, the sequencer notices and stops safely, and the log is not dropped."""
        self.fault_mid_motion(9, "plc cable pulled 1.0 s mid-motion",
                              lambda world: self.cell.link("world", "plc0", False),
                              lambda world: self.cell.link("world", "plc0", True))

    def test_plc_stalled_mid_motion_holds_the_crane_and_loses_no_log(self):
        """The PLC stalls (SIGSTOP of the process that is the PLC: its scan and its Modbus server),
        and runs again a second later: the sequencer notices and stops safely; the PLC, running
        again without fresh writes, trips its watchdog and holds; the log is not dropped."""
        self.fault_mid_motion(11, "plc stalled (SIGSTOP) 1.0 s mid-motion",
                              lambda world: world.proc.send_signal(signal.SIGSTOP),
                              lambda world: world.proc.send_signal(signal.SIGCONT))


def main():
    global BIN
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    BIN = os.path.abspath(sys.argv.pop(1))
    unittest.main(verbosity=2)


if __name__ == "__main__":
    sys.exit(main())
