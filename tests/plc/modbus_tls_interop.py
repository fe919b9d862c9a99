"""Modbus/TCP Security interop: Debian's pymodbus (an independent implementation, Python's ssl
module over OpenSSL) against cranepick's plc-emulator serving TLS only.

    /usr/bin/python3 tests/plc/modbus_tls_interop.py BIN_DIR

The emulator's certificates come from deploy/security/cranepick-pki. pymodbus 3.0's
ModbusTlsClient defaults to its own "TLS framer", which drops the MBAP header; the Modbus/TCP
Security specification keeps the Modbus/TCP ADU (MBAP + PDU) inside TLS, so the client is given
pymodbus's socket (MBAP) framer. Every wait is bounded.
"""

import os
import ssl
import struct
import subprocess
import sys
import tempfile
import time
import unittest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PKI = os.path.join(REPO, "deploy", "security", "cranepick-pki")
BIN = None


def pki(*args):
    subprocess.run([PKI, *args], check=True, capture_output=True, timeout=60)


def context(folder):
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    ctx.load_verify_locations(os.path.join(folder, "ca.pem"))
    ctx.load_cert_chain(os.path.join(folder, "cert.pem"), os.path.join(folder, "key.pem"))
    ctx.check_hostname = False  # the PLC's certificate names its IP (SAN), checked below by hand
    return ctx


class PymodbusTls(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="cranepick-mbtls-")
        site = os.path.join(cls.tmp.name, "site")
        pki("init", site, "--site", "interop")
        pki("tls", site, "plc", "server", "--ip", "127.0.0.1")
        pki("tls", site, "pymodbus", "client")
        other = os.path.join(cls.tmp.name, "other")
        pki("init", other, "--site", "stranger")
        pki("tls", other, "pymodbus", "client")
        cls.ours = os.path.join(site, "tls", "pymodbus")
        cls.stranger = os.path.join(other, "tls", "pymodbus")
        cls.log = open(os.path.join(cls.tmp.name, "emulator.log"), "w+", encoding="utf-8")
        cls.emulator = subprocess.Popen(
            [os.path.join(BIN, "plc-emulator"), "--config", os.path.join(REPO, "deploy", "config", "crane.yaml"),
             "--port", "0", "--tls", os.path.join(site, "tls", "plc")],
            stdout=cls.log, stderr=subprocess.STDOUT)
        cls.port = None
        end = time.time() + 30
        while time.time() < end and cls.port is None:
            cls.log.seek(0)
            for line in cls.log.read().splitlines():
                if "listening on 127.0.0.1:" in line:
                    cls.port = int(line.split("127.0.0.1:")[1].split()[0])
            time.sleep(0.1)
        if cls.port is None:
            cls.emulator.kill()
            raise AssertionError("plc-emulator did not start")

    @classmethod
    def tearDownClass(cls):
        cls.emulator.terminate()
        try:
            cls.emulator.wait(timeout=10)
        except subprocess.TimeoutExpired:
            cls.emulator.kill()
        cls.log.close()
        cls.tmp.cleanup()

    def client(self, folder):
        from pymodbus.client import ModbusTlsClient
        from pymodbus.framer.socket_framer import ModbusSocketFramer

        class BlockingReads(ModbusTlsClient):
            """pymodbus 3.0.0's synchronous recv() select()s on the raw socket before every read:
            bytes that OpenSSL has already decrypted (the rest of a record, or none at all after
            a TLS 1.3 session ticket) are never seen, and the read fails. Only that is replaced:
            blocking reads of exactly what the framer asks for, within the client's timeout."""

            def recv(self, size):
                if not self.socket:
                    return b""
                self.socket.settimeout(self.params.timeout)
                if size is None:
                    return self.socket.recv(4096)
                data = b""
                while len(data) < size:
                    chunk = self.socket.recv(size - len(data))
                    if not chunk:
                        break
                    data += chunk
                return data

        return BlockingReads("127.0.0.1", port=self.port, sslctx=context(folder), framer=ModbusSocketFramer,
                             timeout=5, retries=0)

    def emulator_log(self):
        self.log.seek(0)
        return self.log.read()

    def test_pymodbus_reads_the_feedback_over_tls(self):
        client = self.client(self.ours)
        self.assertTrue(client.connect(), self.emulator_log())
        try:
            first = client.read_input_registers(0, 56, slave=1)
            self.assertFalse(first.isError(), first)
            time.sleep(0.2)
            mirror = client.read_holding_registers(100, 56, slave=1)
            self.assertFalse(mirror.isError(), mirror)
            scans = [(r.registers[1] << 16) | r.registers[2] for r in (first, mirror)]
            self.assertGreater(scans[1], scans[0])  # the PLC scans on: live data, not a stub
            peer = client.socket.getpeercert()
            self.assertIn(("IP Address", "127.0.0.1"), peer.get("subjectAltName", ()))
            self.assertEqual(client.socket.version() in ("TLSv1.2", "TLSv1.3"), True)
        finally:
            client.close()
        self.assertIn("TLS client CN=pymodbus,O=interop", self.emulator_log())

    def refusals(self):
        return self.emulator_log().count("refused a TLS client")

    def test_a_strangers_certificate_reads_nothing(self):
        before = self.refusals()
        client = self.client(self.stranger)
        self.assertFalse(answered(client), "a stranger read the PLC over TLS")
        end = time.time() + 10
        while time.time() < end and self.refusals() == before:
            time.sleep(0.1)
        self.assertGreater(self.refusals(), before, self.emulator_log())

    def test_plaintext_modbus_gets_no_answer_on_the_tls_port(self):
        from pymodbus.client import ModbusTcpClient

        before = self.refusals()
        client = ModbusTcpClient("127.0.0.1", port=self.port, timeout=3, retries=0)
        self.assertFalse(answered(client), "the TLS port answered plaintext Modbus")
        end = time.time() + 10
        while time.time() < end and self.refusals() == before:
            time.sleep(0.1)
        self.assertIn("wrong version number", self.emulator_log())


def answered(client):
    """Whether `client` got registers back from the PLC: False when it could not connect, when
    the connection was closed under it (pymodbus raises), or when the answer was an error."""
    from pymodbus.exceptions import ModbusException

    try:
        if not client.connect():
            return False
        return not client.read_input_registers(0, 56, slave=1).isError()
    except (ModbusException, OSError):
        return False
    finally:
        client.close()

def main():
    global BIN
    BIN = os.path.abspath(sys.argv[1])
    try:
        import pymodbus  # noqa: F401
    except ImportError:
        print("modbus_tls_interop: python3-pymodbus is not installed (scripts/bootstrap installs it)",
              file=sys.stderr)
        return 1
    program = unittest.main(argv=[sys.argv[0], "-v", *sys.argv[2:]], exit=False)
    return 0 if program.result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
