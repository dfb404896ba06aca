//! Camera images as nodes receive them (`sensor_msgs/Image`), checked before use: perception and smoke_flow read frames through [`to_rgb`].
use crate::sensor_msgs::Image;

/// Pixel layouts the node accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Rgb8,
    Bgr8,
    Mono8,
}

impl Encoding {
    pub fn parse(s: &str) -> Option<Encoding> {
        match s {
            "rgb8" => Some(Encoding::Rgb8),
            "bgr8" => Some(Encoding::Bgr8),
            "mono8" | "8UC1" => Some(Encoding::Mono8),
            _ => None,
        }
    }

    pub fn channels(self) -> usize {
        match self {
            Encoding::Rgb8 | Encoding::Bgr8 => 3,
            Encoding::Mono8 => 1,
        }
    }
}

/// Why an image was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    #[error("image encoding '{0}' is not supported: send rgb8, bgr8 or mono8")]
    Encoding(String),
    #[error("image is {width}x{height}: both sides must be at least 1 and at most 16384")]
    Size { width: u32, height: u32 },
    #[error("image step {step} is less than width x channels = {min}")]
    Step { step: u32, min: usize },
    #[error("image data has {got} bytes, step x height = {expected}")]
    DataLength { got: usize, expected: usize },
}

/// Largest side accepted (a guard against absurd sizes, far above any camera here).
const MAX_SIDE: u32 = 16_384;

/// A checked image: packed RGB, row-major, `width * height * 3` bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl RgbImage {
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// Check `img` and convert it to packed RGB (BGR swapped, mono replicated, row padding dropped).
pub fn to_rgb(img: &Image) -> Result<RgbImage, ImageError> {
    let enc = Encoding::parse(&img.encoding).ok_or_else(|| ImageError::Encoding(img.encoding.clone()))?;
    if img.width == 0 || img.height == 0 || img.width > MAX_SIDE || img.height > MAX_SIDE {
        return Err(ImageError::Size { width: img.width, height: img.height });
    }
    let (w, h, c) = (img.width as usize, img.height as usize, enc.channels());
    let min = w * c;
    if (img.step as usize) < min {
        return Err(ImageError::Step { step: img.step, min });
    }
    let expected = img.step as usize * h;
    if img.data.len() != expected {
        return Err(ImageError::DataLength { got: img.data.len(), expected });
    }
    let mut data = Vec::with_capacity(w * h * 3);
    for row in img.data.chunks_exact(img.step as usize) {
        let row = &row[..min];
        match enc {
            Encoding::Rgb8 => data.extend_from_slice(row),
            Encoding::Bgr8 => row.chunks_exact(3).for_each(|p| data.extend_from_slice(&[p[2], p[1], p[0]])),
            Encoding::Mono8 => row.iter().for_each(|&v| data.extend_from_slice(&[v, v, v])),
        }
    }
    Ok(RgbImage { width: w, height: h, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
        Image { encoding: encoding.into(), width: w, height: h, step, data, ..Default::default() }
    }

    #[test]
    fn encodings_and_padding() {
        // 2x2 bgr8 with 2 bytes of row padding
        let bgr = img("bgr8", 2, 2, 8, vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0]);
        let r = to_rgb(&bgr).unwrap();
        assert_eq!(r.data, [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        assert_eq!(r.pixel(1, 1), [12, 11, 10]);
        let mono = to_rgb(&img("mono8", 2, 1, 2, vec![7, 9])).unwrap();
        assert_eq!(mono.data, [7, 7, 7, 9, 9, 9]);
        let rgb = to_rgb(&img("rgb8", 1, 1, 3, vec![1, 2, 3])).unwrap();
        assert_eq!(rgb.data, [1, 2, 3]);
    }

    #[test]
    fn bad_images_are_named() {
        assert_eq!(to_rgb(&img("rgba8", 1, 1, 4, vec![0; 4])), Err(ImageError::Encoding("rgba8".into())));
        assert!(matches!(to_rgb(&img("rgb8", 0, 1, 0, vec![])), Err(ImageError::Size { .. })));
        assert_eq!(to_rgb(&img("rgb8", 2, 1, 5, vec![0; 5])), Err(ImageError::Step { step: 5, min: 6 }));
        assert_eq!(to_rgb(&img("rgb8", 2, 2, 6, vec![0; 11])), Err(ImageError::DataLength { got: 11, expected: 12 }));
        let e = to_rgb(&img("yuv422", 1, 1, 2, vec![0; 2])).unwrap_err().to_string();
        assert!(e.contains("yuv422") && e.contains("rgb8"), "{e}");
    }
}
