"""``plumetrack dashboard``: the drone live in a browser, with its controls.

One page (``web/dashboard.html``, plain HTML, CSS and JavaScript: no build step), fed over one
websocket: the camera frame with the segmentation mask, the detection boxes and the centroid drawn
over it; the mission state and its transition log; link, mode, armed, battery, altitude, velocity;
the active controller with its action; each node's ``/diagnostics`` statuses, and every topic's
rate and age; plots of the tracking errors, of the inside-plume flag (simulation) and of commanded
against measured velocity; a top-down map of the trajectory over the plume (in simulation: the
observer's smoke from ``sim/plume_map``, the source and the wind from ``sim/ground_truth``). Controls: start, abort (with a confirmation), hold (the
autopilot's hold mode over ``/mavros/set_mode``) and the controller switch. A value whose topic has
stopped is greyed with a stale badge.

Access, as Jupyter does it: a token made at start is printed in the URL to open; the page and the
websocket need it (in the URL, or the cookie the page gets). The websocket's ``Origin`` must be the
page's own (no command from another site's script), and the ``Host`` must be a loopback name while
bound to loopback (no DNS rebinding). Binding another address needs ``--allow-remote`` and prints a
warning: the token is then the only thing between the network and the drone's controls, and it
travels in clear over HTTP.

The ROS side runs in its own thread (rclpy, or the stand-in: :mod:`plumetrack_ros.ros`) and owns
every subscription and service client; it makes the state at 5 Hz and frames at up to 10 Hz and
hands each to the asyncio side, which serves the page, sends them out, and hands commands over to
the ROS thread through a queue.
"""
from __future__ import annotations

import argparse
import asyncio
import base64
import collections
import hmac
import json
import math
import os
import queue
import secrets
import stat
import struct
import sys
import threading
import time
import urllib.parse
from pathlib import Path

import numpy as np

from . import names
from .serving import check_bind, interrupt_on_signals, is_loopback, run_until_signalled
from .images import ImageError, mask_like, parse_image, to_rgb
from .status import STALE_S, Monitor, finite, json_ready

DEFAULT_PORT = 8780
WEB = Path(__file__).resolve().parent / "web"
STATIC = {"/dashboard.js": "text/javascript; charset=utf-8", "/dashboard.css": "text/css; charset=utf-8"}
#: Topics the page shows besides the monitor's own; images stay serialized until drawn.
EXTRA = ("SMOKE_DETECTIONS", "SIM_GROUND_TRUTH", "SIM_METRICS", "SIM_PLUME_MAP", "MAVROS_SETPOINT_VELOCITY", "MAVROS_REL_ALT")
RAW = ("CAMERA_IMAGE", "SMOKE_MASK")
#: Frames are sent at most this often, and this wide (every k-th pixel), px.
FRAME_RATE_HZ = 10.0
FRAME_WIDTH = 320
#: A page whose connection has more than this waiting to be sent gets no new frame, bytes.
FRAME_BACKLOG_BYTES = 1_000_000
#: A mask older than this is not drawn over the newest frame, s (perception's own staleness limit).
MASK_MAX_AGE_S = 0.5
#: The plots' and the map's memory: 5 samples a second for 2 minutes; the trajectory for 10.
HISTORY = 600
TRAJECTORY = 3000
#: A service that has not answered within this is reported as failed, s.
CALL_TIMEOUT_S = 10.0
FRAME_MAGIC = b"PTF1"
CONTROLLERS = ("pid", "drl", "auto")
#: Modes that tell a PX4 autopilot from ArduPilot (their hold modes differ): PX4's that ArduCopter lacks.
PX4_ONLY_MODES = frozenset(names.AUTOPILOTS["px4"]["modes"]) - frozenset(names.AUTOPILOTS["ardupilot"]["modes"])


class CommandError(ValueError):
    """A command the dashboard refuses, with why."""


def hold_mode_for(mode: str | None) -> str:
    """The autopilot's position-hold mode, told from the mode it reports: PX4's (``AUTO.LOITER``)
    where the mode is PX4's alone, else ArduPilot's (``LOITER``)."""
    px4 = (mode or "").upper() in PX4_ONLY_MODES
    return names.AUTOPILOTS["px4" if px4 else "ardupilot"]["hold"]


def command_request(cmd: dict, link_mode: str | None, hold_mode: str | None = None) -> tuple[str, dict]:
    """(service id, request) for one of the page's commands, or :class:`CommandError`."""
    name = cmd.get("name")
    if name == "start":
        return "SRV_SUPERVISOR_START", {}
    if name == "abort":
        if cmd.get("confirm") is not True:
            raise CommandError("abort needs confirm: true (the page asks the operator first)")
        return "SRV_SUPERVISOR_ABORT", {}
    if name == "hold":
        return "SRV_MAVROS_SET_MODE", {"base_mode": 0, "custom_mode": hold_mode or hold_mode_for(link_mode)}
    if name == "select":
        c = cmd.get("controller")
        if c not in CONTROLLERS:
            raise CommandError(f"controller {c!r}: one of {', '.join(CONTROLLERS)}")
        return "SRV_CONTROLLER_SELECT", {"controller": c}
    raise CommandError(f"unknown command {name!r} (start, abort, hold, select)")


def reply_ok(service_id: str, reply: dict) -> tuple[bool, str]:
    """Whether a service's reply says it worked, and its words."""
    if service_id == "SRV_MAVROS_SET_MODE":
        return bool(reply.get("mode_sent")), "mode sent" if reply.get("mode_sent") else "the autopilot refused the mode"
    return bool(reply.get("success")), str(reply.get("message", ""))


class Access:
    """Who may open the page and its websocket: the token, the Host and the Origin checks."""

    def __init__(self, token: str, port: int, loopback_only: bool, allowed_origins: tuple[str, ...] = ()):
        self.token, self.port, self.loopback_only = token, port, loopback_only
        self.allowed_origins = set(allowed_origins)
        self.cookie = f"plumetrack_token_{port}"

    def token_ok(self, query: dict, cookie_header: str | None) -> bool:
        given = query.get("token", [""])[0]
        if not given and cookie_header:
            for part in cookie_header.split(";"):
                k, _, v = part.strip().partition("=")
                if k == self.cookie:
                    given = v
        return bool(given) and hmac.compare_digest(given.encode(), self.token.encode())

    def host_ok(self, host: str | None) -> bool:
        """Bound to loopback, the page answers only to loopback names (a DNS-rebinding page has
        its own name in Host)."""
        if host is None:
            return False
        if not self.loopback_only:
            return True
        return is_loopback(host.rsplit(":", 1)[0] if not host.endswith("]") else host)

    def origin_ok(self, origin: str | None, host: str | None) -> bool:
        """A browser always sends Origin on a websocket: it must be this page's (or one allowed
        with --allow-origin). Tools that are not browsers send none and need only the token."""
        if origin is None:
            return True
        return origin == f"http://{host}" or origin in self.allowed_origins

    def check(self, path: str, headers) -> tuple[int, str] | None:
        """None if the request may go on, else (HTTP status, why)."""
        url = urllib.parse.urlsplit(path)
        query = urllib.parse.parse_qs(url.query)
        for name in ("Host", "Origin", "Cookie"):
            try:
                headers.get(name)
            except LookupError:  # websockets' Headers: the header given more than once
                return 400, f"{name} given more than once"
        host = headers.get("Host")
        if not self.host_ok(host):
            return 403, f"Host {host!r} is not this dashboard's (open it as http://127.0.0.1:{self.port}/)"
        if url.path in STATIC:
            return None
        if url.path == "/ws" and not self.origin_ok(headers.get("Origin"), host):
            return 403, f"Origin {headers.get('Origin')!r} may not use this dashboard"
        if url.path not in ("/", "/ws"):
            return 404, f"{url.path}: no such page"
        if not self.token_ok(query, headers.get("Cookie")):
            return 401, "plumetrack dashboard: open the URL it printed at start (it carries ?token=...)"
        return None


class View:
    """What the page shows, made from a :class:`Monitor` (called from the ROS thread)."""

    def __init__(self, mon: Monitor, hold_mode: str | None = None):
        self.mon, self.hold_mode = mon, hold_mode
        self.lock = threading.Lock()
        self.history: collections.deque = collections.deque(maxlen=HISTORY)
        self.trajectory: collections.deque = collections.deque(maxlen=TRAJECTORY)
        self.frame_error: str | None = None
        self.map_error: str | None = None
        self._frame_seen = 0.0
        self._map_seen = 0.0

    def _topics(self, now: float) -> dict:
        out = {}
        for k in self.mon.topics:
            age = self.mon.age(k, now)
            out[k] = {"name": names.resolve(names.TOPICS[k]["name"], self.mon.ns), "rate_hz": round(self.mon.rate(k, now), 1),
                      "age_s": None if age is None else round(age, 2), "stale": self.mon.stale(k, now)}
        return out

    def _diagnostics(self, now: float) -> list[dict]:
        out = []
        for name, (seen, st) in sorted(self.mon.statuses.items()):
            values = {kv["key"]: kv["value"] for kv in st["values"]}
            out.append({"name": name, "hardware_id": st["hardware_id"], "level": st["level"], "message": st["message"],
                        "rate_hz": values.get("rate_hz"), "age_s": round(now - seen, 1),
                        "stale": now - seen > STALE_S["DIAGNOSTICS"]})
        return out

    def _sample(self) -> dict:
        seg, truth = self.mon.msg("SMOKE_SEGMENT"), self.mon.msg("SIM_GROUND_TRUTH")
        sp, vel = self.mon.msg("MAVROS_SETPOINT_VELOCITY"), self.mon.msg("MAVROS_LOCAL_VELOCITY")
        now = time.monotonic()
        fresh = lambda k: not self.mon.stale(k, now)
        return {
            "t": round(time.time(), 2),
            "eh": finite(seg["eh"]) if seg and seg["valid"] and fresh("SMOKE_SEGMENT") else None,
            "ev": finite(seg["ev"]) if seg and seg["valid"] and fresh("SMOKE_SEGMENT") else None,
            "dm": finite(truth["distance_to_mean_line_m"]) if truth and fresh("SIM_GROUND_TRUTH") else None,
            "inside": (1 if truth["inside_plume"] else 0) if truth and fresh("SIM_GROUND_TRUTH") else None,
            "cmd": [finite(sp["twist"]["linear"][k]) for k in "xyz"] if sp and fresh("MAVROS_SETPOINT_VELOCITY") else None,
            "meas": [finite(vel["twist"]["linear"][k]) for k in "xyz"] if vel and fresh("MAVROS_LOCAL_VELOCITY") else None,
        }

    def _point(self) -> dict | None:
        pose, truth = self.mon.msg("MAVROS_LOCAL_POSE"), self.mon.msg("SIM_GROUND_TRUTH")
        if pose is None:
            return None
        p = pose["pose"]["position"]
        if finite(p["x"]) is None or finite(p["y"]) is None:
            return None
        inside = None
        if truth is not None and not self.mon.stale("SIM_GROUND_TRUTH"):
            inside = bool(truth["inside_plume"])
        pt = {"x": round(p["x"], 2), "y": round(p["y"], 2), "inside": inside}
        if self.trajectory and math.hypot(pt["x"] - self.trajectory[-1]["x"], pt["y"] - self.trajectory[-1]["y"]) < 0.05:
            return None
        return pt

    def tick(self) -> dict:
        """The newest state message (the page's ``op: state``); adds to the plots and the map."""
        now = time.monotonic()
        self.mon.check(now)
        with self.lock:
            sample = self._sample()
            self.history.append(sample)
            point = self._point()
            if point is not None:
                self.trajectory.append(point)
        s = self.mon.summary()
        seg, det, truth, met = (self.mon.msg(k) for k in ("SMOKE_SEGMENT", "SMOKE_DETECTIONS", "SIM_GROUND_TRUTH", "SIM_METRICS"))
        alt = self.mon.msg("MAVROS_REL_ALT")
        act = self.mon.msg("CONTROLLER_ACTION")
        return {
            "op": "state",
            "t": sample["t"],
            "ns": self.mon.ns or "/",
            "summary": s,
            "altitude_m": None if alt is None else finite(alt["data"]),
            "action": None if act is None else {"action": act["action"], "eh": finite(act["eh"]),
                                                "ev": finite(act["ev"]), "inference_ms": finite(act["inference_ms"]),
                                                "controller": act["controller"], "mode": act["mode"],
                                                "probabilities": [finite(p) for p in act["probabilities"]],
                                                "switch_reason": act["switch_reason"]},
            "hold_mode": self.hold_mode or hold_mode_for((s["link"] or {}).get("mode")),
            "topics": self._topics(now),
            "diagnostics": self._diagnostics(now),
            "segment": None if seg is None else {k: finite(seg[k]) if k != "valid" else seg[k]
                                                 for k in ("valid", "centroid_x", "centroid_y", "eh", "ev", "area_fraction")},
            "detections": [] if det is None else [_box(d, det) for d in det["detections"]],
            "truth": None if truth is None else {"position": [truth["position"][k] for k in "xyz"],
                                                 "source": [truth["source"][k] for k in "xyz"],
                                                 "wind": [truth["wind"][k] for k in "xyz"],
                                                 "inside": truth["inside_plume"], "dm_m": finite(truth["distance_to_mean_line_m"]),
                                                 "scenario": truth["scenario"]},
            "metrics": None if met is None else {k: finite(met[k]) for k in ("t_r_pct", "mean_dm_pct", "max_dm_pct", "l_ref_m")},
            "frame_error": self.frame_error,
            "map_error": self.map_error,
            "sample": sample,
            "point": point,
        }

    def backlog(self) -> dict:
        """What a page that has just connected needs to draw the plots and the map."""
        with self.lock:
            return {"op": "history", "samples": list(self.history), "trajectory": list(self.trajectory)}

    def plume_map(self) -> dict | None:
        """The simulator's plume map (``sim/plume_map``, an OccupancyGrid), if a new one came: its
        geometry and its cells as base64 bytes (value + 1: 0 unknown, 1..101 for 0..100)."""
        got = self.mon.newest.get("SIM_PLUME_MAP")
        if got is None or got[0] <= self._map_seen:
            return None
        self._map_seen = got[0]
        m = got[1]
        info, o = m["info"], m["info"]["origin"]
        q = o["orientation"]
        cells = np.asarray(m["data"], np.int16)
        geometry = [info["resolution"], o["position"]["x"], o["position"]["y"], q["z"], q["w"]]
        if cells.size != info["width"] * info["height"] or cells.size == 0:
            self.map_error = f"sim/plume_map: {cells.size} cells for {info['width']}x{info['height']}"
            return None
        if any(finite(v) is None for v in geometry) or not info["resolution"] > 0:
            self.map_error = f"sim/plume_map: resolution, origin or orientation not finite and positive: {geometry}"
            return None
        self.map_error = None
        return {"op": "plume_map", "resolution": info["resolution"], "width": info["width"], "height": info["height"],
                "origin": [o["position"]["x"], o["position"]["y"]],
                "yaw": 2.0 * math.atan2(q["z"], q["w"]),
                "data": base64.b64encode((np.clip(cells, -1, 100) + 1).astype(np.uint8).tobytes()).decode()}

    def frame(self) -> bytes | None:
        """The newest camera frame with the mask over it, if one came since the last: ``PTF1``,
        uint16 width, height (as sent), uint16 width, height (the camera's, the boxes' pixels),
        uint8 flags (1: a mask follows), 3 pad bytes, float64 stamp; then RGB rows; then (flag 1)
        one byte per pixel, 1 where the mask is set. Little endian."""
        got = self.mon.newest.get("CAMERA_IMAGE")
        if got is None or got[0] <= self._frame_seen:
            return None
        self._frame_seen = got[0]
        try:
            img = parse_image(got[1])
            rgb = to_rgb(img, FRAME_WIDTH)
            mask = None
            m = self.mon.newest.get("SMOKE_MASK")
            if m is not None and time.monotonic() - m[0] <= MASK_MAX_AGE_S:
                mask = mask_like(parse_image(m[1]), rgb.shape[:2])
        except ImageError as e:
            self.frame_error = f"{names.TOPICS['CAMERA_IMAGE']['name']} or smoke/mask: {e}"
            return None
        h, w = rgb.shape[:2]
        if max(h, img.width, img.height) > 0xFFFF:
            self.frame_error = f"{names.TOPICS['CAMERA_IMAGE']['name']}: {img.width}x{img.height} is too large to show"
            return None
        self.frame_error = None
        head = struct.pack("<4sHHHHB3xd", FRAME_MAGIC, w, h, img.width, img.height, 1 if mask is not None else 0, img.stamp_s)
        return head + rgb.tobytes() + (mask.tobytes() if mask is not None else b"")


def _box(d: dict, det: dict) -> dict:
    """A detection's box as the page draws it: pixels of the detector's image (the camera's)."""
    b = d["bbox"]
    score = max((r["hypothesis"]["score"] for r in d["results"]), default=None)
    return {"cx": finite(b["center"]["position"]["x"]), "cy": finite(b["center"]["position"]["y"]),
            "w": finite(b["size_x"]), "h": finite(b["size_y"]), "score": finite(score)}


class RosSide(threading.Thread):
    """The ROS thread: spins the node, makes the page's state and frames, calls the services."""

    def __init__(self, ns: str, hold_mode: str | None):
        super().__init__(name="ros", daemon=True)
        from . import ros

        self.ros = ros
        ros.rclpy.init()
        self.node = ros.rclpy.create_node("plumetrack_dashboard")
        self.view = View(Monitor(self.node, ns, extra=EXTRA, raw=RAW), hold_mode)
        self.ns = ns
        self.clients = {sid: self.node.create_client(ros.get_service(names.SERVICES[sid]["type"]), names.service(sid, ns)[0])
                        for sid in ("SRV_SUPERVISOR_START", "SRV_SUPERVISOR_ABORT", "SRV_MAVROS_SET_MODE", "SRV_CONTROLLER_SELECT")}
        self.commands: queue.Queue = queue.Queue()
        self._pending: list[tuple[str, object, float, object]] = []  # (service id, future, deadline, done)
        # the newest state and plume map, as JSON text, for pages that connect later
        self.state: str | None = None
        self.plume_map: str | None = None
        #: ``deliver(kind, payload)``, set by the server: hands each new state ("state", text),
        #: plume map ("plume_map", text) and frame ("frame", bytes) to the pages.
        self.deliver = None
        self._next_state = self._next_frame = self._next_error_log = 0.0
        self.stopping = threading.Event()

    def submit(self, cmd: dict, done) -> None:
        """Queues a page command; ``done(ok, message, service)`` is called from this thread."""
        self.commands.put((cmd, done))

    def run(self) -> None:
        while not self.stopping.is_set():
            try:
                self._once()
            except Exception as e:  # a message the view did not expect: logged, and the loop goes on
                now = time.monotonic()
                if now >= self._next_error_log:
                    print(f"plumetrack dashboard: {type(e).__name__}: {e} (further errors in the next 10 s not shown)",
                          file=sys.stderr, flush=True)
                    self._next_error_log = now + 10.0
                time.sleep(0.05)
        self.node.destroy_node()

    def _emit(self, kind: str, payload) -> None:
        if self.deliver is not None:
            self.deliver(kind, payload)

    def _once(self) -> None:
        self.ros.rclpy.spin_once(self.node, timeout_sec=0.01)
        now = time.monotonic()
        while True:
            try:
                cmd, done = self.commands.get_nowait()
            except queue.Empty:
                break
            self._start_call(cmd, done, now)
        for item in list(self._pending):
            sid, fut, deadline, done = item
            service = names.service(sid, self.ns)[0]
            if fut.done():
                self._pending.remove(item)
                ok, text = reply_ok(sid, self.ros.to_dict(fut.result()))
                done(ok, text, service)
            elif now > deadline:
                self._pending.remove(item)
                self.clients[sid].remove_pending_request(fut)  # not sent again: the operator was told it failed
                done(False, f"no reply within {CALL_TIMEOUT_S:.0f} s (not retried)", service)
        if now >= self._next_state:
            self._next_state = now + 0.2
            self.state = json.dumps(json_ready(self.view.tick()), allow_nan=False)
            self._emit("state", self.state)
            m = self.view.plume_map()
            if m is not None:
                self.plume_map = json.dumps(m, allow_nan=False)
                self._emit("plume_map", self.plume_map)
        if now >= self._next_frame:
            self._next_frame = now + 1.0 / FRAME_RATE_HZ
            f = self.view.frame()
            if f is not None:
                self._emit("frame", f)

    def _start_call(self, cmd: dict, done, now: float) -> None:
        link = self.view.mon.msg("MAVROS_STATE")
        try:
            sid, request = command_request(cmd, link["mode"] if link else None, self.view.hold_mode)
        except CommandError as e:
            done(False, str(e), None)
            return
        client = self.clients[sid]
        service = names.service(sid, self.ns)[0]
        if not client.service_is_ready():
            done(False, f"{service} is not available (is its node running?)", service)
            return
        srv = self.ros.get_service(names.SERVICES[sid]["type"])
        fut = client.call_async(self.ros.from_dict(srv.Request, request))
        self._pending.append((sid, fut, now + CALL_TIMEOUT_S, done))


def _response(connection, status: int, body: bytes, content_type: str, extra: dict | None = None):
    r = connection.respond(status, "")
    r.body = body
    del r.headers["Content-Type"], r.headers["Content-Length"]
    r.headers["Content-Type"] = content_type
    r.headers["Content-Length"] = str(len(body))
    r.headers["Cache-Control"] = "no-store"
    r.headers["X-Content-Type-Options"] = "nosniff"
    r.headers["X-Frame-Options"] = "DENY"
    r.headers["Content-Security-Policy"] = "default-src 'self'; connect-src 'self'; img-src 'self' data:; frame-ancestors 'none'"
    for k, v in (extra or {}).items():
        r.headers[k] = v
    return r


async def serve(side: RosSide, access: Access, host: str, port: int, ready=None, unix: str | None = None) -> None:
    """Serves the page and the websocket until cancelled: on host:port, or on the Unix socket
    ``unix`` (that a :func:`plumetrack_ros.serving.forward` on ``port`` relays to)."""
    from websockets.asyncio.server import broadcast, unix_serve
    from websockets.asyncio.server import serve as ws_serve
    from websockets.exceptions import ConnectionClosed

    loop = asyncio.get_running_loop()
    clients: set = set()

    def process_request(connection, request):
        refused = access.check(request.path, request.headers)
        peer = connection.remote_address[0] if connection.remote_address else "?"
        if refused is not None:
            status, why = refused
            print(f"plumetrack dashboard: refused {request.path.split('?')[0]} from {peer}: {why}", flush=True)
            return _response(connection, status, (why + "\n").encode(), "text/plain; charset=utf-8")
        path = urllib.parse.urlsplit(request.path).path
        if path in STATIC:
            return _response(connection, 200, (WEB / path[1:]).read_bytes(), STATIC[path])
        if path == "/":
            query = urllib.parse.parse_qs(urllib.parse.urlsplit(request.path).query)
            cookie = {}
            if query.get("token"):
                cookie = {"Set-Cookie": f"{access.cookie}={access.token}; HttpOnly; SameSite=Strict; Path=/"}
            return _response(connection, 200, (WEB / "dashboard.html").read_bytes(), "text/html; charset=utf-8", cookie)
        return None  # /ws: the websocket handshake goes on

    async def handler(connection) -> None:
        peer = connection.remote_address[0] if connection.remote_address else "?"
        await connection.send(json.dumps(json_ready(side.view.backlog()), allow_nan=False))
        if side.state is not None:
            await connection.send(side.state)
        if side.plume_map is not None:
            await connection.send(side.plume_map)
        clients.add(connection)
        try:
            async for message in connection:
                try:
                    cmd = json.loads(message)
                    if not isinstance(cmd, dict) or cmd.get("op") != "command":
                        raise ValueError("expected {\"op\": \"command\", \"name\": ...}")
                except ValueError as e:
                    await connection.send(json.dumps({"op": "reply", "id": None, "ok": False, "message": f"bad message: {e}"}))
                    continue

                def done(ok, text, service, cmd=cmd):
                    print(f"plumetrack dashboard: {cmd.get('name')} from {peer} -> {service or '-'}: "
                          f"{'ok' if ok else 'refused'}{' (' + text + ')' if text else ''}", flush=True)
                    reply = json.dumps({"op": "reply", "id": cmd.get("id"), "name": cmd.get("name"), "ok": ok, "message": text,
                                        "service": service})
                    loop.call_soon_threadsafe(lambda: asyncio.ensure_future(_send(connection, reply)))

                side.submit(cmd, done)
        except ConnectionClosed:
            pass
        finally:
            clients.discard(connection)

    async def _send(connection, text: str) -> None:
        try:
            await connection.send(text)
        except ConnectionClosed:
            pass

    def send_out(kind: str, payload) -> None:
        # frames only to pages that keep up: a slow link gets fewer, not a growing buffer
        to = [c for c in clients if kind != "frame" or c.transport.get_write_buffer_size() < FRAME_BACKLOG_BYTES]
        broadcast(to, payload)

    def deliver(kind: str, payload) -> None:  # called from the ROS thread
        try:
            loop.call_soon_threadsafe(send_out, kind, payload)
        except RuntimeError:  # the loop has closed: shutting down
            pass

    # close_timeout: at shutdown, a page that does not answer the closing handshake is dropped
    # after 2 s rather than websockets' 10
    opts = {"process_request": process_request, "max_size": 2 ** 16, "ping_interval": 5, "close_timeout": 2}
    async with (unix_serve(handler, unix, **opts) if unix else ws_serve(handler, host, port, **opts)):
        side.deliver = deliver
        if ready is not None:
            ready()
        try:
            await asyncio.Future()  # until cancelled (SIGINT, SIGTERM)
        finally:
            side.deliver = None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="plumetrack dashboard", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ns", default="", type=names.namespace_arg, help="the drone's namespace (e.g. /drone1)")
    ap.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this machine only)")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT}); with --unix, the forwarder's")
    ap.add_argument("--unix", metavar="PATH", help="serve on this Unix socket instead, for a forwarder on 127.0.0.1:PORT outside a "
                                                   "private network namespace (python -m plumetrack_ros.serving forward; "
                                                   "scripts/launch_sim.sh --dashboard does both)")
    ap.add_argument("--allow-remote", action="store_true", help="allow a --host that is not loopback (read the warning)")
    ap.add_argument("--allow-origin", action="append", default=[], metavar="URL",
                    help="another page origin (scheme://host:port) allowed to use the websocket, e.g. behind a proxy")
    ap.add_argument("--hold-mode", help="the mode the hold button sets (default: LOITER, or AUTO.LOITER on PX4)")
    ap.add_argument("--token", help="use this token instead of a fresh one (scripts; other users see it in ps: prefer "
                                    "PLUMETRACK_DASHBOARD_TOKEN in the environment)")
    a = ap.parse_args(argv)
    interrupt_on_signals()
    refused = check_bind("plumetrack dashboard", a.host, a.allow_remote,
                         "anyone who can reach it and has the token can steer the drone, and the token travels in clear over HTTP")
    if refused is not None:
        return refused
    if a.unix and os.path.exists(a.unix):
        if not stat.S_ISSOCK(os.stat(a.unix).st_mode):
            print(f"plumetrack dashboard: --unix {a.unix} exists and is not a socket", file=sys.stderr)
            return 2
        os.unlink(a.unix)  # a socket left by an earlier run
    token = a.token or os.environ.get("PLUMETRACK_DASHBOARD_TOKEN") or secrets.token_urlsafe(24)
    access = Access(token, a.port, is_loopback(a.host), tuple(a.allow_origin))
    side = RosSide(a.ns, a.hold_mode)
    side.start()
    shown = "127.0.0.1" if a.host in ("127.0.0.1", "0.0.0.0") else a.host
    url = f"http://{shown if ':' not in shown else '[' + shown + ']'}:{a.port}/?token={token}"

    def ready() -> None:
        print(f"plumetrack dashboard: {side.ros.BACKEND}, namespace {a.ns or '/'}; open {url}", flush=True)

    try:
        run_until_signalled(serve(side, access, a.host, a.port, ready, a.unix))
    except KeyboardInterrupt:  # before the loop took the signals over
        pass
    except OSError as e:
        print(f"plumetrack dashboard: cannot serve on {a.unix or f'{a.host}:{a.port}'}: {e}", file=sys.stderr)
        return 2
    finally:
        side.stopping.set()
        side.join(timeout=2.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
