//! Eq. (7) as a dynamical system: the hand-derived collapse condition against the simulation,
//! and the alignment targets and the anchor on hand-computed gradients.
use pyramidbench::theory::online::{
    alignments, anchor_bounds, predicted_leader, project_to_anchor, simulate,
    two_tier_log_ratio_step, AlignmentTarget, Gram, SimSpec,
};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn sim(gram: Gram, init: &[f64], eta: f64, updates: usize) -> Vec<Vec<f64>> {
    simulate(&SimSpec {
        gram,
        init: init.to_vec(),
        eta,
        updates,
        target: AlignmentTarget::Mixture,
        anchor: None,
    })
    .unwrap()
    .weights
}

#[test]
fn one_step_matches_the_hand_derived_two_tier_formula() {
    // a = 1, b = 2, c = 0.5, w = (0.5, 0.5): |g|^2 = 0.25 + 1 + 0.5 = 1.75,
    // G_1 = 1/sqrt(1.75) = 0.755929, G_2 = 2.5/(2 sqrt(1.75)) = 0.944911; with eta = 0.1,
    // w_1' = 1/(1 + e^{0.1 (G_2 - G_1)}) = 0.495276 and log(w1/w2) moves by -0.0188982.
    let g = Gram::equicorrelated(&[1.0, 2.0], 0.5, None).unwrap();
    let a = alignments(&g, &[0.5, 0.5], AlignmentTarget::Mixture).unwrap();
    assert!(close(a[0], 0.755_928_946, 1e-8) && close(a[1], 0.944_911_183, 1e-8));
    let w = sim(g, &[0.5, 0.5], 0.1, 1);
    assert!(close(w[1][0], 0.495_275_585, 1e-8), "{:?}", w[1]);
    assert!(close(
        two_tier_log_ratio_step(1.0, 2.0, 0.5, 0.5, 0.1),
        -0.018_898_224,
        1e-8
    ));
}

#[test]
fn the_formula_predicts_every_step_of_the_simulation() {
    // Over a grid of norms, cosines and starting weights, the simulated change of log(w1/w2)
    // equals eta (1 - c)(w1 a - w2 b)/|g|, and its sign is sign(w1 a - w2 b) whatever c.
    for &(a, b) in &[(1.0, 1.0), (1.0, 2.5), (3.0, 0.7)] {
        for &c in &[-0.6, 0.0, 0.3, 0.9, 0.99] {
            for &w1 in &[0.05, 0.3, 0.5, 0.71, 0.95] {
                let g = Gram::equicorrelated(&[a, b], c, None).unwrap();
                let w = sim(g, &[w1, 1.0 - w1], 0.2, 1);
                let got = (w[1][0] / w[1][1]).ln() - (w1 / (1.0 - w1)).ln();
                let want = two_tier_log_ratio_step(a, b, c, w1, 0.2);
                assert!(close(got, want, 1e-12), "a {a} b {b} c {c} w1 {w1}");
                let lead = w1 * a - (1.0 - w1) * b;
                if lead.abs() > 1e-12 {
                    assert_eq!(got > 0.0, lead > 0.0, "a {a} b {b} c {c} w1 {w1}");
                }
            }
        }
    }
}

#[test]
fn the_interior_point_is_a_repeller_and_the_leader_takes_all() {
    // a = 1, b = 2: the fixed point is w1 = b/(a + b) = 2/3. Just above it Eq. (7) runs to
    // Tier 1, just below to Tier 2; exactly on it nothing moves.
    let g = || Gram::equicorrelated(&[1.0, 2.0], 0.3, None).unwrap();
    let up = sim(g(), &[2.0 / 3.0 + 0.01, 1.0 / 3.0 - 0.01], 0.1, 2000);
    let down = sim(g(), &[2.0 / 3.0 - 0.01, 1.0 / 3.0 + 0.01], 0.1, 2000);
    let still = sim(g(), &[2.0 / 3.0, 1.0 / 3.0], 0.1, 50);
    assert!(up.last().unwrap()[0] > 0.99, "{:?}", up.last());
    assert!(down.last().unwrap()[1] > 0.99, "{:?}", down.last());
    assert!(close(still.last().unwrap()[0], 2.0 / 3.0, 1e-12));
    // K = 3, equal cosines: the winner is argmax w_k(0) |g_k| -- here Tier 3, the one with the
    // smallest starting weight (0.26 x 1.8 = 0.468 > 0.41 x 1.0, 0.33 x 1.3 = 0.429).
    for c in [0.0, 0.5, 0.9] {
        let g = Gram::equicorrelated(&[1.0, 1.3, 1.8], c, None).unwrap();
        let init = [0.41, 0.33, 0.26];
        assert_eq!(predicted_leader(&g, &init), 2);
        let tr = simulate(&SimSpec {
            gram: g,
            init: init.to_vec(),
            eta: 0.1,
            updates: 20_000,
            target: AlignmentTarget::Mixture,
            anchor: None,
        })
        .unwrap();
        assert_eq!(tr.leader, 2, "c {c}");
        assert!(tr.collapsed_at.is_some(), "c {c}");
        // w_3 |g_3| only gains on the others at every update.
        for (w0, w1) in tr.weights.iter().zip(&tr.weights[1..]) {
            let r0 = w0[2] * 1.8 / (w0[0] * 1.0).max(w0[1] * 1.3);
            let r1 = w1[2] * 1.8 / (w1[0] * 1.0).max(w1[1] * 1.3);
            assert!(r1 >= r0 * (1.0 - 1e-12), "c {c}");
        }
    }
}

#[test]
fn collapse_takes_longer_the_smaller_eta_and_the_more_similar_the_gradients() {
    let at = |eta: f64, c: f64| {
        simulate(&SimSpec {
            gram: Gram::equicorrelated(&[1.0, 1.3, 1.8], c, None).unwrap(),
            init: vec![0.41, 0.33, 0.26],
            eta,
            updates: 100_000,
            target: AlignmentTarget::Mixture,
            anchor: None,
        })
        .unwrap()
        .collapsed_at
        .expect("collapses")
    };
    let (fast, slow_eta, slow_c) = (at(0.1, 0.3), at(0.05, 0.3), at(0.1, 0.9));
    assert!(
        slow_eta > fast && slow_c > fast,
        "{fast} {slow_eta} {slow_c}"
    );
    // In the continuous limit the time scales as 1/eta: half the step, about twice the updates.
    let ratio = slow_eta as f64 / fast as f64;
    assert!((1.8..2.2).contains(&ratio), "{ratio}");
}

#[test]
fn targets_on_hand_computed_gradients() {
    // g1 = (1, 0), g2 = (0, 1), g3 = (1, 1), w = (0.5, 0.25, 0.25).
    let g = Gram::from_vectors(
        &[vec![1.0, 0.0], vec![0.0, 1.0], vec![1.0, 1.0]],
        Some(&[0.0, 1.0]),
    )
    .unwrap();
    let w = [0.5, 0.25, 0.25];
    // Leave-one-out: g_-1 = (0.25, 0.5): 0.25/sqrt(0.3125) = 0.447214; g_-2 = (0.75, 0.25):
    // 0.25/sqrt(0.625) = 0.316228; g_-3 = (0.5, 0.25): 0.75/(sqrt 2 sqrt 0.3125) = 0.948683.
    let loo = alignments(&g, &w, AlignmentTarget::LeaveOneOut).unwrap();
    for (a, b) in loo
        .iter()
        .zip([0.447_213_595, 0.316_227_766, 0.948_683_298])
    {
        assert!(close(*a, b, 1e-8), "{loo:?}");
    }
    // Held-out g_val = (0, 1): cosines 0, 1, 1/sqrt 2.
    let ho = alignments(&g, &w, AlignmentTarget::HeldOut).unwrap();
    for (a, b) in ho.iter().zip([0.0, 1.0, std::f64::consts::FRAC_1_SQRT_2]) {
        assert!(close(*a, b, 1e-12), "{ho:?}");
    }
    // Mixture: g = (0.75, 0.5), |g| = sqrt(0.8125): 0.75/0.901388 = 0.832050, 0.5/0.901388 =
    // 0.554700, 1.25/(sqrt 2 x 0.901388) = 0.980581.
    let mx = alignments(&g, &w, AlignmentTarget::Mixture).unwrap();
    for (a, b) in mx.iter().zip([0.832_050_294, 0.554_700_196, 0.980_580_676]) {
        assert!(close(*a, b, 1e-8), "{mx:?}");
    }
    // No held-out gradient: the held-out target refuses, naming what is missing.
    let bare = Gram::from_vectors(&[vec![1.0, 0.0], vec![0.0, 1.0]], None).unwrap();
    let e = alignments(&bare, &[0.5, 0.5], AlignmentTarget::HeldOut)
        .unwrap_err()
        .to_string();
    assert!(e.contains("held-out"), "{e}");
}

#[test]
fn leave_one_out_does_not_move_two_tiers_and_heldout_goes_to_the_aligned_tier() {
    // K = 2: G_1 = G_2 = cos(g1, g2), so the ratio never changes.
    let g = Gram::equicorrelated(&[1.0, 2.0], 0.5, None).unwrap();
    let tr = simulate(&SimSpec {
        gram: g,
        init: vec![0.7, 0.3],
        eta: 0.1,
        updates: 500,
        target: AlignmentTarget::LeaveOneOut,
        anchor: None,
    })
    .unwrap();
    assert!(close(tr.weights[500][0], 0.7, 1e-12));
    // Held-out: G is constant, w_k ∝ w_k(0) e^{eta t G_k}: after t = 10 at eta = 0.1 from
    // (0.5, 0.5) with G = (0, sqrt(3)/2) (g1 = (1,0), g2 = (1, sqrt 3), g_val = (0, 1)),
    // w_1 = 1/(1 + e^{sqrt(3)/2}) = 0.296082.
    let g =
        Gram::from_vectors(&[vec![1.0, 0.0], vec![1.0, 3f64.sqrt()]], Some(&[0.0, 1.0])).unwrap();
    let tr = simulate(&SimSpec {
        gram: g,
        init: vec![0.5, 0.5],
        eta: 0.1,
        updates: 10,
        target: AlignmentTarget::HeldOut,
        anchor: None,
    })
    .unwrap();
    assert!(
        close(tr.weights[10][0], 0.296_082_005, 1e-8),
        "{:?}",
        tr.weights[10]
    );
}

#[test]
fn the_anchor_bounds_every_step_whatever_the_gradients() {
    // Property: from w* under arbitrary alignments in [-1, 1] and eta up to 1, every step stays
    // within [w*/c, c w*] and on the simplex, and Eq. (7) alone leaves the box.
    let anchor = [0.4, 0.33, 0.27];
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for &c in &[1.0, 1.5, 2.0, 4.0] {
        let (lo, hi) = anchor_bounds(&anchor, c);
        let mut w = anchor.to_vec();
        for _ in 0..300 {
            let g: Vec<f64> = (0..3).map(|_| 2.0 * next() - 1.0).collect();
            let eta = next();
            let stepped = pyramidbench::theory::eq7_step(&w, &g, eta).unwrap();
            w = project_to_anchor(&stepped, &anchor, c).unwrap();
            assert!(close(w.iter().sum::<f64>(), 1.0, 1e-12));
            for k in 0..3 {
                assert!(
                    w[k] >= lo[k] - 1e-12 && w[k] <= hi[k] + 1e-12,
                    "c {c}: {w:?}"
                );
            }
        }
    }
    // Norms (1, 1.3, 1.8): w_k |g_k| = (0.4, 0.429, 0.486), so Eq. (7) alone runs to Tier 3 and
    // leaves the factor-2 box (Tier 1 below 0.2, Tier 3 above 0.54).
    let g = Gram::equicorrelated(&[1.0, 1.3, 1.8], 0.3, None).unwrap();
    let free = sim(g.clone(), &anchor, 0.1, 300);
    let f = free.last().unwrap();
    assert!(f[0] < 0.2 && f[2] > 0.54, "{f:?}");
    let tr = simulate(&SimSpec {
        gram: g,
        init: anchor.to_vec(),
        eta: 0.1,
        updates: 300,
        target: AlignmentTarget::Mixture,
        anchor: Some(2.0),
    })
    .unwrap();
    let end = tr.weights.last().unwrap();
    // Anchored, the same run ends on the box: Tier 3 at its cap 2 x 0.27 = 0.54, Tier 1 at its
    // floor 0.4 / 2 = 0.2 (w_2 |g_2| > w_1 |g_1| keeps growing, and the projection scales the
    // free tiers alike), Tier 2 the rest, 0.26.
    for (a, b) in end.iter().zip([0.2, 0.26, 0.54]) {
        assert!(close(*a, b, 1e-9), "{end:?}");
    }
    assert!(tr.collapsed_at.is_none());
}

#[test]
fn leave_one_out_matches_its_hand_derived_form() {
    // Equal pairwise cosine c: G_k = c S / sqrt(c S^2 + (1 - c) Q), S and Q the sum and the sum
    // of squares of w_j |g_j| over j != k. With c > 0 the tier whose complement is most evenly
    // spread aligns best -- from (0.8, 0.1, 0.1) that is Tier 1, so K = 3 still runs to a vertex.
    let norms = [1.0, 1.3, 1.8];
    let w = [0.5, 0.2, 0.3];
    for c in [0.1, 0.3, 0.8] {
        let g = Gram::equicorrelated(&norms, c, None).unwrap();
        let got = alignments(&g, &w, AlignmentTarget::LeaveOneOut).unwrap();
        for k in 0..3 {
            let others: Vec<f64> = (0..3)
                .filter(|&j| j != k)
                .map(|j| w[j] * norms[j])
                .collect();
            let s: f64 = others.iter().sum();
            let q: f64 = others.iter().map(|x| x * x).sum();
            let want = c * s / (c * s * s + (1.0 - c) * q).sqrt();
            assert!(close(got[k], want, 1e-12), "c {c} k {k}: {got:?}");
        }
    }
    let tr = simulate(&SimSpec {
        gram: Gram::equicorrelated(&[1.0; 3], 0.3, None).unwrap(),
        init: vec![0.8, 0.1, 0.1],
        eta: 0.1,
        updates: 2000,
        target: AlignmentTarget::LeaveOneOut,
        anchor: None,
    })
    .unwrap();
    assert_eq!(tr.leader, 0);
    assert!(tr.collapsed_at.is_some());
}
