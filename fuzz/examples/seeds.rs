//! Writes the fuzz targets' seed inputs to fuzz/seeds/<target>/ (valid inputs the fuzzers start
//! from): `cargo run -p plume_fuzz --example seeds`.
use std::path::Path;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MavHeader, MavlinkVersion};
use mavlink_wire::frame::{encode_command_ack, encode_message};
use plume_interfaces::{cdr_from_json, registered_types, sample_json};

fn write(target: &str, name: &str, data: &[u8]) -> anyhow::Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("seeds").join(target);
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join(name), data)?;
    Ok(())
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn main() -> anyhow::Result<()> {
    // mavlink: an ArduCopter heartbeat in GUIDED, a position, an ack, and the three in one datagram
    let fcu = MavHeader { system_id: 1, component_id: 1, sequence: 7 };
    let hb = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 4,
        mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    let pos = apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA { time_boot_ms: 1000, x: 1.0, y: 2.0, z: -4.0, vx: 0.5, vy: 0.0, vz: 0.0 });
    let hb2 = encode_message(MavlinkVersion::V2, fcu, &hb, None)?;
    let hb1 = encode_message(MavlinkVersion::V1, fcu, &hb, None)?;
    let pos2 = encode_message(MavlinkVersion::V2, fcu, &pos, None)?;
    let ack = encode_command_ack(MavlinkVersion::V2, fcu, 11, apm::MavResult::MAV_RESULT_ACCEPTED, None)?;
    write("mavlink", "heartbeat_v2", &hb2)?;
    write("mavlink", "heartbeat_v1", &hb1)?;
    write("mavlink", "local_position", &pos2)?;
    write("mavlink", "set_mode_ack", &ack)?;
    write("mavlink", "three_frames", &[hb2.clone(), pos2.clone(), ack.clone()].concat())?;
    write("mavlink", "garbage_then_frame", &[&[0xFD, 0x20, 0xFE, 0x00, 0x55][..], &hb2].concat())?;
    // cdr: a sample of every registered type
    for (i, t) in registered_types().iter().enumerate() {
        let bytes = cdr_from_json(t, &sample_json(t, 1)?)?;
        let index = u16::try_from(i)?.to_le_bytes();
        write("cdr", &t.replace('/', "_"), &[&index[..], &bytes].concat())?;
    }
    // ros_args: what the launch scripts pass, and a parameter file
    write("ros_args", "launch", b"-r\0__ns:=/drone1\0-r\0__node:=bridge\0-p\0fcu_url:=udp://127.0.0.1:14550@127.0.0.1:14555\0--params-file\0params/mavlink_bridge.yaml\0--log-level\0debug")?;
    write(
        "ros_args",
        "params_file",
        b"/**/node:\n  ros__parameters:\n    rate_hz: 3.0\n    name: \"x\"\n    gains: [1.0, 2.5]\n    nested:\n      flag: true\n",
    )?;
    // yolo: a segmentation layout (2 anchors, 1 class, 32 coefficients, 8x8 prototypes) with
    // one confident box, and a detection layout with one
    let header_seg = [1u8, 0, 32, 7, 7, 1, 1, 0x80, 0x02, 0xE0, 0x01];
    let params = [64u8, 178]; // 0.25, 0.7
    let mut out0 = vec![0.0f32; (4 + 1 + 32) * 2];
    for (r, v) in [(0, 30.0), (1, 30.0), (2, 20.0), (3, 20.0), (4, 0.9)] {
        out0[r * 2] = v;
    }
    for k in 0..32 {
        out0[(5 + k) * 2] = 0.1;
    }
    let protos = vec![1.0f32; 32 * 8 * 8];
    write("yolo", "segment", &[&header_seg[..], &params, &[100], &f32s(&out0), &f32s(&protos), &[32, 200, 0]].concat())?;
    let header_det = [0u8, 0, 0, 0, 0, 1, 1, 0x80, 0x02, 0xE0, 0x01];
    write("yolo", "detect", &[&header_det[..], &params, &[100], &f32s(&[30.0, 30.0, 20.0, 20.0, 0.9])].concat())?;
    // image: 4x2 rgb8 and mono8 frames
    let rgb: Vec<u8> = (0..24).collect();
    write("image", "rgb8", &[&[4, 0, 2, 0, 6, 0, 0, 0][..], &rgb].concat())?;
    write("image", "mono8", &[&[4, 0, 2, 0, 2, 0, 2, 0][..], &rgb[..8]].concat())?;
    Ok(())
}
