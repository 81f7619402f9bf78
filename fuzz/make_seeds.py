"""Writes the fuzz targets' seed corpora (fuzz/corpus/<target>/): small valid inputs of each reader, from which the
fuzzer mutates. Run from the repository root with the project's .venv (numpy, robocook):

    python fuzz/make_seeds.py

The IPC seeds follow the wire types' #[repr(C)] layouts, mirrored here with ctypes (the same C layout rules); the
MCAP seeds are a run written by robocook.data.Recorder, one with every kind of message and a camera frame
(`crates/record/examples/fuzz_seed.rs`), and each cut short.
"""
from __future__ import annotations

import ctypes
import io
import shutil
import struct
import subprocess
import tempfile
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"


def png(pixels: np.ndarray) -> bytes:
    """A PNG of a (H, W) uint16 grey or (H, W, 3) uint8 RGB image, no filter (enough for a seed)."""
    h, w = pixels.shape[:2]
    if pixels.dtype == np.uint16:
        depth, colour, rows = 16, 0, pixels.astype(">u2").tobytes()
    else:
        depth, colour, rows = 8, 2, pixels.astype(np.uint8).tobytes()
    stride = len(rows) // h
    raw = b"".join(b"\0" + rows[r * stride:(r + 1) * stride] for r in range(h))

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def write(target: str, name: str, data: bytes) -> None:
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def ply_seeds() -> None:
    pts = [(0.1, 0.2, 0.3), (0.4, -0.5, 0.6), (0.0, 0.0, 0.01)]
    ascii_ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n" \
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n" + \
        "".join(f"{x} {y} {z} 200 180 90\n" for x, y, z in pts)
    write("ply", "ascii_rgb.ply", ascii_ply.encode())
    header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n" \
        "property float z\nproperty float nx\nproperty float ny\nproperty float nz\nend_header\n"
    body = b"".join(struct.pack("<6f", x, y, z, 0.0, 0.0, 1.0) for x, y, z in pts)
    write("ply", "binary_normals.ply", header.encode() + body)


def npy_seeds() -> None:
    for name, a in [("points.npy", np.arange(12, dtype=np.float32).reshape(4, 3)),
                    ("shard.npy", np.zeros((2, 2, 3, 3), np.float32))]:
        buf = io.BytesIO()
        np.save(buf, a)
        write("npy", name, buf.getvalue())


def frame_seed() -> None:
    w, h = 4, 3
    frame = {"format": "robocook-frame/1", "timestamp_s": 1.5, "frame_id": 7,
             "cameras": [{"name": "cam0", "width": w, "height": h, "fx": 3.0, "fy": 3.0, "cx": 2.0, "cy": 1.5,
                          "world_from_camera": [[1, 0, 0, 0.1], [0, 1, 0, 0.2], [0, 0, 1, 0.3], [0, 0, 0, 1]],
                          "depth": "d.png", "color": "c.png"}],
             "robot": {"ee_pose": [0.4, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0], "gripper_width_m": 0.03,
                       "tool": "gripper_sym_rod"}}
    import json

    depth = png((np.arange(w * h, dtype=np.uint16) * 37 + 400).reshape(h, w))
    colour = png((np.arange(w * h * 3) % 251).astype(np.uint8).reshape(h, w, 3))
    sep = b"\n--\n"
    assert sep not in depth and sep not in colour
    write("frame_dir", "one_camera", json.dumps(frame).encode() + sep + depth + sep + colour)


def toml_seeds() -> None:
    for src in sorted((ROOT / "crates/sim/cells").glob("*.toml")) + sorted((ROOT / "crates/sim/materials").glob("*.toml")):
        write("toml", src.name, src.read_bytes())


def mcap_seeds() -> None:
    from robocook.data import Recorder

    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run.mcap"
        with Recorder(run) as r:
            r.robot([0.4, 0.0, 0.2], [0.0, 0.0, 0.0, 1.0], 0.03, "gripper_sym_rod", 0.0)
            r.particles(np.linspace(0.0, 0.05, 30, dtype=np.float32).reshape(10, 3), 0.5)
            r.action("gripper_sym_rod", [0.0, 0.5, 0.01], 1.0)
            r.mark(0, "start", 0, 0.0, 1.1)
            r.true_particles(np.zeros((4, 3), np.float32), 1.2)
        data = run.read_bytes()
        write("mcap", "run.mcap", data)
        write("mcap", "run_cut.mcap", data[: len(data) * 2 // 3])
        frames = Path(tmp) / "frames.mcap"
        subprocess.run(["cargo", "run", "-q", "--release", "-p", "robocook-record", "--example", "fuzz_seed", "--",
                        str(frames)], check=True, cwd=ROOT)
        data = frames.read_bytes()
        write("mcap", "frames.mcap", data)
        write("mcap", "frames_cut.mcap", data[: len(data) * 3 // 4])


class Pose(ctypes.Structure):
    _fields_ = [("translation", ctypes.c_float * 3), ("rotation_xyzw", ctypes.c_float * 4)]


class RobotState(ctypes.Structure):
    _fields_ = [("ee_pose", Pose), ("gripper_width_m", ctypes.c_float), ("tool", ctypes.c_int32),
                ("seq", ctypes.c_uint64)]


class ViewHeader(ctypes.Structure):
    _fields_ = [("name", ctypes.c_uint8 * 16), ("size", ctypes.c_uint32 * 2), ("intrinsics", ctypes.c_float * 4),
                ("world_from_camera", Pose), ("depth_offset", ctypes.c_uint64), ("color_offset", ctypes.c_uint64)]


MAX_VIEWS, MAX_REASON, MAX_PARAMS = 8, 480, 16


class FrameHeader(ctypes.Structure):
    _fields_ = [("frame_id", ctypes.c_uint64), ("timestamp_s", ctypes.c_double), ("n_views", ctypes.c_uint32),
                ("has_robot", ctypes.c_uint32), ("robot", RobotState), ("views", ViewHeader * MAX_VIEWS)]


class Response(ctypes.Structure):
    _fields_ = [("failure", ctypes.c_uint32), ("tool", ctypes.c_uint32), ("frame_id", ctypes.c_uint64),
                ("waited_ms", ctypes.c_uint64), ("busy_us", ctypes.c_uint64), ("robot", RobotState),
                ("reason", ctypes.c_uint8 * MAX_REASON), ("reason_len", ctypes.c_uint32)]


class Request(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_uint32), ("tool", ctypes.c_uint32), ("n_params", ctypes.c_uint32),
                ("params", ctypes.c_float * MAX_PARAMS)]


def ipc_seed() -> None:
    w, h = 4, 2
    header = FrameHeader(frame_id=3, timestamp_s=0.25, n_views=1, has_robot=1)
    header.robot.ee_pose.rotation_xyzw[3] = 1.0
    header.robot.tool = 1
    v = header.views[0]
    v.name[:4] = list(b"cam0")
    v.size[:] = [w, h]
    v.intrinsics[:] = [3.0, 3.0, 2.0, 1.0]
    v.world_from_camera.rotation_xyzw[3] = 1.0
    v.depth_offset, v.color_offset = 0, 16  # 2 * w * h bytes of depth, padded to 8
    payload = np.arange(w * h, dtype="<u2").tobytes() + bytes(range(3 * w * h))
    response = Response(failure=5, tool=2, reason_len=4)
    response.reason[:4] = list(b"slip")
    request = Request(kind=4, tool=1, n_params=3)
    request.params[:3] = [0.0, 0.5, 0.01]
    write("ipc", "frame_act", bytes(header) + bytes(response) + bytes(request) + payload)


def main() -> None:
    shutil.rmtree(CORPUS, ignore_errors=True)
    ply_seeds()
    npy_seeds()
    frame_seed()
    toml_seeds()
    mcap_seeds()
    ipc_seed()
    for d in sorted(CORPUS.iterdir()):
        print(f"{d.name}: {', '.join(f'{p.name} ({p.stat().st_size} B)' for p in sorted(d.iterdir()))}")


if __name__ == "__main__":
    main()
