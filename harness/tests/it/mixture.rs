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
    let mut input = MixtureInput::new(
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
    );
    // tasks for the task-matched schedules (no draws: the other inputs stay as they were);
    // each task has a single-task dataset, as on the default corpus
    let vocab: [&[&str]; 4] = [&["pick"], &["stack"], &["drawer"], &["pick", "drawer"]];
    input.tasks = (0..n)
        .map(|i| vocab[i % 4].iter().map(|t| t.to_string()).collect())
        .collect();
    input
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
        "pyramidmix-heldout-align",
        "pyramidmix-loo",
        "pyramidmix-anchored",
        "exact-optimum",
        "remix-dro",
        "pyramidmix-two-batch",
        "align-trajectories",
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
        tasks: Vec::new(),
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

/// Three datasets in three tiers (q 3, 2, 1), one per tier.
fn three_tiers() -> MixtureInput {
    MixtureInput::new(vec![
        ds("a", 3.0, 10, &["panda"]),
        ds("b", 2.0, 10, &["sawyer"]),
        ds("c", 1.0, 10, &["ur5"]),
    ])
}

/// One update of `method` from tier weights `w` with G_k from the Gram matrix of g1 = (1, 0),
/// g2 = (0, 1), g3 = (1, 1) and g_val = (0, 1), under the strategy's own alignment target.
fn update_on_hand_gradients(method: &str, w: [f64; 3]) -> (Vec<f64>, Vec<f64>) {
    use pyramidbench::theory::online::{alignments, Gram};
    let mut s = registry::build(method, &StrategyConfig::default()).unwrap();
    let init = s.initial_weights(&three_tiers()).unwrap();
    let current = init.with_tier_weights(w.to_vec());
    let gram = Gram::from_vectors(
        &[vec![1.0, 0.0], vec![0.0, 1.0], vec![1.0, 1.0]],
        Some(&[0.0, 1.0]),
    )
    .unwrap();
    let g = alignments(&gram, &w, s.alignment_target()).unwrap();
    let signal = TrainingSignal {
        step: 50,
        tier_alignment: Some(g.clone()),
        ..Default::default()
    };
    (s.update(&current, &signal).unwrap().tier_weights, g)
}

fn assert_close(got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len());
    for (a, b) in got.iter().zip(want) {
        assert!((a - b).abs() <= tol, "{got:?} vs {want:?}");
    }
}

#[test]
fn alignment_variants_update_on_hand_computed_gradients() {
    use pyramidbench::mixture::AlignmentTarget;
    let w = [0.5, 0.25, 0.25];
    // Eq. (7): g = (0.75, 0.5): G = (0.832050, 0.554700, 0.980581); w e^{0.1 G} normalised.
    let (full, g) = update_on_hand_gradients("pyramidmix", w);
    assert_close(&g, &[0.832_050_294, 0.554_700_196, 0.980_580_676], 1e-8);
    let u: Vec<f64> = w.iter().zip(&g).map(|(w, g)| w * (0.1 * g).exp()).collect();
    let s: f64 = u.iter().sum();
    assert_close(&full, &u.iter().map(|x| x / s).collect::<Vec<_>>(), 1e-12);
    // Held-out: G = cos(g_k, g_val) = (0, 1, 1/sqrt 2); (0.5, 0.25 e^0.1, 0.25 e^0.0707107)/sum
    // = (0.478647, 0.264494, 0.256859).
    let (ho, g) = update_on_hand_gradients("pyramidmix-heldout-align", w);
    assert_close(&g, &[0.0, 1.0, std::f64::consts::FRAC_1_SQRT_2], 1e-12);
    assert_close(&ho, &[0.478_647_353, 0.264_493_567, 0.256_859_080], 1e-8);
    // Leave-one-out: G = (0.447214, 0.316228, 0.948683) -> (0.495244, 0.244400, 0.260356).
    let (loo, g) = update_on_hand_gradients("pyramidmix-loo", w);
    assert_close(&g, &[0.447_213_595, 0.316_227_766, 0.948_683_298], 1e-8);
    assert_close(&loo, &[0.495_244_116, 0.244_399_710, 0.260_356_174], 1e-8);
    let cfg = StrategyConfig::default();
    for (name, t) in [
        ("pyramidmix", AlignmentTarget::Mixture),
        ("pyramidmix-heldout-align", AlignmentTarget::HeldOut),
        ("pyramidmix-loo", AlignmentTarget::LeaveOneOut),
        ("pyramidmix-anchored", AlignmentTarget::Mixture),
        ("remix-dro", AlignmentTarget::Mixture),
    ] {
        assert_eq!(
            registry::build(name, &cfg).unwrap().alignment_target(),
            t,
            "{name}"
        );
    }
}

#[test]
fn anchored_update_stays_on_its_box_by_hand() {
    // w* = (0.5, 0.3, 0.2), c = 2: bounds [0.25, 1], [0.15, 0.6], [0.1, 0.4]. From the corner
    // w = (0.25, 0.35, 0.4) with G = (-1, 0, 1), Eq. (7) gives (0.222149, 0.343718, 0.434133),
    // outside the box on Tiers 1 and 3; the projection clips them to 0.25 and 0.4 and scales
    // the free Tier 2 to the rest, 0.35: the weights do not move.
    let mut s = registry::build("pyramidmix-anchored", &StrategyConfig::default()).unwrap();
    let init = s.initial_weights(&three_tiers()).unwrap();
    assert_eq!(init.anchor.as_deref(), Some(init.tier_weights.as_slice()));
    let mut current = init.with_tier_weights(vec![0.25, 0.35, 0.4]);
    current.anchor = Some(vec![0.5, 0.3, 0.2]);
    let signal = TrainingSignal {
        step: 50,
        tier_alignment: Some(vec![-1.0, 0.0, 1.0]),
        ..Default::default()
    };
    let next = s.update(&current, &signal).unwrap();
    assert_close(&next.tier_weights, &[0.25, 0.35, 0.4], 1e-12);
    assert_eq!(
        next.anchor, current.anchor,
        "the anchor travels with the mixture"
    );
    let free = registry::build("pyramidmix", &StrategyConfig::default())
        .unwrap()
        .update(&current, &signal)
        .unwrap();
    assert_close(
        &free.tier_weights,
        &[0.222_148_977, 0.343_717_625, 0.434_133_398],
        1e-8,
    );
    // c from the config: c = 1 pins the weights to w*.
    let cfg = StrategyConfig {
        anchor_factor: 1.0,
        ..StrategyConfig::default()
    };
    let mut pinned = registry::build("pyramidmix-anchored", &cfg).unwrap();
    let next = pinned.update(&current, &signal).unwrap();
    assert_close(&next.tier_weights, &[0.5, 0.3, 0.2], 1e-12);
    let bad = StrategyConfig {
        anchor_factor: 0.9,
        ..StrategyConfig::default()
    };
    let e = registry::build("pyramidmix-anchored", &bad)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("anchor-factor"), "{e}");
}

#[test]
fn anchored_weights_stay_within_the_factor_under_random_alignments() {
    // Property: from its own init on random corpora, any sequence of updates keeps every tier
    // within [w*/c, c w*] and on the simplex.
    let mut r = ChaCha8Rng::seed_from_u64(20);
    for c in [1.2, 2.0, 5.0] {
        let cfg = StrategyConfig {
            anchor_factor: c,
            ..StrategyConfig::default()
        };
        for _ in 0..20 {
            let n = r.gen_range(3..12);
            let input = random_input(&mut r, n);
            let mut s = registry::build("pyramidmix-anchored", &cfg).unwrap();
            let mut m = s.initial_weights(&input).unwrap();
            let star = m.tier_weights.clone();
            for step in 0..60 {
                let g: Vec<f64> = (0..star.len()).map(|_| r.gen_range(-1.0..1.0)).collect();
                m = s
                    .update(
                        &m,
                        &TrainingSignal {
                            step,
                            tier_alignment: Some(g),
                            ..Default::default()
                        },
                    )
                    .unwrap();
                check_mixture(&m);
                for (w, a) in m.tier_weights.iter().zip(&star) {
                    assert!(
                        *w >= a / c - 1e-12 && *w <= (a * c).min(1.0) + 1e-12,
                        "{w} {a} {c}"
                    );
                }
            }
        }
    }
}

/// A corpus where Eq. (6)'s weights favour the low-diversity Tier 1, so the equal-tiers floor
/// binds: T1 {a, b} D = 1, T2 {c..f} D = 4, T3 {g, h} D = 2 (q25, q75 between the bands).
fn binding_corpus() -> MixtureInput {
    MixtureInput::new(vec![
        ds("a", 2.0, 10, &["franka"]),
        ds("b", 1.9, 10, &["franka"]),
        ds("c", 1.0, 10, &["franka", "widowx"]),
        ds("d", 0.95, 10, &["ur5"]),
        ds("e", 0.9, 10, &["kuka"]),
        ds("f", 0.85, 10, &["widowx"]),
        ds("g", 0.5, 10, &["ur5"]),
        ds("h", 0.45, 10, &["kuka"]),
    ])
}

#[test]
fn equal_tiers_floor_is_mean_diversity_and_binds() {
    use pyramidbench::mixture::CoverageRule;
    let input = binding_corpus();
    let cfg = StrategyConfig {
        coverage_rule: Some(CoverageRule::EqualTiers),
        ..StrategyConfig::default()
    };
    let m = registry::build("pyramidmix", &cfg)
        .unwrap()
        .initial_weights(&input)
        .unwrap();
    assert_eq!(m.tiering.diversity, vec![1, 4, 2]);
    // Hand-derived: D_min = (1 + 4 + 2) / 3.
    let dmin = 7.0 / 3.0;
    assert!((CoverageRule::EqualTiers.floor(&m.tiering) - dmin).abs() < 1e-12);
    let cov = |w: &[f64]| w[0] + 4.0 * w[1] + 2.0 * w[2];
    assert!(m.mu.unwrap() > 0.0, "the floor binds");
    assert!(
        (cov(&m.tier_weights) - dmin).abs() < 1e-9,
        "active at D_min"
    );
    let free = registry::build("no-coverage", &cfg)
        .unwrap()
        .initial_weights(&input)
        .unwrap();
    assert!(
        cov(&free.tier_weights) < dmin,
        "Eq. (6) alone is below the floor"
    );
    // A number and a rule together are refused, naming the field.
    let both = StrategyConfig {
        min_coverage: Some(2.0),
        ..cfg
    };
    let e = registry::build("pyramidmix", &both)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("min-coverage") && e.contains("equal-tiers"),
        "{e}"
    );
}

/// Tier weights after each update over a 10k-step run under a fixed sequence of alignments
/// (tier 1 drifting up, the others down): the whole strategy, schedule included.
fn trajectory(name: &str, cfg: &StrategyConfig, input: &MixtureInput) -> Vec<(u64, Vec<f64>)> {
    let total = 10_000u64;
    let mut s = registry::build(name, cfg).unwrap();
    let mut m = s.initial_weights(input).unwrap();
    let mut out = vec![(0, m.tier_weights.clone())];
    if let Some(iv) = s.update_interval(total) {
        let mut step = iv;
        while step < total {
            let k = m.tier_weights.len();
            let g: Vec<f64> = (0..k)
                .map(|t| {
                    (0.9 - 0.3 * t as f64 + 0.01 * (step / iv) as f64 * (t as f64 - 1.0))
                        .clamp(-1.0, 1.0)
                })
                .collect();
            let signal = TrainingSignal {
                step,
                tier_alignment: Some(g),
                ..TrainingSignal::default()
            };
            m = s.update(&m, &signal).unwrap();
            out.push((step, m.tier_weights.clone()));
            step += iv;
        }
    }
    out
}

#[test]
fn no_two_table_2_rows_are_the_same_strategy_where_the_floor_binds() {
    use pyramidbench::mixture::CoverageRule;
    let input = binding_corpus();
    let cfg = StrategyConfig {
        coverage_rule: Some(CoverageRule::EqualTiers),
        ..StrategyConfig::default()
    };
    let mut rows = vec!["pyramidmix"];
    rows.extend(registry::ablations());
    let trajs: Vec<_> = rows.iter().map(|r| trajectory(r, &cfg, &input)).collect();
    let same = |a: &[(u64, Vec<f64>)], b: &[(u64, Vec<f64>)]| {
        a.len() == b.len()
            && a.iter().zip(b).all(|((sa, wa), (sb, wb))| {
                sa == sb
                    && wa.len() == wb.len()
                    && wa.iter().zip(wb).all(|(x, y)| (x - y).abs() < 1e-9)
            })
    };
    for i in 0..rows.len() {
        for j in i + 1..rows.len() {
            assert!(
                !same(&trajs[i], &trajs[j]),
                "Table 2 rows {} and {} are the same strategy",
                rows[i],
                rows[j]
            );
        }
    }
    // The check can fail: without a floor Eq. 2 is Eq. 6 and the coverage rows coincide.
    let free = StrategyConfig::default();
    assert!(same(
        &trajectory("pyramidmix", &free, &input),
        &trajectory("no-coverage", &free, &input)
    ));
}
