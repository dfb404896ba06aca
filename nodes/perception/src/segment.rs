//! The in-plume measurement from segmentation (DESIGN §3, §4): the "denser smoke" instance is the
//! largest mask whose area reaches a threshold (the authors ignore segments under ~200 px); its
//! centroid is the mean of its pixel centres, normalised to the image, and the errors are
//! eh = cx − 0.5 (right positive) and ev = 0.5 − cy (up positive), as `plume_tracking::segment`
//! defines them for perception and the simulator alike. The mask the DRL policy reads is
//! that instance, resized to 320 x 320 (nearest neighbour), 0/255.
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;

use crate::decode::Mask;

/// The authors' minimum segment area, px (DESIGN §4).
pub const DEFAULT_MIN_AREA_PX: usize = 200;
/// Side of the mask the policy reads (DESIGN §3).
pub const POLICY_MASK_SIDE: usize = 320;

/// The chosen instance: its mask (image resolution) and confidence.
pub struct Chosen<'a> {
    pub mask: &'a Mask,
    pub confidence: f32,
}

/// The index of the largest segment whose area (px of the image) is at least `min_area_px`; on a
/// tie, the first (the most confident, as decoding orders them).
pub fn choose(areas: &[usize], min_area_px: usize) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &a) in areas.iter().enumerate() {
        if a >= min_area_px && best.is_none_or(|b| a > areas[b]) {
            best = Some(i);
        }
    }
    best
}

/// `smoke/segment` for the chosen instance (or an invalid one when there is none).
pub fn segment_msg(chosen: Option<&Chosen<'_>>, width: usize, height: usize, stamp: Time, frame_id: &str) -> SmokeSegment {
    let header = Header { stamp, frame_id: frame_id.to_owned() };
    let base = SmokeSegment { header, image_width: width as u32, image_height: height as u32, ..SmokeSegment::default() };
    let Some(c) = chosen else { return base };
    let seg = plume_tracking::segment::of_mask(&c.mask.data, c.mask.width, c.mask.height, 1);
    SmokeSegment {
        valid: seg.valid,
        area_px: seg.area_px,
        area_fraction: (seg.area_px as f64 / (width * height) as f64) as f32,
        centroid_x: seg.cx as f32,
        centroid_y: seg.cy as f32,
        eh: seg.eh() as f32,
        ev: seg.ev() as f32,
        confidence: c.confidence,
        ..base
    }
}

/// `smoke/mask`: the chosen instance (all zero when none) as mono8 0/255, `side` x `side`.
pub fn mask_image(chosen: Option<&Chosen<'_>>, side: usize, stamp: Time, frame_id: &str) -> Image {
    let mut data = vec![0u8; side * side];
    if let Some(c) = chosen {
        for y in 0..side {
            let sy = ((y as f64 + 0.5) * c.mask.height as f64 / side as f64) as usize;
            for x in 0..side {
                let sx = ((x as f64 + 0.5) * c.mask.width as f64 / side as f64) as usize;
                if c.mask.data[sy.min(c.mask.height - 1) * c.mask.width + sx.min(c.mask.width - 1)] {
                    data[y * side + x] = 255;
                }
            }
        }
    }
    Image {
        header: Header { stamp, frame_id: frame_id.to_owned() },
        height: side as u32,
        width: side as u32,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: side as u32,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(w: usize, h: usize, x0: usize, y0: usize, x1: usize, y1: usize) -> Mask {
        let mut data = vec![false; w * h];
        for y in y0..y1 {
            for x in x0..x1 {
                data[y * w + x] = true;
            }
        }
        Mask { width: w, height: h, data }
    }

    #[test]
    fn largest_valid_segment_and_its_errors() {
        // 100x100: a 10x10 (100 px, under the threshold), a 20x30 (600 px) upper right, a 15x15 (225 px)
        let masks = [(rect(100, 100, 0, 0, 10, 10), 0.9), (rect(100, 100, 70, 10, 90, 40), 0.6), (rect(100, 100, 40, 60, 55, 75), 0.8)];
        let areas: Vec<usize> = masks.iter().map(|(m, _)| m.count()).collect();
        let i = choose(&areas, DEFAULT_MIN_AREA_PX).unwrap();
        assert_eq!(i, 1);
        let c = Chosen { mask: &masks[i].0, confidence: masks[i].1 };
        let s = segment_msg(Some(&c), 100, 100, Time::default(), "camera_optical_frame");
        assert!(s.valid);
        assert_eq!(s.area_px, 600);
        assert!((s.area_fraction - 0.06).abs() < 1e-6);
        // pixel centres: mean of x 70.5..89.5 = 80, of y 10.5..39.5 = 25
        assert!((s.centroid_x - 0.8).abs() < 1e-6 && (s.centroid_y - 0.25).abs() < 1e-6);
        assert!((s.eh - 0.3).abs() < 1e-6 && (s.ev - 0.25).abs() < 1e-6, "right and up positive");
        assert_eq!(s.confidence, 0.6);
        assert!(choose(&areas[..1], DEFAULT_MIN_AREA_PX).is_none());
        assert_eq!(choose(&[300, 500, 500], DEFAULT_MIN_AREA_PX), Some(1), "a tie goes to the first");
        let none = segment_msg(None, 100, 100, Time::default(), "f");
        assert!(!none.valid && none.area_px == 0 && none.image_width == 100);
        let img = mask_image(Some(&c), POLICY_MASK_SIDE, Time::default(), "f");
        assert_eq!((img.width, img.height, img.step, img.encoding.as_str()), (320, 320, 320, "mono8"));
        let on = img.data.iter().filter(|&&v| v == 255).count();
        assert_eq!(on, 64 * 96, "20x30 of 100x100 is 64x96 of 320x320");
        assert!(img.data.iter().all(|&v| v == 0 || v == 255));
        assert!(mask_image(None, 320, Time::default(), "f").data.iter().all(|&v| v == 0));
    }
}
