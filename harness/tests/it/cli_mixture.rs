//! The `bench weights` / `bench theory` binaries: JSON shape, every name runs, bad input exits != 0.
use std::process::Command;

fn bench(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

#[test]
fn weights_json_and_every_name() {
    let (ok, out, err) = bench(&[
        "weights",
        "--method",
        "uniform",
        "--quality",
        "3,2,1",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["alpha"].is_null());
    assert_eq!(v["weights"].as_array().unwrap().len(), 3);
    let (ok, out, _) = bench(&[
        "weights",
        "--method",
        "pyramidmix-static",
        "--quality",
        "1,4.1,2",
        "--json",
    ]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let w: Vec<f64> = v["weights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // Input order kept: the 4.1 entry is the heaviest.
    assert!(w[1] > w[2] && w[2] > w[0]);
    assert!((v["alpha"].as_f64().unwrap() - 1.3617265).abs() < 1e-6);
    for line in bench(&["weights", "--method", "?", "--quality", "1"])
        .2
        .split("known: ")
        .nth(1)
        .unwrap()
        .trim()
        .trim_end_matches(')')
        .split(", ")
    {
        let (ok, out, err) = bench(&[
            "weights",
            "--method",
            line,
            "--quality",
            "4,3.5,3,2,1.5,1.2,1,0.8",
            "--sizes",
            "100,200,300,400,500,600,700,800",
            "--min-coverage",
            "1.5",
            "--tasks",
            "a,b,a+c,c,a,b+c,b,c",
            "--json",
        ]);
        assert!(ok, "{line}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let s: f64 = v["weights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .sum();
        assert!((s - 1.0).abs() < 1e-9, "{line}");
    }
}

#[test]
fn bad_inputs_exit_nonzero_with_one_line() {
    for args in [
        vec!["weights", "--method", "pyramidmix", "--quality", "1,0,2"],
        vec!["weights", "--method", "pyramidmix", "--quality", "1,-2,2"],
        vec!["weights", "--method", "pyramidmix", "--quality", "1,nan,2"],
        vec!["weights", "--method", "pyramidmix", "--quality", "1,x,2"],
        vec![
            "weights",
            "--method",
            "pyramidmix",
            "--quality",
            "3,2,1",
            "--k",
            "2",
        ],
        vec![
            "weights",
            "--method",
            "temperature",
            "--quality",
            "3,2,1",
            "--sizes",
            "1,2,3",
            "--temperature",
            "0",
        ],
        vec![
            "weights",
            "--method",
            "temperature",
            "--quality",
            "3,2,1",
            "--sizes",
            "1,2",
        ],
        vec!["weights", "--method", "nope", "--quality", "3,2,1"],
        vec![
            "weights",
            "--method",
            "pyramidmix-coverage",
            "--quality",
            "3,2,1",
            "--diversity",
            "1,2,3",
            "--level",
            "tier",
            "--min-coverage",
            "9",
        ],
        vec!["theory", "fit", "--points", "1:1,2:0.5"],
        vec!["theory", "check", "--quality", "3,2,1", "--k", "2"],
    ] {
        let (ok, _, err) = bench(&args);
        assert!(!ok, "{args:?} succeeded");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
    }
}

#[test]
fn theory_fit_json_keys() {
    let pts: Vec<String> = [1e3f64, 3e3, 1e4, 3e4, 1e5]
        .iter()
        .map(|n| format!("{n}:{}", 2.0 * n.powf(-0.38) + 0.1))
        .collect();
    let (ok, out, err) = bench(&[
        "theory",
        "fit",
        "--points",
        &pts.join(","),
        "--bootstrap",
        "50",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for k in ["A", "beta", "L_inf", "A_ci", "beta_ci", "L_inf_ci"] {
        assert!(!v[k].is_null(), "{k}");
    }
    assert!((v["beta"].as_f64().unwrap() - 0.38).abs() < 1e-3);
}

#[test]
fn alignment_variants_run_by_name_with_their_target_and_bounds() {
    let json = |m: &str, extra: &[&str]| {
        let mut a = vec!["weights", "--method", m, "--quality", "3,2,1", "--json"];
        a.extend_from_slice(extra);
        let (ok, out, err) = bench(&a);
        assert!(ok, "{m}: {err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()
    };
    assert_eq!(json("pyramidmix", &[])["alignment_target"], "mixture");
    assert_eq!(
        json("pyramidmix-heldout-align", &[])["alignment_target"],
        "held-out"
    );
    assert_eq!(
        json("pyramidmix-loo", &[])["alignment_target"],
        "leave-one-out"
    );
    assert!(json("pyramidmix-static", &[])["alignment_target"].is_null());
    // Anchored: the bounds are w*/c and c w* of its own (Eq. 6 here) start.
    let v = json("pyramidmix-anchored", &["--anchor-factor", "1.5"]);
    let w: Vec<f64> = serde_json::from_value(v["tier_weights"].clone()).unwrap();
    let lo: Vec<f64> = serde_json::from_value(v["anchor_bounds"]["low"].clone()).unwrap();
    let hi: Vec<f64> = serde_json::from_value(v["anchor_bounds"]["high"].clone()).unwrap();
    for k in 0..3 {
        assert!((lo[k] - w[k] / 1.5).abs() < 1e-12 && (hi[k] - w[k] * 1.5).abs() < 1e-12);
    }
    let (ok, _, err) = bench(&[
        "weights",
        "--method",
        "pyramidmix-anchored",
        "--quality",
        "3,2,1",
        "--anchor-factor",
        "0.5",
    ]);
    assert!(!ok && err.contains("anchor-factor"), "{err}");
}

#[test]
fn theory_online_shows_the_collapse_and_refuses_bad_cosines() {
    let (ok, out, err) = bench(&["theory", "online", "--norms", "1,1.3,1.8"]);
    assert!(ok, "{err}");
    assert!(
        out.contains("runs to argmax_k w_k(0)|g_k| = Tier 3"),
        "{out}"
    );
    let (ok, _, err) = bench(&["theory", "online", "--cosine=-0.9"]);
    assert!(!ok && err.contains("positive semi-definite"), "{err}");
    let (ok, _, err) = bench(&["theory", "online", "--target", "heldout"]);
    assert!(!ok && err.contains("--heldout-cosine"), "{err}");
}

#[test]
fn theory_fit_on_rising_losses_is_refused_as_at_its_bounds() {
    // Losses that rise with N: no decreasing power law fits, the best is A = 0 (flat).
    let (ok, out, err) = bench(&[
        "theory",
        "fit",
        "--points",
        "1000:1.0,3000:1.1,10000:1.25,30000:1.4",
        "--bootstrap",
        "20",
    ]);
    assert!(!ok, "a fit at its bounds exited 0: {out}");
    assert!(
        out.contains("A     = 0.000000"),
        "the fit is still shown: {out}"
    );
    let last = err.trim().lines().last().unwrap_or("");
    assert!(
        last.starts_with("error: ")
            && last.contains("the fit sits at its bounds")
            && last.contains("A = 0"),
        "{err}"
    );
}
