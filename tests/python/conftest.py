import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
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


import subprocess  # noqa: E402
import time  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture
def isolated_net():
    """DDS tests run only in a private network namespace with loopback alone (scripts/test.sh
    makes one), so discovery traffic never leaves the machine."""
    lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    ifaces = sorted(line.split(":")[0].strip() for line in lines)
    if ifaces != ["lo"]:
        pytest.fail(f"DDS tests must run in a private network namespace (interfaces here: {ifaces}); use scripts/test.sh")
    os.environ["ROS_LOCALHOST_ONLY"] = "1"


class Proc:
    """A node process whose output is collected in a file."""

    def __init__(self, args, env=None, tmp_path=None, name="node"):
        self.log = (tmp_path / f"{name}.log") if tmp_path else Path(os.devnull)
        self.out = open(self.log, "w")
        self.p = subprocess.Popen(args, stdout=self.out, stderr=subprocess.STDOUT, env={**os.environ, **(env or {})})

    def text(self) -> str:
        if not self.out.closed:
            self.out.flush()
        return self.log.read_text()

    def wait_for(self, needle: str, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if needle in self.text():
                return True
            if self.p.poll() is not None:
                return needle in self.text()
            time.sleep(0.05)
        return False

    def stop(self) -> int:
        if self.p.poll() is None:
            self.p.send_signal(2)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self.out.close()
        return self.p.returncode
