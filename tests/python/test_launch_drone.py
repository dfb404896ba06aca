"""scripts/launch_drone.sh as a user on a companion computer runs it, in the private network
namespace: against a fake ArduCopter (tests/python/fake_fcu.py, pymavlink over 127.0.0.1 UDP,
hovering at 5 m in LOITER) with image_folder_camera publishing the held-out camera frames of
tests/fixtures/frames. The graph comes up; the pilot's switch to GUIDED brings velocity setpoints
(SET_POSITION_TARGET_LOCAL_NED, velocity only) to the FCU, the switch back to LOITER stops them;
SIGTERM stops everything cleanly. (A V4L2 camera and a real flight controller are not tested here.)"""
import os
import signal
import subprocess
import time

from bridge_util import VEL_ONLY_MASK, free_udp_port
from conftest import ROOT
from fake_fcu import FakeFCU


def test_launch_drone_against_a_fake_fcu_and_a_frame_folder(isolated_net, tmp_path):
    fcu = FakeFCU("ardupilot").start()
    with fcu.lock:
        fcu.armed = True
        fcu.pos = [0.0, 0.0, -5.0]
    fcu.set_mode_local("LOITER")
    bridge_port = free_udp_port()
    out = tmp_path / "run"
    p = subprocess.Popen([str(ROOT / "scripts" / "launch_drone.sh"), "--fcu-url", f"udp://127.0.0.1:{bridge_port}@127.0.0.1:{fcu.port}",
                          "--camera-folder", str(ROOT / "tests" / "fixtures" / "frames"), "--autostart", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        log = out / "launch.log"
        end = time.monotonic() + 90
        while time.monotonic() < end and not (log.exists() and "WAIT_FOR_GUIDED" in log.read_text()):
            assert p.poll() is None, p.stdout.read()
            time.sleep(0.2)
        assert "WAIT_FOR_GUIDED" in log.read_text(), log.read_text()
        assert "image_folder_camera up" in log.read_text()
        t = time.monotonic()
        time.sleep(1.5)
        waiting = fcu.setpoints_since(t)
        assert waiting and all(sp.is_zero for sp in waiting), "before the handover only the hold stream, zero velocity"
        fcu.set_mode_local("GUIDED")
        t = time.monotonic()

        def commands():  # the hold stream before the handover is zero velocity: these are the controller's
            return [sp for sp in fcu.setpoints_since(t) if not sp.is_zero]

        assert fcu.wait(lambda: len(commands()) >= 10, 8), log.read_text()
        sp = commands()[-1]
        assert sp.type_mask == VEL_ONLY_MASK, sp
        fcu.set_mode_local("LOITER")
        t = time.monotonic()
        time.sleep(2.0)
        late = [s for s in fcu.setpoints_since(t) if s.t > t + 1.5 and not s.is_zero]
        assert late == [], f"{len(late)} commands 1.5 s after the pilot took over"
        assert "WAIT_FOR_GUIDED (vehicle in LOITER" in log.read_text(), log.read_text()
    finally:
        # SIGTERM: a test run from a background shell (as CI's is) inherits SIGINT ignored, and a
        # bash script cannot trap a signal ignored on entry.
        p.send_signal(signal.SIGTERM)
        try:
            text, _ = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            text, _ = p.communicate()
            raise AssertionError(f"launch_drone.sh did not stop within 60 s of SIGTERM\n{text}")
        finally:
            fcu.stop()
    assert p.returncode == 0, text
    assert "stopping" in text and "died" not in text, text
    for n in ("mavlink_bridge", "image_folder_camera", "smoke_perception", "plume_controller", "mission_supervisor"):
        assert "panicked" not in (out / "logs" / f"{n}.log").read_text(), n
