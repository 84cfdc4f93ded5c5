//! Mixture strategies: registry, tiers, simplex, coverage, online updates, validation.
use pyramidbench::mixture::{
    registry, tiers, Dataset, Mixture, MixtureInput, SplitRule, StrategyConfig, TrainingSignal,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn ds(name: &str, q: f64, size: u64, emb: &[&str]) -> Dataset {
    Dataset {
        name: name.into(),
        quality: q,
        size,
        embodiments: emb.iter().map(|s| s.to_string()).collect(),
        tier: None,
    }
}

fn random_input(r: &mut ChaCha8Rng, n: usize) -> MixtureInput {
    let robots = [
        "franka", "widowx", "ur5", "sawyer", "kuka", "jaco", "panda", "xarm",
    ];
    MixtureInput::new(
        (0..n)
            .map(|i| {
                let e: Vec<&str> = (0..r.gen_range(1..3))
                    .map(|_| robots[r.gen_range(0..robots.len())])
                    .collect();
                ds(
                    &format!("d{i}"),
                    r.gen_range(0.2..5.0),
                    r.gen_range(10..100_000),
                    &e,
                )
            })
            .collect(),
    )
}

fn check_mixture(m: &Mixture) {
    for w in [&m.tier_weights, &m.dataset_weights] {
        assert!(
            w.iter().all(|&x| (-1e-15..=1.0 + 1e-12).contains(&x)),
            "{w:?}"
        );
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{w:?}");
    }
    for (i, &t) in m.tiering.tier_of.iter().enumerate() {
        assert!((m.dataset_weights[i] - m.tier_weights[t - 1] * m.within_tier[i]).abs() < 1e-12);
    }
}

#[test]
fn registry_has_every_strategy() {
    let names = registry::names();
    for n in [
        "uniform",
        "quality-filter",
        "temperature",
        "octo-size-weighted",
        "pyramidmix-static",
        "pyramidmix-coverage",
        "pyramidmix",
        "alpha-1",
        "alpha-0",
        "no-coverage",
        "gradient-only",
        "beta-0.25",
        "delta-short",
        "delta-long",
        "k-2",
        "k-5",
        "exact-optimum",
        "remix-dro",
    ] {
        assert!(names.contains(&n), "{n} missing");
        assert_eq!(
            registry::build(n, &StrategyConfig::default())
                .unwrap()
                .name(),
            n
        );
    }
    let e = registry::build("nope", &StrategyConfig::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("nope") && e.contains("pyramidmix-coverage"),
        "{e}"
    );
    let bad = StrategyConfig {
        temperature: 0.0,
        ..StrategyConfig::default()
    };
    assert!(registry::build("temperature", &bad)
        .err()
        .unwrap()
        .to_string()
        .contains("temperature"));
}

#[test]
fn tiers_by_percentile_by_hand() {
    // q = 1..8: q25 = 1 + 0.25·7 = 2.75, q75 = 1 + 0.75·7 = 6.25.
    let q: Vec<f64> = (1..=8).map(|x| x as f64).collect();
    assert_eq!(tiers::assign(&q, 3), vec![3, 3, 2, 2, 2, 2, 1, 1]);
    // K = 2: median 4.5.
    assert_eq!(tiers::assign(&q, 2), vec![2, 2, 2, 2, 1, 1, 1, 1]);
    // K = 5: q20, q40, q60, q80 = 2.4, 3.8, 5.2, 6.6.
    assert_eq!(tiers::assign(&q, 5), vec![5, 5, 4, 3, 3, 2, 1, 1]);
    // Per-tier quality = member mean; diversity = distinct embodiments.
    let input = MixtureInput::new(vec![
        ds("a", 4.0, 1, &["franka"]),
        ds("b", 3.9, 1, &["franka", "widowx"]),
        ds("c", 2.0, 1, &["ur5"]),
        ds("d", 1.0, 1, &["ur5"]),
    ]);
    let t = tiers::tiering(&input, 2).unwrap();
    assert_eq!(t.tier_of, vec![1, 1, 2, 2]);
    assert!((t.quality[0] - 3.95).abs() < 1e-12 && (t.quality[1] - 1.5).abs() < 1e-12);
    assert_eq!(t.diversity, vec![2, 1]);
}

#[test]
fn every_strategy_on_the_simplex_random_inputs() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    for trial in 0..40 {
        let n = r.gen_range(3..14);
        let input = random_input(&mut r, n);
        for &name in &registry::names() {
            let cfg = StrategyConfig {
                split: if trial % 2 == 0 {
                    SplitRule::Uniform
                } else {
                    SplitRule::SizeProportional
                },
                ..StrategyConfig::default()
            };
            let mut s = registry::build(name, &cfg).unwrap();
            let m = s
                .initial_weights(&input)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            check_mixture(&m);
            let k = m.tiering.k;
            let sig = TrainingSignal {
                step: 1,
                tier_alignment: Some((0..k).map(|_| r.gen_range(-1.0..1.0)).collect()),
                dataset_losses: Some(
                    (0..input.datasets.len())
                        .map(|_| r.gen_range(0.0..2.0))
                        .collect(),
                ),
                reference_losses: Some(
                    (0..input.datasets.len())
                        .map(|_| r.gen_range(0.0..2.0))
                        .collect(),
                ),
            };
            let m2 = s.update(&m, &sig).unwrap_or_else(|e| panic!("{name}: {e}"));
            check_mixture(&m2);
            if s.update_interval(500_000).is_none() {
                assert_eq!(m2, m, "{name} is static but changed");
            }
        }
    }
}

#[test]
fn coverage_strategy_meets_floor_and_errors_when_infeasible() {
    let input = MixtureInput::new(vec![
        ds("a", 4.0, 10, &["franka"]),
        ds("b", 3.0, 10, &["widowx"]),
        ds("c", 2.0, 10, &["ur5", "kuka"]),
        ds("d", 1.5, 10, &["jaco", "xarm", "sawyer"]),
        ds("e", 1.0, 10, &["panda", "baxter", "stretch"]),
    ]);
    // Tiers: q25 = 1.5, q75 = 3 → T1 {a, b} D=2, T2 {c, d} D=5, T3 {e} D=3.
    let cfg = StrategyConfig {
        min_coverage: Some(3.5),
        ..StrategyConfig::default()
    };
    let m = registry::build("pyramidmix-coverage", &cfg)
        .unwrap()
        .initial_weights(&input)
        .unwrap();
    let d = &m.tiering.diversity;
    assert_eq!(d, &vec![2, 5, 3]);
    let cov: f64 = m
        .tier_weights
        .iter()
        .zip(d)
        .map(|(w, d)| w * *d as f64)
        .sum();
    assert!(cov >= 3.5 - 1e-9, "coverage {cov}");
    assert!(m.mu.unwrap() > 0.0);
    let no_cov = registry::build("no-coverage", &cfg)
        .unwrap()
        .initial_weights(&input)
        .unwrap();
    assert!(no_cov.mu.is_none());
    let cfg = StrategyConfig {
        min_coverage: Some(6.0),
        ..StrategyConfig::default()
    };
    let e = registry::build("pyramidmix", &cfg)
        .unwrap()
        .initial_weights(&input)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("min-coverage") && e.contains("infeasible"),
        "{e}"
    );
}

#[test]
fn pyramidmix_update_is_eq7_and_intervals() {
    let input = MixtureInput::new(vec![
        ds("a", 4.1, 10, &["x"]),
        ds("b", 2.0, 10, &["y"]),
        ds("c", 1.0, 10, &["z"]),
    ]);
    let mut s = registry::build("pyramidmix", &StrategyConfig::default()).unwrap();
    let m = s.initial_weights(&input).unwrap();
    let g = [0.9, 0.1, -0.5];
    let m2 = s
        .update(
            &m,
            &TrainingSignal {
                tier_alignment: Some(g.to_vec()),
                ..Default::default()
            },
        )
        .unwrap();
    let un: Vec<f64> = m
        .tier_weights
        .iter()
        .zip(g)
        .map(|(w, g)| w * (0.1 * g).exp())
        .collect();
    let z: f64 = un.iter().sum();
    for (a, b) in m2.tier_weights.iter().zip(&un) {
        assert!((a - b / z).abs() < 1e-12);
    }
    assert!(s.update(&m, &TrainingSignal::default()).is_err());
    let iv = |n: &str| {
        registry::build(n, &StrategyConfig::default())
            .unwrap()
            .update_interval(500_000)
    };
    assert_eq!(iv("pyramidmix"), Some(5_000));
    assert_eq!(iv("delta-short"), Some(1_000));
    assert_eq!(iv("delta-long"), Some(50_000));
    assert_eq!(iv("pyramidmix-static"), None);
    assert_eq!(iv("uniform"), None);
}

#[test]
fn remix_dro_upweights_excess_loss() {
    let input = MixtureInput::new(vec![
        ds("a", 1.0, 10, &["x"]),
        ds("b", 2.0, 10, &["y"]),
        ds("c", 3.0, 10, &["z"]),
    ]);
    let mut s = registry::build("remix-dro", &StrategyConfig::default()).unwrap();
    let m = s.initial_weights(&input).unwrap();
    let sig = TrainingSignal {
        dataset_losses: Some(vec![1.5, 1.0, 0.5]),
        reference_losses: Some(vec![1.0, 1.0, 1.0]),
        ..Default::default()
    };
    let m2 = s.update(&m, &sig).unwrap();
    // λ = (0.5, 0, 0): w ∝ (e^0.5, 1, 1)/3 → (0.45186, 0.27407, 0.27407), then 0.999·w + 0.001/3.
    let e = 0.5f64.exp();
    let want = [e / (e + 2.0), 1.0 / (e + 2.0), 1.0 / (e + 2.0)].map(|w| 0.999 * w + 0.001 / 3.0);
    for (a, b) in m2.dataset_weights.iter().zip(want) {
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn validation_errors_name_the_argument() {
    let cfg = StrategyConfig::default();
    let s = registry::build("pyramidmix", &cfg).unwrap();
    let e = s
        .initial_weights(&MixtureInput::new(vec![]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("empty"), "{e}");
    for bad in [0.0, -1.0, f64::NAN] {
        let e = s
            .initial_weights(&MixtureInput::new(vec![
                ds("a", 1.0, 1, &["x"]),
                ds("b", bad, 1, &["y"]),
            ]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("quality") && e.contains("'b'"), "{e}");
    }
    let mut input = MixtureInput::new(vec![ds("a", 2.0, 1, &["x"]), ds("b", 1.0, 1, &["y"])]);
    input.datasets[0].tier = Some(1);
    input.datasets[1].tier = Some(2);
    let e = s.initial_weights(&input).unwrap_err().to_string();
    assert!(e.contains("K mismatch"), "{e}");
    let e = registry::build("temperature", &cfg)
        .unwrap()
        .initial_weights(&MixtureInput::new(vec![ds("a", 2.0, 0, &["x"])]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("sizes"), "{e}");
}

#[test]
fn exact_optimum_respects_epoch_caps() {
    let input = MixtureInput {
        datasets: vec![
            ds("a", 4.0, 1000, &["x"]),
            ds("b", 2.0, 3000, &["y"]),
            ds("c", 1.0, 20000, &["z"]),
        ],
        draws: Some(10_000),
    };
    let cfg = StrategyConfig {
        max_epochs: Some(2.0),
        ..StrategyConfig::default()
    };
    let m = registry::build("exact-optimum", &cfg)
        .unwrap()
        .initial_weights(&input)
        .unwrap();
    // Tier caps (one dataset per tier): a 2·1000/10000 = 0.2, b 0.6, c 4. S = Σ w^0.62/q at the
    // polytope's vertices: (0.2, 0.6, 0.2) → 0.0922 + 0.3643 + 0.3687 = 0.8251;
    // (0, 0.6, 0.4) → 0.9309; (0.2, 0, 0.8) → 0.9630; (0, 0, 1) → 1. Optimum (0.2, 0.6, 0.2).
    let want = [0.2, 0.6, 0.2];
    for (a, b) in m.tier_weights.iter().zip(want) {
        assert!((a - b).abs() < 1e-9, "{:?}", m.tier_weights);
    }
    // Without the b cap binding (b = 5000 → cap 1.0) the pure Tier-2 vertex wins:
    // (0, 1, 0) → 1/2 = 0.5 < (0.2, 0.8, 0) → 0.0922 + 0.4354 = 0.5276 (concavity penalises mixing).
    let mut input = input;
    input.datasets[1].size = 5000;
    let m = registry::build("exact-optimum", &cfg)
        .unwrap()
        .initial_weights(&input)
        .unwrap();
    for (a, b) in m.tier_weights.iter().zip([0.0, 1.0, 0.0]) {
        assert!((a - b).abs() < 1e-9, "{:?}", m.tier_weights);
    }
}
