//! Theory: closed forms, the exact optimum and the scaling-law fit against independent truths.
use pyramidbench::theory::closed_form::{
    alpha_star, coverage, coverage_weights, coverage_weights_at, eq7_step, power_weights,
};
use pyramidbench::theory::exact::{brute_force_k3, exact_loss, exact_optimum, Constraints};
use pyramidbench::theory::fit::{fit_power_law, fit_with_bootstrap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(20240605)
}

fn on_simplex(w: &[f64]) -> bool {
    w.iter().all(|&x| (0.0..=1.0 + 1e-12).contains(&x))
        && (w.iter().sum::<f64>() - 1.0).abs() < 1e-9
}

#[test]
fn alpha_star_paper_point_by_hand() {
    // ln 4.1 = 1.4109870; 0.38·1.4109870 = 0.5361751; + 1/(3−1) = 1.0361751;
    // 1.4109870 / 1.0361751 = 1.3617265 (not the paper's stated 1.28).
    let a = alpha_star(4.1, 0.38, 3).unwrap();
    assert!((a - 1.3617265).abs() < 1e-6, "{a}");
    // ρ = 1 → log ρ = 0 → α* = 0; K = 1 → α* = 0.
    assert_eq!(alpha_star(1.0, 0.38, 3).unwrap(), 0.0);
    assert_eq!(alpha_star(4.1, 0.38, 1).unwrap(), 0.0);
    assert!(alpha_star(4.1, 1.2, 3).is_err());
    assert!(alpha_star(0.5, 0.38, 3).is_err());
}

#[test]
fn power_weights_properties() {
    let mut r = rng();
    for _ in 0..500 {
        let k = r.gen_range(1..8);
        let q: Vec<f64> = (0..k).map(|_| r.gen_range(0.01..20.0)).collect();
        let alpha = r.gen_range(0.0..6.0);
        let w = power_weights(&q, alpha).unwrap();
        assert!(on_simplex(&w));
        // α = 0 gives uniform.
        let u = power_weights(&q, 0.0).unwrap();
        assert!(u.iter().all(|&x| (x - 1.0 / k as f64).abs() < 1e-12));
        // Monotone in q for α > 0: q_i > q_j ⇒ w_i > w_j.
        if alpha > 1e-3 {
            for i in 0..k {
                for j in 0..k {
                    if q[i] > q[j] * (1.0 + 1e-6) {
                        assert!(w[i] > w[j], "q {q:?} alpha {alpha} w {w:?}");
                    }
                }
            }
        }
    }
    assert!(power_weights(&[1.0, 0.0], 1.0).is_err());
    assert!(power_weights(&[1.0, f64::NAN], 1.0).is_err());
    assert!(power_weights(&[], 1.0).is_err());
}

#[test]
fn coverage_met_when_feasible_and_mu_smallest() {
    let mut r = rng();
    let mut tried = 0;
    for _ in 0..300 {
        let k = r.gen_range(2..6);
        let q: Vec<f64> = (0..k).map(|_| r.gen_range(0.5..5.0)).collect();
        let d: Vec<f64> = (0..k).map(|_| r.gen_range(0..10) as f64).collect();
        let alpha = r.gen_range(0.3..3.0);
        let w0 = power_weights(&q, alpha).unwrap();
        let c0 = coverage(&w0, &d);
        // A floor that some μ > 0 is known to reach: the coverage at a random μ_true.
        let mu_true = r.gen_range(0.01..5.0);
        let target = coverage(&coverage_weights_at(&q, &d, alpha, mu_true), &d);
        let s = coverage_weights(&q, &d, alpha, target).unwrap();
        assert!(on_simplex(&s.weights));
        assert!(
            s.coverage >= target - 1e-9,
            "coverage {} < {target}",
            s.coverage
        );
        assert!(
            s.mu <= mu_true * (1.0 + 1e-9),
            "mu {} > a known feasible {mu_true}",
            s.mu
        );
        if target <= c0 {
            assert_eq!(s.mu, 0.0);
        } else {
            tried += 1;
        }
    }
    assert!(tried > 50);
    // Infeasible: D_min above every tier's diversity.
    let e = coverage_weights(&[3.0, 2.0, 1.0], &[1.0, 2.0, 3.0], 1.2, 3.5).unwrap_err();
    assert!(e.to_string().contains("infeasible"), "{e}");
}

#[test]
fn eq7_step_by_hand() {
    // w = (0.5, 0.3, 0.2), G = (1, 0, −1), η = 0.1:
    // 0.5·e^0.1 = 0.5·1.1051709 = 0.5525855; 0.3·e^0 = 0.3; 0.2·e^−0.1 = 0.2·0.9048374 = 0.1809675;
    // Σ = 1.0335529; w' = (0.5346465, 0.2902609, 0.1750926).
    let w = eq7_step(&[0.5, 0.3, 0.2], &[1.0, 0.0, -1.0], 0.1).unwrap();
    let want = [0.5346465, 0.2902609, 0.1750926];
    for (a, b) in w.iter().zip(want) {
        assert!((a - b).abs() < 1e-6, "{w:?}");
    }
    assert!(eq7_step(&[0.5, 0.5], &[1.0], 0.1).is_err());
    assert!(eq7_step(&[0.5, 0.5], &[1.5, 0.0], 0.1).is_err());
}

#[test]
fn exact_optimum_matches_brute_force_k3() {
    let mut r = rng();
    for case in 0..40 {
        let q: Vec<f64> = (0..3).map(|_| r.gen_range(0.5..5.0)).collect();
        let beta = r.gen_range(0.1..0.9);
        let d: Vec<f64> = (0..3).map(|_| r.gen_range(1..10) as f64).collect();
        let mut cons = Constraints::default();
        if case % 2 == 0 {
            let dmax = d.iter().cloned().fold(0.0, f64::max);
            let dmin = d.iter().cloned().fold(f64::MAX, f64::min);
            cons.coverage = Some((d.clone(), dmin + r.gen_range(0.0..1.0) * (dmax - dmin)));
        }
        if case % 3 == 0 {
            cons.caps = Some((0..3).map(|_| r.gen_range(0.35..1.0)).collect());
        }
        let w = exact_optimum(&q, beta, &cons).unwrap();
        assert!(on_simplex(&w));
        if let Some(c) = &cons.caps {
            assert!(w.iter().zip(c).all(|(a, b)| *a <= b + 1e-9));
        }
        if let Some((d, m)) = &cons.coverage {
            assert!(coverage(&w, d) >= m - 1e-9);
        }
        let s = exact_loss(&w, &q, beta);
        let (sb, _) = brute_force_k3(&q, beta, &cons, 400).unwrap();
        // Global optimum: never worse than any feasible grid point, and the grid gets close.
        assert!(s <= sb + 1e-12, "case {case}: vertex {s} > grid {sb}");
        assert!(sb - s < 0.02, "case {case}: grid {sb} far above vertex {s}");
    }
    // Without constraints the concave objective puts all mass on the best tier.
    let w = exact_optimum(&[2.0, 4.0, 1.0], 0.38, &Constraints::default()).unwrap();
    assert_eq!(w, vec![0.0, 1.0, 0.0]);
}

#[test]
fn fit_recovers_beta_noiseless() {
    for &(a, beta, linf) in &[(3.0, 0.38, 0.2), (10.0, 0.7, 0.05), (1.5, 0.25, 0.0)] {
        let pts: Vec<(f64, f64)> = [1e3, 3e3, 1e4, 3e4, 1e5, 1e6]
            .iter()
            .map(|&n: &f64| (n, a * n.powf(-beta) + linf))
            .collect();
        let f = fit_power_law(&pts).unwrap();
        assert!((f.beta - beta).abs() < 1e-3, "beta {} vs {beta}", f.beta);
        assert!((f.a - a).abs() / a < 1e-2, "A {} vs {a}", f.a);
        assert!((f.l_inf - linf).abs() < 1e-3, "L_inf {} vs {linf}", f.l_inf);
    }
    assert!(fit_power_law(&[(1.0, 1.0), (2.0, 0.5)]).is_err());
    assert!(fit_power_law(&[(1.0, 1.0), (2.0, 0.5), (-3.0, 0.2)]).is_err());
}

#[test]
fn bootstrap_is_seeded_and_covers_truth() {
    let mut r = rng();
    let pts: Vec<(f64, f64)> = [1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5]
        .iter()
        .map(|&n: &f64| (n, 2.0 * n.powf(-0.4) + 0.1 + r.gen_range(-2e-4..2e-4)))
        .collect();
    let a = fit_with_bootstrap(&pts, 200, 7).unwrap();
    let b = fit_with_bootstrap(&pts, 200, 7).unwrap();
    assert_eq!(a.beta_ci, b.beta_ci);
    assert!(a.beta_ci[0] <= a.fit.beta && a.fit.beta <= a.beta_ci[1]);
    assert!(a.beta_ci[0] < 0.4 + 0.05 && a.beta_ci[1] > 0.4 - 0.05);
}
