//! `{{placeholder}}` templates: every placeholder must be supplied, and every value used.
use crate::errors::{BenchError, Result};
use std::collections::BTreeMap;

pub const MD_TEMPLATE: &str = include_str!("../../../reports/templates/report.md.tmpl");
pub const HTML_TEMPLATE: &str = include_str!("../../../reports/templates/report.html.tmpl");

/// Replaces each `{{name}}` with `values[name]`; an unknown placeholder is an error naming it.
pub fn render(template: &str, name: &str, values: &BTreeMap<&str, String>) -> Result<String> {
    let mut out = String::with_capacity(template.len() * 2);
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let Some(end) = after.find("}}") else {
            return Err(BenchError::invalid(name, "unclosed '{{' in template"));
        };
        let key = after[..end].trim();
        match values.get(key) {
            Some(v) => out.push_str(v),
            None => {
                return Err(BenchError::invalid(
                    name,
                    format!("template placeholder '{{{{{key}}}}}' has no value"),
                ))
            }
        }
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_and_rejects_unknowns() {
        let mut v = BTreeMap::new();
        v.insert("a", "1".to_string());
        assert_eq!(render("x{{a}}y{{ a }}", "t", &v).unwrap(), "x1y1");
        let e = render("{{b}}", "t", &v).unwrap_err().to_string();
        assert!(e.contains("'{{b}}'"), "{e}");
        assert!(render("{{a", "t", &v).is_err());
    }

    #[test]
    fn shipped_templates_use_only_known_placeholders() {
        let keys = super::super::PLACEHOLDERS;
        let v: BTreeMap<&str, String> = keys.iter().map(|k| (*k, String::new())).collect();
        render(MD_TEMPLATE, "md", &v).unwrap();
        render(HTML_TEMPLATE, "html", &v).unwrap();
    }
}
