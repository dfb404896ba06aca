//! The camera frame: per-pixel rays and their geometry, made once per image size.

use super::*;

/// The camera pose, re-orthonormalised (the pyramid tables assume |w|² = 1 + x² + y²).
#[derive(Debug, Clone, Copy)]
pub(super) struct Frame {
    pub(super) o: [f64; 3],
    pub(super) r: [f64; 3],
    pub(super) d: [f64; 3],
    pub(super) f: [f64; 3],
    /// Camera height above the ground, m (at least `MIN_CAMERA_HEIGHT_M`).
    pub(super) h: f64,
}

impl Frame {
    pub(super) fn new(pose: &CameraPose) -> Frame {
        let f = normalize(pose.forward);
        let rr = pose.right;
        let r = normalize(sub(rr, [f[0] * dot(rr, f), f[1] * dot(rr, f), f[2] * dot(rr, f)]));
        let mut d = cross(f, r);
        if dot(d, pose.down) < 0.0 {
            d = [-d[0], -d[1], -d[2]];
        }
        let ok = f.iter().chain(r.iter()).chain(d.iter()).all(|v| v.is_finite());
        let (f, r, d) = if ok {
            (f, r, d)
        } else {
            let p = CameraPose::looking(pose.pos, 0.0, 0.0);
            (p.forward, p.right, p.down)
        };
        Frame { o: pose.pos, r, d, f, h: pose.pos[2].max(MIN_CAMERA_HEIGHT_M) }
    }

    /// Camera coordinates (right, down, forward) of a world point.
    #[inline]
    pub(super) fn cam(&self, p: [f64; 3]) -> [f64; 3] {
        let q = sub(p, self.o);
        [dot(q, self.r), dot(q, self.d), dot(q, self.f)]
    }

    /// Unnormalised world direction of normalised image coordinates (x, y).
    #[inline]
    pub(super) fn dir(&self, x: f64, y: f64) -> [f64; 3] {
        [0, 1, 2].map(|i| self.f[i] + x * self.r[i] + y * self.d[i])
    }

    /// Length of the ray to the ground along the unit direction `wn`, m (`SKY_RAY_M` for sky rays).
    #[inline]
    pub(super) fn ground_s(&self, wn_z: f64) -> f64 {
        if wn_z < 0.0 {
            (self.h / -wn_z).min(SKY_RAY_M)
        } else {
            SKY_RAY_M
        }
    }
}

/// The reference column density along one pixel's ray (pixel coordinates `u`, `v`, centres at +0.5),
/// kg/m²: `Plume::column_density` from the camera to the ground hit, or to infinity for a sky ray.
pub fn exact_column_kgpm2(plume: &Plume, pose: &CameraPose, k: &Intrinsics, u: f64, v: f64) -> f64 {
    let fr = Frame::new(pose);
    let w = fr.dir((u - k.cx) / k.fx, (v - k.cy) / k.fy);
    let wn = normalize(w);
    let o = [fr.o[0], fr.o[1], fr.h];
    plume.column_density(o, wn, fr.ground_s(wn[2]))
}
