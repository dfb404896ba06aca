"""The web dashboard (``plumetrack dashboard``): its image reader against the generic CDR decoder,
its access rules and commands as functions, then as processes in the private network namespace:
refused websockets (no token, wrong token, another site's Origin, a rebinding Host) never reach
the supervisor while an allowed one does; and a real browser (Debian's chromium driven by
Playwright) watches a simulated run, sees the camera go stale, and aborts the mission."""
import asyncio
import base64
import json
import math
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from conftest import Proc, binary, ROOT
from plumetrack_ros import names
from plumetrack_ros.dashboard import EXTRA, RAW, Access, CommandError, View, command_request, hold_mode_for, reply_ok
from plumetrack_ros.status import Monitor, json_ready
from plumetrack_ros.dds import LATCHED, RosParticipant, wait_matched
from plumetrack_ros.images import ImageError, mask_like, parse_image, to_rgb
from plumetrack_ros.msgdefs import to_json
from plumetrack_ros.params import ParamClient
from plumetrack_ros.ros import from_dict, get_message, to_dict
from plumetrack_ros.testing import free_tcp_port
from test_mission_faults import graph  # noqa: F401  (the fixture)

IMAGE = get_message("sensor_msgs/msg/Image")
CHROMIUM = "/usr/bin/chromium"


def serialized(height, width, encoding, data, step=None, frame_id="camera", sec=12, nanosec=500_000_000) -> bytes:
    msg = from_dict(IMAGE, {"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}, "height": height,
                            "width": width, "encoding": encoding, "step": step or width * len(data) // max(1, height * width),
                            "data": bytes(data)})
    return msg.serialize()


@pytest.mark.parametrize("frame_id", ["", "c", "cam", "camera_optical_frame"])
@pytest.mark.parametrize("encoding,ch", [("rgb8", 3), ("mono8", 1), ("bgra8", 4)])
def test_the_image_reader_agrees_with_the_generic_decoder(frame_id, encoding, ch):
    rng = np.random.default_rng(len(frame_id) * 10 + ch)
    h, w, pad = 5, 7, 3  # rows padded: step > width * channels
    data = rng.integers(0, 256, h * (w * ch + pad), dtype=np.uint8).tobytes()
    raw = serialized(h, w, encoding, data, step=w * ch + pad, frame_id=frame_id, sec=-3)
    want = IMAGE.deserialize(raw)
    got = parse_image(raw)
    assert (got.height, got.width, got.encoding, got.step, got.frame_id) == (want.height, want.width, want.encoding, want.step,
                                                                             want.header.frame_id)
    assert got.stamp_s == pytest.approx(-3 + 0.5)
    assert bytes(got.data) == bytes(want.data)


def test_frames_become_rgb_whatever_their_encoding():
    px = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    rgb = to_rgb(parse_image(serialized(4, 6, "rgb8", px.tobytes())), 640)
    assert (rgb == px).all()
    bgr = to_rgb(parse_image(serialized(4, 6, "bgr8", px[:, :, ::-1].tobytes())), 640)
    assert (bgr == px).all(), "bgr8 is shown in RGB order"
    grey = to_rgb(parse_image(serialized(4, 6, "mono8", px[:, :, 0].tobytes())), 640)
    assert (grey[:, :, 1] == px[:, :, 0]).all() and grey.shape == (4, 6, 3)
    big = np.zeros((480, 640, 3), np.uint8)
    big[:, 500:] = 255
    small = to_rgb(parse_image(serialized(480, 640, "rgb8", big.tobytes())), 320)
    assert small.shape == (240, 320, 3) and small[0, 250:].min() == 255 and small[0, :250].max() == 0
    mask = np.zeros((48, 64), np.uint8)
    mask[:, 32:] = 255
    m = mask_like(parse_image(serialized(48, 64, "mono8", mask.tobytes())), (24, 32))
    assert m.shape == (24, 32) and m[:, 16:].all() and not m[:, :16].any()


def test_unreadable_frames_say_what_is_wrong():
    good = serialized(4, 6, "rgb8", bytes(72))
    with pytest.raises(ImageError, match="data says 72 bytes"):
        parse_image(good[:-10])
    with pytest.raises(ImageError, match="encapsulation"):
        parse_image(b"\x00\x07" + good[2:])
    with pytest.raises(ImageError, match="'yuv422' is not shown"):
        to_rgb(parse_image(serialized(4, 6, "yuv422", bytes(48))), 320)
    with pytest.raises(ImageError, match="needs step >= 18"):
        to_rgb(parse_image(serialized(4, 6, "rgb8", bytes(40), step=10)), 320)
    with pytest.raises(ImageError, match="a mask is mono8"):
        mask_like(parse_image(good), (2, 3))


class Headers(dict):
    def get(self, k, default=None):
        return super().get(k, default)


def test_access_needs_the_token_a_loopback_host_and_the_pages_own_origin():
    a = Access("s3cret", 8780, loopback_only=True)
    page = Headers(Host="127.0.0.1:8780")
    assert a.check("/?token=s3cret", page) is None
    assert a.check("/", page)[0] == 401, "no token"
    assert a.check("/?token=guess", page)[0] == 401
    assert a.check("/", Headers(Host="127.0.0.1:8780", Cookie="x=1; plumetrack_token_8780=s3cret")) is None, "the page's cookie"
    assert a.check("/", Headers(Host="127.0.0.1:8780", Cookie="plumetrack_token_8781=s3cret"))[0] == 401, "another dashboard's"
    assert a.check("/dashboard.js", page) is None, "static files carry no data"
    assert a.check("/secrets", page)[0] == 404
    ws = "/ws?token=s3cret"
    assert a.check(ws, Headers(Host="127.0.0.1:8780", Origin="http://127.0.0.1:8780")) is None
    assert a.check(ws, Headers(Host="localhost:8780", Origin="http://localhost:8780")) is None
    assert a.check(ws, Headers(Host="127.0.0.1:8780")) is None, "a tool that is not a browser sends no Origin"
    status, why = a.check(ws, Headers(Host="127.0.0.1:8780", Origin="http://evil.example"))
    assert status == 403 and "evil.example" in why
    assert a.check(ws, Headers(Host="evil.example:8780", Origin="http://evil.example:8780"))[0] == 403, "DNS rebinding"
    assert a.check(ws, Headers())[0] == 403, "no Host"
    class Twice(Headers):
        def get(self, k, default=None):
            if k == "Host":
                raise LookupError("Host given twice")  # as websockets' Headers does
            return super().get(k, default)

    assert a.check(ws, Twice(Host="127.0.0.1:8780", Origin="http://127.0.0.1:8780")) == (400, "Host given more than once")
    remote = Access("s3cret", 8780, loopback_only=False, allowed_origins=("https://gcs.example",))
    assert remote.check(ws, Headers(Host="10.0.0.5:8780", Origin="http://10.0.0.5:8780")) is None
    assert remote.check(ws, Headers(Host="10.0.0.5:8780", Origin="https://gcs.example")) is None
    assert remote.check(ws, Headers(Host="10.0.0.5:8780", Origin="http://evil.example"))[0] == 403


def test_commands_map_onto_the_graphs_services():
    assert command_request({"name": "start"}, "GUIDED") == ("SRV_SUPERVISOR_START", {})
    with pytest.raises(CommandError, match="confirm"):
        command_request({"name": "abort"}, "GUIDED")
    assert command_request({"name": "abort", "confirm": True}, "GUIDED") == ("SRV_SUPERVISOR_ABORT", {})
    assert command_request({"name": "hold"}, "GUIDED")[1]["custom_mode"] == "LOITER"
    assert command_request({"name": "hold"}, "OFFBOARD")[1]["custom_mode"] == "AUTO.LOITER"
    assert command_request({"name": "hold"}, "GUIDED", "BRAKE")[1]["custom_mode"] == "BRAKE"
    assert hold_mode_for(None) == "LOITER" and hold_mode_for("AUTO.MISSION") == "AUTO.LOITER"
    assert hold_mode_for("POSCTL") == "AUTO.LOITER" and hold_mode_for("ACRO") == "LOITER", "ACRO is both autopilots': ArduPilot's"
    assert command_request({"name": "select", "controller": "drl"}, None) == ("SRV_CONTROLLER_SELECT", {"controller": "drl"})
    with pytest.raises(CommandError, match="pid, drl, auto"):
        command_request({"name": "select", "controller": "mpc"}, None)
    with pytest.raises(CommandError, match="unknown command 'land'"):
        command_request({"name": "land"}, None)
    assert reply_ok("SRV_MAVROS_SET_MODE", {"mode_sent": False}) == (False, "the autopilot refused the mode")
    assert reply_ok("SRV_SUPERVISOR_ABORT", {"success": True, "message": "aborted"}) == (True, "aborted")


class ScriptedNode:
    """Stands in for a node: keeps the callbacks, so a test feeds the monitor messages itself."""

    def __init__(self):
        self.callbacks, self.raw = {}, set()

    def create_subscription(self, cls, name, callback, qos, raw=False):
        self.callbacks[name] = callback
        if raw:
            self.raw.add(name)

    def feed(self, topic_id, value):
        name, type_name = names.topic(topic_id)
        if name in self.raw:
            self.callbacks[name](value)
        else:
            self.callbacks[name](from_dict(get_message(type_name), value))


def state(phase, reason="r"):
    return {"phase_name": phase, "reason": reason, "controller": "pid", "smoke_visible": True}


def test_the_monitor_notes_alarms_and_the_view_draws_what_came():
    node = ScriptedNode()
    view = View(Monitor(node, "", extra=EXTRA, raw=RAW))
    mon = view.mon
    node.feed("SUPERVISOR_STATE", state("TRACKING"))
    node.feed("MAVROS_STATE", {"connected": True, "mode": "GUIDED", "armed": True})
    node.feed("DIAGNOSTICS", {"status": [{"level": 1, "name": "smoke_perception: frame rate", "hardware_id": "smoke_perception",
                                          "message": "rate 20.0 Hz below 28.0 Hz", "values": [{"key": "rate_hz", "value": "20.000"}]}]})
    node.feed("SUPERVISOR_STATE", state("HOLD", "perception stale"))
    node.feed("MAVROS_STATE", {"connected": False, "mode": "GUIDED", "armed": True})
    texts = [a["text"] for a in mon.alarms]
    assert texts == ["smoke_perception: rate 20.0 Hz below 28.0 Hz", "mission HOLD: perception stale", "FCU link lost"], texts
    assert [t["phase"] for t in mon.transitions] == ["TRACKING", "HOLD"]
    mon.check(time.monotonic() + 10.0)
    stale = [a["text"] for a in mon.alarms if a["text"].startswith("/") and a["text"].endswith(" stale")]
    assert stale == ["/mavros/state stale", "/supervisor/state stale", "/diagnostics stale"], "each topic that came, once"
    mon.check(time.monotonic() + 10.0)
    assert len(mon.alarms) == 3 + 3, "nothing new to say"
    node.feed("SUPERVISOR_STATE", state("TRACKING", "all clear"))
    mon.check()
    back = [a["text"] for a in mon.alarms if a["text"].endswith(" back")]
    assert back == ["/mavros/state back", "/supervisor/state back", "/diagnostics back"], back
    # a frame and its mask, a detection box and the segment
    px = np.zeros((48, 64, 3), np.uint8)
    px[:, :, 1] = 200
    node.feed("CAMERA_IMAGE", serialized(48, 64, "rgb8", px.tobytes()))
    mask = np.zeros((24, 32), np.uint8)
    mask[:12] = 255
    node.feed("SMOKE_MASK", serialized(24, 32, "mono8", mask.tobytes()))
    det = to_dict(get_message("vision_msgs/msg/Detection2D")())
    det["bbox"].update({"center": {"position": {"x": 32.0, "y": 10.0}, "theta": 0.0}, "size_x": 20.0, "size_y": 8.0})
    hyp = to_dict(get_message("vision_msgs/msg/ObjectHypothesisWithPose")())
    hyp["hypothesis"] = {"class_id": "smoke", "score": 0.8}
    det["results"] = [hyp]
    node.feed("SMOKE_DETECTIONS", {"detections": [det]})
    node.feed("SMOKE_SEGMENT", {"valid": True, "centroid_x": 0.25, "centroid_y": 0.75, "eh": -0.25, "ev": -0.25})
    node.feed("MAVROS_LOCAL_POSE", {"pose": {"position": {"x": 1.0, "y": -40.0, "z": 4.0}}})
    frame = view.frame()
    w, h, src_w, src_h, flags = struct.unpack_from("<4xHHHHB", frame)
    assert (w, h, src_w, src_h, flags) == (64, 48, 64, 48, 1)
    rgb = np.frombuffer(frame, np.uint8, w * h * 3, 24).reshape(h, w, 3)
    shown_mask = np.frombuffer(frame, np.uint8, w * h, 24 + w * h * 3).reshape(h, w)
    assert (rgb[:, :, 1] == 200).all() and shown_mask[:24].all() and not shown_mask[24:].any(), "the mask scaled to the frame"
    assert view.frame() is None, "one frame is sent once"
    st = view.tick()
    assert st["detections"] == [{"cx": 32.0, "cy": 10.0, "w": 20.0, "h": 8.0, "score": 0.8}]
    assert st["segment"]["centroid_x"] == 0.25 and st["sample"]["eh"] == -0.25
    assert st["point"] == {"x": 1.0, "y": -40.0, "inside": None} and st["hold_mode"] == "LOITER"
    assert st["diagnostics"][0]["rate_hz"] == "20.000" and st["diagnostics"][0]["level"] == 1
    assert st["topics"]["CAMERA_IMAGE"]["stale"] is False and st["topics"]["SIM_GROUND_TRUTH"]["age_s"] is None
    json.dumps(st)  # what the page gets is JSON
    grid = to_dict(get_message("nav_msgs/msg/OccupancyGrid")())
    grid["info"].update({"resolution": 0.5, "width": 3, "height": 2})
    grid["info"]["origin"] = {"position": {"x": 1.0, "y": 2.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(0.25), "w": math.cos(0.25)}}
    grid["data"] = [0, 50, 100, -1, 0, 0]
    node.feed("SIM_PLUME_MAP", grid)
    pm = view.plume_map()
    assert (pm["width"], pm["height"], pm["origin"], pm["resolution"]) == (3, 2, [1.0, 2.0], 0.5)
    assert pm["yaw"] == pytest.approx(0.5) and list(base64.b64decode(pm["data"])) == [1, 51, 101, 0, 1, 1]
    assert view.plume_map() is None, "sent once"
    node.feed("CAMERA_IMAGE", serialized(2, 2, "yuv422", bytes(8)))
    assert view.frame() is None and "yuv422" in view.tick()["frame_error"], "a bad frame is named, not fatal"
    node.feed("CAMERA_IMAGE", serialized(70000, 1, "mono8", bytes(70000)))
    assert view.frame() is None and "too large" in view.tick()["frame_error"]
    node.feed("MAVROS_LOCAL_POSE", {"pose": {"position": {"x": float("nan"), "y": 1.0, "z": 4.0}}})
    node.feed("MAVROS_LOCAL_VELOCITY", {"twist": {"linear": {"x": float("inf"), "y": 0.0, "z": 0.0}}})
    st = view.tick()
    assert st["point"] is None and st["summary"]["position_m"][0] is None and st["sample"]["meas"][0] is None
    json.dumps(json_ready(st), allow_nan=False)
    grid["info"]["resolution"] = float("nan")
    node.feed("SIM_PLUME_MAP", grid)
    assert view.plume_map() is None and "not finite" in view.tick()["map_error"]


def test_a_call_given_up_is_not_sent_again(isolated_net):
    from plumetrack_ros import ros

    ros.rclpy.init()
    node = ros.rclpy.create_node("giving_up")
    client = node.create_client(ros.get_service("std_srvs/srv/Trigger"), "/nobody/abort")
    fut = client.call_async(ros.get_service("std_srvs/srv/Trigger").Request())
    assert len(client._wire._pending) == 1
    client.remove_pending_request(fut)
    assert client._wire._pending == {} and not fut.done()
    node.destroy_node()


def dashboard(tmp_path, *args, token="t0ken-for-tests"):
    port = free_tcp_port()
    p = Proc([sys.executable, "-m", "plumetrack_ros.dashboard", "--port", port, *args], tmp_path=tmp_path, name="dashboard",
             env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp", "PLUMETRACK_DASHBOARD_TOKEN": token})
    assert p.wait_for("open http://", 30), p.text()
    return p, port, token


def test_another_address_than_loopback_needs_the_flag(tmp_path):
    r = subprocess.run([sys.executable, "-m", "plumetrack_ros.dashboard", "--host", "0.0.0.0", "--port", str(free_tcp_port())],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "--allow-remote" in r.stderr, r.stderr


def test_a_dashboard_on_a_unix_socket_is_reached_through_the_relay(isolated_net, tmp_path):
    """What launch_sim.sh --dashboard does across its network namespace."""
    from websockets.sync.client import connect

    sock, port = tmp_path / "dashboard.sock", free_tcp_port()
    relay = Proc([sys.executable, "-m", "plumetrack_ros.serving", "forward", "--listen", f"127.0.0.1:{port}", "--unix", sock],
                 tmp_path=tmp_path, name="relay")
    assert relay.wait_for("->", 20), relay.text()
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
    assert e.value.code == 502 and "not up" in e.value.read().decode()
    # the dashboard in a network namespace of its own, as the graph's is in the demo: only the
    # socket file joins them
    ns = ["unshare", "--net"] + ([] if os.geteuid() == 0 else ["--map-root-user"])
    dash = Proc([*ns, "sh", "-c", f'ip link set lo up && exec "{sys.executable}" -m plumetrack_ros.dashboard --unix {sock} --port {port}'],
                tmp_path=tmp_path, name="dashboard", env={"PLUMETRACK_DASHBOARD_TOKEN": "tk"})
    assert dash.wait_for(f"open http://127.0.0.1:{port}/?token=tk", 30), dash.text()
    page = urllib.request.urlopen(f"http://127.0.0.1:{port}/?token=tk", timeout=10)
    assert page.status == 200 and b"plumetrack dashboard" in page.read()
    with connect(f"ws://127.0.0.1:{port}/ws?token=tk", additional_headers={"Origin": f"http://127.0.0.1:{port}"}, open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))["op"] == "history"
    assert handshake_status(port, "/ws?token=tk", {"Origin": "http://evil.example"}) == 403, "the same rules behind the relay"
    assert dash.stop() in (0, -2) and relay.stop() in (0, -2)


class _SignalsItselfWhenFinalised:
    """Sends this process SIGINT from its finaliser, so that Python runs the handler there."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(1000))  # bytecode after the kill: the pending handler runs inside the finaliser


def test_a_signal_that_comes_while_a_finaliser_runs_still_stops_the_server():
    """A KeyboardInterrupt raised in a finaliser is printed and dropped; the loop's own signal
    handling cannot lose it (the dashboard once ignored SIGINT this way and was killed)."""
    from plumetrack_ros.serving import run_until_signalled

    async def serving() -> None:
        _SignalsItselfWhenFinalised()  # dropped at once
        await asyncio.sleep(20)

    t0 = time.monotonic()
    assert run_until_signalled(serving()) is True
    assert time.monotonic() - t0 < 5
    assert run_until_signalled(asyncio.sleep(0)) is False, "returns False when main ends by itself"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler, "the loop gives SIGINT back when it ends"


class Supervisor:
    """mission_supervisor alone, started (autostart): WAIT_FOR_GUIDED, since no vehicle is there."""

    def __init__(self, tmp_path):
        self.p = Proc([binary("mission_supervisor"), "--ros-args", "--params-file", ROOT / "params" / "mission_supervisor.yaml",
                       "-p", "autostart:=true"], env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path,
                      name="mission_supervisor")
        assert self.p.wait_for("setpoints at", 30), self.p.text()
        self.part = RosParticipant()
        self.reader = self.part.subscriber("/supervisor/state", "plume_msgs/msg/MissionState", LATCHED)
        assert wait_matched(self.reader, 20)
        self.phase = None

    def phases_for(self, seconds: float) -> set:
        """The phases published over `seconds` and, where none came in them, up to the next one
        (the state is repeated every 1 s, so a window of 1 s may fall between two)."""
        seen, start = set(), time.monotonic()
        while time.monotonic() < start + seconds or (not seen and time.monotonic() < start + seconds + 10.0):
            for s in self.reader.take(N=64):
                self.phase = to_json("plume_msgs/msg/MissionState", s)["phase_name"]
                seen.add(self.phase)
            time.sleep(0.02)
        return seen


def handshake_status(port, path, headers) -> int:
    """The HTTP status of a websocket opening handshake sent by hand (so that Host is what the
    test says, and given once)."""
    head = {"Host": f"127.0.0.1:{port}", "Upgrade": "websocket", "Connection": "Upgrade",
            "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version": "13", **headers}
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall((f"GET {path} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in head.items()) + "\r\n").encode())
        status_line = s.makefile("rb").readline().decode()
    return int(status_line.split()[1])


def test_refused_commands_never_reach_the_supervisor(isolated_net, tmp_path):
    from websockets.sync.client import connect

    sup = Supervisor(tmp_path)
    dash, port, token = dashboard(tmp_path)
    origin = f"http://127.0.0.1:{port}"
    assert sup.phases_for(1.0) == {"WAIT_FOR_GUIDED"}
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
    assert e.value.code == 401
    page = urllib.request.urlopen(f"http://127.0.0.1:{port}/?token={token}", timeout=10)
    assert page.status == 200 and f"plumetrack_token_{port}={token}" in page.headers["Set-Cookie"]
    assert "HttpOnly" in page.headers["Set-Cookie"] and "SameSite=Strict" in page.headers["Set-Cookie"]
    abort = json.dumps({"op": "command", "id": 1, "name": "abort", "confirm": True})
    refused = {
        "no token": ("/ws", {"Origin": origin}),
        "wrong token": ("/ws?token=guess", {"Origin": origin}),
        "another site": (f"/ws?token={token}", {"Origin": "http://evil.example"}),
        "another site's cookie": ("/ws", {"Origin": "http://evil.example", "Cookie": f"plumetrack_token_{port}={token}"}),
        "another dashboard's cookie": ("/ws", {"Origin": origin, "Cookie": f"plumetrack_token_{port + 1}={token}"}),
        "rebinding Host": (f"/ws?token={token}", {"Origin": "http://evil.example:80", "Host": "evil.example:80"}),
        "rebinding Host, same origin": (f"/ws?token={token}", {"Origin": f"http://evil.example:{port}", "Host": f"evil.example:{port}"}),
    }
    for why, (path, headers) in refused.items():
        assert handshake_status(port, path, headers) in (401, 403), why
    assert handshake_status(port, "/ws", {"Origin": origin, "Cookie": f"plumetrack_token_{port}={token}"}) == 101, "the page's cookie"
    assert sup.phases_for(1.5) == {"WAIT_FOR_GUIDED"}, "a refused command reached the supervisor"
    assert dash.text().count("refused /ws") == len(refused), dash.text()
    assert token not in dash.text().split("open http", 1)[1].split("\n", 1)[1], "the token is printed once, in the URL"
    with connect(f"ws://127.0.0.1:{port}/ws?token={token}", additional_headers={"Origin": origin}, open_timeout=10) as ws:
        ws.send(json.dumps({"op": "command", "id": 7, "name": "abort"}))
        reply = _reply(ws, 7)
        assert not reply["ok"] and "confirm" in reply["message"], reply
        assert sup.phases_for(1.0) == {"WAIT_FOR_GUIDED"}
        ws.send(abort.replace('"id": 1', '"id": 8'))
        reply = _reply(ws, 8)
        assert reply["ok"] and reply["service"] == "/supervisor/abort", reply
    assert "IDLE" in sup.phases_for(2.0), "the allowed abort did not take effect"
    assert dash.stop() in (0, -2) and sup.p.stop() in (0, -2)


@pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="chromium is installed by scripts/setup.sh")
def test_the_page_names_the_missing_mission_under_the_drones_namespace(isolated_net, tmp_path):
    """No graph under --ns drone1 (read as /drone1): the page says which topic did not come, in full."""
    from playwright.sync_api import expect, sync_playwright

    dash, port, token = dashboard(tmp_path, "--ns", "drone1")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page()
        page.goto(f"http://127.0.0.1:{port}/?token={token}")
        expect(page.locator("#conn")).to_have_text("live", timeout=15_000)
        expect(page.locator("#ns")).to_have_text("namespace /drone1")
        expect(page.locator("#phase")).to_have_text("no /drone1/supervisor/state")
        browser.close()
    assert dash.stop() in (0, -2)


def _reply(ws, want_id, timeout_s=15.0) -> dict:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = ws.recv(timeout=timeout_s)
        if isinstance(m, str):
            m = json.loads(m)
            if m.get("op") == "reply" and m.get("id") == want_id:
                return m
    raise AssertionError(f"no reply {want_id}")


@pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="chromium is installed by scripts/setup.sh")
def test_the_browser_sees_the_run_a_stale_camera_and_aborts_it(graph, tmp_path):
    from playwright.sync_api import expect, sync_playwright

    g = graph
    dash, port, token = dashboard(tmp_path)
    summary_file = tmp_path / "summary.json"
    watch = Proc([sys.executable, "-m", "plumetrack_ros.cli", "status", "--watch", "120", "--until", "DONE,FAILSAFE", "--out",
                  summary_file], tmp_path=tmp_path, name="status_watch")
    shots = [tmp_path / "dashboard.png", tmp_path / "dashboard-stale.png"]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1400, "height": 1350})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"http://127.0.0.1:{port}/?token={token}")
        expect(page.locator("#conn")).to_have_text("live", timeout=15_000)
        expect(page.locator("#phase")).to_have_text(re.compile(r"^(TRACKING|SMOKE_LOST)$"), timeout=15_000)
        frames = lambda: int(page.locator("#camera").get_attribute("data-frames"))  # noqa: E731 (drawn by the page)
        first, end = frames(), time.monotonic() + 15
        while frames() < first + 5 and time.monotonic() < end:
            page.wait_for_timeout(100)
        assert frames() >= first + 5, f"{frames() - first} new frames drawn in 15 s"
        expect(page.locator("#link")).to_have_text("connected")
        expect(page.locator("#mode")).to_have_text("GUIDED")
        expect(page.locator("[data-badge-for=CAMERA_IMAGE]")).to_have_text("")
        page.wait_for_timeout(3000)  # a few seconds of plots and map in the picture
        page.screenshot(path=str(shots[0]), full_page=True)
        # The camera stopped (0.1 Hz): the camera card greys out with a stale badge.
        assert ParamClient("/plume_sim", g.part).set({"camera.rate_hz": 0.1}) == [(True, "")]
        expect(page.locator("[data-badge-for=CAMERA_IMAGE]")).to_contain_text("stale", timeout=10_000)
        expect(page.locator("section.camera")).to_have_class("card camera stale")
        page.screenshot(path=str(shots[1]), full_page=True)
        # Abort, confirmed: the supervisor ends the run.
        page.click("#btn-abort")
        expect(page.locator("#confirm")).to_be_visible()
        page.click("#btn-abort-confirm")
        g.wait_phase(["DONE"], 10)
        expect(page.locator("#phase")).to_have_text("DONE", timeout=10_000)
        expect(page.locator("#replies li").first).to_contain_text("abort (/supervisor/abort): ok")
        browser.close()
    assert not errors, errors
    # The same run, summarised headless by plumetrack status --watch (it stopped at DONE).
    watch.p.wait(20)
    assert watch.p.returncode == 0, watch.text()
    summary = json.loads(summary_file.read_text())
    assert summary["final_phase"] == "DONE", summary["transitions"]
    assert {"TRACKING", "HOLD", "DONE"} <= {t["phase"] for t in summary["transitions"]}, summary["transitions"]
    assert summary["phases_s"]["TRACKING"] > 1.0, summary["phases_s"]
    alarms = [a["text"] for a in summary["alarms"]]
    assert "/smoke/segment stale" in alarms, alarms
    assert any(a.startswith("mission HOLD: perception stale") for a in alarms), alarms
    rates = summary["rates_hz"]
    assert rates["/smoke/segment"]["max"] > 3.0 and rates["/mavros/state"]["samples"] >= 5, rates
    assert summary["final"]["link"]["connected"] is True
    print("screenshots:", *shots)
    keep = os.environ.get("PLUMETRACK_SCREENSHOTS")
    if keep:
        for s in shots:
            shutil.copy(s, keep)
    assert dash.stop() in (0, -2), dash.text()
