//! Ultralytics' `LetterBox` (as `ultralytics/data/augment.py` does it for a fixed-size export:
//! `auto=False`, `scaleup=True`, centred): resize keeping the aspect ratio with bilinear
//! interpolation, pad with grey 114 to the model's size, then RGB, NCHW, divided by 255 — and the
//! geometry to map boxes and masks back (`ultralytics.utils.ops.scale_boxes`, `scale_image`).
use plume_interfaces::image::RgbImage;

/// Ultralytics' padding colour.
pub const PAD_VALUE: u8 = 114;

/// Python's `round()`: half to even (ultralytics computes sizes and padding with it).
pub fn round_half_even(x: f64) -> f64 {
    let r = x.round();
    if (x - x.trunc()).abs() == 0.5 && r % 2.0 != 0.0 {
        r - x.signum()
    } else {
        r
    }
}

/// Where the image sits in the model input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    /// Model input size.
    pub input_w: usize,
    pub input_h: usize,
    /// Original image size.
    pub image_w: usize,
    pub image_h: usize,
    /// Scale from original to input pixels.
    pub gain: f64,
    /// Resized image size inside the input.
    pub resized_w: usize,
    pub resized_h: usize,
    /// Padding left and top, px.
    pub pad_left: usize,
    pub pad_top: usize,
}

impl Letterbox {
    /// The geometry of fitting an `image_w` x `image_h` image into `input_w` x `input_h`.
    pub fn new(image_w: usize, image_h: usize, input_w: usize, input_h: usize) -> Letterbox {
        let gain = (input_h as f64 / image_h as f64).min(input_w as f64 / image_w as f64);
        let resized_w = (round_half_even(image_w as f64 * gain) as usize).clamp(1, input_w);
        let resized_h = (round_half_even(image_h as f64 * gain) as usize).clamp(1, input_h);
        let dw = (input_w - resized_w) as f64 / 2.0;
        let dh = (input_h - resized_h) as f64 / 2.0;
        Letterbox {
            input_w,
            input_h,
            image_w,
            image_h,
            gain,
            resized_w,
            resized_h,
            pad_left: round_half_even(dw - 0.1) as usize,
            pad_top: round_half_even(dh - 0.1) as usize,
        }
    }

    /// A box (x1, y1, x2, y2) in input pixels → original image pixels, clipped to the image
    /// (`scale_boxes`: its padding is `round((in - img * gain) / 2 - 0.1)`, as here).
    pub fn box_to_image(&self, b: [f32; 4]) -> [f32; 4] {
        let g = self.gain as f32;
        let (px, py) = (self.pad_left as f32, self.pad_top as f32);
        let (w, h) = (self.image_w as f32, self.image_h as f32);
        [((b[0] - px) / g).clamp(0.0, w), ((b[1] - py) / g).clamp(0.0, h), ((b[2] - px) / g).clamp(0.0, w), ((b[3] - py) / g).clamp(0.0, h)]
    }

    /// The model input for `img`: 3 x input_h x input_w floats, RGB, in [0, 1].
    pub fn input(&self, img: &RgbImage) -> Vec<f32> {
        let plane = self.input_w * self.input_h;
        let mut out = vec![PAD_VALUE as f32 / 255.0; 3 * plane];
        let sx = img.width as f64 / self.resized_w as f64;
        let sy = img.height as f64 / self.resized_h as f64;
        // bilinear with half-pixel centres, as cv2.INTER_LINEAR
        let taps = |dst: usize, scale: f64, n: usize| {
            let s = ((dst as f64 + 0.5) * scale - 0.5).max(0.0);
            let i0 = (s.floor() as usize).min(n - 1);
            let i1 = (i0 + 1).min(n - 1);
            (i0, i1, (s - i0 as f64).clamp(0.0, 1.0) as f32)
        };
        let xs: Vec<_> = (0..self.resized_w).map(|x| taps(x, sx, img.width)).collect();
        let level: [f32; 256] = std::array::from_fn(|v| v as f32 / 255.0);
        let row_len = img.width * 3;
        // one source row resampled along x, channels interleaved
        let resample = |y: usize, dst: &mut [f32]| {
            let src = &img.data[y * row_len..(y + 1) * row_len];
            for (d, &(x0, x1, fx)) in dst.chunks_exact_mut(3).zip(&xs) {
                let (a, b) = (&src[x0 * 3..x0 * 3 + 3], &src[x1 * 3..x1 * 3 + 3]);
                for c in 0..3 {
                    d[c] = a[c] as f32 * (1.0 - fx) + b[c] as f32 * fx;
                }
            }
        };
        let (mut top, mut bot) = (vec![0.0f32; 3 * self.resized_w], vec![0.0f32; 3 * self.resized_w]);
        for y in 0..self.resized_h {
            let (y0, y1, fy) = taps(y, sy, img.height);
            resample(y0, &mut top);
            resample(y1, &mut bot);
            let o = (y + self.pad_top) * self.input_w + self.pad_left;
            for c in 0..3 {
                let dst = &mut out[c * plane + o..c * plane + o + self.resized_w];
                for (x, d) in dst.iter_mut().enumerate() {
                    let v = top[3 * x + c] * (1.0 - fy) + bot[3 * x + c] * fy;
                    // round half up (v >= 0), without a libm call
                    *d = level[((v + 0.5) as i32).clamp(0, 255) as usize];
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_rounding() {
        assert_eq!(round_half_even(0.5), 0.0);
        assert_eq!(round_half_even(1.5), 2.0);
        assert_eq!(round_half_even(2.5), 2.0);
        assert_eq!(round_half_even(2.4), 2.0);
        assert_eq!(round_half_even(-0.5), 0.0);
        assert_eq!(round_half_even(39.9), 40.0);
    }

    #[test]
    fn geometry_of_the_camera_frame() {
        // 640x480 into 320x320: half size, 40 px of grey above and below
        let lb = Letterbox::new(640, 480, 320, 320);
        assert_eq!((lb.resized_w, lb.resized_h, lb.pad_left, lb.pad_top), (320, 240, 0, 40));
        assert_eq!(lb.box_to_image([0.0, 40.0, 320.0, 280.0]), [0.0, 0.0, 640.0, 480.0]);
        assert_eq!(lb.box_to_image([-5.0, 0.0, 10.0, 300.0]), [0.0, 0.0, 20.0, 480.0], "clipped");
        // odd padding: 100x61 into 64x64 -> 64x39, 25 px split 12 / 13 (round(12.4), round(12.6))
        let lb = Letterbox::new(100, 61, 64, 64);
        assert_eq!((lb.resized_w, lb.resized_h, lb.pad_top), (64, 39, 12));
        // upscaling is allowed (scaleup=True)
        let lb = Letterbox::new(100, 50, 640, 640);
        assert_eq!((lb.resized_w, lb.resized_h, lb.pad_top), (640, 320, 160));
    }

    #[test]
    fn input_tensor() {
        // a 4x2 image, left half red, right half blue, into 4x4: rows 0 and 3 are padding
        let mut data = Vec::new();
        for _y in 0..2 {
            for x in 0..4 {
                data.extend_from_slice(if x < 2 { &[255, 0, 0] } else { &[0, 0, 255] });
            }
        }
        let img = RgbImage { width: 4, height: 2, data };
        let lb = Letterbox::new(4, 2, 4, 4);
        assert_eq!((lb.pad_top, lb.resized_h), (1, 2));
        let t = lb.input(&img);
        assert_eq!(t.len(), 3 * 16);
        let at = |c: usize, y: usize, x: usize| t[c * 16 + y * 4 + x];
        assert_eq!(at(0, 0, 0), 114.0 / 255.0);
        assert_eq!(at(0, 1, 0), 1.0);
        assert_eq!(at(2, 1, 0), 0.0);
        assert_eq!(at(2, 2, 3), 1.0);
        assert_eq!(at(1, 3, 2), 114.0 / 255.0);
        // halving a 4x4 checker of 0/200 averages neighbours exactly (half-pixel centres)
        let mut data = Vec::new();
        for y in 0..4 {
            for x in 0..4 {
                let v = if (x + y) % 2 == 0 { 200 } else { 0 };
                data.extend_from_slice(&[v, v, v]);
            }
        }
        let t = Letterbox::new(4, 4, 2, 2).input(&RgbImage { width: 4, height: 4, data });
        assert!(t.iter().all(|&v| (v - 100.0 / 255.0).abs() < 1e-6), "{t:?}");
    }
}
