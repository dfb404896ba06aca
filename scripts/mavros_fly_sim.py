#!/usr/bin/env python3
"""A MAVROS user's flight script: GUIDED, arm, take off, fly east on velocity setpoints, check.

Talks only to MAVROS names (`/mavros/set_mode`, `/mavros/cmd/arming`, `/mavros/cmd/takeoff`,
`/mavros/state`, `/mavros/local_position/pose`, `/mavros/setpoint_velocity/cmd_vel`), so it flies
whatever answers them: mavlink_bridge in front of plume_sim, or real MAVROS in front of ArduCopter
SITL. Uses rclpy when it is importable (a machine with ROS 2 and mavros_msgs), else Cyclone DDS
with ROS 2 naming (scripts/plumetrack_ros) — the same bytes on the wire. (The rclpy path cannot be
run here: no ROS 2 on this machine.)

    scripts/netns.sh .venv/bin/python scripts/mavros_fly_sim.py --altitude 5 --speed 1 --seconds 3

Prints each step; exits 0 when the vehicle reached the altitude and moved east as commanded,
1 on any failure (with the reason), 2 on bad arguments. Run DDS only inside scripts/netns.sh.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path


class Failure(Exception):
    pass


# --- backends -------------------------------------------------------------------------------

class CycloneBackend:
    """Cyclone DDS with ROS 2 naming (plumetrack_ros): what rclpy on rmw_cyclonedds sends."""

    name = "Cyclone DDS (plumetrack_ros)"

    def __init__(self):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from plumetrack_ros.dds import LATCHED, SENSOR, RosParticipant, wait_matched
        from plumetrack_ros.msgdefs import from_json
        from plumetrack_ros.params import ServiceClient

        self._wait_matched, self._from_json = wait_matched, from_json
        self.part = RosParticipant()
        self.state_r = self.part.subscriber("/mavros/state", "mavros_msgs/msg/State", LATCHED)
        self.pose_r = self.part.subscriber("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", SENSOR)
        self.cmd_w = self.part.publisher("/mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", SENSOR)
        self.clients = {
            "set_mode": ServiceClient(self.part, "/mavros/set_mode", "mavros_msgs/srv/SetMode"),
            "arming": ServiceClient(self.part, "/mavros/cmd/arming", "mavros_msgs/srv/CommandBool"),
            "takeoff": ServiceClient(self.part, "/mavros/cmd/takeoff", "mavros_msgs/srv/CommandTOL"),
        }
        # ServiceClient resends an unanswered request with the same id every second (a reply can be
        # lost while the service's reply writer is still matching us); MAVROS-compatible servers
        # (mavlink_bridge) answer a resend from their cache without commanding the FCU twice.
        self.state = None
        self.pose = None

    def wait_ready(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        entities = [self.state_r, self.pose_r, self.cmd_w] + [e for c in self.clients.values() for e in (c.writer, c.reader)]
        for e in entities:
            if not self._wait_matched(e, max(0.1, end - time.monotonic())):
                raise Failure("MAVROS (or mavlink_bridge) not found on DDS: /mavros/* endpoints did not match")
        time.sleep(1.0)  # the service's reply writers match our readers a little after ours match theirs

    def spin(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while True:
            for s in self.state_r.take(N=32):
                self.state = {"connected": s.connected, "armed": s.armed, "guided": s.guided, "mode": s.mode}
            for p in self.pose_r.take(N=32):
                q = p.pose.position
                self.pose = (q.x, q.y, q.z)
            if time.monotonic() >= end:
                return
            time.sleep(min(0.01, max(0.0, end - time.monotonic())))

    def call(self, service: str, request: dict, timeout_s: float) -> dict:
        try:
            return self.clients[service].call(request, timeout_s)
        except TimeoutError as e:
            raise Failure(str(e)) from e

    def cmd_vel(self, vx: float, vy: float, vz: float, wz: float = 0.0) -> None:
        now = time.time()
        self.cmd_w.write(self._from_json("geometry_msgs/msg/TwistStamped", {
            "header": {"stamp": {"sec": int(now), "nanosec": int((now % 1) * 1e9)}, "frame_id": "map"},
            "twist": {"linear": {"x": vx, "y": vy, "z": vz}, "angular": {"x": 0.0, "y": 0.0, "z": wz}}}))

    def close(self) -> None:
        pass


class RclpyBackend:
    """rclpy with mavros_msgs (a ROS 2 machine). Not exercised here: rclpy cannot be installed."""

    name = "rclpy"

    def __init__(self):
        import rclpy
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from mavros_msgs.msg import State
        from mavros_msgs.srv import CommandBool, CommandTOL, SetMode
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.rclpy = rclpy
        self.TwistStamped, self.srv_types = TwistStamped, {"set_mode": SetMode, "arming": CommandBool, "takeoff": CommandTOL}
        rclpy.init()
        self.node = rclpy.create_node("mavros_fly_sim")
        sensor = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                            history=HistoryPolicy.KEEP_LAST, depth=5)
        latched = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             history=HistoryPolicy.KEEP_LAST, depth=1)
        self.state, self.pose = None, None
        self.node.create_subscription(State, "/mavros/state", self._on_state, latched)
        self.node.create_subscription(PoseStamped, "/mavros/local_position/pose", self._on_pose, sensor)
        self.cmd_pub = self.node.create_publisher(TwistStamped, "/mavros/setpoint_velocity/cmd_vel", sensor)
        names = {"set_mode": "/mavros/set_mode", "arming": "/mavros/cmd/arming", "takeoff": "/mavros/cmd/takeoff"}
        self.clients = {k: self.node.create_client(self.srv_types[k], n) for k, n in names.items()}

    def _on_state(self, s):
        self.state = {"connected": s.connected, "armed": s.armed, "guided": s.guided, "mode": s.mode}

    def _on_pose(self, p):
        q = p.pose.position
        self.pose = (q.x, q.y, q.z)

    def wait_ready(self, timeout_s: float) -> None:
        for c in self.clients.values():
            if not c.wait_for_service(timeout_sec=timeout_s):
                raise Failure(f"service {c.srv_name} not available")

    def spin(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while True:
            self.rclpy.spin_once(self.node, timeout_sec=max(0.0, min(0.01, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def call(self, service: str, request: dict, timeout_s: float) -> dict:
        req = self.srv_types[service].Request()
        for k, v in request.items():
            setattr(req, k, v)
        fut = self.clients[service].call_async(req)
        self.rclpy.spin_until_future_complete(self.node, fut, timeout_sec=timeout_s)
        if not fut.done():
            raise Failure(f"no reply from {service} within {timeout_s} s")
        r = fut.result()
        return {k: getattr(r, k) for k in r.get_fields_and_field_types()}

    def cmd_vel(self, vx: float, vy: float, vz: float, wz: float = 0.0) -> None:
        m = self.TwistStamped()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.header.frame_id = "map"
        m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = vx, vy, vz
        m.twist.angular.z = wz
        self.cmd_pub.publish(m)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.shutdown()


def backend():
    try:
        import rclpy  # noqa: F401
        import mavros_msgs  # noqa: F401
    except ImportError:
        return CycloneBackend()
    return RclpyBackend()


# --- the flight -----------------------------------------------------------------------------

def say(t0: float, text: str) -> None:
    print(f"[{time.monotonic() - t0:6.2f} s] {text}", flush=True)


def wait_for(ros, cond, timeout_s: float, what: str):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ros.spin(0.05)
        v = cond()
        if v:
            return v
    raise Failure(f"timed out after {timeout_s:.0f} s waiting for {what} (state {ros.state}, pose {ros.pose})")


def fly(ros, a, t0) -> None:
    say(t0, f"using {ros.name}; waiting for /mavros/*")
    ros.wait_ready(a.timeout)
    wait_for(ros, lambda: ros.state and ros.state["connected"], a.timeout, "/mavros/state connected")
    say(t0, f"connected: mode {ros.state['mode']}, armed {ros.state['armed']}")
    wait_for(ros, lambda: ros.pose, a.timeout, "/mavros/local_position/pose")
    say(t0, "pose: x %.2f y %.2f z %.2f (ENU)" % ros.pose)

    r = ros.call("set_mode", {"base_mode": 0, "custom_mode": a.mode}, a.timeout)
    if not r["mode_sent"]:
        raise Failure(f"/mavros/set_mode {a.mode}: mode_sent false")
    wait_for(ros, lambda: ros.state["mode"] == a.mode, 5, f"mode {a.mode}")
    say(t0, f"set_mode {a.mode}: accepted, state mode {ros.state['mode']}")

    r = ros.call("arming", {"value": True}, a.timeout)
    if not r["success"]:
        raise Failure(f"/mavros/cmd/arming: refused, MAV_RESULT {r['result']}")
    wait_for(ros, lambda: ros.state["armed"], 5, "armed")
    say(t0, f"armed (result {r['result']})")

    ground = ros.pose
    r = ros.call("takeoff", {"min_pitch": 0.0, "yaw": 0.0, "latitude": 0.0, "longitude": 0.0, "altitude": a.altitude}, a.timeout)
    if not r["success"]:
        raise Failure(f"/mavros/cmd/takeoff {a.altitude} m: refused, MAV_RESULT {r['result']}")
    say(t0, f"takeoff to {a.altitude:.1f} m accepted; climbing from z {ground[2]:.2f}")
    wait_for(ros, lambda: ros.pose[2] - ground[2] >= a.altitude - a.tolerance, a.timeout, f"altitude {a.altitude} m")
    ros.spin(1.0)  # settle
    start = ros.pose
    say(t0, "at altitude: x %.2f y %.2f z %.2f" % start)

    period = 1.0 / a.rate
    n = int(round(a.seconds * a.rate))
    say(t0, f"cmd_vel: {a.speed:.2f} m/s east for {a.seconds:.1f} s at {a.rate:.0f} Hz ({n} setpoints)")
    t_next = time.monotonic()
    for _ in range(n):
        ros.cmd_vel(a.speed, 0.0, 0.0)
        t_next += period
        ros.spin(max(0.0, t_next - time.monotonic()))
    ros.spin(1.5)  # setpoints stop: the bridge's watchdog zero, the vehicle brakes
    end = ros.pose
    dx, dy, dz = (end[i] - start[i] for i in range(3))
    say(t0, f"after the setpoints: x %.2f y %.2f z %.2f (moved east {dx:.2f} m, north {dy:.2f} m, up {dz:.2f} m)" % end)
    expected = a.speed * a.seconds
    if dx < 0.6 * expected:
        raise Failure(f"moved only {dx:.2f} m east for {a.speed} m/s x {a.seconds} s (expected about {expected:.1f} m)")
    if abs(dy) > 0.25 * expected + 0.5 or abs(dz) > a.tolerance + 0.5:
        raise Failure(f"drifted: north {dy:.2f} m, up {dz:.2f} m")
    last = ros.pose
    ros.spin(1.0)
    drift = math.dist(last, ros.pose)
    say(t0, f"holding: moved {drift:.2f} m in the last second")
    if drift > 0.5:
        raise Failure(f"still moving {drift:.2f} m/s after the setpoints stopped")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", default="GUIDED", help="mode to fly in (PX4: OFFBOARD needs a setpoint stream first)")
    ap.add_argument("--altitude", type=float, default=5.0, help="takeoff altitude, m above home")
    ap.add_argument("--speed", type=float, default=1.0, help="east speed, m/s")
    ap.add_argument("--seconds", type=float, default=3.0, help="how long to fly east")
    ap.add_argument("--rate", type=float, default=20.0, help="setpoint rate, Hz")
    ap.add_argument("--tolerance", type=float, default=0.3, help="altitude tolerance, m")
    ap.add_argument("--timeout", type=float, default=20.0, help="per-step timeout, s")
    a = ap.parse_args(argv)
    if not (a.altitude > 0 and a.speed > 0 and a.seconds > 0 and a.rate > 2):
        ap.error("altitude, speed and seconds must be positive, rate above 2 Hz")
    t0 = time.monotonic()
    try:
        ros = backend()
    except Exception as e:  # noqa: BLE001 - any DDS start-up failure is the script's failure
        print(f"mavros_fly_sim: FAILED: cannot start ROS: {e}", flush=True)
        return 1
    try:
        fly(ros, a, t0)
    except Failure as e:
        say(t0, f"FAILED: {e}")
        return 1
    finally:
        ros.close()
    say(t0, "OK: took off, flew east, holding")
    return 0


if __name__ == "__main__":
    sys.exit(main())
