"""A small fake flight controller for tests: pymavlink on 127.0.0.1 UDP (or a pty), in a thread.

Two flavours, each only as deep as the bridge's tests need:

- ``ardupilot``: MAVLink 2, HEARTBEAT autopilot ARDUPILOTMEGA / type QUADROTOR with ArduCopter's
  custom_mode numbers (STABILIZE 0, GUIDED 4, LOITER 5, LAND 9, ...); SET_MODE is acked with
  COMMAND_ACK command = 11 (the message id, as ArduPilot does), DO_SET_MODE (176: p1 base mode,
  p2 custom mode) with 176; arming only in the modes ArduCopter arms in (else FAILED);
  NAV_TAKEOFF only armed in GUIDED (p7 = altitude above home); NAV_LAND switches to LAND.
  Velocity targets act only in GUIDED and in the air, and time out after GUID_TIMEOUT (3 s).
- ``px4``: autopilot PX4, MAVLink 1 until it hears a MAVLink 2 frame (then 2 for good);
  custom_mode = (main << 16) | (sub << 24); DO_SET_MODE p2 main, p3 sub (SET_MODE too), both acked
  with command 176; OFFBOARD (main 6) only while a setpoint stream runs (>= 3 setpoints in the last
  1 s, the newest younger than 0.5 s; else TEMPORARILY_REJECTED), and OFFBOARD is left for
  AUTO.LOITER 1 s after the last setpoint (COM_OF_LOSS_T). Simplification: NAV_TAKEOFF p7 is
  taken as metres above home (real PX4 reads it as AMSL).

Both stream SYS_STATUS and EXTENDED_SYS_STATE (1 Hz), LOCAL_POSITION_NED and
ATTITUDE_QUATERNION (``stream_hz``), GLOBAL_POSITION_INT (half that), STATUSTEXT on events, and
record every frame they receive (``received``), every COMMAND_LONG (``commands``) and every
SET_POSITION_TARGET_LOCAL_NED with its receive time (``setpoints``, ``time.monotonic()``).

Like SITL it answers whoever spoke to it last (the source address of the last good datagram); give
``remote_port`` to send there from the start. With ``signing_key`` (32 bytes) its frames are
signed and only validly signed frames are accepted (the others are counted in ``rejected``).

    fcu = FakeFCU("ardupilot", remote_port=bridge_port).start()
    ...; fcu.wait(lambda: fcu.armed, 3); fcu.stop()
"""
from __future__ import annotations

import math
import os
import select
import socket
import threading
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mav

ARDU_MODES = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
              "CIRCLE": 7, "LAND": 9, "POSHOLD": 16, "BRAKE": 17}
ARDU_SETTABLE = {0, 1, 2, 4, 5, 6, 9, 16, 17}  # AUTO is refused: no mission
ARDU_ARMABLE = {0, 1, 2, 4, 5, 16}
ARDU_GUIDED_FLAG_MODES = {3, 4, 5, 6, 7, 16, 17}  # ArduCopter sets MAV_MODE_FLAG_GUIDED_ENABLED in these
GUID_TIMEOUT_S = 3.0

PX4_MODES = {"MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "AUTO.READY": (4, 1), "AUTO.TAKEOFF": (4, 2),
             "AUTO.LOITER": (4, 3), "AUTO.MISSION": (4, 4), "AUTO.RTL": (4, 5), "AUTO.LAND": (4, 6),
             "ACRO": (5, 0), "OFFBOARD": (6, 0), "STABILIZED": (7, 0)}
PX4_SETTABLE = {"MANUAL", "ALTCTL", "POSCTL", "AUTO.TAKEOFF", "AUTO.LOITER", "AUTO.RTL", "AUTO.LAND", "OFFBOARD", "STABILIZED"}
PX4_ARMABLE = {"MANUAL", "ALTCTL", "POSCTL", "AUTO.LOITER", "AUTO.TAKEOFF", "OFFBOARD", "STABILIZED", "ACRO"}
PX4_OFFBOARD_LOSS_S = 1.0


def px4_custom_mode(name: str) -> int:
    main, sub = PX4_MODES[name]
    return (main << 16) | (sub << 24)


def px4_mode_name(custom_mode: int) -> str | None:
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    for name, ms in PX4_MODES.items():
        if ms == (main, sub):
            return name
    return None


def signing_timestamp_now() -> int:
    """MAVLink 2 signing time: 10 us units since 2015-01-01."""
    return int((time.time() - 1420070400) * 100_000)


@dataclass
class Rx:
    """One frame received: the decoded message and how it came."""
    t: float
    msg: object
    version: int  # 1 or 2
    signed: bool  # the frame carried a signature (checked only when the fake has a key)
    raw: bytes

    @property
    def src(self) -> tuple[int, int]:
        return self.msg.get_srcSystem(), self.msg.get_srcComponent()


@dataclass
class Setpoint:
    """A SET_POSITION_TARGET_LOCAL_NED as received."""
    t: float
    target_system: int
    target_component: int
    coordinate_frame: int
    type_mask: int
    vx: float
    vy: float
    vz: float
    yaw_rate: float
    src: tuple[int, int]
    fields: dict = field(repr=False, default_factory=dict)

    @property
    def is_zero(self) -> bool:
        return self.vx == 0.0 and self.vy == 0.0 and self.vz == 0.0 and self.yaw_rate == 0.0


class FakeFCU:
    def __init__(self, flavour: str = "ardupilot", *, port: int = 0, remote_port: int | None = None,
                 serial_fd: int | None = None, sysid: int = 1, compid: int = 1, signing_key: bytes | None = None,
                 heartbeat_hz: float = 1.0, stream_hz: float = 10.0):
        if flavour not in ("ardupilot", "px4"):
            raise ValueError(flavour)
        self.flavour = flavour
        self.px4 = flavour == "px4"
        self.sysid, self.compid = sysid, compid
        self.heartbeat_hz, self.stream_hz = heartbeat_hz, stream_hz
        self.heartbeat_enabled = True
        self.silent_commands: set[int] = set()  # COMMAND_LONGs not acked (to test ack timeouts)
        self.ack_delay_s = 0.0

        self.serial_fd = serial_fd
        self.sock = None
        self.peer = None
        if serial_fd is None:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind(("127.0.0.1", port))
            self.sock.setblocking(False)
            if remote_port is not None:
                self.peer = ("127.0.0.1", remote_port)
        else:
            os.set_blocking(serial_fd, False)
        self.port = self.sock.getsockname()[1] if self.sock else None

        self.mav = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._rx_signing = mav.MAVLinkSigning()
        if signing_key is not None:
            assert len(signing_key) == 32
            for s in (self.mav.signing, self._rx_signing):
                s.secret_key = signing_key
                s.timestamp = signing_timestamp_now()
            self.mav.signing.sign_outgoing = True
        self._stream_dec = self._decoder()  # serial: one stream decoder
        self.v2 = not self.px4 or signing_key is not None

        # vehicle
        self.armed = False
        self.custom_mode = px4_custom_mode("AUTO.LOITER") if self.px4 else ARDU_MODES["STABILIZE"]
        self.pos = [0.0, 0.0, 0.0]  # NED m
        self.vel = [0.0, 0.0, 0.0]
        self.yaw = 0.0
        self.yaw_rate = 0.0
        self.takeoff_alt: float | None = None
        self.home = (47.397742, 8.545594, 488.0)

        # records
        self.lock = threading.RLock()
        self.received: list[Rx] = []
        self.commands: list[Rx] = []
        self.setpoints: list[Setpoint] = []
        self.sent: list[tuple[float, bytes]] = []
        self.rejected = 0  # frames dropped: bad signature / unsigned while signing
        self.bad = 0  # other undecodable data

        self._later: list[tuple[float, object]] = []
        self._stop = threading.Event()
        self._thread = None
        self._t0 = time.monotonic()

    # ---- public ------------------------------------------------------------------------------------

    def start(self) -> "FakeFCU":
        self._thread = threading.Thread(target=self._run, name=f"fake_fcu_{self.flavour}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread:
            self._thread.join(5)
        if self.sock:
            self.sock.close()

    @property
    def mode(self) -> str:
        if self.px4:
            return px4_mode_name(self.custom_mode) or f"?{self.custom_mode:#x}"
        for name, num in ARDU_MODES.items():
            if num == self.custom_mode:
                return name
        return f"?{self.custom_mode}"

    def set_mode_local(self, name: str) -> None:
        """Switch mode as if the pilot did (no ack)."""
        with self.lock:
            self._enter_mode(px4_custom_mode(name) if self.px4 else ARDU_MODES[name])

    def send(self, msg) -> None:
        with self.lock:
            self._send(msg)

    def wait(self, pred, timeout_s: float, poll_s: float = 0.01) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self.lock:
                if pred():
                    return True
            time.sleep(poll_s)
        with self.lock:
            return bool(pred())

    def messages(self, type_: str, since: float = 0.0) -> list[Rx]:
        with self.lock:
            return [r for r in self.received if r.t >= since and r.msg.get_type() == type_]

    def setpoints_since(self, t: float) -> list[Setpoint]:
        with self.lock:
            return [s for s in self.setpoints if s.t >= t]

    # ---- link --------------------------------------------------------------------------------------

    def _decoder(self):
        d = mav.MAVLink(None)
        d.robust_parsing = True
        d.signing = self._rx_signing
        return d

    def _send(self, msg) -> None:
        buf = msg.pack(self.mav, force_mavlink1=not self.v2)
        self.mav.seq = (self.mav.seq + 1) % 256
        try:
            if self.sock is not None:
                if self.peer is None:
                    return
                self.sock.sendto(buf, self.peer)
            else:
                os.write(self.serial_fd, buf)
        except (BlockingIOError, OSError):
            return  # a full pty / unreachable peer drops the frame, as a real link would
        self.sent.append((time.monotonic(), buf))

    def _poll(self, timeout_s: float) -> None:
        fd = self.sock if self.sock is not None else self.serial_fd
        try:
            r, _, _ = select.select([fd], [], [], timeout_s)
        except (OSError, ValueError):
            time.sleep(timeout_s)
            return
        if not r:
            return
        for _ in range(64):
            try:
                if self.sock is not None:
                    data, addr = self.sock.recvfrom(65535)
                    # each datagram on its own, like a MAVLink UDP endpoint should
                    self._handle_bytes(data, self._decoder(), addr)
                else:
                    data = os.read(self.serial_fd, 4096)
                    if not data:
                        return
                    self._handle_bytes(data, self._stream_dec, None)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # pty without a reader (EIO): nothing to read yet
                time.sleep(0.01)
                return

    def _handle_bytes(self, data: bytes, dec, addr) -> None:
        msgs = dec.parse_buffer(data) or []
        now = time.monotonic()
        good = False
        with self.lock:
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    if "signature" in str(getattr(m, "reason", "")).lower():
                        self.rejected += 1
                    else:
                        self.bad += 1
                    continue
                raw = bytes(m.get_msgbuf())
                version = 2 if raw[0] == mav.PROTOCOL_MARKER_V2 else 1
                signed = version == 2 and bool(raw[2] & mav.MAVLINK_IFLAG_SIGNED)
                rx = Rx(now, m, version, signed, raw)
                self.received.append(rx)
                good = True
                if version == 2 and not self.v2:
                    self.v2 = True  # PX4: heard MAVLink 2, speaks it from now on
                self._on_message(rx)
            if good and addr is not None:
                self.peer = addr

    # ---- behaviour ---------------------------------------------------------------------------------

    def _ack(self, command: int, result: int, to) -> None:
        ack = self.mav.command_ack_encode(command, result, 0, 0, to[0], to[1])
        if self.ack_delay_s > 0:
            self._later.append((time.monotonic() + self.ack_delay_s, ack))
        else:
            self._send(ack)

    def _text(self, severity: int, text: str) -> None:
        self._send(self.mav.statustext_encode(severity, text.encode()[:50]))

    def _for_me(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.sysid) and target_component in (0, self.compid)

    def _on_message(self, rx: Rx) -> None:
        m = rx.msg
        t = m.get_type()
        if t == "SET_POSITION_TARGET_LOCAL_NED":
            self.setpoints.append(Setpoint(rx.t, m.target_system, m.target_component, m.coordinate_frame, m.type_mask,
                                           m.vx, m.vy, m.vz, m.yaw_rate, rx.src, m.to_dict()))
        elif t == "COMMAND_LONG" and self._for_me(m.target_system, m.target_component):
            self.commands.append(rx)
            if m.command not in self.silent_commands:
                self._command(m, rx.src)
        elif t == "SET_MODE" and m.target_system in (0, self.sysid):
            if self.px4:
                name = px4_mode_name(m.custom_mode)
                self._ack(mav.MAV_CMD_DO_SET_MODE, self._px4_set_mode(name), rx.src)
            else:
                ok = m.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and m.custom_mode in ARDU_SETTABLE
                if ok:
                    self._enter_mode(m.custom_mode)
                self._ack(11, mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_FAILED, rx.src)

    def _command(self, m, src) -> None:
        c = m.command
        if c == mav.MAV_CMD_DO_SET_MODE:
            if self.px4:
                name = px4_mode_name((int(m.param2) << 16) | (int(m.param3) << 24))
                result = self._px4_set_mode(name) if int(m.param1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else mav.MAV_RESULT_DENIED
            else:
                mode = int(m.param2)
                ok = int(m.param1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and mode in ARDU_SETTABLE
                if ok:
                    self._enter_mode(mode)
                result = mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_FAILED
        elif c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm(m.param1 >= 0.5)
        elif c == mav.MAV_CMD_NAV_TAKEOFF:
            result = self._takeoff(m.param7)
        elif c == mav.MAV_CMD_NAV_LAND:
            self._enter_mode(px4_custom_mode("AUTO.LAND") if self.px4 else ARDU_MODES["LAND"])
            result = mav.MAV_RESULT_ACCEPTED
        elif c in (mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAV_CMD_REQUEST_MESSAGE):
            result = mav.MAV_RESULT_ACCEPTED
        else:
            result = mav.MAV_RESULT_UNSUPPORTED
        self._ack(c, result, src)

    def _refused(self) -> int:
        return mav.MAV_RESULT_TEMPORARILY_REJECTED if self.px4 else mav.MAV_RESULT_FAILED

    def _arm(self, arm: bool) -> int:
        if not arm:
            if self.armed:
                self.armed = False
                self._text(mav.MAV_SEVERITY_INFO, "Disarmed by external command" if self.px4 else "Disarming motors")
            return mav.MAV_RESULT_ACCEPTED
        ok = (self.mode in PX4_ARMABLE) if self.px4 else (self.custom_mode in ARDU_ARMABLE)
        if self.px4 and self.mode == "OFFBOARD" and not self._offboard_stream_ok():
            ok = False
        if not ok:
            self._text(mav.MAV_SEVERITY_CRITICAL, f"Arming denied: mode {self.mode}" if self.px4 else "Arm: Mode not armable")
            return self._refused()
        if not self.armed:
            self.armed = True
            self._text(mav.MAV_SEVERITY_INFO, "Armed by external command" if self.px4 else "Arming motors")
        return mav.MAV_RESULT_ACCEPTED

    def _takeoff(self, alt: float) -> int:
        if not self.armed or not (alt > 0) or (not self.px4 and self.custom_mode != ARDU_MODES["GUIDED"]):
            return self._refused()
        self.takeoff_alt = float(alt)
        if self.px4:
            self._enter_mode(px4_custom_mode("AUTO.TAKEOFF"))
        self._text(mav.MAV_SEVERITY_INFO, f"Takeoff to {alt:.1f} m")
        return mav.MAV_RESULT_ACCEPTED

    def _offboard_stream_ok(self) -> bool:
        now = time.monotonic()
        recent = [s.t for s in self.setpoints if now - s.t <= 1.0]
        return len(recent) >= 3 and now - recent[-1] < 0.5

    def _px4_set_mode(self, name: str | None) -> int:
        if name is None or name not in PX4_SETTABLE:
            return mav.MAV_RESULT_DENIED
        if name == "OFFBOARD" and not self._offboard_stream_ok():
            self._text(mav.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available")
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        self._enter_mode(px4_custom_mode(name))
        return mav.MAV_RESULT_ACCEPTED

    def _enter_mode(self, custom_mode: int) -> None:
        if custom_mode != self.custom_mode:
            self.custom_mode = custom_mode
            self._text(mav.MAV_SEVERITY_INFO, f"Mode {self.mode}")

    def _base_mode(self) -> int:
        b = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            b |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if self.px4:
            name = self.mode
            if name.startswith("AUTO") or name == "OFFBOARD":
                b |= mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
            elif name in ("POSCTL", "ALTCTL"):
                b |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED | (mav.MAV_MODE_FLAG_GUIDED_ENABLED if name == "POSCTL" else 0)
            else:
                b |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        else:
            b |= mav.MAV_MODE_FLAG_STABILIZE_ENABLED
            if self.custom_mode in ARDU_GUIDED_FLAG_MODES:
                b |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        return b

    def _in_air(self) -> bool:
        return self.pos[2] < -0.1

    def _step(self, dt: float) -> None:
        now = time.monotonic()
        last = self.setpoints[-1] if self.setpoints else None
        fresh = last is not None and last.type_mask & 0b111000 == 0  # velocity fields used
        v = [0.0, 0.0, 0.0]
        wz = 0.0
        if self.px4 and self.mode == "OFFBOARD" and (last is None or now - last.t > PX4_OFFBOARD_LOSS_S):
            self._enter_mode(px4_custom_mode("AUTO.LOITER"))
            self._text(mav.MAV_SEVERITY_WARNING, "Connection to offboard control lost")
        if self.armed:
            if self.takeoff_alt is not None:
                v[2] = -1.5
                if -self.pos[2] >= self.takeoff_alt:
                    self.takeoff_alt = None
                    self._text(mav.MAV_SEVERITY_INFO, "Takeoff complete")
                    if self.px4:
                        self._enter_mode(px4_custom_mode("AUTO.LOITER"))
            elif self.mode in ("LAND", "AUTO.LAND"):
                v[2] = 1.0
                if not self._in_air():
                    self.armed = False
                    self._text(mav.MAV_SEVERITY_INFO, "Landed, disarmed")
            elif fresh and ((self.px4 and self.mode == "OFFBOARD") or
                            (not self.px4 and self.mode == "GUIDED" and self._in_air() and now - last.t < GUID_TIMEOUT_S)):
                v = [last.vx, last.vy, last.vz]
                wz = last.yaw_rate
        self.vel = v
        self.yaw_rate = wz
        for i in range(3):
            self.pos[i] += v[i] * dt
        self.pos[2] = min(self.pos[2], 0.0)
        self.yaw = (self.yaw + wz * dt + math.pi) % (2 * math.pi) - math.pi

    def _streams(self, kind: str) -> None:
        tb = int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF
        if kind == "hb":
            if self.heartbeat_enabled:
                status = mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY
                ap = mav.MAV_AUTOPILOT_PX4 if self.px4 else mav.MAV_AUTOPILOT_ARDUPILOTMEGA
                self._send(self.mav.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, ap, self._base_mode(), self.custom_mode, status))
        elif kind == "slow":
            self._send(self.mav.sys_status_encode(0, 0, 0, 100, 12600, 520, 80, 0, 0, 0, 0, 0, 0))
            if self._in_air():
                landed = mav.MAV_LANDED_STATE_TAKEOFF if self.takeoff_alt is not None else (
                    mav.MAV_LANDED_STATE_LANDING if self.mode in ("LAND", "AUTO.LAND") else mav.MAV_LANDED_STATE_IN_AIR)
            else:
                landed = mav.MAV_LANDED_STATE_ON_GROUND
            self._send(self.mav.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, landed))
        elif kind == "fast":
            x, y, z = self.pos
            self._send(self.mav.local_position_ned_encode(tb, x, y, z, *self.vel))
            self._send(self.mav.attitude_quaternion_encode(tb, math.cos(self.yaw / 2), 0.0, 0.0, math.sin(self.yaw / 2), 0.0, 0.0, self.yaw_rate))
        elif kind == "global":
            lat0, lon0, alt0 = self.home
            lat = lat0 + math.degrees(self.pos[0] / 6_378_137.0)
            lon = lon0 + math.degrees(self.pos[1] / (6_378_137.0 * math.cos(math.radians(lat0))))
            hdg = int(round(math.degrees(self.yaw) * 100)) % 36000
            self._send(self.mav.global_position_int_encode(tb, int(lat * 1e7), int(lon * 1e7), int((alt0 - self.pos[2]) * 1000),
                                                           int(-self.pos[2] * 1000), int(self.vel[0] * 100), int(self.vel[1] * 100),
                                                           int(self.vel[2] * 100), hdg))

    def _run(self) -> None:
        periods = {"hb": lambda: 1.0 / self.heartbeat_hz if self.heartbeat_hz > 0 else None, "slow": lambda: 1.0,
                   "fast": lambda: 1.0 / self.stream_hz, "global": lambda: 2.0 / self.stream_hz}
        due = {k: time.monotonic() for k in periods}
        last_step = time.monotonic()
        while not self._stop.is_set():
            self._poll(0.005)
            now = time.monotonic()
            with self.lock:
                self._step(now - last_step)
                last_step = now
                for k, period in periods.items():
                    p = period()
                    if p is not None and now >= due[k]:
                        self._streams(k)
                        due[k] = due[k] + p if due[k] + p > now else now + p
                for item in [x for x in self._later if x[0] <= now]:
                    self._later.remove(item)
                    self._send(item[1])
