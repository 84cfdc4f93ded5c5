//! A run folder's fingerprint (`run.json`'s `fingerprint`): field name -> value for everything
//! its results depend on that `run.json`'s own fields (methods, seeds, trials, cells, eval
//! seed) do not already say. The engine builds it (`engine::fingerprint`); this module compares
//! two, so a resume and a report name the first field that differs.
use serde_json::Value;
use std::collections::BTreeMap;

/// Recorded fields, as `run.json` holds them.
pub type Fingerprint = BTreeMap<String, Value>;

/// A field that differs between a recorded fingerprint and another one.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub field: String,
    /// `None`: the field is not recorded there.
    pub recorded: Option<Value>,
    pub now: Option<Value>,
}

impl Difference {
    /// `FIELD is A in WHERE_A, B in WHERE_B`.
    pub fn between_places(&self, a: &str, b: &str) -> String {
        format!(
            "{} is {} in {a}, {} in {b}",
            self.field,
            show(&self.recorded),
            show(&self.now)
        )
    }
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} is {} there, {} now",
            self.field,
            show(&self.recorded),
            show(&self.now)
        )
    }
}

fn show(v: &Option<Value>) -> String {
    match v {
        None => "not recorded".to_string(),
        Some(v) => short(v),
    }
}

/// A value on one line, long ones cut (a hash stays recognisable by its start).
fn short(v: &Value) -> String {
    let s = match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(57).collect::<String>())
    } else {
        s
    }
}

/// The first of `now`'s fields (in its order) whose value `recorded` does not hold; a field
/// `recorded` lacks counts as differing only when `missing_differs`.
pub fn first_difference<'a>(
    recorded: &Fingerprint,
    now: impl IntoIterator<Item = (&'a str, &'a Value)>,
    missing_differs: bool,
) -> Option<Difference> {
    now.into_iter().find_map(|(k, v)| match recorded.get(k) {
        Some(r) if r == v => None,
        None if !missing_differs => None,
        None if added_default(k).as_ref() == Some(v) => None,
        r => Some(Difference {
            field: k.to_string(),
            recorded: r.cloned(),
            now: Some(v.clone()),
        }),
    })
}

/// Fields added to the fingerprint after run folders and baselines were recorded without them,
/// with the value that reproduces what ran before the field existed: a fingerprint lacking the
/// field matches one holding exactly this value (`quality.variant`: the paper's proxy, the only
/// one there was; `strategy.coverage`: no coverage rule).
pub fn added_default(field: &str) -> Option<Value> {
    match field {
        "quality.variant" => Some(Value::String("paper".into())),
        "strategy.coverage" => Some(Value::Null),
        _ => None,
    }
}

/// The first field (by name) in which two recorded fingerprints differ, either way round.
pub fn between(a: &Fingerprint, b: &Fingerprint) -> Option<Difference> {
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    keys.into_iter().find_map(|k| {
        let or_added = |f: &Fingerprint| f.get(k).cloned().or_else(|| added_default(k));
        if or_added(a) == or_added(b) {
            return None;
        }
        let (x, y) = (a.get(k), b.get(k));
        (x != y).then(|| Difference {
            field: k.clone(),
            recorded: x.cloned(),
            now: y.cloned(),
        })
    })
}

/// Twelve hex digits of the SHA-256 of a fingerprint (its canonical, key-sorted JSON).
pub fn short_hash(f: &Fingerprint) -> String {
    use sha2::{Digest, Sha256};
    let bytes = serde_json::to_vec(f).unwrap_or_default();
    Sha256::digest(&bytes)
        .iter()
        .take(6)
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn fp(pairs: &[(&str, Value)]) -> Fingerprint {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect()
    }

    fn diff(rec: &Fingerprint, now: &[(&str, Value)], missing: bool) -> Option<String> {
        first_difference(rec, now.iter().map(|(k, v)| (*k, v)), missing).map(|d| d.to_string())
    }

    #[test]
    fn a_field_added_later_matches_a_fingerprint_without_it_only_at_its_old_behaviour() {
        // A baseline recorded before `quality.variant` and `strategy.coverage` existed.
        let old = fp(&[("strategy.k", json!(3))]);
        let same = fp(&[
            ("strategy.k", json!(3)),
            ("quality.variant", json!("paper")),
            ("strategy.coverage", Value::Null),
        ]);
        assert_eq!(between(&old, &same), None);
        assert_eq!(between(&same, &old), None);
        let now = [
            ("quality.variant", json!("paper")),
            ("strategy.k", json!(3)),
        ];
        assert_eq!(diff(&old, &now, true), None);
        let other = fp(&[
            ("strategy.k", json!(3)),
            ("quality.variant", json!("covered")),
        ]);
        let d = between(&old, &other).expect("another variant differs");
        assert_eq!(d.field, "quality.variant");
        assert_eq!(d.recorded, None);
        let floor = fp(&[
            ("strategy.k", json!(3)),
            ("strategy.coverage", json!("equal-tiers")),
        ]);
        assert_eq!(
            between(&old, &floor).map(|d| d.field),
            Some("strategy.coverage".into())
        );
        let changed = [("quality.variant", json!("cell-norm"))];
        assert!(diff(&old, &changed, true)
            .unwrap()
            .contains("quality.variant"));
        // Any other field a recorded fingerprint lacks still differs.
        assert!(between(
            &old,
            &fp(&[("strategy.k", json!(3)), ("train.steps", json!(5))])
        )
        .is_some());
    }

    #[test]
    fn the_first_differing_field_is_named_in_the_current_order() {
        let rec = fp(&[
            ("train.steps", json!(20)),
            ("corpus", json!("smoke")),
            ("strategy.k", json!(3)),
        ]);
        let now = [
            ("corpus", json!("smoke")),
            ("strategy.k", json!(4)),
            ("train.steps", json!(40)),
        ];
        assert_eq!(
            diff(&rec, &now, true).as_deref(),
            Some("strategy.k is 3 there, 4 now")
        );
        // A field recorded nowhere differs only when asked to.
        let rec2 = fp(&[("corpus", json!("smoke"))]);
        assert_eq!(diff(&rec2, &[("corpus", json!("smoke"))], true), None);
        assert_eq!(diff(&rec2, &[("beta", json!(0.5))], false), None);
        assert_eq!(
            diff(&rec2, &[("beta", json!(0.5))], true).as_deref(),
            Some("beta is not recorded there, 0.5 now")
        );
        // Between two recorded ones: by name, either side's extra field.
        assert_eq!(
            between(&rec, &rec2).unwrap().to_string(),
            "strategy.k is 3 there, not recorded now"
        );
        assert_eq!(
            between(&rec, &rec2).unwrap().between_places("A", "B"),
            "strategy.k is 3 in A, not recorded in B"
        );
        assert_eq!(between(&rec, &rec.clone()), None);
        assert_ne!(short_hash(&rec), short_hash(&rec2));
        assert_eq!(short_hash(&rec).len(), 12);
        // Long values (hashes) are cut on one line.
        let h = "ab".repeat(40);
        let d = diff(
            &fp(&[("corpus.sha256", json!(h))]),
            &[("corpus.sha256", json!("cd"))],
            true,
        )
        .unwrap();
        assert!(
            d.contains("ababab") && d.contains("... there") && !d.contains(&h),
            "{d}"
        );
    }
}
