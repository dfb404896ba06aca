//! Pyramidal Lucas–Kanade (Bouguet's formulation, as OpenCV's `calcOpticalFlowPyrLK`): each
//! point's displacement is found on the coarsest level first and refined level by level, each
//! level by Newton steps on the window's brightness-constancy error.
use crate::pyramid::Pyramid;

/// Settings of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LkParams {
    /// Half the window's side, px: 7 is a 15 x 15 window (OpenCV's default is 21 x 21; the cost
    /// of a point grows with the window's area).
    pub window_radius: usize,
    pub max_iterations: usize,
    /// A level's iteration stops once a step is shorter than this, px.
    pub epsilon_px: f32,
    /// A window whose structure tensor's smaller eigenvalue, per pixel, is under this
    /// (intensity² / px²) has too little texture in some direction to be tracked: a blank field,
    /// an edge.
    pub min_eigen: f32,
    /// Tracked back from where it landed, a point must come back within this, px (forward–
    /// backward check: drops occluded and mismatched windows).
    pub max_fb_error_px: f32,
}

impl Default for LkParams {
    fn default() -> LkParams {
        LkParams { window_radius: 7, max_iterations: 20, epsilon_px: 0.01, min_eigen: 1.0, max_fb_error_px: 1.0 }
    }
}

/// Where `p` (full-resolution pixel coordinates) of `a` lies in `b`; `None` where the window is
/// too weakly textured, the point leaves the image, or the solve is singular.
pub fn track(a: &Pyramid, b: &Pyramid, p: [f32; 2], prm: &LkParams) -> Option<[f32; 2]> {
    let top = a.levels.len().min(b.levels.len()) - 1;
    let r = prm.window_radius as isize;
    let n = ((2 * r + 1) * (2 * r + 1)) as usize;
    let mut ia = Vec::with_capacity(n);
    let mut ix = Vec::with_capacity(n);
    let mut iy = Vec::with_capacity(n);
    let mut guess = [0.0f32; 2];
    for l in (0..=top).rev() {
        let scale = (1u32 << l) as f32;
        let (px, py) = (p[0] / scale, p[1] / scale);
        let (la, lb) = (&a.levels[l], &b.levels[l]);
        ia.clear();
        ix.clear();
        iy.clear();
        let (mut gxx, mut gxy, mut gyy) = (0.0f32, 0.0f32, 0.0f32);
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (px + dx as f32, py + dy as f32);
                let (gx, gy) = (la.gx.sample(x, y), la.gy.sample(x, y));
                ia.push(la.image.sample(x, y));
                ix.push(gx);
                iy.push(gy);
                gxx += gx * gx;
                gxy += gx * gy;
                gyy += gy * gy;
            }
        }
        let det = gxx * gyy - gxy * gxy;
        let min_eig = 0.5 * ((gxx + gyy) - ((gxx - gyy).powi(2) + 4.0 * gxy * gxy).sqrt()) / n as f32;
        if min_eig < prm.min_eigen || det <= f32::EPSILON {
            return None;
        }
        let mut d = guess;
        let (w, h) = (lb.image.width as f32, lb.image.height as f32);
        for _ in 0..prm.max_iterations {
            let (mut bx, mut by) = (0.0f32, 0.0f32);
            let mut k = 0;
            for dy in -r..=r {
                for dx in -r..=r {
                    let e = ia[k] - lb.image.sample(px + d[0] + dx as f32, py + d[1] + dy as f32);
                    bx += e * ix[k];
                    by += e * iy[k];
                    k += 1;
                }
            }
            let step = [(gyy * bx - gxy * by) / det, (gxx * by - gxy * bx) / det];
            d = [d[0] + step[0], d[1] + step[1]];
            let (qx, qy) = (px + d[0], py + d[1]);
            if !(qx.is_finite() && qy.is_finite()) || qx < 0.0 || qy < 0.0 || qx > w - 1.0 || qy > h - 1.0 {
                return None;
            }
            if step[0].hypot(step[1]) < prm.epsilon_px {
                break;
            }
        }
        guess = if l > 0 { [2.0 * d[0], 2.0 * d[1]] } else { d };
    }
    Some([p[0] + guess[0], p[1] + guess[1]])
}

/// Each point's displacement from `a` to `b`, px, where it is tracked both ways within
/// `max_fb_error_px`.
pub fn displacements(a: &Pyramid, b: &Pyramid, points: &[[f32; 2]], prm: &LkParams) -> Vec<Option<[f32; 2]>> {
    points
        .iter()
        .map(|&p| {
            let q = track(a, b, p, prm)?;
            let back = track(b, a, q, prm)?;
            ((back[0] - p[0]).hypot(back[1] - p[1]) <= prm.max_fb_error_px).then_some([q[0] - p[0], q[1] - p[1]])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pyramid::Gray;
    use crate::synthetic::Texture;

    #[test]
    fn a_textured_shift_is_found_to_a_tenth_of_a_pixel() {
        let t = Texture::new(3, 12.0);
        for shift in [[3.0f32, -2.0], [-7.5, 4.25], [12.0, 9.0]] {
            let a = Pyramid::new(t.render(160, 120, [0.0, 0.0]), 3, 16);
            let b = Pyramid::new(t.render(160, 120, shift), 3, 16);
            let d = displacements(&a, &b, &[[80.0, 60.0], [60.0, 50.0], [100.0, 70.0]], &LkParams::default());
            for v in d {
                let v = v.expect("tracked");
                assert!((v[0] - shift[0]).abs() < 0.1 && (v[1] - shift[1]).abs() < 0.1, "{v:?} for {shift:?}");
            }
        }
    }

    #[test]
    fn a_blank_window_is_not_tracked() {
        let blank = Pyramid::new(Gray::new(64, 64, vec![128.0; 64 * 64]), 3, 8);
        assert_eq!(track(&blank, &blank, [32.0, 32.0], &LkParams::default()), None);
    }

    #[test]
    fn a_point_that_does_not_come_back_is_dropped() {
        // b is another texture altogether: whatever a window lands on, tracking back misses
        let a = Pyramid::new(Texture::new(1, 10.0).render(96, 96, [0.0, 0.0]), 3, 12);
        let b = Pyramid::new(Texture::new(2, 10.0).render(96, 96, [0.0, 0.0]), 3, 12);
        let pts: Vec<[f32; 2]> = (0..25).map(|i| [20.0 + 14.0 * (i % 5) as f32, 20.0 + 14.0 * (i / 5) as f32]).collect();
        let kept = displacements(&a, &b, &pts, &LkParams::default()).into_iter().flatten().count();
        assert!(kept <= 3, "{kept} of 25 points survived the forward-backward check");
    }
}
