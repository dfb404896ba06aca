//! Fuzz targets for the decoders that face the outside: MAVLink datagrams and the bridge's
//! handling of what they carry, CDR of every registered message type, `--ros-args` and
//! parameter files, YOLO output tensors, and camera image admission.
//!
//! Each target takes arbitrary bytes and must neither panic nor hang; where a property says more
//! than a crash does, the target asserts it (a failed assertion is a crash to the fuzzer):
//!
//! | target | what the bytes are | property checked besides no panic |
//! |---|---|---|
//! | `mavlink` | a datagram, then the same bytes framed as valid MAVLink messages fed to the bridge | a datagram's frames are found whole in it, in order; a stream fed at once gives the same frames; split anywhere, its frames are still the input's, in order |
//! | `cdr` | a type index, then a CDR payload | what decodes re-encodes to bytes that decode and re-encode unchanged |
//! | `ros_args` | NUL-separated arguments after `--ros-args`; the same bytes as a parameter file and a `-p` value | — |
//! | `yolo` | a model layout, an image size, thresholds in [0, 1], then the tensors' floats | every kept detection's score is over the threshold; the mask image has the asked size |
//! | `image` | a `sensor_msgs/Image`'s size, step, encoding and data | an admitted image has `width * height` RGB pixels |
//!
//! `plume_fuzz TARGET` is the AFL harness (`cargo afl build`, scripts/fuzz.sh); the unit tests
//! replay the committed seeds and regressions through every target (docs/fuzzing.md).
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};
use mavlink_bridge::bridge::{Bridge, Request};
use mavlink_bridge::params::BridgeParams;
use mavlink_wire::frame::{decode_datagram, frame_payload, StreamScanner};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::mavros_msgs::MountControl;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;
use plume_interfaces::{cdr_reencode, json_from_cdr, registered_types};
use plume_runtime::args::RosArgs;
use plume_runtime::params::{parse_params_yaml, ParamValue};
use smoke_perception::decode::{decode, DecodeParams, OutputLayout};
use smoke_perception::letterbox::Letterbox;
use smoke_perception::pipeline::{segment_outputs, SegmentFrame};

/// A fuzz target: any bytes in; panics on a defect.
pub type Target = fn(&[u8]);

/// Every target by name, as `plume_fuzz TARGET` and scripts/fuzz.sh name them.
pub const TARGETS: &[(&str, Target)] = &[("mavlink", mavlink), ("cdr", cdr), ("ros_args", ros_args), ("yolo", yolo), ("image", image)];

/// The target called `name`.
pub fn target(name: &str) -> Option<Target> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

/// Bytes read front to back; past the end every read gives zeros.
struct Input<'a> {
    data: &'a [u8],
}

impl<'a> Input<'a> {
    fn u8(&mut self) -> u8 {
        let (b, rest) = self.data.split_first().map_or((0, &[][..]), |(b, r)| (*b, r));
        self.data = rest;
        b
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn bytes(&mut self, n: usize) -> &'a [u8] {
        let (a, b) = self.data.split_at(n.min(self.data.len()));
        self.data = b;
        a
    }
    fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}

/// Each of `frames` is in `data`, whole, after the one before it.
fn in_order(data: &[u8], frames: &[mavlink_wire::frame::RawFrame], what: &str) {
    let mut from = 0;
    for f in frames {
        let at = data[from..].windows(f.bytes.len()).position(|w| w == f.bytes.as_slice());
        let at = at.unwrap_or_else(|| panic!("{what}: frame {} not in the input after byte {from}", f.msg_id));
        from += at + f.bytes.len();
    }
}

/// Message ids the bridge handles from an FCU, so that framed inputs reach its handlers
/// (an input byte picks one, or any id).
const FCU_MESSAGES: [u32; 12] = [0, 1, 30, 31, 32, 33, 74, 77, 147, 245, 253, 265];

/// MAVLink: the datagram scanner on the raw bytes, a stream scanner on them split in two, then
/// the bytes as a sequence of valid frames (ids, headers and payloads from the input, CRCs
/// right) through the bridge's FCU handler, interleaved with setpoints, mount commands, service
/// requests and ticks.
pub fn mavlink(data: &[u8]) {
    let whole = decode_datagram(data);
    in_order(data, &whole.frames, "the datagram");
    let stream = StreamScanner::new().push(data).frames;
    assert_eq!(stream, whole.frames, "a stream fed at once decodes differently from the datagram");
    // Split, a candidate cut at the split waits for its end unless a complete frame follows it
    // (StreamScanner's rule against stalls), so the frames may differ from unsplit; each must
    // still be a frame of the stream, in order.
    let split = data.first().map_or(0, |b| usize::from(*b) % (data.len() + 1));
    let mut scanner = StreamScanner::new();
    let mut split_frames = scanner.push(&data[..split]).frames;
    split_frames.extend(scanner.push(&data[split..]).frames);
    in_order(data, &split_frames, &format!("the stream split at {split}"));

    let Ok(cfg) = BridgeParams::default().config() else { panic!("the default bridge parameters are invalid") };
    let Ok(mut bridge) = Bridge::<u32>::new(cfg, 0) else { panic!("the default bridge cannot be made") };
    let mut input = Input { data };
    let mut now_ns: i64 = 1_000_000_000;
    let mut out = Vec::new();
    let mut id = 0u32;
    while !input.is_empty() {
        now_ns += i64::from(input.u8()) * 10_000_000;
        let now = Time::from_nanos(now_ns);
        match input.u8() % 8 {
            0 => bridge.on_setpoint(now, [(); 3].map(|_| f64::from(input.f32())), f64::from(input.f32()), &mut out),
            1 => {
                let m = MountControl { mode: input.u8(), pitch: input.f32(), roll: input.f32(), yaw: input.f32(), ..MountControl::default() };
                bridge.on_mount(&m, &mut out)
            }
            2 => {
                id += 1;
                let n = usize::from(input.u8() % 16);
                let req = match input.u8() % 5 {
                    0 => Request::SetMode { base_mode: input.u8(), custom_mode: String::from_utf8_lossy(input.bytes(n)).into_owned() },
                    1 => Request::Arming { value: input.u8() & 1 == 1 },
                    2 => Request::Takeoff { min_pitch: input.f32(), yaw: input.f32(), latitude: input.f32(), longitude: input.f32(), altitude: input.f32() },
                    3 => Request::Land { yaw: input.f32(), latitude: input.f32(), longitude: input.f32(), altitude: input.f32() },
                    _ => Request::Command {
                        broadcast: input.u8() & 1 == 1,
                        command: input.u16(),
                        confirmation: input.u8(),
                        params: [(); 7].map(|_| input.f32()),
                    },
                };
                bridge.on_request(id, req, now, &mut out)
            }
            3 => bridge.tick(now, &mut out),
            _ => {
                let pick = input.u8();
                let msg_id = FCU_MESSAGES.get(usize::from(pick)).copied().unwrap_or_else(|| u32::from(input.u16()));
                let header = MavHeader { system_id: u32::from(input.u8() % 3), component_id: input.u8() % 3, sequence: input.u8() };
                let version = if pick & 0x80 == 0 { MavlinkVersion::V2 } else { MavlinkVersion::V1 };
                let n = usize::from(input.u8());
                let payload = input.bytes(n);
                if let Ok(bytes) = frame_payload(version, header, msg_id, payload, MavMessage::extra_crc(msg_id), None) {
                    for f in decode_datagram(&bytes).frames {
                        bridge.on_fcu_frame(&f, now, &mut out);
                    }
                }
            }
        }
        out.clear();
    }
}

/// CDR: the first two bytes pick a registered type, the rest is its payload.
pub fn cdr(data: &[u8]) {
    let types = registered_types();
    let mut input = Input { data };
    let type_name = types[usize::from(input.u16()) % types.len()];
    let payload = input.data;
    let _ = json_from_cdr(type_name, payload);
    if let Ok(once) = cdr_reencode(type_name, payload) {
        match cdr_reencode(type_name, &once) {
            Ok(twice) => assert_eq!(once, twice, "{type_name}: a re-encoded value re-encodes differently"),
            Err(e) => panic!("{type_name}: a re-encoded value does not decode: {e}"),
        }
    }
}

/// `--ros-args` parsing, parameter files and `-p` values.
pub fn ros_args(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let args = std::iter::once("--ros-args".to_owned()).chain(text.split('\0').map(str::to_owned));
    if let Ok(a) = RosArgs::parse(args) {
        let _ = a.namespace("node");
    }
    let _ = parse_params_yaml("fuzz.yaml", &text, "/drone1/node");
    let _ = ParamValue::parse_cli(&text);
}

/// YOLO outputs: a layout (anchors, classes, mask coefficients, prototype size), an image size
/// and decoding thresholds from the first bytes, then the floats of `output0` and the prototypes
/// (zeros past the input's end); decoded, and for segmentation models made into the segment and
/// mask the node publishes.
pub fn yolo(data: &[u8]) {
    let mut input = Input { data };
    let anchors = 1 + usize::from(input.u8() % 64);
    let classes = 1 + usize::from(input.u8() % 3);
    let nm = usize::from(input.u8() % 33);
    let (ph, pw) = (1 + usize::from(input.u8() % 40), 1 + usize::from(input.u8() % 40));
    let (input_w, input_h) = (32 * (1 + usize::from(input.u8() % 10)), 32 * (1 + usize::from(input.u8() % 10)));
    let (width, height) = (1 + usize::from(input.u16() % 1280), 1 + usize::from(input.u16() % 1280));
    // thresholds as the node's parameters allow them ([0, 1]: a NaN or out-of-range value is refused there)
    let p = DecodeParams { confidence: f32::from(input.u8()) / 255.0, iou: f32::from(input.u8()) / 255.0, max_detections: usize::from(input.u8()) };
    let rows = 4 + classes + nm;
    let output0: Vec<f32> = (0..rows * anchors).map(|_| input.f32()).collect();
    let protos: Vec<f32> = (0..nm * ph * pw).map(|_| input.f32()).collect();
    let proto_shape = [1, nm, ph, pw];
    let Ok(layout) = OutputLayout::new(&[1, rows, anchors], (nm > 0).then_some(&proto_shape[..])) else {
        return;
    };
    let Ok(dets) = decode(&output0, layout, p) else { return };
    for d in &dets {
        assert!(d.score > p.confidence, "a detection scored {} kept under the threshold {}", d.score, p.confidence);
    }
    let lb = Letterbox::new(width, height, input_w, input_h);
    for d in &dets {
        let _ = d.box_image(&lb);
    }
    if nm > 0 {
        let header = Header::default();
        let frame = SegmentFrame { input_w, input_h, lb: &lb, width, height, header: &header };
        let side = 1 + usize::from(input.u8() % 64);
        if let Ok((_, mask)) = segment_outputs(&dets, &protos, [nm, ph, pw], &frame, usize::from(input.u16()), side) {
            assert_eq!((mask.width as usize, mask.height as usize, mask.data.len()), (side, side, side * side));
        }
    }
}

/// Encodings an image input names (an input byte past them takes a string from the input).
const ENCODINGS: [&str; 8] = ["rgb8", "bgr8", "mono8", "rgba8", "bgra8", "mono16", "yuv422", "16UC1"];

/// Image admission: a `sensor_msgs/Image` of any size, step, encoding and data through the
/// check every camera frame passes (`plume_interfaces::image::to_rgb`).
pub fn image(data: &[u8]) {
    let mut input = Input { data };
    let (width, height, step) = (u32::from(input.u16()), u32::from(input.u16()), u32::from(input.u16()) * 2);
    let pick = input.u8();
    let encoding = match ENCODINGS.get(usize::from(pick)) {
        Some(e) => (*e).to_owned(),
        None => {
            let n = usize::from(pick % 12);
            String::from_utf8_lossy(input.bytes(n)).into_owned()
        }
    };
    let is_bigendian = input.u8() & 1;
    let img = Image { header: Header::default(), height, width, encoding, is_bigendian, step, data: input.data.to_vec() };
    if let Ok(rgb) = plume_interfaces::image::to_rgb(&img) {
        assert_eq!((rgb.width, rgb.height, rgb.data.len()), (width as usize, height as usize, width as usize * height as usize * 3));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// Every file of `fuzz/seeds/<target>/` and `fuzz/regressions/<target>/` (inputs that once
    /// failed) through its target.
    #[test]
    fn the_seeds_and_the_regressions_pass_every_target() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        for (name, f) in TARGETS {
            let mut n = 0;
            for dir in ["seeds", "regressions"] {
                let Ok(entries) = std::fs::read_dir(root.join(dir).join(name)) else { continue };
                for e in entries.flatten() {
                    let data = std::fs::read(e.path()).unwrap();
                    f(&data);
                    n += 1;
                }
            }
            assert!(n > 0, "{name}: no seeds");
        }
    }

    #[test]
    fn empty_and_short_inputs_pass() {
        for (_, f) in TARGETS {
            for data in [&[][..], &[0], &[255; 3], &[0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0]] {
                f(data);
            }
        }
    }
}
