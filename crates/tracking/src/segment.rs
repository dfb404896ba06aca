//! A smoke segment's centroid and image errors (DESIGN §3).
//!
//! Convention: pixel (x, y) covers [x, x + 1) × [y, y + 1) and stands at its centre
//! (x + 0.5, y + 0.5); the centroid is the mean of the centres of the segment's pixels, divided by
//! the image width and height, so it lies in (0, 1) with x right and y down, and a segment that
//! fills the image has its centroid at exactly (0.5, 0.5). The errors are
//! eh = cx − 0.5 (right positive) and ev = 0.5 − cy (up positive), both in image sizes.

/// The densest-smoke segment of a mask.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// The segment has at least the minimum area.
    pub valid: bool,
    pub area_px: u32,
    /// Centroid, normalised to the image (x right, y down); 0.5 when there are no pixels.
    pub cx: f64,
    pub cy: f64,
}

impl Segment {
    pub const NONE: Segment = Segment { valid: false, area_px: 0, cx: 0.5, cy: 0.5 };

    /// Horizontal error, image widths, right positive.
    pub fn eh(&self) -> f64 {
        self.cx - 0.5
    }

    /// Vertical error, image heights, up positive.
    pub fn ev(&self) -> f64 {
        0.5 - self.cy
    }
}

/// Sums over a segment's pixels, from which its area and centroid follow.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Moments {
    n: u32,
    sx: f64,
    sy: f64,
}

impl Moments {
    /// Counts pixel (x, y).
    pub fn add(&mut self, x: usize, y: usize) {
        self.n += 1;
        self.sx += x as f64 + 0.5;
        self.sy += y as f64 + 0.5;
    }

    pub fn area_px(&self) -> u32 {
        self.n
    }

    /// The segment in an image of `width` × `height` px, valid when it has at least
    /// `min_area_px` pixels (and at least one).
    pub fn segment(&self, width: usize, height: usize, min_area_px: u32) -> Segment {
        if self.n == 0 {
            return Segment::NONE;
        }
        let n = self.n as f64;
        Segment { valid: self.n >= min_area_px.max(1), area_px: self.n, cx: self.sx / n / width as f64, cy: self.sy / n / height as f64 }
    }
}

/// The segment made of every set pixel of a `width` × `height` row-major mask (one instance mask,
/// connected or not).
pub fn of_mask(mask: &[bool], width: usize, height: usize, min_area_px: u32) -> Segment {
    assert_eq!(mask.len(), width * height, "mask of {} px is not {width} x {height}", mask.len());
    let mut m = Moments::default();
    for (i, _) in mask.iter().enumerate().filter(|(_, &set)| set) {
        m.add(i % width, i / width);
    }
    m.segment(width, height, min_area_px)
}

/// The segment made of the largest 4-connected region of non-zero pixels of a `width` × `height`
/// row-major mask (on a tie, the region met first in row-major order).
pub fn largest_region(mask: &[u8], width: usize, height: usize, min_area_px: u32) -> Segment {
    assert_eq!(mask.len(), width * height, "mask of {} px is not {width} x {height}", mask.len());
    let mut seen = vec![false; width * height];
    let mut stack = Vec::new();
    let mut best = Moments::default();
    for start in 0..width * height {
        if mask[start] == 0 || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut m = Moments::default();
        while let Some(i) = stack.pop() {
            let (x, y) = (i % width, i / width);
            m.add(x, y);
            let mut visit = |j: usize| {
                if mask[j] != 0 && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < width {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - width);
            }
            if y + 1 < height {
                visit(i + width);
            }
        }
        if m.area_px() > best.area_px() {
            best = m;
        }
    }
    best.segment(width, height, min_area_px)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_mask_is_centred_and_has_no_error() {
        for (w, h) in [(1, 1), (2, 3), (640, 480), (7, 5)] {
            let s = of_mask(&vec![true; w * h], w, h, 1);
            assert_eq!((s.cx, s.cy, s.eh(), s.ev()), (0.5, 0.5, 0.0, 0.0), "{w} x {h}");
            assert_eq!(largest_region(&vec![255; w * h], w, h, 1), s);
        }
    }

    #[test]
    fn one_pixel_stands_at_its_centre() {
        let (w, h) = (4, 2);
        let mut m = vec![false; w * h];
        m[w + 3] = true;
        let s = of_mask(&m, w, h, 1);
        assert_eq!((s.area_px, s.cx, s.cy), (1, 3.5 / 4.0, 1.5 / 2.0));
        assert_eq!((s.eh(), s.ev()), (0.375, -0.25), "right and below the centre");
    }

    #[test]
    fn the_largest_region_wins_and_the_area_threshold_applies() {
        let (w, h) = (10, 8);
        let mut m = vec![0u8; w * h];
        for y in 1..3 {
            m[y * w + 8] = 255;
        }
        for y in 4..7 {
            for x in 1..4 {
                m[y * w + x] = 255;
            }
        }
        let s = largest_region(&m, w, h, 5);
        assert!(s.valid);
        assert_eq!(s.area_px, 9);
        assert!((s.cx - 2.5 / 10.0).abs() < 1e-12 && (s.cy - 5.5 / 8.0).abs() < 1e-12);
        assert!(!largest_region(&m, w, h, 10).valid, "9 px under a 10 px threshold");
        assert_eq!(largest_region(&vec![0; w * h], w, h, 1), Segment::NONE);
        let all: Vec<bool> = m.iter().map(|&v| v != 0).collect();
        assert_eq!(of_mask(&all, w, h, 1).area_px, 11, "of_mask counts every region");
    }

    #[test]
    fn diagonal_neighbours_are_separate_regions() {
        let m = [255, 0, 0, 255];
        let s = largest_region(&m, 2, 2, 1);
        assert_eq!((s.area_px, s.cx, s.cy), (1, 0.25, 0.25), "the first of two 1 px regions");
    }

    #[test]
    #[should_panic(expected = "is not 3 x 3")]
    fn a_mask_of_the_wrong_size_is_refused() {
        of_mask(&[true; 8], 3, 3, 1);
    }
}
