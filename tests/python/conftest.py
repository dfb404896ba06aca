import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))


def binary(name: str) -> str:
    """A workspace binary; PLUME_BIN_DIR overrides target/release."""
    d = Path(os.environ.get("PLUME_BIN_DIR", ROOT / "target" / "release"))
    p = d / name
    if not p.exists():
        raise FileNotFoundError(f"{p} not built; run scripts/test.sh (or cargo build --release)")
    return str(p)


def example_binary(name: str) -> str:
    """A workspace example (`cargo build --release --examples`, which scripts/test.sh's `cargo test`
    also builds); PLUME_BIN_DIR/examples overrides target/release/examples."""
    d = Path(os.environ.get("PLUME_BIN_DIR", ROOT / "target" / "release")) / "examples"
    p = d / name
    if not p.exists():
        raise FileNotFoundError(f"{p} not built; run scripts/test.sh (or cargo build --release -p plume_sim --examples)")
    return str(p)



import pytest  # noqa: E402

from plumetrack_ros.testing import Proc, free_udp_port  # noqa: E402,F401  (shared by the tests)


@pytest.fixture(autouse=True)
def _no_orphans():
    yield
    for p in Proc.live:
        if p.p.poll() is None:
            p.p.kill()
            p.p.wait()
    Proc.live.clear()


@pytest.fixture
def isolated_net():
    """DDS tests run only in a private network namespace with loopback alone (scripts/test.sh
    makes one), so discovery traffic never leaves the machine."""
    lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    ifaces = sorted(line.split(":")[0].strip() for line in lines)
    if ifaces != ["lo"]:
        pytest.fail(f"DDS tests must run in a private network namespace (interfaces here: {ifaces}); use scripts/test.sh")
    os.environ["ROS_LOCALHOST_ONLY"] = "1"


def read_png_rgb(path) -> "np.ndarray":
    """An 8-bit RGB, non-interlaced PNG as a uint8 [H, W, 3] array (the test frames; the test
    environment has no image library)."""
    import struct
    import zlib

    import numpy as np

    raw = Path(path).read_bytes()
    if raw[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, hdr = 8, [], None
    while pos < len(raw):
        n, kind = struct.unpack(">I4s", raw[pos:pos + 8])
        body = raw[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        pos += 12 + n
    w, h, depth, color, _, _, interlace = hdr
    if (depth, color, interlace) != (8, 2, 0):
        raise ValueError(f"{path}: only 8-bit RGB non-interlaced PNGs are read here")
    data = zlib.decompress(b"".join(idat))
    stride, bpp = w * 3, 3
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f = data[y * (stride + 1)]
        line = np.frombuffer(data, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        elif f == 1:
            cur = line.copy()
            for c in range(bpp):
                cur[c::bpp] = np.cumsum(line[c::bpp]) & 255
        else:
            cur = line.copy()
            a_, p_ = cur.tolist(), prev.tolist()
            for x in range(stride):
                a = a_[x - bpp] if x >= bpp else 0
                b = p_[x]
                if f == 3:
                    a_[x] = (a_[x] + ((a + b) >> 1)) & 255
                else:
                    c = p_[x - bpp] if x >= bpp else 0
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                    a_[x] = (a_[x] + pred) & 255
            cur = np.array(a_, np.int32)
        out[y] = cur
        prev = cur
    return out.reshape(h, w, 3)
