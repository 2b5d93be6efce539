#!/usr/bin/env python3
"""Writes the small seed corpora under fuzz/corpus/ (run from the repository root after a build:
python3 fuzz/make_seeds.py). Frames and datagrams are hand-encoded as in
tests/server/readme_client.py; configs are the shipped examples; the model seed is the head of
the shipped model file (its header and first payload bytes)."""
import os, shutil, struct, sys

def varint(n):
    out = b""
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out += bytes([b | 0x80])
        else:
            return out + bytes([b])

def f_varint(f, v): return varint(f << 3) + varint(v)
def f_bytes(f, b): return varint(f << 3 | 2) + varint(len(b)) + b
def f_double(f, v): return varint(f << 3 | 1) + struct.pack("<d", v)
def f_floats(f, vs): return f_bytes(f, b"".join(struct.pack("<f", v) for v in vs))
def frame(m): return struct.pack(">I", len(m)) + m

GO1 = [0.40, 0.13, 0.08, 0.23, 0.24, 4.80, 0.51, 0.89, 0.16]
profile = b"".join(f_double(i + 1, v) for i, v in enumerate(GO1))
hello = f_bytes(1, f_varint(1, 1) + f_bytes(2, b"seed") + f_bytes(3, profile) + f_varint(5, 1) +
                f_bytes(6, b"go1") + f_double(7, 4.0))
heartbeat = f_bytes(4, f_varint(1, 12345))
health = f_bytes(6, b"")
goodbye = f_bytes(8, f_bytes(1, b"bye"))
obs = (f_varint(1, 7) + f_varint(2, 1000) + f_floats(3, [0.01 * i for i in range(204)]) +
       f_floats(4, [0.5, 0, 0]) + f_floats(5, [0.5, 0, 0]))

def write(target, name, data):
    d = os.path.join("fuzz", "corpus", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)

write("frame_reader", "hello", b"\x07" + frame(hello))
write("frame_reader", "session", b"\x03" + frame(hello) + frame(heartbeat) + frame(health) + frame(goodbye))
write("frame_reader", "oversized", b"\x00" + b"\x7f\x00\x00\x00")
header = b"MD\x01\x01" + struct.pack("<Q", 0x0123456789ABCDEF)
write("datagram", "raw_observation", b"\x00" + header + obs + b"\x00" * 32)
write("datagram", "sealed_observation", b"\x01" + obs)
write("datagram", "sealed_empty", b"\x01")
for i, path in enumerate(["server/configs/default.txtpb", "deploy/go1.txtpb", "deploy/sim-go1.txtpb"]):
    with open(path, "rb") as f:
        write("textproto", os.path.basename(path), bytes([i if i < 2 else 1]) + f.read())
write("textproto", "allow_list", b"\x03" + b'robot { identity: "go1-07" robot: "go1" profile { base_mass: 4.8 } }\n')
write("textproto", "farm", b"\x02" + b'robots: "go1=2" duration_s: 3 tls: true server { scheduler { max_batch: 8 } }\n')
with open("models/policies/default.model", "rb") as f:
    write("model_file", "default_head", f.read(4096))
if len(sys.argv) > 1:  # a dataset file written by `morphd collect` (optional)
    with open(sys.argv[1], "rb") as f:
        write("dataset", "collected_head", f.read(8192))
write("dataset", "magic_only", b"MORPHDDS" + b"\x00" * 24)
