//! The most of a run a speed-limited drone could spend inside the plume, given where the plume is
//! at each of the observer's samples (`examples/reach_bound.rs` builds that from the simulator).
//!
//! The drone's path is reduced to one choice per sample: its offset cell across the path it flies
//! straight ahead, moving at most `reach` cells between samples. [`best_fraction`] finds the
//! offset path with the highest fraction of samples inside, as the harness's t_R counts them, for
//! runs that end at the last sample or at the first sample in an end cell (the source region).

/// The best path's fraction of samples inside and its length in samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Best {
    pub fraction: f64,
    pub samples: usize,
}

/// The highest fraction of samples inside over offset paths that start in cell `start` and move
/// at most `reach` cells between samples. `inside[k][j]`: sample k at offset cell j is inside;
/// `end[k][j]`: a run there ends after sample k. Every row has the same number of cells.
///
/// Dinkelbach's method on the ratio: for a trial ratio λ the path with the largest
/// Σ (inside − λ) is found by backward induction, and λ moves to that path's own ratio until it
/// stops rising (it rises at every step, and there are finitely many ratios).
pub fn best_fraction(inside: &[Vec<bool>], end: &[Vec<bool>], start: usize, reach: usize) -> Best {
    assert!(!inside.is_empty() && inside.len() == end.len(), "one end row per sample");
    let n = inside[0].len();
    assert!(start < n && inside.iter().chain(end).all(|r| r.len() == n), "rows of {n} cells, start within them");
    let mut lambda = 0.0;
    loop {
        // from each cell of sample k on: (Σ (inside − λ), inside samples, samples) of the best path
        let mut next: Vec<(f64, usize, usize)> = vec![];
        for k in (0..inside.len()).rev() {
            let here: Vec<_> = (0..n)
                .map(|j| {
                    let hit = usize::from(inside[k][j]);
                    let (v, c, m) = if next.is_empty() || end[k][j] {
                        (0.0, 0, 0)
                    } else {
                        let (lo, hi) = (j.saturating_sub(reach), (j + reach).min(n - 1));
                        next[lo..=hi].iter().copied().fold((f64::NEG_INFINITY, 0, 0), |b, x| if x.0 > b.0 { x } else { b })
                    };
                    (hit as f64 - lambda + v, c + hit, m + 1)
                })
                .collect();
            next = here;
        }
        let (_, count, samples) = next[start];
        let fraction = count as f64 / samples as f64;
        if fraction <= lambda + 1e-12 {
            return Best { fraction: fraction.max(lambda), samples };
        }
        lambda = fraction;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plume one cell wide at `centre(k)` in rows of `n` cells (none where that is past the row).
    fn strip(n: usize, samples: usize, centre: impl Fn(usize) -> usize) -> Vec<Vec<bool>> {
        (0..samples).map(|k| (0..n).map(|j| j == centre(k)).collect()).collect()
    }

    fn never(n: usize, samples: usize) -> Vec<Vec<bool>> {
        vec![vec![false; n]; samples]
    }

    #[test]
    fn a_plume_within_reach_is_held_throughout() {
        // moves 2 cells a sample; the drone may move 2
        let inside = strip(41, 10, |k| 10 + 2 * k);
        let b = best_fraction(&inside, &never(41, 10), 10, 2);
        assert_eq!(b, Best { fraction: 1.0, samples: 10 });
    }

    #[test]
    fn a_plume_faster_than_the_drone_is_held_once() {
        // moves 3 cells a sample; the drone 2: it is inside at the start only, then falls behind
        let inside = strip(41, 10, |k| 5 + 3 * k);
        let b = best_fraction(&inside, &never(41, 10), 5, 2);
        assert_eq!(b.samples, 10);
        assert!((b.fraction - 0.1).abs() < 1e-12, "{b:?}");
    }

    #[test]
    fn waiting_for_a_plume_that_swings_back_is_counted() {
        // the plume jumps away for 4 samples and comes back to where it was
        let inside = strip(41, 10, |k| if (3..7).contains(&k) { 30 } else { 20 });
        let b = best_fraction(&inside, &never(41, 10), 20, 1);
        assert!((b.fraction - 0.6).abs() < 1e-12, "{b:?}");
    }

    #[test]
    fn an_end_cell_ends_the_path_and_a_better_ratio_is_taken() {
        // inside only at the start; the end cell 2 cells away can be reached at sample 2, which
        // scores 1 of 3 against 1 of 10 flying on
        let inside = strip(11, 10, |k| if k == 0 { 5 } else { usize::MAX });
        let mut end = never(11, 10);
        end[2][7] = true;
        let b = best_fraction(&inside, &end, 5, 1);
        assert_eq!(b.samples, 3);
        assert!((b.fraction - 1.0 / 3.0).abs() < 1e-12, "{b:?}");
        // out of reach (3 cells away by sample 2): the run goes on to the last sample
        let mut far = never(11, 10);
        far[2][8] = true;
        assert_eq!(best_fraction(&inside, &far, 5, 1).samples, 10);
    }

    #[test]
    fn the_ratio_beats_the_count_when_they_disagree() {
        // flying on gives at most 4 of 10 (inside at 0, then 3 samples at cell 10); ending at
        // sample 1 gives 1 of 2
        let inside = strip(11, 10, |k| if k == 0 || k >= 8 { 5 } else { 10 });
        let mut end = never(11, 10);
        end[1][4] = true;
        let b = best_fraction(&inside, &end, 5, 1);
        assert_eq!((b.samples, b.fraction), (2, 0.5));
    }
}
