//! The library's layering, checked: every module file under `harness/src/` (but `main.rs`) is
//! read, the modules it names through `crate::…` and `super::…` paths are collected (comments,
//! string literals and `#[cfg(test)]` items left out), and the test fails on
//! - an import from a top-level module to one in a higher layer of [`LAYERS`],
//! - an import circle between top-level modules (within one layer, where imports are allowed),
//! - an import circle between the sibling files of one module folder (`engine/reuse.rs` →
//!   `engine/scaling.rs` → `engine/reuse.rs`; a file naming its own folder's `mod.rs`, or
//!   `mod.rs` naming its children, is not an edge).
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers of `harness/src/`, lowest first: a module may name modules of its own layer or of
/// a lower one, never of a higher one. Every top-level module is listed exactly once.
const LAYERS: &[(&str, &[&str])] = &[
    (
        // Depends on nothing of the crate: typed errors, where files live, seed derivation,
        // the progress events stages emit.
        "foundation",
        &["errors", "paths", "seed", "progress"],
    ),
    (
        // The process's outside world: the embedded Python interpreter, rerun recordings, the
        // cluster share folder units' files travel through.
        "runtime",
        &["python", "recording", "cluster_share"],
    ),
    (
        // The domain's values and maths: the simulator boundary (specs, splits, episodes), the
        // run-folder files, statistics, the paper's theory, the mixture strategies.
        "domain",
        &["sim", "results", "stats", "theory", "mixture"],
    ),
    (
        // Where units of work run: the job interface, local worker processes, Ray.
        "execution",
        &["executor", "workers", "ray"],
    ),
    (
        // The units of work and the data they work on: episode and Python-call jobs, training,
        // the corpus, quality scores, presets, LeRobot export.
        "stages",
        &[
            "jobs",
            "training",
            "presets",
            "corpus",
            "quality",
            "lerobot_export",
            "own_data",
        ],
    ),
    (
        // The pipeline: stages chained into `bench run`, `bench train`; the cost estimate of
        // `bench plan`.
        "engine",
        &["engine", "estimate"],
    ),
    (
        // Tables, figures and the report written from a finished run.
        "report",
        &["report"],
    ),
    (
        // `bench perf`'s measurements: the engine's loops against bare Python loops, worker
        // and Ray scaling (they render their tables with the report's).
        "measurement",
        &["perf"],
    ),
    (
        // The command line: argument parsing and printing, one file per subcommand.
        "cli",
        &["cli"],
    ),
];

/// A module: its path below the crate root (`["engine", "reuse"]`; `[]` is `lib.rs`).
type Module = Vec<String>;

/// One import: from a module to another, with where it was seen.
struct Edge {
    from: Module,
    to: Module,
    at: String,
}

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file below `dir`, with its module path.
fn module_files(dir: &Path, prefix: &[String], out: &mut Vec<(Module, PathBuf)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if path.is_dir() {
            let mut p = prefix.to_vec();
            p.push(name);
            module_files(&path, &p, out);
        } else if let Some(stem) = name.strip_suffix(".rs") {
            let mut m = prefix.to_vec();
            if prefix.is_empty() && (stem == "lib" || stem == "main") {
                if stem == "main" {
                    continue; // the binary, not the library
                }
            } else if stem != "mod" {
                m.push(stem.to_string());
            }
            out.push((m, path));
        }
    }
}

/// The source with comments and string/char literals blanked out (newlines kept, so line
/// numbers still hold).
fn strip(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    let blank = |c: u8| if c == b'\n' { b'\n' } else { b' ' };
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                out.push(b' ');
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    out.extend([b' ', b' ']);
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    out.extend([b' ', b' ']);
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if c == b'r'
            && (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#'))
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'))
        {
            // A raw string r"…" / r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push(c);
                i += 1;
                continue;
            }
            let close: Vec<u8> = std::iter::once(b'"')
                .chain(std::iter::repeat_n(b'#', hashes))
                .collect();
            j += 1;
            while j < b.len() && !b[j..].starts_with(&close) {
                j += 1;
            }
            let end = (j + close.len()).min(b.len());
            out.extend(b[i..end].iter().map(|&c| blank(c)));
            i = end;
        } else if c == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(b.len());
            out.extend(b[i..end].iter().map(|&c| blank(c)));
            i = end;
        } else if c == b'\''
            && (b.get(i + 2) == Some(&b'\'')
                || (b.get(i + 1) == Some(&b'\\')
                    && b[i + 2..].iter().take(10).any(|&x| x == b'\'')))
        {
            // A char literal ('x', '\n', '\u{..}'); a lifetime has no closing quote.
            let mut j = i + 1;
            while j < b.len() && b[j] != b'\'' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(b.len());
            out.extend(b[i..end].iter().map(|&c| blank(c)));
            i = end;
        } else {
            out.push(c);
            i += 1;
        }
    }
    String::from_utf8(out).expect("ASCII blanks keep UTF-8")
}

/// Blanks every `#[cfg(test)]` item (a `mod tests { … }`, a function, a `use`), and returns the
/// names of `#[cfg(test)] mod NAME;` files it declares.
fn drop_test_items(src: &mut String) -> Vec<String> {
    let mut test_files = Vec::new();
    while let Some(at) = src.find("#[cfg(test)]") {
        let b = src.as_bytes();
        let mut j = at + "#[cfg(test)]".len();
        let mut depth = 0;
        while j < b.len() {
            match b[j] {
                b'{' => depth += 1,
                b'}' => {
                    depth -= 1;
                    if depth == 0 {
                        j += 1;
                        break;
                    }
                }
                b';' if depth == 0 => {
                    j += 1;
                    break;
                }
                _ => {}
            }
            j += 1;
        }
        let item = src[at..j].to_string();
        let words: Vec<&str> = item.split_whitespace().collect();
        if let Some(k) = words.iter().position(|w| *w == "mod") {
            if let Some(name) = words.get(k + 1).and_then(|w| w.strip_suffix(';')) {
                test_files.push(name.to_string());
            }
        }
        let blanked: String = item
            .chars()
            .map(|c| if c == '\n' { '\n' } else { ' ' })
            .collect();
        src.replace_range(at..j, &blanked);
    }
    test_files
}

/// The paths a use-tree or expression path names, starting right after its first `::`
/// (`a::{b, c::d}` gives `[a, b]`, `[a, c, d]`).
fn paths_after(src: &[u8], mut i: usize) -> Vec<Vec<String>> {
    fn skip_ws(src: &[u8], i: &mut usize) {
        while *i < src.len() && src[*i].is_ascii_whitespace() {
            *i += 1;
        }
    }
    fn tree(src: &[u8], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
        let mut path = prefix;
        loop {
            skip_ws(src, i);
            if *i < src.len() && src[*i] == b'{' {
                *i += 1;
                loop {
                    tree(src, i, path.clone(), out);
                    skip_ws(src, i);
                    match src.get(*i) {
                        Some(b',') => *i += 1,
                        Some(b'}') => {
                            *i += 1;
                            return;
                        }
                        _ => return,
                    }
                    skip_ws(src, i);
                    if src.get(*i) == Some(&b'}') {
                        *i += 1;
                        return;
                    }
                }
            }
            let start = *i;
            while *i < src.len() && (src[*i].is_ascii_alphanumeric() || src[*i] == b'_') {
                *i += 1;
            }
            if *i == start {
                out.push(path); // `*` or the end of the path
                return;
            }
            path.push(String::from_utf8_lossy(&src[start..*i]).to_string());
            skip_ws(src, i);
            if src[*i..].starts_with(b"::") {
                *i += 2;
            } else {
                if src[*i..].starts_with(b"as")
                    && src.get(*i + 2).is_some_and(|c| c.is_ascii_whitespace())
                {
                    *i += 2;
                    skip_ws(src, i);
                    while *i < src.len() && (src[*i].is_ascii_alphanumeric() || src[*i] == b'_') {
                        *i += 1;
                    }
                }
                out.push(path);
                return;
            }
        }
    }
    let mut out = Vec::new();
    tree(src, &mut i, Vec::new(), &mut out);
    out
}

/// The longest prefix of `path` that is a module.
fn resolve(path: &[String], modules: &BTreeSet<Module>) -> Module {
    (0..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|p| modules.contains(p))
        .unwrap_or_default()
}

/// Every import edge of the library.
fn edges() -> (Vec<Edge>, BTreeSet<Module>) {
    let mut files = Vec::new();
    module_files(&src_dir(), &[], &mut files);
    let mut sources: Vec<(Module, PathBuf, String)> = Vec::new();
    let mut test_only: BTreeSet<Module> = BTreeSet::new();
    for (m, path) in &files {
        let raw =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut src = strip(&raw);
        for name in drop_test_items(&mut src) {
            let mut t = m.clone();
            t.push(name);
            test_only.insert(t);
        }
        sources.push((m.clone(), path.clone(), src));
    }
    let modules: BTreeSet<Module> = files.iter().map(|(m, _)| m.clone()).collect();
    let mut out = Vec::new();
    for (m, path, src) in &sources {
        if test_only.contains(m) {
            continue;
        }
        let b = src.as_bytes();
        for (at, kw) in src
            .match_indices("crate::")
            .map(|(i, _)| (i, "crate::"))
            .chain(src.match_indices("super::").map(|(i, _)| (i, "super::")))
        {
            if at > 0
                && (b[at - 1].is_ascii_alphanumeric()
                    || b[at - 1] == b'_'
                    || b[at - 1] == b':'
                    || b[at - 1] == b'$')
            {
                continue; // `$crate::`, `pyo3::…::super::`, or the second `super::` of a chain
            }
            // `super::` from `engine/reuse.rs` is `engine`; from `engine/mod.rs`, the crate root.
            let mut base: Module = m.clone();
            let mut i = at + kw.len();
            if kw == "super::" {
                base.pop();
                while src[i..].starts_with("super::") {
                    base.pop();
                    i += "super::".len();
                }
            } else {
                base.clear();
            }
            let line = src[..at].matches('\n').count() + 1;
            for p in paths_after(b, i) {
                let mut full = base.clone();
                full.extend(p);
                let to = resolve(&full, &modules);
                out.push(Edge {
                    from: m.clone(),
                    to,
                    at: format!("{}:{line}", path.strip_prefix(src_dir()).unwrap().display()),
                });
            }
        }
    }
    (out, modules)
}

/// An edge seen where the two modules part: `engine/reuse` → `engine/scaling/x` is the sibling
/// edge `engine/reuse` → `engine/scaling` in folder `engine`; `None` when one module contains
/// the other (a file and its folder's `mod.rs`).
fn sibling_edge(from: &Module, to: &Module) -> Option<(Module, String, String)> {
    let common = from.iter().zip(to).take_while(|(a, b)| a == b).count();
    if common == from.len() || common == to.len() {
        return None;
    }
    Some((
        from[..common].to_vec(),
        from[common].clone(),
        to[common].clone(),
    ))
}

/// The strongly connected components of more than one node (Tarjan).
fn circles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct T<'a> {
        g: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<String, usize>,
        low: BTreeMap<String, usize>,
        stack: Vec<String>,
        on: BTreeSet<String>,
        out: Vec<Vec<String>>,
    }
    fn visit(t: &mut T, v: &str) {
        let n = t.index.len();
        t.index.insert(v.to_string(), n);
        t.low.insert(v.to_string(), n);
        t.stack.push(v.to_string());
        t.on.insert(v.to_string());
        for w in t.g.get(v).into_iter().flatten() {
            if !t.index.contains_key(w) {
                visit(t, w);
                let lw = t.low[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if t.on.contains(w) {
                let iw = t.index[w];
                let lv = t.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if t.low[v] == t.index[v] {
            let mut scc = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(&w);
                let done = w == v;
                scc.push(w);
                if done {
                    break;
                }
            }
            if scc.len() > 1 {
                scc.sort();
                t.out.push(scc);
            }
        }
    }
    let mut t = T {
        g: graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !t.index.contains_key(v) {
            visit(&mut t, v);
        }
    }
    t.out
}

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, ms)| ms.contains(&module))
}

#[test]
fn every_top_level_module_has_one_layer() {
    let (_, modules) = edges();
    let top: BTreeSet<&str> = modules
        .iter()
        .filter_map(|m| m.first())
        .map(|s| s.as_str())
        .collect();
    let missing: Vec<&&str> = top.iter().filter(|m| layer_of(m).is_none()).collect();
    assert!(
        missing.is_empty(),
        "modules without a layer in LAYERS: {missing:?}"
    );
    let mut listed: Vec<&str> = LAYERS
        .iter()
        .flat_map(|(_, ms)| ms.iter().copied())
        .collect();
    let stale: Vec<&&str> = listed.iter().filter(|m| !top.contains(*m)).collect();
    assert!(
        stale.is_empty(),
        "LAYERS lists modules that do not exist: {stale:?}"
    );
    listed.sort();
    let n = listed.len();
    listed.dedup();
    assert_eq!(n, listed.len(), "a module is listed in two layers");
}

#[test]
fn no_upward_imports_and_no_circles() {
    let (edges, _) = edges();
    let mut problems = Vec::new();
    // Sibling graphs, one per folder (the crate root is the folder of the top-level modules).
    let mut graphs: BTreeMap<Module, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    let mut seen_at: BTreeMap<(Module, String, String), Vec<String>> = BTreeMap::new();
    for e in &edges {
        let Some((folder, a, b)) = sibling_edge(&e.from, &e.to) else {
            continue;
        };
        if folder.is_empty() {
            let (la, lb) = (layer_of(&a), layer_of(&b));
            if let (Some(la), Some(lb)) = (la, lb) {
                let line = format!("{}: upward import {a} -> {b}", e.at);
                if lb > la && !problems.iter().any(|p: &String| p.starts_with(&line)) {
                    problems.push(format!("{line} ({} -> {})", LAYERS[la].0, LAYERS[lb].0));
                }
            }
        }
        graphs
            .entry(folder.clone())
            .or_default()
            .entry(a.clone())
            .or_default()
            .insert(b.clone());
        let at = seen_at.entry((folder, a, b)).or_default();
        if !at.contains(&e.at) {
            at.push(e.at.clone());
        }
    }
    for (folder, g) in &graphs {
        for scc in circles(g) {
            let members: BTreeSet<&String> = scc.iter().collect();
            let mut why = Vec::new();
            for ((f, a, b), at) in &seen_at {
                if f == folder && members.contains(a) && members.contains(b) {
                    why.push(format!("{a} -> {b} ({})", at[0]));
                }
            }
            problems.push(format!(
                "import circle in {}: {} [{}]",
                if folder.is_empty() {
                    "crate root".to_string()
                } else {
                    folder.join("/")
                },
                scc.join(", "),
                why.join("; ")
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "{} layering problems:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

/// The checker itself: a hand-made graph with one circle and one clean chain.
#[test]
fn the_checker_finds_a_circle_and_parses_use_trees() {
    let g: BTreeMap<String, BTreeSet<String>> = [
        ("a", vec!["b"]),
        ("b", vec!["c"]),
        ("c", vec!["a"]),
        ("d", vec!["a"]),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.into_iter().map(String::from).collect()))
    .collect();
    assert_eq!(
        circles(&g),
        vec![vec!["a".to_string(), "b".into(), "c".into()]]
    );
    let src = b"x::{y, z::{w, v}, u as t};";
    let got = paths_after(src, 0);
    let want: Vec<Vec<String>> = [
        vec!["x", "y"],
        vec!["x", "z", "w"],
        vec!["x", "z", "v"],
        vec!["x", "u"],
    ]
    .iter()
    .map(|p| p.iter().map(|s| s.to_string()).collect())
    .collect();
    assert_eq!(got, want);
    let stripped = strip("let s = \"crate::cli\"; // crate::cli\nr#\"crate::cli\"#; 'c'; crate::a");
    assert_eq!(stripped.matches("crate::").count(), 1);
    assert_eq!(
        sibling_edge(
            &vec!["e".into(), "r".into()],
            &vec!["e".into(), "s".into(), "x".into()]
        ),
        Some((vec!["e".into()], "r".into(), "s".into()))
    );
    assert_eq!(
        sibling_edge(&vec!["e".into(), "r".into()], &vec!["e".into()]),
        None
    );
}
