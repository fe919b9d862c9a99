"""DDS Security between real processes on loopback (issue 18; docs/security.md).

    /usr/bin/python3 tests/security/dds_security_test.py BIN_DIR [-k PATTERN]

A site PKI made by deploy/security/cranepick-pki; graspd secured with its own identity; graspctl
(the same DetectClient as crane-sequencer) as the operator; dds-inject (tests/security/) as a
rogue detection server. Every child runs under a timeout; every wait is bounded.

The wire test (encryption) needs root for a network namespace of its own and a packet socket
on its loopback interface; without root it is skipped, and says so.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PKI = os.path.join(REPO, "deploy", "security", "cranepick-pki")
LOOPBACK = "file://" + os.path.join(REPO, "deploy", "cyclonedds", "loopback.xml")
BIN = None  # set by main

# DDS domains of these tests, 180-189 (tests/messaging/messaging_test_support.h lists the others).
DOMAIN_SERVED = 180     # the secured graspd
DOMAIN_ROGUE = 181      # dds-inject alone, secured clients
DOMAIN_OPEN_ROGUE = 182  # dds-inject alone, open (the attack without security)
DOMAIN_WIRE = 183       # the wire test, inside its own network namespace
TIMEOUT_S = 60


def env():
    return dict(os.environ, CYCLONEDDS_URI=LOOPBACK)


def run(args, timeout=TIMEOUT_S, **kw):
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env(), **kw)


def pki(*args):
    done = subprocess.run([PKI, *args], capture_output=True, text=True, timeout=TIMEOUT_S)
    if done.returncode != 0:
        raise AssertionError(f"cranepick-pki {' '.join(args)} failed: {done.stderr}")
    return done.stdout


def sign(site, xml, p7s):
    subprocess.run(["openssl", "smime", "-sign", "-text", "-in", xml, "-out", p7s,
                    "-signer", os.path.join(site, "ca", "permissions", "ca.pem"),
                    "-inkey", os.path.join(site, "ca", "permissions", "ca.key")],
                   check=True, capture_output=True, timeout=TIMEOUT_S)


class Graspd:
    """graspd on the inline source, secured with `folder` (or open), its stderr in a file."""

    def __init__(self, tmp, domain, folder=None, name="graspd"):
        self.log_path = os.path.join(tmp, f"{name}-{domain}.log")
        args = [os.path.join(BIN, "graspd"), "--config", os.path.join(REPO, "deploy", "config", "graspd.yaml"),
                "--source", "inline", "--domain", str(domain)]
        if folder:
            args += ["--dds-security", folder]
        self.log = open(self.log_path, "w", encoding="utf-8")
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT, env=env())

    def text(self):
        with open(self.log_path, encoding="utf-8", errors="replace") as f:
            return f.read()

    def wait_ready(self, timeout=120):
        end = time.time() + timeout
        while time.time() < end:
            if "ready:" in self.text():
                return
            if self.proc.poll() is not None:
                raise AssertionError(f"graspd exited {self.proc.returncode}: {self.text()}")
            time.sleep(0.2)
        raise AssertionError(f"graspd not ready within {timeout} s: {self.text()}")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self.log.close()


def graspctl(*args, folder=None, timeout_ms=8000):
    cmd = [os.path.join(BIN, "graspctl"), *args, "--timeout-ms", str(timeout_ms)]
    if folder:
        cmd += ["--dds-security", folder]
    return run(cmd, timeout=timeout_ms / 1000 + 30)


class Site:
    """A site PKI and every identity the tests use."""

    def __init__(self, tmp):
        self.dir = os.path.join(tmp, "site")
        pki("init", self.dir, "--site", "test crane site")
        for name, role in (("graspd", "graspd"), ("op", "operator"), ("cam", "camera"), ("rev", "operator")):
            pki("enrol", self.dir, name, role)
        pki("enrol", self.dir, "old", "operator", "--not-before", "20250101000000Z", "--not-after", "20250201000000Z")
        # the revoked operator keeps its folder as it was before the revocation (its own CRL does
        # not list it): what a stolen laptop holds
        self.revoked = os.path.join(tmp, "rev-as-stolen")
        shutil.copytree(self.folder("rev"), self.revoked)
        pki("revoke", self.dir, "rev")
        # another site's PKI: its operator authenticates against its own CA only
        self.other = os.path.join(tmp, "other-site")
        pki("init", self.other, "--site", "someone else")
        pki("enrol", self.other, "op", "operator")
        # forged permissions: our camera's genuine identity, with permissions to answer detection
        # signed by a permissions CA of the attacker's own (which its own folder trusts)
        self.forged = os.path.join(tmp, "forged")
        shutil.copytree(self.folder("cam"), self.forged)
        rogue_ca = os.path.join(tmp, "rogue-ca")
        pki("init", rogue_ca, "--site", "test crane site")
        with open(os.path.join(self.folder("cam"), "permissions.xml"), encoding="utf-8") as f:
            xml = f.read().replace("<topic>camera/rgbd</topic>",
                                   "<topic>camera/rgbd</topic>\n            <topic>rr/detect_graspsReply</topic>")
        xml = xml.replace("</publish>", "</publish>\n        <subscribe>\n          <topics>\n"
                                        "            <topic>rq/detect_graspsRequest</topic>\n"
                                        "          </topics>\n        </subscribe>")
        with open(os.path.join(self.forged, "permissions.xml"), "w", encoding="utf-8") as f:
            f.write(xml)
        sign(rogue_ca, os.path.join(self.forged, "permissions.xml"), os.path.join(self.forged, "permissions.p7s"))
        sign(rogue_ca, os.path.join(self.dir, "governance.xml"), os.path.join(self.forged, "governance.p7s"))
        shutil.copy(os.path.join(rogue_ca, "permissions_ca.pem"), os.path.join(self.forged, "permissions_ca.pem"))

    def folder(self, name):
        return os.path.join(self.dir, "participants", name)


def stop_injector(inject):
    """Stops a dds-inject started with --seconds 25 once the client has its answer (SIGTERM ends
    its loop; it still prints its count) and returns its (stdout, stderr)."""
    if inject.poll() is None:
        inject.send_signal(signal.SIGTERM)
    return inject.communicate(timeout=60)


def frame_files(tmp):
    """One crane-sim scene: (rgb, depth) PNGs."""
    out = os.path.join(tmp, "frame")
    done = run([os.path.join(BIN, "crane-sim"), "dataset", "--out", out, "--scenes", "1", "--seed", "18",
                "--camera", os.path.join(REPO, "deploy", "config", "camera.yaml"),
                "--sequencer", os.path.join(REPO, "deploy", "config", "sequencer.yaml")], timeout=300)
    if done.returncode != 0:
        raise AssertionError(f"crane-sim dataset failed: {done.stderr}")
    for root, _, files in os.walk(out):
        for f in files:
            if f.endswith(".png") and os.path.basename(root) == "rgb":
                rgb = os.path.join(root, f)
                depth = os.path.join(os.path.dirname(root), "depth", f)
                return rgb, depth
    raise AssertionError(f"no rgb/*.png under {out}")


class SecuredDomain(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="cranepick-dds-security-")
        cls.site = Site(cls.tmp)
        cls.rgb, cls.depth = frame_files(cls.tmp)
        cls.graspd = Graspd(cls.tmp, DOMAIN_SERVED, cls.site.folder("graspd"))
        cls.graspd.wait_ready()

    @classmethod
    def tearDownClass(cls):
        cls.graspd.stop()
        if os.environ.get("KEEP_TMP") is None:
            shutil.rmtree(cls.tmp, ignore_errors=True)

    def detect(self, domain, folder, timeout_ms=20000):
        return graspctl("detect", "--json", "--domain", str(domain), "--rgb", self.rgb, "--depth", self.depth,
                        "--camera", os.path.join(REPO, "deploy", "config", "camera.yaml"),
                        folder=folder, timeout_ms=timeout_ms)

    def graspd_log_grows_with(self, text, timeout=20):
        end = time.time() + timeout
        while time.time() < end:
            if text in self.graspd.text():
                return True
            time.sleep(0.2)
        return False

    def test_secured_operator_gets_grasps_from_secured_graspd(self):
        self.assertIn("DDS Security on: identity O=test crane site,CN=graspd", self.graspd.text())
        done = self.detect(DOMAIN_SERVED, self.site.folder("op"), timeout_ms=120000)
        self.assertEqual(done.returncode, 0, done.stderr)
        reply = json.loads(done.stdout)
        self.assertEqual(reply["status"], "OK")
        self.assertEqual(reply["model_id"], "default")
        self.assertGreater(len(reply["candidates"]), 0)

    def test_without_identity_nothing_is_discovered_nor_answered(self):
        ping = graspctl("ping", "--domain", str(DOMAIN_SERVED), timeout_ms=5000)
        self.assertEqual(ping.returncode, 4, ping.stdout + ping.stderr)
        self.assertIn("no graspd in DDS domain", ping.stderr)
        done = self.detect(DOMAIN_SERVED, None, timeout_ms=5000)
        self.assertNotEqual(done.returncode, 0)
        self.assertNotIn('"candidates"', done.stdout)

    def test_identity_of_another_site_is_refused(self):
        ping = graspctl("ping", "--domain", str(DOMAIN_SERVED),
                        folder=os.path.join(self.site.other, "participants", "op"), timeout_ms=5000)
        self.assertEqual(ping.returncode, 4, ping.stdout + ping.stderr)

    def test_camera_may_not_answer_detection(self):
        inject = run([os.path.join(BIN, "dds-inject"), "--domain", str(DOMAIN_ROGUE), "--seconds", "1",
                      "--dds-security", self.site.folder("cam")])
        self.assertEqual(inject.returncode, 3, inject.stderr)  # refused the request topic already
        self.assertIn("Not Allowed By Security", inject.stderr)

    def test_forged_permissions_inject_no_reply(self):
        """The attacker holds a genuine camera identity and permissions to answer detection signed
        by its own permissions CA: its own side lets it write, ours never matches it."""
        inject = subprocess.Popen([os.path.join(BIN, "dds-inject"), "--domain", str(DOMAIN_ROGUE), "--seconds", "25",
                                   "--dds-security", self.site.forged],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
        try:
            done = self.detect(DOMAIN_ROGUE, self.site.folder("op"), timeout_ms=8000)
        finally:
            out, err = stop_injector(inject)
        self.assertIn("answering detection requests", err)  # its own side let it write
        self.assertNotIn("INJECTED", done.stdout + done.stderr)
        self.assertNotEqual(done.returncode, 0)
        self.assertIn("0 forged replies written", err)

    def test_control_without_security_the_forged_reply_is_taken(self):
        """The same attack on an open domain succeeds: what the tests above would see if security
        were off (and how each of them can fail)."""
        inject = subprocess.Popen([os.path.join(BIN, "dds-inject"), "--domain", str(DOMAIN_OPEN_ROGUE),
                                   "--seconds", "25"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
        try:
            done = self.detect(DOMAIN_OPEN_ROGUE, None, timeout_ms=15000)
        finally:
            out, err = stop_injector(inject)
        self.assertRegex(err, r"[1-9][0-9]* forged replies written")
        self.assertEqual(done.returncode, 0, done.stderr)
        self.assertEqual(json.loads(done.stdout)["message"], "INJECTED BY dds-inject")

    def test_expired_identity_is_refused_by_name(self):
        ping = graspctl("ping", "--domain", str(DOMAIN_SERVED), folder=self.site.folder("old"), timeout_ms=3000)
        self.assertEqual(ping.returncode, 2)
        self.assertRegex(ping.stderr, r"identity certificate .*old/identity\.pem \(O=test crane site,CN=old, "
                                      r"serial [0-9A-F]+\) expired on 2025-02-01 00:00:00 UTC")

    def test_revoked_identity_is_refused_with_a_log_line(self):
        ping = graspctl("ping", "--domain", str(DOMAIN_SERVED), folder=self.site.revoked, timeout_ms=5000)
        self.assertEqual(ping.returncode, 4, ping.stdout + ping.stderr)
        self.assertTrue(self.graspd_log_grows_with("certificate revoked; subject: /CN=rev/O=test crane site"),
                        self.graspd.text()[-2000:])
        # with the site's current CRL the revoked folder is refused at once, by name
        stolen = os.path.join(self.tmp, "rev-with-new-crl")
        shutil.copytree(self.site.revoked, stolen)
        shutil.copy(os.path.join(self.site.dir, "crl.pem"), os.path.join(stolen, "crl.pem"))
        ping = graspctl("ping", "--domain", str(DOMAIN_SERVED), folder=stolen, timeout_ms=3000)
        self.assertEqual(ping.returncode, 2)
        self.assertRegex(ping.stderr, r"\(O=test crane site,CN=rev, serial [0-9A-F]+\) is revoked by .*crl\.pem")


class SecuredClosedLoop(unittest.TestCase):
    def test_secured_world_graspd_and_sequencer_pick_a_pile(self):
        """crane-sim run with every participant under DDS Security: the world's frames reach
        graspd, the sequencer's requests get replies, and logs are picked."""
        tmp = tempfile.mkdtemp(prefix="cranepick-dds-loop-")
        try:
            site = os.path.join(tmp, "site")
            pki("init", site)
            for name in ("graspd", "sequencer", "world"):
                pki("enrol", site, name, name)
            out = os.path.join(tmp, "report")
            done = run([os.path.join(BIN, "crane-sim"), "run", "--runs", "1", "--max-logs", "2", "--min-logs", "2",
                        "--dds-security-site", site, "--out", out, "--domain", "185"], timeout=600,
                       cwd=REPO)  # crane-sim's default configs are the source tree's, by relative path
            self.assertEqual(done.returncode, 0, done.stdout[-3000:] + done.stderr[-3000:])
            # at least one pick made: frames reached graspd, the sequencer's request got a reply, the
            # crane moved and the world saw the pick (how many logs are left is the detector's
            # business, issue 15, not security's)
            self.assertRegex(done.stdout, r"crane-sim: runs=1 attempts=[1-9]\d* ")
            for log, name in (("graspd.log", "graspd"), ("run-1/sequencer.log", "sequencer"),
                              ("run-1/world.log", "world")):
                with open(os.path.join(out, log), encoding="utf-8") as f:
                    self.assertIn(f"DDS Security on: identity O=cranepick site,CN={name}", f.read())
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


class PkiTool(unittest.TestCase):
    def test_renew_issues_a_new_identity_and_revokes_the_old(self):
        tmp = tempfile.mkdtemp(prefix="cranepick-pki-")
        try:
            site = os.path.join(tmp, "site")
            pki("init", site, "--site", "renewals")
            pki("enrol", site, "op", "operator")
            old = os.path.join(tmp, "op-before")
            shutil.copytree(os.path.join(site, "participants", "op"), old)
            pki("renew", site, "op", "--days", "30")
            new = os.path.join(site, "participants", "op")
            serial = lambda folder: subprocess.run(["openssl", "x509", "-in", os.path.join(folder, "identity.pem"),
                                                    "-noout", "-serial"], capture_output=True, text=True,
                                                   check=True).stdout.strip()
            self.assertNotEqual(serial(old), serial(new))
            with open(os.path.join(new, "role"), encoding="utf-8") as f:
                self.assertEqual(f.read().strip(), "operator")
            crl = subprocess.run(["openssl", "crl", "-in", os.path.join(new, "crl.pem"), "-noout", "-text"],
                                 capture_output=True, text=True, check=True).stdout
            self.assertIn("Serial Number: " + serial(old).split("=")[1], crl)
            # the old folder with the site's new CRL: refused by name; the new one is valid
            shutil.copy(os.path.join(new, "crl.pem"), os.path.join(old, "crl.pem"))
            ping = graspctl("ping", "--domain", "186", folder=old, timeout_ms=1000)
            self.assertEqual(ping.returncode, 2)
            self.assertIn("is revoked by", ping.stderr)
            listing = pki("list", site)
            self.assertRegex(listing, r"op +operator .* valid")
            bad = subprocess.run([PKI, "enrol", site, "op", "operator"], capture_output=True, text=True, timeout=60)
            self.assertEqual(bad.returncode, 2)
            self.assertIn("'op' exists", bad.stderr)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


class DaemonRefusesOpenLan(unittest.TestCase):
    def test_graspd_refuses_the_crane_lan_profile_without_security(self):
        # refused before any participant exists: nothing is sent on the crane-LAN profile here
        lan = "file://" + os.path.join(REPO, "deploy", "cyclonedds", "crane-lan.xml")
        done = subprocess.run([os.path.join(BIN, "graspd"), "--config", os.path.join(REPO, "deploy", "config", "graspd.yaml"),
                               "--source", "inline", "--domain", "184"], capture_output=True, text=True,
                              timeout=TIMEOUT_S, env=dict(os.environ, CYCLONEDDS_URI=lan))
        self.assertEqual(done.returncode, 2, done.stdout + done.stderr)
        self.assertIn("graspd refuses to run without DDS Security on the DDS profile", done.stdout + done.stderr)

    def test_sequencer_refuses_the_crane_lan_profile_without_security(self):
        lan = "file://" + os.path.join(REPO, "deploy", "cyclonedds", "crane-lan.xml")
        done = subprocess.run([os.path.join(BIN, "crane-sequencer"),
                               "--config", os.path.join(REPO, "deploy", "config", "sequencer.yaml"),
                               "--crane", os.path.join(REPO, "deploy", "config", "crane.yaml"), "--domain", "184"],
                              capture_output=True, text=True, timeout=TIMEOUT_S, env=dict(os.environ, CYCLONEDDS_URI=lan))
        self.assertEqual(done.returncode, 2, done.stdout + done.stderr)
        self.assertIn("crane-sequencer refuses to run without DDS Security on the DDS profile",
                      done.stdout + done.stderr)


# --- the wire --------------------------------------------------------------------------------

ETH_P_ALL = 0x0003


class Sniffer(threading.Thread):
    """Every frame on interface `lo` of this network namespace, until stop()."""

    def __init__(self):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 64 << 20)  # lose no frame
        self.sock.bind(("lo", 0))
        self.sock.settimeout(0.2)
        self.frames = []
        self.running = True

    def run(self):
        while self.running:
            try:
                self.frames.append(self.sock.recv(65536))
            except socket.timeout:
                continue

    def stop(self):
        self.running = False
        self.join(timeout=5)
        self.sock.close()
        return b"".join(self.frames)


def image_windows(rgb_png, count=400, size=24):
    """`count` distinct byte windows of the frame's BGR pixels as they travel in a request."""
    import cv2
    import numpy as np

    bgr = cv2.imread(rgb_png, cv2.IMREAD_COLOR)
    raw = np.ascontiguousarray(bgr).tobytes()
    rng = np.random.default_rng(7)
    windows = set()
    while len(windows) < count:
        start = int(rng.integers(0, len(raw) - size))
        w = raw[start:start + size]
        if len(set(w)) > 8:  # skip flat patches that could occur anywhere
            windows.add(w)
    return windows


def wire_child():
    """Runs inside `unshare --net`: captures an open and a secured detection on this namespace's lo
    and prints the counts as JSON."""
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True, timeout=10)
    tmp = tempfile.mkdtemp(prefix="cranepick-dds-wire-")
    try:
        site = Site(tmp)
        rgb, depth = frame_files(tmp)
        windows = image_windows(rgb)
        result = {}
        for mode, folder_graspd, folder_op in (("open", None, None),
                                               ("secured", site.folder("graspd"), site.folder("op"))):
            graspd = Graspd(tmp, DOMAIN_WIRE, folder_graspd, name=mode)
            try:
                graspd.wait_ready()
                sniffer = Sniffer()
                sniffer.start()
                done = graspctl("detect", "--json", "--domain", str(DOMAIN_WIRE), "--rgb", rgb, "--depth", depth,
                                "--camera", os.path.join(REPO, "deploy", "config", "camera.yaml"),
                                folder=folder_op, timeout_ms=120000)
                captured = sniffer.stop()
            finally:
                graspd.stop()
            result[mode] = {"rc": done.returncode, "bytes": len(captured),
                            "image_windows_seen": sum(1 for w in windows if w in captured),
                            "topic_name_seen": b"detect_graspsRequest" in captured,
                            "candidates": len(json.loads(done.stdout)["candidates"]) if done.returncode == 0 else None}
        print(json.dumps(result))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class Wire(unittest.TestCase):
    def test_secured_traffic_carries_no_plaintext_of_the_frame(self):
        if os.geteuid() != 0 or shutil.which("unshare") is None:
            self.skipTest("needs root and unshare for a network namespace of its own")
        done = subprocess.run(["unshare", "--net", sys.executable, os.path.abspath(__file__), BIN, "--wire-child"],
                              capture_output=True, text=True, timeout=600, env=env())
        if done.returncode != 0 and "unshare failed" in done.stderr:
            self.skipTest(f"no network namespace here: {done.stderr.strip()}")
        self.assertEqual(done.returncode, 0, done.stderr[-3000:])
        result = json.loads(done.stdout.strip().splitlines()[-1])
        print(f"wire: {result}", file=sys.stderr)
        for mode in ("open", "secured"):
            self.assertEqual(result[mode]["rc"], 0, result)
            self.assertGreater(result[mode]["candidates"], 0, result)
            self.assertGreater(result[mode]["bytes"], 921600, result)  # at least the frame went by
        # the control: the open capture shows the frame and the topic in plaintext
        self.assertGreater(result["open"]["image_windows_seen"], 300, result)
        self.assertTrue(result["open"]["topic_name_seen"], result)
        self.assertEqual(result["secured"]["image_windows_seen"], 0, result)
        # topic names do travel in the clear when secured: in the permissions document that the
        # authentication handshake carries (signed, not encrypted, as the standard has it)


def main():
    global BIN
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    BIN = os.path.abspath(sys.argv[1])
    if "--wire-child" in sys.argv[2:]:
        wire_child()
        return 0
    program = unittest.main(argv=[sys.argv[0], "-v", *sys.argv[2:]], exit=False)
    return 0 if program.result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
