//! The statistics against scipy: harness/tests/fixtures/stats_reference.json, written by
//! tests/reference/gen_stats_reference.py (kept in sync by tests/test_stats_reference.py).
use pyramidbench::stats::{fisher, paired, power, sequential, special, welch, wilson};
use serde_json::Value;

fn fixture() -> Value {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/stats_reference.json"
    );
    serde_json::from_str(&std::fs::read_to_string(p).expect("fixture")).expect("json")
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

fn u(v: &Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or_else(|| panic!("{k} in {v}"))
}

fn close(got: f64, want: f64, rel: f64, what: &str) {
    let tol = rel * want.abs().max(1e-300) + 1e-300;
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:e}, scipy {want:e} (rel diff {:e})",
        ((got - want) / want).abs()
    );
}

fn cases<'a>(fx: &'a Value, key: &str) -> &'a Vec<Value> {
    let c = fx[key].as_array().unwrap_or_else(|| panic!("{key}"));
    assert!(!c.is_empty(), "{key} has no cases");
    c
}

#[test]
fn welch_matches_scipy_ttest_ind_unequal_var() {
    let fx = fixture();
    for c in cases(&fx, "welch") {
        let xs = |k: &str| -> Vec<f64> {
            c[k].as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        match welch::welch(&xs("a"), &xs("b")) {
            welch::WelchOutcome::Tested { t, df, p } => {
                close(t, f(c, "t"), 1e-9, "t");
                close(df, f(c, "df"), 1e-9, "df");
                close(p, f(c, "p"), 1e-8, "p");
            }
            o => panic!("{o:?} for {c}"),
        }
    }
}

#[test]
fn distributions_match_scipy() {
    let fx = fixture();
    for c in cases(&fx, "t_sf") {
        close(
            special::t_sf(f(c, "t"), f(c, "df")),
            f(c, "sf"),
            1e-10,
            "t.sf",
        );
    }
    for c in cases(&fx, "t_ppf") {
        close(
            special::t_ppf(f(c, "p"), f(c, "df")),
            f(c, "x"),
            1e-10,
            "t.ppf",
        );
    }
    for c in cases(&fx, "norm_ppf") {
        close(special::normal_ppf(f(c, "p")), f(c, "x"), 1e-12, "norm.ppf");
    }
    for c in cases(&fx, "norm_cdf") {
        close(special::normal_cdf(f(c, "x")), f(c, "p"), 1e-12, "norm.cdf");
    }
    for c in cases(&fx, "betainc") {
        let got = special::beta_inc(f(c, "a"), f(c, "b"), f(c, "x"));
        close(got, f(c, "i"), 1e-11, "betainc");
    }
}

#[test]
fn wilson_matches_the_hand_formula() {
    let fx = fixture();
    for c in cases(&fx, "wilson95") {
        let i = wilson::wilson(u(c, "k"), u(c, "n"), 0.95).unwrap();
        assert!((i.lo - f(c, "lo")).abs() < 1e-13, "lo {c}");
        assert!((i.hi - f(c, "hi")).abs() < 1e-13, "hi {c}");
    }
}

#[test]
fn regression_mde_matches_scipy_fisher_and_binom() {
    let fx = fixture();
    for c in cases(&fx, "mde_drop") {
        let (x0, n0, n1, a) = (u(c, "x0"), u(c, "n0"), u(c, "n1"), f(c, "alpha"));
        assert_eq!(
            power::drop_critical_count(x0, n0, n1, a),
            Some(u(c, "c")),
            "critical count {c}"
        );
        let d = power::mde_drop(x0, n0, n1, a, 0.8).unwrap();
        close(d, f(c, "mde"), 1e-7, &format!("mde drop {c}"));
    }
}

#[test]
fn sign_test_matches_scipy_binomtest_two_sided() {
    let fx = fixture();
    for c in cases(&fx, "sign_test") {
        let p = paired::sign_test(u(c, "b"), u(c, "c"));
        close(p, f(c, "p"), 1e-9, &format!("sign test {c}"));
    }
}

#[test]
fn fisher_matches_scipy_fisher_exact_less() {
    let fx = fixture();
    for c in cases(&fx, "fisher_less") {
        let p = fisher::fisher_less(u(c, "x1"), u(c, "n1"), u(c, "x2"), u(c, "n2")).unwrap();
        close(p, f(c, "p"), 1e-9, "fisher");
    }
}

#[test]
fn detectable_effects_match_scipy() {
    let fx = fixture();
    for c in cases(&fx, "mde_proportions") {
        let d = power::mde_proportions(f(c, "p0"), u(c, "n"), 0.05, 0.8).unwrap();
        close(d, f(c, "mde"), 1e-9, "mde_proportions");
    }
    for c in cases(&fx, "mde_seeds") {
        // Equal SDs and seeds per arm: Welch–Satterthwaite ν = 2(s − 1), the fixture's df.
        let (sd, s) = (f(c, "sd"), u(c, "seeds"));
        let d = power::mde_seeds(sd, s, sd, s, 0.05, 0.8).unwrap();
        close(d.mde, f(c, "mde"), 1e-9, "mde_seeds");
    }
}

#[test]
fn mixture_lr_matches_numerical_integration() {
    let fx = fixture();
    for c in cases(&fx, "msprt") {
        let (p, m) = sequential::log_mixture_lr(u(c, "x"), u(c, "y"), f(c, "a"));
        assert!((p - f(c, "ln_lr_plus")).abs() < 1e-9, "plus {c}: {p}");
        assert!((m - f(c, "ln_lr_minus")).abs() < 1e-9, "minus {c}: {m}");
    }
}

/// The seed-level verdict against numbers scipy 1.15.3 printed once (pasted, not regenerated):
/// for each (a, b),
/// `r = scipy.stats.ttest_ind(a, b, equal_var=False)`: `r.pvalue`, `r.df`,
/// `r.confidence_interval(0.95)` (`.low`, `.high`), and
/// `scipy.stats.mannwhitneyu(a, b).statistic` (U, ties ½; P(X > Y) = U / (len(a)·len(b))).
#[test]
fn seed_level_verdict_matches_scipy() {
    use pyramidbench::stats::verdict;
    // (a, b, p, df, ci low, ci high, U)
    type Case = (&'static [f64], &'static [f64], f64, f64, f64, f64, f64);
    let cases: [Case; 4] = [
        (
            &[0.62, 0.55, 0.71, 0.58, 0.66],
            &[0.48, 0.52, 0.41, 0.57, 0.45],
            0.008320822071597966,
            7.994823648163365,
            0.046560193252888044,
            0.22943980674711187,
            24.0,
        ),
        (
            &[0.30, 0.45],
            &[0.35, 0.20, 0.28],
            0.3921481550674498,
            1.685195327541692,
            -0.3497096197680386,
            0.5463762864347053,
            5.0,
        ),
        (
            &[0.80, 0.76, 0.80],
            &[0.80, 0.70, 0.74, 0.62],
            0.15353752766147255,
            3.708647558788473,
            -0.04301751218276702,
            0.18635084551610032,
            10.0,
        ),
        (
            &[0.5, 0.5, 0.5],
            &[0.1, 0.3],
            0.20483276469913345,
            1.0,
            -0.9706204736432094,
            1.5706204736432094,
            6.0,
        ),
    ];
    for (a, b, p, df, lo, hi, u) in cases {
        let v = verdict::cell(a, b);
        match v.test {
            welch::WelchOutcome::Tested { df: d, p: q, .. } => {
                close(q, p, 1e-8, "Welch p");
                close(d, df, 1e-9, "Welch df");
            }
            o => panic!("{o:?} for {a:?} {b:?}"),
        }
        let ci = v.ci.expect("interval");
        close(ci.lo, lo, 1e-9, "ci low");
        close(ci.hi, hi, 1e-9, "ci high");
        assert_eq!(verdict::mann_whitney_u(a, b), u, "U of {a:?} {b:?}");
        close(
            v.poi.unwrap(),
            u / (a.len() * b.len()) as f64,
            1e-15,
            "P(X>Y)",
        );
        assert_eq!(v.mark(), welch::mark(Some(p)));
    }
}
