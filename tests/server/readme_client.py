#!/usr/bin/env python3
"""A robot client written from proto/README.md alone: plain Python (socket, struct, hmac,
hashlib), no protobuf library; the few messages are encoded and decoded by hand from the
protobuf wire format. Starts the real `morphd serve` binary on 127.0.0.1 with free ports,
opens a session, gets actions, checks a forged datagram is dropped and counted, reloads with
SIGHUP and shuts the server down with SIGTERM.

usage: readme_client.py path/to/morphd [layout]      (exit 0 = pass)
layout: the observation layout the server was built with (proto/README.md), 2 (the default)
or 3; it decides the history step's length and where the joint positions sit in it.
"""
import hashlib
import hmac
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request

# --- protobuf wire format, by hand ------------------------------------------------------------

def varint(n):
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)

def key(field, wire_type):
    return varint(field << 3 | wire_type)

def f_varint(field, n):
    return key(field, 0) + varint(n)

def f_bytes(field, b):
    return key(field, 2) + varint(len(b)) + b

def f_double(field, x):
    return key(field, 1) + struct.pack("<d", x)

def f_packed_floats(field, xs):
    return f_bytes(field, struct.pack("<%df" % len(xs), *xs))

def read_varint(b, i):
    n = shift = 0
    while True:
        c = b[i]
        i += 1
        n |= (c & 0x7F) << shift
        shift += 7
        if not c & 0x80:
            return n, i

def decode(b):
    """field number -> list of raw values (int for varint/fixed, bytes for length-delimited)."""
    out, i = {}, 0
    while i < len(b):
        k, i = read_varint(b, i)
        field, wt = k >> 3, k & 7
        if wt == 0:
            v, i = read_varint(b, i)
        elif wt == 1:
            v = struct.unpack_from("<Q", b, i)[0]
            i += 8
        elif wt == 2:
            n, i = read_varint(b, i)
            v = bytes(b[i:i + n])
            i += n
        elif wt == 5:
            v = struct.unpack_from("<I", b, i)[0]
            i += 4
        else:
            raise ValueError("unknown wire type %d" % wt)
        out.setdefault(field, []).append(v)
    return out

# --- the protocol of proto/README.md -------------------------------------------------------------

LAYOUT = 2                           # set from argv in main()

GO1 = [0.40, 0.13, 0.08, 0.23, 0.24, 4.80, 0.51, 0.89, 0.16]  # RobotProfile fields 1..9

def hello(credential):
    profile = b"".join(f_double(i + 1, v) for i, v in enumerate(GO1))
    h = (f_varint(1, 1) + f_bytes(2, b"readme-client.py") + f_bytes(3, profile) +
         f_bytes(4, credential.encode()) + f_varint(5, LAYOUT) + f_bytes(6, b"go1"))
    return f_bytes(1, h)  # ControlMessage.hello = 1

def frame(msg):
    return struct.pack(">I", len(msg)) + msg

def read_frame(sock, timeout=5.0):
    sock.settimeout(timeout)
    head = b""
    while len(head) < 4:
        c = sock.recv(4 - len(head))
        if not c:
            return None
        head += c
    n = struct.unpack(">I", head)[0]
    body = b""
    while len(body) < n:
        c = sock.recv(n - len(body))
        if not c:
            return None
        body += c
    return decode(body)

def seal(kind, session_id, key_bytes, payload):
    body = b"MD" + bytes([1, kind]) + struct.pack("<Q", session_id) + payload
    return body + hmac.new(key_bytes, body, hashlib.sha512).digest()[:32]

def observation(seq):
    history = []
    for t in range(4):
        extra = 3 if LAYOUT >= 3 else 0     # layout 3: the trunk-velocity estimate at 6..8
        step = [0.0] * (54 + extra)         # proto/README.md's step table
        step[2] = -1.0                      # projected gravity (0, 0, -1)
        step[5] = 0.05                      # trunk angular velocity: a slow turn left
        if extra:
            step[6] = 0.5                   # trunk velocity estimate: walking at 0.5 m/s
        for j in range(12):
            step[18 + extra + j] = 0.01 * (j - 6)   # joint positions minus default
        history += step
    return (f_varint(1, seq) + f_varint(2, 1000 + seq) + f_packed_floats(3, history) +
            f_packed_floats(4, [0.5, 0.0, 0.0]) + f_packed_floats(5, [0.5, 0.0, 0.0]))

def read_action(udp, session_id, key_bytes, timeout=3.0):
    udp.settimeout(timeout)
    try:
        d = udp.recv(4096)
    except socket.timeout:
        return None
    assert d[:2] == b"MD" and d[2] == 1 and d[3] == 2, "bad action envelope"
    assert struct.unpack_from("<Q", d, 4)[0] == session_id, "wrong session id"
    tag = hmac.new(key_bytes, d[:-32], hashlib.sha512).digest()[:32]
    assert hmac.compare_digest(tag, d[-32:]), "action tag does not verify"
    a = decode(d[12:-32])
    targets = list(struct.unpack("<%df" % (len(a[3][0]) // 4), a[3][0])) if 3 in a else []
    return {"sequence": a.get(1, [0])[0], "status": a.get(2, [0])[0], "targets": targets,
            "steps_used": a.get(4, [0])[0], "detail": a.get(9, [b""])[0]}

def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)

def main():
    global LAYOUT
    morphd = sys.argv[1]
    if len(sys.argv) > 2:
        LAYOUT = int(sys.argv[2])
        if LAYOUT not in (2, 3):
            fail("layout must be 2 or 3, not %d" % LAYOUT)
    tmp = tempfile.mkdtemp()
    ports_file = os.path.join(tmp, "ports.json")
    srv = subprocess.Popen([morphd, "serve", "--bind_address", "127.0.0.1", "--tcp_port", "0",
                            "--udp_port", "0", "--metrics_port", "0", "--credential", "readme",
                            "--port_file", ports_file, "--model", "",
                            # a loaded CI machine must not turn this protocol test into a timing one
                            "--scheduler.deadline_ms", "1000"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        for _ in range(300):
            if os.path.exists(ports_file):
                break
            if srv.poll() is not None:
                fail("morphd serve exited early:\n" + srv.stdout.read().decode())
            time.sleep(0.05)
        else:
            fail("no port file")
        ports = json.load(open(ports_file))
        tcp = socket.create_connection(("127.0.0.1", ports["tcp"]))
        # Wrong credential first: a typed refusal (code 2)
        bad = socket.create_connection(("127.0.0.1", ports["tcp"]))
        bad.sendall(frame(hello("nope")))
        r = read_frame(bad)
        if not r or 3 not in r or decode(r[3][0]).get(1) != [2]:
            fail("bad credential not refused with REFUSAL_BAD_CREDENTIAL: %r" % r)
        bad.close()
        # The session
        tcp.sendall(frame(hello("readme")))
        r = read_frame(tcp)
        if not r or 2 not in r:
            fail("no SessionInfo: %r" % r)
        info = decode(r[2][0])
        session_id, key_bytes = info[1][0], info[2][0]
        udp_port, steps = info[7][0], info[9][0]
        print("session %016x, model %s, udp %d, %d steps" %
              (session_id, info[3][0].decode(), udp_port, steps))
        assert len(key_bytes) == 32
        udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        udp.connect(("127.0.0.1", udp_port))
        for seq in (1, 2, 3):
            udp.send(seal(1, session_id, key_bytes, observation(seq)))
            a = read_action(udp, session_id, key_bytes)
            if a is None:
                fail("no action for seq %d" % seq)
            if a["status"] != 1 or a["sequence"] != seq or len(a["targets"]) != 12:
                fail("unexpected action %r" % a)
            if not all(math.isfinite(x) for x in a["targets"]) or a["steps_used"] != steps:
                fail("bad targets or steps %r" % a)
        print("3 actions OK, e.g.", ["%.3f" % x for x in a["targets"][:3]])
        # A forged datagram (wrong key) is dropped, not answered, and counted
        udp.send(seal(1, session_id, b"\x00" * 32, observation(9)))
        if read_action(udp, session_id, key_bytes, timeout=0.3) is not None:
            fail("forged datagram was answered")
        metrics = urllib.request.urlopen("http://127.0.0.1:%d/metrics" % ports["metrics"]).read().decode()
        if 'morphd_dropped_packets_total{reason="bad_mac"} 1' not in metrics:
            fail("bad_mac drop not counted")
        if "morphd_requests_total 3" not in metrics:
            fail("requests not counted")
        # SIGHUP with no model file: logged, keeps serving
        srv.send_signal(signal.SIGHUP)
        time.sleep(0.2)
        udp.send(seal(1, session_id, key_bytes, observation(10)))
        a = read_action(udp, session_id, key_bytes)
        if a is None or a["status"] != 1:
            fail("not serving after SIGHUP: %r" % a)
        # SIGTERM: notice (9) then goodbye (8), clean exit
        srv.send_signal(signal.SIGTERM)
        got = []
        while True:
            m = read_frame(tcp)
            if m is None:
                break
            got += list(m.keys())
        if 9 not in got or 8 not in got:
            fail("expected Notice and Goodbye on shutdown, got fields %r" % got)
        rc = srv.wait(timeout=10)
        if rc != 0:
            fail("morphd serve exited with %d" % rc)
        print("PASS")
    finally:
        if srv.poll() is None:
            srv.kill()
            srv.wait()

if __name__ == "__main__":
    main()
