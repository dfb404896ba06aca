//! Smoke motion apart from the ground's: the flow vectors inside the detection box and in a ring
//! around it are split into two groups (2-medians), the group that holds most of the ring is the
//! background (the ground, moving in the image by the camera's own drift), and the smoke's flow is
//! the median of the other group's vectors inside the box, minus the background's median — the
//! authors' two-cluster split with the background subtracted, made robust by medians. Windows
//! that see both thin smoke and the ground through it move in between the two motions, so the
//! smoke's median is taken from the densest part of its group: the vectors within a quarter of
//! the two motions' separation of it, iterated (a mode search), so that the core's pure smoke
//! windows, not the mixed ones at the edges, set it.

/// One tracked point's displacement between the two frames, px, and whether it lies inside the
/// box (else in the ring around it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vector {
    pub d: [f32; 2],
    pub inside: bool,
}

/// Limits of the split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitParams {
    /// Two group centres closer than this, px per frame, are one motion.
    pub min_separation_px: f32,
    /// Fewer valid ring vectors than this: no background measured, the camera taken as still.
    pub min_background_vectors: usize,
    /// Fewer smoke vectors than this: no estimate.
    pub min_smoke_vectors: usize,
}

impl Default for SplitParams {
    fn default() -> SplitParams {
        SplitParams { min_separation_px: 0.3, min_background_vectors: 8, min_smoke_vectors: 8 }
    }
}

/// The smoke's displacement against the background, px per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// Median smoke displacement minus the background's.
    pub smoke: [f32; 2],
    /// The background's median displacement (zero when no background was measured).
    pub background: [f32; 2],
    /// Length of the mean of the smoke vectors' unit directions (relative to the background),
    /// 0–1: 1 when every vector points the same way.
    pub coherence: f32,
    pub smoke_vectors: usize,
    pub background_vectors: usize,
}

/// Why no smoke motion came out of a frame pair.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplitError {
    #[error("{got} smoke flow vectors, fewer than {min}")]
    TooFewSmokeVectors { got: usize, min: usize },
    #[error("the box moves with the background ({background_vectors} ring vectors): no smoke motion against the ground")]
    NoMotionAgainstBackground { background_vectors: usize },
}

/// Component-wise median (of a non-empty set).
pub fn median2(v: &[[f32; 2]]) -> [f32; 2] {
    let m = |i: usize| {
        let mut c: Vec<f32> = v.iter().map(|p| p[i]).collect();
        c.sort_by(f32::total_cmp);
        let n = c.len();
        if n % 2 == 1 {
            c[n / 2]
        } else {
            0.5 * (c[n / 2 - 1] + c[n / 2])
        }
    };
    [m(0), m(1)]
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// 2-medians (Lloyd's iterations with medians for centres) from two starting centres. Each
/// vector's group (0 or 1), the two centres, and the cost (the sum of each vector's distance to
/// its centre).
fn lloyd(v: &[[f32; 2]], start: [[f32; 2]; 2]) -> (Vec<u8>, [[f32; 2]; 2], f32) {
    let mut c = start;
    let mut group = vec![0u8; v.len()];
    for _ in 0..20 {
        let next: Vec<u8> = v.iter().map(|p| u8::from(dist(*p, c[1]) < dist(*p, c[0]))).collect();
        let changed = next != group;
        group = next;
        for (k, centre) in c.iter_mut().enumerate() {
            let members: Vec<[f32; 2]> = v.iter().zip(&group).filter(|(_, g)| **g as usize == k).map(|(p, _)| *p).collect();
            if !members.is_empty() {
                *centre = median2(&members);
            }
        }
        if !changed {
            break;
        }
    }
    let cost = v.iter().zip(&group).map(|(p, g)| dist(*p, c[*g as usize])).sum();
    (group, c, cost)
}

/// 2-medians started from `seed` and, for the other centre, from each of two vectors of
/// `starts`: the farthest from `seed` and the one at the 90th percentile of distance (the
/// farthest can be a lone outlier, which a centre can then keep to itself); the split with the
/// lower cost wins.
fn two_medians(v: &[[f32; 2]], seed: [f32; 2], starts: &[[f32; 2]]) -> (Vec<u8>, [[f32; 2]; 2]) {
    let mut by_distance: Vec<[f32; 2]> = starts.to_vec();
    by_distance.sort_by(|a, b| dist(*a, seed).total_cmp(&dist(*b, seed)));
    let n = by_distance.len();
    let candidates = [n.checked_sub(1), (n > 0).then(|| ((n - 1) as f32 * 0.9).round() as usize)];
    candidates
        .into_iter()
        .flatten()
        .map(|i| lloyd(v, [seed, by_distance[i]]))
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .map_or_else(|| (vec![0; v.len()], [seed, seed]), |(g, c, _)| (g, c))
}

/// The densest point of `v`: from the median, the median of the vectors within `radius` of the
/// current centre, until it stays put (a mean-shift with a flat kernel and medians).
fn mode_near(v: &[[f32; 2]], radius: f32) -> [f32; 2] {
    let mut c = median2(v);
    for _ in 0..20 {
        let near: Vec<[f32; 2]> = v.iter().copied().filter(|p| dist(*p, c) <= radius).collect();
        if near.is_empty() {
            break;
        }
        let next = median2(&near);
        let moved = dist(next, c);
        c = next;
        if moved < 1e-3 {
            break;
        }
    }
    c
}

/// The smoke's motion from the vectors of one frame pair.
pub fn split(vectors: &[Vector], p: &SplitParams) -> Result<Split, SplitError> {
    let all: Vec<[f32; 2]> = vectors.iter().map(|v| v.d).collect();
    let ring: Vec<[f32; 2]> = vectors.iter().filter(|v| !v.inside).map(|v| v.d).collect();
    let inside_count = vectors.len() - ring.len();
    if inside_count < p.min_smoke_vectors {
        return Err(SplitError::TooFewSmokeVectors { got: inside_count, min: p.min_smoke_vectors });
    }
    let has_ring = ring.len() >= p.min_background_vectors;
    let seed = median2(if has_ring { &ring } else { &all });
    let inside: Vec<[f32; 2]> = vectors.iter().filter(|v| v.inside).map(|v| v.d).collect();
    let (group, c) = two_medians(&all, seed, &inside);
    let one_motion = dist(c[0], c[1]) < p.min_separation_px;
    let (smoke_group, background) = if one_motion {
        if has_ring {
            return Err(SplitError::NoMotionAgainstBackground { background_vectors: ring.len() });
        }
        (None, [0.0, 0.0])
    } else if has_ring {
        let ring_in_1 = vectors.iter().zip(&group).filter(|(v, g)| !v.inside && **g == 1).count();
        let bg = u8::from(2 * ring_in_1 > ring.len());
        let members: Vec<[f32; 2]> = vectors.iter().zip(&group).filter(|(v, g)| !v.inside && **g == bg).map(|(v, _)| v.d).collect();
        (Some(1 - bg), median2(&members))
    } else {
        // no ground measured: the still group is the ground of a hovering camera
        let bg = u8::from(c[1][0].hypot(c[1][1]) < c[0][0].hypot(c[0][1]));
        (Some(1 - bg), [0.0, 0.0])
    };
    let smoke: Vec<[f32; 2]> = vectors
        .iter()
        .zip(&group)
        .filter(|(v, g)| v.inside && smoke_group.is_none_or(|s| **g == s))
        .map(|(v, _)| [v.d[0] - background[0], v.d[1] - background[1]])
        .collect();
    if smoke.len() < p.min_smoke_vectors {
        return Err(SplitError::TooFewSmokeVectors { got: smoke.len(), min: p.min_smoke_vectors });
    }
    let m = match (smoke_group, one_motion) {
        (Some(_), false) => mode_near(&smoke, 0.25 * dist(c[0], c[1])),
        _ => median2(&smoke),
    };
    let (mut ux, mut uy) = (0.0f32, 0.0f32);
    for s in &smoke {
        let n = s[0].hypot(s[1]);
        if n > 0.0 {
            ux += s[0] / n;
            uy += s[1] / n;
        }
    }
    Ok(Split {
        smoke: m,
        background,
        coherence: ux.hypot(uy) / smoke.len() as f32,
        smoke_vectors: smoke.len(),
        background_vectors: if has_ring { ring.len() } else { 0 },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jitter(i: usize) -> [f32; 2] {
        let a = (i as f32 * 2.399).sin() * 0.05;
        let b = (i as f32 * 1.731).cos() * 0.05;
        [a, b]
    }

    fn vectors(n: usize, d: [f32; 2], inside: bool) -> Vec<Vector> {
        (0..n).map(|i| Vector { d: [d[0] + jitter(i)[0], d[1] + jitter(i)[1]], inside }).collect()
    }

    #[test]
    fn smoke_is_measured_against_a_drifting_ground() {
        // ground drifts (1, -0.5) px a frame everywhere, also through the smoke's gaps in the box;
        // smoke moves (3, 2) over the ground
        let mut v = vectors(40, [1.0, -0.5], false);
        v.extend(vectors(30, [4.0, 1.5], true));
        v.extend(vectors(10, [1.0, -0.5], true));
        let s = split(&v, &SplitParams::default()).unwrap();
        assert!(dist(s.smoke, [3.0, 2.0]) < 0.1, "{s:?}");
        assert!(dist(s.background, [1.0, -0.5]) < 0.1, "{s:?}");
        assert_eq!((s.smoke_vectors, s.background_vectors), (30, 40));
        assert!(s.coherence > 0.99, "{s:?}");
    }

    #[test]
    fn smoke_spilling_into_the_ring_does_not_become_the_background() {
        let mut v = vectors(30, [0.0, 0.0], false);
        v.extend(vectors(12, [2.0, 0.0], false));
        v.extend(vectors(40, [2.0, 0.0], true));
        let s = split(&v, &SplitParams::default()).unwrap();
        assert!(dist(s.smoke, [2.0, 0.0]) < 0.1, "{s:?}");
    }

    #[test]
    fn a_box_moving_with_the_ground_has_no_smoke_motion() {
        let mut v = vectors(30, [0.5, 0.5], false);
        v.extend(vectors(30, [0.5, 0.5], true));
        assert_eq!(split(&v, &SplitParams::default()), Err(SplitError::NoMotionAgainstBackground { background_vectors: 30 }));
    }

    #[test]
    fn without_a_ring_the_still_group_is_the_ground() {
        let mut v = vectors(25, [0.0, 0.1], true);
        v.extend(vectors(20, [-2.0, 1.0], true));
        let s = split(&v, &SplitParams::default()).unwrap();
        assert!(dist(s.smoke, [-2.0, 1.0]) < 0.1 && s.background_vectors == 0, "{s:?}");
        // one motion and no ring: that motion is the smoke's
        let s = split(&vectors(20, [1.0, 1.0], true), &SplitParams::default()).unwrap();
        assert!(dist(s.smoke, [1.0, 1.0]) < 0.1, "{s:?}");
    }

    #[test]
    fn an_outlier_does_not_take_the_smokes_place() {
        // a mismatched window far from both motions: the smoke must still be the other group
        let mut v = vectors(40, [0.3, -0.2], false);
        v.extend(vectors(20, [0.3, -0.2], true));
        v.extend(vectors(60, [2.3, -3.2], true));
        v.push(Vector { d: [-25.0, 30.0], inside: true });
        let s = split(&v, &SplitParams::default()).unwrap();
        assert!(dist(s.smoke, [2.0, -3.0]) < 0.1 && s.smoke_vectors >= 60, "{s:?}");
    }

    #[test]
    fn too_few_vectors_is_an_error_not_a_guess() {
        let v = vectors(5, [1.0, 0.0], true);
        assert_eq!(split(&v, &SplitParams::default()), Err(SplitError::TooFewSmokeVectors { got: 5, min: 8 }));
    }

    #[test]
    fn medians_of_odd_and_even_sets() {
        assert_eq!(median2(&[[1.0, 5.0], [3.0, 1.0], [2.0, 9.0]]), [2.0, 5.0]);
        assert_eq!(median2(&[[1.0, 0.0], [3.0, 2.0]]), [2.0, 1.0]);
    }
}
