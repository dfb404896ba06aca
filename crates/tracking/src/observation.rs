//! The DRL policy's observation: a smoke mask reduced to the policy's input side, and the stack of
//! the last few reduced masks. The simulator's tracking environment (training) and the DRL
//! controller (flight, fed by `smoke/mask`) build it with these same functions, so the policy sees
//! in flight what it was trained on.

use std::collections::VecDeque;

/// Reduces a `width` × `height` row-major mask (any non-zero byte is smoke) to `side` × `side`,
/// 0/255: each output pixel is 255 when smoke covers at least half of the source area it spans
/// (area averaging, exact in integers, so a 320 → 64 reduction is the 5 × 5 block mean and any
/// other ratio weighs the source pixels a block edge cuts by the part inside). A 4:3 mask becomes
/// square as the paper's resize to 320 × 320 makes it.
///
/// Panics if `mask.len() != width * height` or a size is 0: callers check their inputs
/// (`plume_controller` refuses a malformed `smoke/mask` before it gets here).
pub fn reduce_mask(mask: &[u8], width: usize, height: usize, side: usize) -> Vec<u8> {
    assert!(width > 0 && height > 0 && side > 0, "reduce_mask: sizes must be > 0 ({width} x {height} -> {side})");
    assert_eq!(mask.len(), width * height, "reduce_mask: mask of {} px is not {width} x {height}", mask.len());
    // On one integer axis (a source pixel is `side` long, an output pixel `n`), source pixel i
    // spans [i·side, (i+1)·side) and output pixel j [j·n, (j+1)·n); their overlap is the weight.
    let spans = |n: usize| -> Vec<Vec<(usize, u64)>> {
        (0..side)
            .map(|j| {
                let (lo, hi) = (j * n, (j + 1) * n);
                (lo / side..hi.div_ceil(side).min(n))
                    .filter_map(|i| {
                        let w = hi.min((i + 1) * side).saturating_sub(lo.max(i * side));
                        (w > 0).then_some((i, w as u64))
                    })
                    .collect()
            })
            .collect()
    };
    let (xs, ys) = (spans(width), spans(height));
    // Rows first: per source row, each output column's covered weight (0..=width).
    let mut rows = vec![0u64; height * side];
    for y in 0..height {
        let src = &mask[y * width..(y + 1) * width];
        for (j, span) in xs.iter().enumerate() {
            rows[y * side + j] = span.iter().filter(|(i, _)| src[*i] != 0).map(|(_, w)| w).sum();
        }
    }
    // Then columns: the covered weight out of width × height.
    let full = (width * height) as u64;
    let mut out = vec![0u8; side * side];
    for (k, span) in ys.iter().enumerate() {
        for j in 0..side {
            let covered: u64 = span.iter().map(|(y, w)| rows[y * side + j] * w).sum();
            out[k * side + j] = if 2 * covered >= full { 255 } else { 0 };
        }
    }
    out
}

/// The last `depth` reduced masks, oldest first: the policy's input. A new episode (or a
/// controller becoming active) starts it full of copies of its first frame, as the environment's
/// reset does.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameStack {
    side: usize,
    depth: usize,
    frames: VecDeque<Vec<u8>>,
}

impl FrameStack {
    /// An empty stack of `depth` frames of `side` × `side`.
    pub fn new(side: usize, depth: usize) -> FrameStack {
        assert!(side > 0 && depth > 0, "FrameStack: side and depth must be > 0");
        FrameStack { side, depth, frames: VecDeque::with_capacity(depth + 1) }
    }

    pub fn side(&self) -> usize {
        self.side
    }
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// No frame yet (since [`FrameStack::clear`]).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn clear(&mut self) {
        self.frames.clear();
    }

    /// Adds the newest frame; into an empty stack, `depth` copies of it.
    pub fn push(&mut self, frame: Vec<u8>) {
        assert_eq!(frame.len(), self.side * self.side, "FrameStack: a frame of {} px is not {0} x {0}", self.side);
        if self.frames.is_empty() {
            for _ in 1..self.depth {
                self.frames.push_back(frame.clone());
            }
        }
        self.frames.push_back(frame);
        while self.frames.len() > self.depth {
            self.frames.pop_front();
        }
    }

    /// The newest frame.
    pub fn newest(&self) -> Option<&[u8]> {
        self.frames.back().map(Vec::as_slice)
    }

    /// The stack as one buffer, `depth` × `side` × `side`, oldest frame first (empty while the
    /// stack is).
    pub fn observation(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.depth * self.side * self.side);
        for f in &self.frames {
            out.extend_from_slice(f);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An independent oracle: the coverage of each output pixel counted on a grid of sample
    /// points, 2·w per output pixel across and 2·h down, so that source pixel edges fall between
    /// samples and the count is exact.
    fn reduce_by_sampling(mask: &[u8], w: usize, h: usize, side: usize) -> Vec<u8> {
        let (sx, sy) = (2 * w, 2 * h);
        let mut out = vec![0u8; side * side];
        for k in 0..side {
            for j in 0..side {
                let mut set = 0usize;
                for a in 0..sy {
                    let y = ((k * sy + a) as f64 + 0.5) * h as f64 / (side * sy) as f64;
                    for b in 0..sx {
                        let x = ((j * sx + b) as f64 + 0.5) * w as f64 / (side * sx) as f64;
                        set += usize::from(mask[y as usize * w + x as usize] != 0);
                    }
                }
                out[k * side + j] = if 2 * set >= sx * sy { 255 } else { 0 };
            }
        }
        out
    }

    #[test]
    fn an_integer_ratio_is_the_block_majority() {
        // 10 x 10 -> 2 x 2: each output is a 5 x 5 block; 13 of 25 set is a majority, 12 is not
        let mut m = vec![0u8; 100];
        for i in 0..13 {
            m[(i / 5) * 10 + i % 5] = 255;
        }
        for i in 0..12 {
            m[(i / 5) * 10 + 5 + i % 5] = 1;
        }
        assert_eq!(reduce_mask(&m, 10, 10, 2), vec![255, 0, 0, 0]);
    }

    #[test]
    fn any_ratio_weighs_the_cut_pixels_by_their_part_inside() {
        // a 3 px wide image to 2 px: output 0 spans source [0, 1.5); the middle pixel counts half
        assert_eq!(reduce_mask(&[255, 0, 0], 3, 1, 2)[..2], [255, 0]);
        assert_eq!(reduce_mask(&[0, 255, 0], 3, 1, 2)[..2], [0, 0], "a third of each half");
        assert_eq!(reduce_mask(&[255, 255, 0], 3, 1, 2)[..2], [255, 0], "half a pixel of the second's 1.5");
        assert_eq!(reduce_mask(&[255, 0, 0, 0], 4, 1, 2)[..2], [255, 0], "exactly half counts");
        let mut seed = 11u32;
        for (w, h, side) in [(7, 5, 3), (16, 12, 8), (9, 6, 4), (5, 5, 7)] {
            let m: Vec<u8> = (0..w * h)
                .map(|_| {
                    seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    if (seed >> 16).is_multiple_of(3) {
                        255
                    } else {
                        0
                    }
                })
                .collect();
            assert_eq!(reduce_mask(&m, w, h, side), reduce_by_sampling(&m, w, h, side), "{w} x {h} -> {side}");
        }
    }

    #[test]
    fn a_full_or_empty_mask_stays_so() {
        assert!(reduce_mask(&[255; 640 * 480], 640, 480, 64).iter().all(|&v| v == 255));
        assert!(reduce_mask(&[0; 320 * 320], 320, 320, 64).iter().all(|&v| v == 0));
    }

    #[test]
    fn the_stack_starts_full_of_its_first_frame_and_keeps_the_newest_last() {
        let mut s = FrameStack::new(2, 3);
        assert!(s.is_empty() && s.observation().is_empty());
        s.push(vec![1; 4]);
        assert_eq!(s.observation(), [1; 12]);
        s.push(vec![2; 4]);
        s.push(vec![3; 4]);
        s.push(vec![4; 4]);
        assert_eq!(s.observation(), [[2; 4], [3; 4], [4; 4]].concat());
        assert_eq!(s.newest(), Some(&[4u8; 4][..]));
        s.clear();
        s.push(vec![5; 4]);
        assert_eq!(s.observation(), [5; 12]);
    }
}
