//! Which samples make up each batch: per-dataset counts |B_k| = w_k B by systematic stochastic
//! rounding (every count's expectation is exactly w_k B and the counts always sum to B), and the
//! sample indices inside each dataset, all derived from (seed, step) so that any step can be
//! replayed without replaying the ones before it (what makes resuming exact).
use crate::errors::{BenchError, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;

/// A reproducible random stream for one purpose at one step.
pub fn step_rng(seed: u64, purpose: &str, step: u64) -> ChaCha20Rng {
    ChaCha20Rng::seed_from_u64(crate::seed::derive(&[
        "train".into(),
        seed.into(),
        purpose.into(),
        step.into(),
    ]))
}

/// Splits `batch` samples over datasets with weights `w` (on the simplex).
///
/// floor(w_k B) each, then the remaining R = B - sum floor(.) samples go to datasets by
/// systematic sampling over the fractional parts with one uniform offset u: dataset k gets one
/// more iff an integer lies in [c_{k-1} - u, c_k - u), where c_k are the cumulative fractional
/// parts. P(extra_k) = frac_k, so E|B_k| = w_k B exactly, and the sum is exactly B.
pub fn batch_counts(w: &[f64], batch: usize, rng: &mut impl Rng) -> Result<Vec<usize>> {
    if w.is_empty() {
        return Err(BenchError::invalid("weights", "no datasets"));
    }
    if w.iter().any(|x| !x.is_finite() || *x < 0.0) {
        return Err(BenchError::invalid(
            "weights",
            "negative or non-finite weight",
        ));
    }
    let total: f64 = w.iter().sum();
    if (total - 1.0).abs() > 1e-6 {
        return Err(BenchError::invalid(
            "weights",
            format!("sum to {total}, not 1"),
        ));
    }
    let exact: Vec<f64> = w.iter().map(|x| x / total * batch as f64).collect();
    let mut counts: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
    let assigned: usize = counts.iter().sum();
    let remainder = batch.saturating_sub(assigned);
    if remainder > 0 {
        let u: f64 = rng.gen::<f64>();
        let mut cum = 0.0f64;
        for (k, x) in exact.iter().enumerate() {
            let frac = x - x.floor();
            let lo = cum;
            cum += frac;
            // number of points u + m (m integer) in [lo, cum)
            let hits = ((cum - u).ceil() - (lo - u).ceil()).max(0.0) as usize;
            counts[k] += hits;
        }
        // Floating-point slack: make the total exact without biasing any dataset.
        let mut sum: usize = counts.iter().sum();
        while sum > batch {
            let k = (0..counts.len())
                .filter(|&k| counts[k] > exact[k].floor() as usize)
                .max_by(|&a, &b| {
                    (exact[a] - exact[a].floor()).total_cmp(&(exact[b] - exact[b].floor()))
                })
                .unwrap_or(0);
            counts[k] -= 1;
            sum -= 1;
        }
        while sum < batch {
            let k = (0..counts.len())
                .max_by(|&a, &b| {
                    (exact[a] - counts[a] as f64).total_cmp(&(exact[b] - counts[b] as f64))
                })
                .unwrap_or(0);
            counts[k] += 1;
            sum += 1;
        }
    }
    Ok(counts)
}

/// `count` indices drawn uniformly with replacement from `0..size`.
pub fn draw_indices(size: usize, count: usize, rng: &mut impl Rng) -> Vec<i64> {
    if size == 0 {
        return Vec::new();
    }
    (0..count).map(|_| rng.gen_range(0..size) as i64).collect()
}

/// One tier's alignment mini-batch, drawn with the training sampler's own within-tier
/// proportions: `members` (dataset indices, ascending: the tier's index space is their frames
/// concatenated in that order, as `Trainer.group_sizes`), `shares[i]` each member's share of the
/// tier (the mixture's `within_tier`, which is what the training batches give it: dataset weight
/// = tier weight × share), `sizes[i]` its frames. The `batch` samples are split over the members
/// by [`batch_counts`] on the shares (members without frames get none and the others' shares are
/// renormalised, as training never draws from them), then uniform within each member; returns
/// indices into the tier's concatenated space.
pub fn tier_batch_indices(
    members: &[usize],
    shares: &[f64],
    sizes: &[usize],
    batch: usize,
    rng: &mut impl Rng,
) -> Result<Vec<i64>> {
    let w: Vec<f64> = members
        .iter()
        .map(|&i| if sizes[i] == 0 { 0.0 } else { shares[i] })
        .collect();
    let total: f64 = w.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return Err(BenchError::invalid(
            "alignment batch",
            format!("tier of datasets {members:?} has no frames or no share"),
        ));
    }
    let w: Vec<f64> = w.iter().map(|x| x / total).collect();
    let counts = batch_counts(&w, batch, rng)?;
    let mut out = Vec::with_capacity(batch);
    let mut offset = 0i64;
    for (j, &i) in members.iter().enumerate() {
        out.extend(
            draw_indices(sizes[i], counts[j], rng)
                .into_iter()
                .map(|x| x + offset),
        );
        offset += sizes[i] as i64;
    }
    Ok(out)
}

/// Checks one bounds list per dataset: `episodes[i]` are dataset i's episodes as (first local
/// frame, frames), in order, each non-empty, tiling `0..sizes[i]` exactly (what
/// `Trainer.episode_bounds` returns).
pub fn check_episodes(episodes: &[Vec<(usize, usize)>], sizes: &[usize]) -> Result<()> {
    if episodes.len() != sizes.len() {
        return Err(BenchError::invalid(
            "episode bounds",
            format!("{} lists for {} datasets", episodes.len(), sizes.len()),
        ));
    }
    for (i, (eps, &size)) in episodes.iter().zip(sizes).enumerate() {
        let mut next = 0usize;
        for &(start, len) in eps {
            if start != next || len == 0 {
                return Err(BenchError::invalid(
                    "episode bounds",
                    format!("dataset {i}: episode ({start}, {len}) after frame {next}: episodes must tile the frames in order"),
                ));
            }
            next += len;
        }
        if next != size {
            return Err(BenchError::invalid(
                "episode bounds",
                format!("dataset {i}: episodes cover {next} frames, the dataset has {size}"),
            ));
        }
    }
    Ok(())
}

/// One tier's alignment batch of whole episodes (issue 29, the paper's "128 trajectories"):
/// `n_episodes` draws, each picks a member dataset with probability its share of the tier
/// (`shares`, the mixture's `within_tier` as in [`tier_batch_indices`]; members without
/// episodes get none, the others renormalised), then one of its episodes uniformly, with
/// replacement; every frame of each drawn episode goes in. `episodes[i]` are dataset i's
/// episodes (checked by [`check_episodes`]); returns indices into the tier's concatenated
/// space (members' frames in ascending order), episode by episode in draw order.
pub fn tier_episode_indices(
    members: &[usize],
    shares: &[f64],
    episodes: &[Vec<(usize, usize)>],
    sizes: &[usize],
    n_episodes: usize,
    rng: &mut impl Rng,
) -> Result<Vec<i64>> {
    let w: Vec<f64> = members
        .iter()
        .map(|&i| {
            if episodes[i].is_empty() {
                0.0
            } else {
                shares[i]
            }
        })
        .collect();
    let total: f64 = w.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return Err(BenchError::invalid(
            "alignment batch",
            format!("tier of datasets {members:?} has no episodes or no share"),
        ));
    }
    let mut offsets = Vec::with_capacity(members.len());
    let mut offset = 0i64;
    for &i in members {
        offsets.push(offset);
        offset += sizes[i] as i64;
    }
    let mut out = Vec::new();
    for _ in 0..n_episodes {
        let u = rng.gen::<f64>() * total;
        let mut cum = 0.0;
        // The last member with a share takes what rounding leaves above the sum.
        let mut j = w.iter().rposition(|&x| x > 0.0).unwrap_or(0);
        for (m, &x) in w.iter().enumerate() {
            cum += x;
            if x > 0.0 && u < cum {
                j = m;
                break;
            }
        }
        let eps = &episodes[members[j]];
        let (start, len) = eps[rng.gen_range(0..eps.len())];
        out.extend((start..start + len).map(|f| f as i64 + offsets[j]));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_batches_are_whole_episodes_with_the_shares_of_the_tier() {
        // Tier {0, 2, 3}: dataset 0 has episodes of 3, 5 and 2 frames; 2 of 4 and 4; 3 one of
        // 7. Shares 0.5 / 0.3 / 0.2 (dataset 1 is another tier's).
        let episodes = vec![
            vec![(0, 3), (3, 5), (8, 2)],
            vec![(0, 6)],
            vec![(0, 4), (4, 4)],
            vec![(0, 7)],
        ];
        let sizes = [10usize, 6, 8, 7];
        check_episodes(&episodes, &sizes).unwrap();
        let members = [0usize, 2, 3];
        let shares = [0.5, 1.0, 0.3, 0.2];
        // The tier's episodes as (first, frames) in its concatenated space, and their member.
        let mut tier_eps = std::collections::BTreeMap::new();
        let mut off = 0;
        for (j, &i) in members.iter().enumerate() {
            for &(s, l) in &episodes[i] {
                tier_eps.insert(off + s, (l, j));
            }
            off += sizes[i];
        }
        let (rounds, n) = (4000u64, 16usize);
        let mut counts = [0f64; 3];
        for r in 0..rounds {
            let idx = tier_episode_indices(
                &members,
                &shares,
                &episodes,
                &sizes,
                n,
                &mut step_rng(7, "e", r),
            )
            .unwrap();
            // Walk the batch: every run starts at an episode's first frame and is that whole
            // episode.
            let mut pos = 0;
            let mut drawn = 0;
            while pos < idx.len() {
                let first = idx[pos] as usize;
                let &(len, j) = tier_eps
                    .get(&first)
                    .unwrap_or_else(|| panic!("{first} is no episode start"));
                let run: Vec<i64> = (first..first + len).map(|f| f as i64).collect();
                assert_eq!(&idx[pos..pos + len], &run[..], "episode at {first} whole");
                counts[j] += 1.0;
                pos += len;
                drawn += 1;
            }
            assert_eq!(drawn, n);
        }
        // Member counts over all draws are multinomial(rounds n, shares): each within 4 sd.
        let total = (rounds as usize * n) as f64;
        for (j, &p) in [0.5, 0.3, 0.2].iter().enumerate() {
            let sd = (total * p * (1.0 - p)).sqrt();
            assert!(
                (counts[j] - total * p).abs() < 4.0 * sd,
                "member {j}: {} vs {} ± {sd}",
                counts[j],
                total * p
            );
        }
        // Deterministic under a fixed rng; another stream differs.
        let draw = |r: u64| {
            tier_episode_indices(
                &members,
                &shares,
                &episodes,
                &sizes,
                n,
                &mut step_rng(7, "e", r),
            )
            .unwrap()
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
    }

    #[test]
    fn episode_bounds_must_tile_the_frames() {
        assert!(check_episodes(&[vec![(0, 3), (3, 2)]], &[5]).is_ok());
        let gap = check_episodes(&[vec![(0, 3), (4, 1)]], &[5]).unwrap_err();
        assert!(gap.to_string().contains("tile"), "{gap}");
        let short = check_episodes(&[vec![(0, 3)]], &[5]).unwrap_err();
        assert!(short.to_string().contains("cover 3"), "{short}");
        assert!(check_episodes(&[vec![]], &[0]).is_ok());
        // A member without episodes gets no draws; a tier with none at all is an error.
        let eps = vec![vec![], vec![(0, 2)]];
        let idx = tier_episode_indices(
            &[0, 1],
            &[0.5, 0.5],
            &eps,
            &[0, 2],
            5,
            &mut step_rng(0, "e", 0),
        )
        .unwrap();
        assert_eq!(idx, vec![0, 1, 0, 1, 0, 1, 0, 1, 0, 1]);
        assert!(tier_episode_indices(
            &[0],
            &[1.0, 0.0],
            &eps,
            &[0, 2],
            1,
            &mut step_rng(0, "e", 0)
        )
        .is_err());
    }

    /// Which member a tier-space index falls in.
    fn member_of(idx: i64, members: &[usize], sizes: &[usize]) -> usize {
        let mut start = 0i64;
        for (j, &i) in members.iter().enumerate() {
            let end = start + sizes[i] as i64;
            if idx < end {
                return j;
            }
            start = end;
        }
        panic!("index {idx} outside the tier");
    }

    #[test]
    fn alignment_batches_have_the_training_samplers_within_tier_proportions() {
        // Tier {0, 2, 3} of unequal sizes; equal shares (the uniform split) and a tier weight.
        let sizes = [500usize, 80, 2000, 150];
        let members = [0usize, 2, 3];
        let shares = [1.0 / 3.0, 1.0, 1.0 / 3.0, 1.0 / 3.0];
        let dataset_w = [0.2, 0.4, 0.2, 0.2]; // tier weights 0.6 (the tier) and 0.4 (dataset 1)
        let rounds = 3000;
        // Training sampler: per-dataset counts of the B = 256 batches, restricted to the tier.
        let mut train = [0f64; 3];
        for step in 0..rounds {
            let c = batch_counts(&dataset_w, 256, &mut step_rng(3, "counts", step)).unwrap();
            for (j, &i) in members.iter().enumerate() {
                train[j] += c[i] as f64;
            }
        }
        // Alignment sampler: 128 samples per draw.
        let mut align = [0f64; 3];
        for step in 0..rounds {
            let idx =
                tier_batch_indices(&members, &shares, &sizes, 128, &mut step_rng(3, "a", step))
                    .unwrap();
            assert_eq!(idx.len(), 128);
            for x in idx {
                align[member_of(x, &members, &sizes)] += 1.0;
            }
        }
        let (nt, na) = (train.iter().sum::<f64>(), align.iter().sum::<f64>());
        // The old draw: frames uniform over the tier's concatenation (shares by size).
        let tier_frames: usize = members.iter().map(|&i| sizes[i]).sum();
        for j in 0..3 {
            let (pt, pa) = (train[j] / nt, align[j] / na);
            // Two-sample binomial interval (4 sigma; systematic rounding has less variance).
            let p = (train[j] + align[j]) / (nt + na);
            let half = 4.0 * (p * (1.0 - p) * (1.0 / nt + 1.0 / na)).sqrt();
            assert!(
                (pt - pa).abs() <= half,
                "member {j}: train {pt}, align {pa}, ±{half}"
            );
            assert!(
                (pt - 1.0 / 3.0).abs() < 1e-3,
                "training gives each dataset its share"
            );
            // The check can fail: frames by size would be far outside the interval.
            let by_size = sizes[members[j]] as f64 / tier_frames as f64;
            assert!(
                (pt - by_size).abs() > 10.0 * half,
                "member {j}: {by_size} vs {pt}"
            );
        }
    }

    #[test]
    fn an_empty_member_gets_no_alignment_samples() {
        let sizes = [0usize, 40];
        let idx =
            tier_batch_indices(&[0, 1], &[0.5, 0.5], &sizes, 64, &mut step_rng(0, "a", 0)).unwrap();
        assert_eq!(idx.len(), 64);
        assert!(idx.iter().all(|&x| (0..40).contains(&x)));
        assert!(
            tier_batch_indices(&[0], &[1.0, 0.0], &sizes, 8, &mut step_rng(0, "a", 0)).is_err()
        );
    }

    #[test]
    fn counts_sum_to_batch_and_expectation_is_exact() {
        let w = [0.5, 0.3, 0.15, 0.05];
        let b = 7; // w*B = 3.5, 2.1, 1.05, 0.35: every dataset has a fractional part
        let trials = 200_000;
        let mut sums = [0f64; 4];
        let mut rng = step_rng(1, "test", 0);
        for _ in 0..trials {
            let c = batch_counts(&w, b, &mut rng).unwrap();
            assert_eq!(c.iter().sum::<usize>(), b);
            for k in 0..4 {
                // never more than one above the floor, never below it
                let fl = (w[k] * b as f64).floor() as usize;
                assert!(c[k] == fl || c[k] == fl + 1, "{c:?}");
                sums[k] += c[k] as f64;
            }
        }
        for k in 0..4 {
            let mean = sums[k] / trials as f64;
            let want = w[k] * b as f64;
            // std of a Bernoulli mean over 2e5 trials <= 0.0012; allow 5 sigma
            assert!((mean - want).abs() < 0.006, "k={k} mean={mean} want={want}");
        }
    }

    #[test]
    fn integral_weights_are_deterministic() {
        let mut rng = step_rng(0, "t", 0);
        let c = batch_counts(&[0.25, 0.25, 0.5], 256, &mut rng).unwrap();
        assert_eq!(c, vec![64, 64, 128]);
    }

    #[test]
    fn same_seed_and_step_give_the_same_batch() {
        let w = [0.2, 0.7, 0.1];
        let a = batch_counts(&w, 256, &mut step_rng(5, "counts", 42)).unwrap();
        let b = batch_counts(&w, 256, &mut step_rng(5, "counts", 42)).unwrap();
        assert_eq!(a, b);
        let ia = draw_indices(1000, 50, &mut step_rng(5, "idx", 42));
        let ib = draw_indices(1000, 50, &mut step_rng(5, "idx", 42));
        assert_eq!(ia, ib);
        let ic = draw_indices(1000, 50, &mut step_rng(5, "idx", 43));
        assert_ne!(ia, ic);
        assert!(ia.iter().all(|&i| (0..1000).contains(&i)));
    }

    #[test]
    fn bad_weights_are_rejected() {
        let mut rng = step_rng(0, "t", 0);
        assert!(batch_counts(&[0.5, f64::NAN], 8, &mut rng).is_err());
        assert!(batch_counts(&[0.5, 0.6], 8, &mut rng).is_err());
        assert!(batch_counts(&[-0.5, 1.5], 8, &mut rng).is_err());
        assert!(batch_counts(&[], 8, &mut rng).is_err());
    }
}
