//! The structure the code promises (ARCHITECTURE.md): no file imports a file that imports it
//! back, directly or around a loop, inside any crate of the workspace; no function runs over
//! 120 lines. Read from the sources as text, so the test needs no build of what it checks.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The crates' source roots, relative to the repository root.
const CRATE_ROOTS: [&str; 4] = ["src", "agents/src", "sim/src", "python/src"];
/// Longest function body allowed, in lines from its `fn` line to its closing brace.
const MAX_FN_LINES: usize = 120;
/// Functions allowed to be longer, as `FILE:NAME`: wgpu's set-up is one long builder chain.
const LONG_FN_ALLOWED: [&str; 1] = ["sim/src/render/mod.rs:new"];

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The source with comments, string and char literals blanked (newlines kept), so braces and
/// paths are only ever code.
fn code_only(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let blank = |ch: char| if ch == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (next == Some('"') || next == Some('#'))
            && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_'))
        {
            // A raw string: r"...", r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.extend(c[i..j.min(c.len())].iter().map(|&ch| blank(ch)));
            i = j;
        } else if c[i] == '"' {
            out.push(' ');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < c.len() {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c[i] == '\'' {
            // A char literal ('x', '\n', '\u{7f}') or a lifetime ('a), which is left alone.
            let end = if next == Some('\\') {
                (i + 2..c.len()).find(|&j| c[j] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    out.extend(std::iter::repeat_n(' ', e + 1 - i));
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// The module path of a source file within its crate (`run/job.rs` -> `["run", "job"]`).
fn module_of(root: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(root).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// Every path into the crate in the code (from `crate`, `self`, `super`, or a child module's
/// name), resolved against the module it is written in (`module`, or an inline `mod name {
/// .. }` inside it) to a path from the crate root; `use` trees are expanded into their leaves.
/// Visibilities (`pub(crate)`, `pub(super)`, `pub(in ..)`) are not references.
fn referenced_paths(
    code: &str,
    module: &[String],
    modules: &BTreeSet<Vec<String>>,
) -> Vec<Reference> {
    let tokens = tokenize(code);
    let mut paths = Vec::new();
    let mut here = module.to_vec();
    // Brace depth at which each inline module of `here` (beyond `module`) was opened.
    let mut inline_opened: Vec<usize> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    while i < tokens.len() {
        let t = tokens[i].as_str();
        let preceded_by_sep = i > 0 && tokens[i - 1] == "::";
        if t == "mod"
            && tokens.get(i + 1).is_some_and(|n| is_ident(n))
            && tokens.get(i + 2).map(String::as_str) == Some("{")
        {
            here.push(tokens[i + 1].clone());
            inline_opened.push(depth);
            depth += 1;
            i += 3;
        } else if t == "{" {
            depth += 1;
            i += 1;
        } else if t == "}" {
            depth = depth.saturating_sub(1);
            if inline_opened.last() == Some(&depth) {
                inline_opened.pop();
                here.pop();
            }
            i += 1;
        } else if starts_path(&tokens, i, &here, modules) && !preceded_by_sep {
            let (leaves, next) = path_tree(&tokens, i);
            let exported = here == module && is_pub_use(&tokens, i);
            for (leaf, alias) in leaves {
                if let Some(path) = resolve(&leaf, &here) {
                    let name =
                        exported.then(|| alias.unwrap_or_else(|| leaf.last().unwrap().clone()));
                    paths.push(Reference {
                        path,
                        exported_as: name,
                    });
                }
            }
            // A `use` tree's braces are its own: skip past them.
            i = next.max(i + 1);
        } else {
            i += 1;
        }
    }
    paths
}

/// A path into the crate, and the name this file re-exports it as (`pub use`), if it does.
struct Reference {
    path: Vec<String>,
    exported_as: Option<String>,
}

/// Whether the path at `tokens[i]` follows `pub use` or `pub(..) use`.
fn is_pub_use(tokens: &[String], i: usize) -> bool {
    if i == 0 || tokens[i - 1] != "use" {
        return false;
    }
    let mut j = i - 1;
    if j > 0 && tokens[j - 1] == ")" {
        while j > 0 && tokens[j - 1] != "(" {
            j -= 1;
        }
        j = j.saturating_sub(1);
    }
    j > 0 && tokens[j - 1] == "pub"
}

fn starts_path(
    tokens: &[String],
    i: usize,
    here: &[String],
    modules: &BTreeSet<Vec<String>>,
) -> bool {
    let t = tokens[i].as_str();
    let before = |k: usize| i.checked_sub(k).map(|j| tokens[j].as_str());
    let in_visibility =
        (before(1) == Some("(") && before(2) == Some("pub")) || before(1) == Some("in");
    if in_visibility {
        return false;
    }
    if matches!(t, "crate" | "self" | "super") {
        return true;
    }
    let mut child = here.to_vec();
    child.push(t.to_string());
    tokens.get(i + 1).map(String::as_str) == Some("::") && modules.contains(&child)
}

fn tokenize(code: &str) -> Vec<String> {
    let mut tokens = Vec::new();
    let c: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_alphanumeric() || c[i] == '_' {
            let s = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            tokens.push(c[s..i].iter().collect());
        } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
            tokens.push("::".into());
            i += 2;
        } else if c[i].is_whitespace() {
            i += 1;
        } else {
            tokens.push(c[i].to_string());
            i += 1;
        }
    }
    tokens
}

/// A leaf of a path or `use` tree: its segments, and the name it is bound to (`as NAME`).
type Leaf = (Vec<String>, Option<String>);

/// Reads a path (possibly a `use` tree with braces) from `tokens[start]`; returns its leaves
/// and the index after it.
fn path_tree(tokens: &[String], start: usize) -> (Vec<Leaf>, usize) {
    let mut prefix = Vec::new();
    let mut i = start;
    loop {
        match tokens.get(i).map(String::as_str) {
            Some(t) if is_ident(t) => {
                prefix.push(t.to_string());
                i += 1;
            }
            _ => break,
        }
        if tokens.get(i).map(String::as_str) != Some("::") {
            let alias = (tokens.get(i).map(String::as_str) == Some("as"))
                .then(|| tokens.get(i + 1).cloned())
                .flatten();
            return (vec![(prefix, alias)], i);
        }
        i += 1;
        if tokens.get(i).map(String::as_str) == Some("{") {
            let mut leaves = Vec::new();
            i += 1;
            while i < tokens.len() && tokens[i] != "}" {
                if tokens[i] == "," {
                    i += 1;
                    continue;
                }
                let (inner, next) = path_tree(tokens, i);
                for (leaf, alias) in inner {
                    let mut p = prefix.clone();
                    p.extend(leaf);
                    leaves.push((p, alias));
                }
                // Skip `as name` and anything else up to the next item of the tree.
                i = next;
                while i < tokens.len() && tokens[i] != "," && tokens[i] != "}" {
                    i += 1;
                }
            }
            return (leaves, i + 1);
        }
        if tokens.get(i).map(String::as_str) == Some("*") {
            prefix.push("*".into());
            return (vec![(prefix, None)], i + 1);
        }
    }
    (vec![(prefix, None)], i)
}

fn is_ident(t: &str) -> bool {
    t.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
}

fn resolve(path: &[String], module: &[String]) -> Option<Vec<String>> {
    let mut segs = path.iter().peekable();
    let mut base: Vec<String> = match segs.peek()?.as_str() {
        "crate" => {
            segs.next();
            Vec::new()
        }
        "self" => {
            segs.next();
            module.to_vec()
        }
        _ => module.to_vec(),
    };
    while segs.peek().map(|s| s.as_str()) == Some("super") {
        segs.next();
        base.pop()?;
    }
    base.extend(segs.filter(|s| *s != "self").cloned());
    Some(base)
}

struct Crate {
    /// Module path -> the file that holds it.
    files: BTreeMap<Vec<String>, PathBuf>,
    /// Module path -> every path its file names, with what it re-exports.
    references: BTreeMap<Vec<String>, Vec<Reference>>,
}

impl Crate {
    fn read(root: &Path) -> Crate {
        let mut list = Vec::new();
        rust_files(root, &mut list);
        let files: BTreeMap<Vec<String>, PathBuf> = list
            .into_iter()
            .filter(|f| !f.ends_with("main.rs") || !root.join("lib.rs").exists())
            .map(|f| (module_of(root, &f), f))
            .collect();
        let modules: BTreeSet<Vec<String>> = files.keys().cloned().collect();
        let references = files
            .iter()
            .map(|(module, file)| {
                let code = code_only(&std::fs::read_to_string(file).unwrap());
                (module.clone(), referenced_paths(&code, module, &modules))
            })
            .collect();
        Crate { files, references }
    }

    /// The file that defines what `path` names: the file of its longest module prefix, or,
    /// where that file only re-exports the name (`pub use`), the file it comes from. An index
    /// file (`lib.rs`, a `mod.rs` of re-exports) is thus no knot between its children.
    fn file_of(&self, path: &[String]) -> Option<&PathBuf> {
        let mut path = path.to_vec();
        for _ in 0..16 {
            let n = (0..=path.len())
                .rev()
                .find(|&n| self.files.contains_key(&path[..n]))?;
            let Some(name) = path.get(n) else {
                return self.files.get(&path[..n]);
            };
            let refs = &self.references[&path[..n]];
            let named = refs.iter().find(|r| r.exported_as.as_ref() == Some(name));
            let glob = || refs.iter().find(|r| r.exported_as.as_deref() == Some("*"));
            match named.or_else(glob) {
                Some(r) if r.path != path[..n] => {
                    let mut to = r.path.clone();
                    if to.last().map(String::as_str) == Some("*") {
                        to.pop();
                        to.push(name.clone());
                    }
                    to.extend(path[n + 1..].iter().cloned());
                    path = to;
                }
                _ => return self.files.get(&path[..n]),
            }
        }
        None
    }

    /// File -> the other files of this crate whose items it names.
    fn imports(&self) -> BTreeMap<PathBuf, BTreeSet<PathBuf>> {
        let mut graph = BTreeMap::new();
        for (module, file) in &self.files {
            let mut to = BTreeSet::new();
            for r in &self.references[module] {
                let mut path = r.path.clone();
                if path.last().map(String::as_str) == Some("*") {
                    path.pop();
                }
                if let Some(target) = self.file_of(&path) {
                    if target != file {
                        to.insert(target.clone());
                    }
                }
            }
            graph.insert(file.clone(), to);
        }
        graph
    }
}

/// One file loop per strongly connected component of more than one file (Tarjan).
fn circles(graph: &BTreeMap<PathBuf, BTreeSet<PathBuf>>) -> Vec<Vec<PathBuf>> {
    struct State<'a> {
        graph: &'a BTreeMap<PathBuf, BTreeSet<PathBuf>>,
        index: BTreeMap<&'a PathBuf, usize>,
        low: BTreeMap<&'a PathBuf, usize>,
        stack: Vec<&'a PathBuf>,
        on_stack: BTreeSet<&'a PathBuf>,
        out: Vec<Vec<PathBuf>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a PathBuf) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        for w in &s.graph[v] {
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

fn rel(p: &Path) -> String {
    p.strip_prefix(repo()).unwrap_or(p).display().to_string()
}

#[test]
fn no_file_imports_a_file_that_imports_it_back() {
    let mut found = Vec::new();
    for root in CRATE_ROOTS {
        let krate = Crate::read(&repo().join(root));
        let graph = krate.imports();
        for comp in circles(&graph) {
            let names: Vec<String> = comp.iter().map(|p| rel(p)).collect();
            let arrows: Vec<String> = comp
                .iter()
                .flat_map(|a| {
                    graph[a]
                        .iter()
                        .filter(|b| comp.contains(b))
                        .map(move |b| format!("{} -> {}", rel(a), rel(b)))
                })
                .collect();
            found.push(format!(
                "circle of {} files: {}\n    {}",
                names.len(),
                names.join(", "),
                arrows.join("\n    ")
            ));
        }
    }
    assert!(found.is_empty(), "import circles:\n{}", found.join("\n"));
}

/// `(fn name, first line, line count)` of every function in `code`, nested ones included.
fn functions(code: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    let chars: Vec<(usize, char)> = lines
        .iter()
        .enumerate()
        .flat_map(|(n, l)| l.chars().chain(std::iter::once('\n')).map(move |c| (n, c)))
        .collect();
    let tokens_at = |i: usize, word: &str| {
        let w: Vec<char> = word.chars().collect();
        chars.len() >= i + w.len()
            && (0..w.len()).all(|k| chars[i + k].1 == w[k])
            && (i == 0 || !(chars[i - 1].1.is_alphanumeric() || chars[i - 1].1 == '_'))
            && chars.get(i + w.len()).is_some_and(|c| c.1.is_whitespace())
    };
    for i in 0..chars.len() {
        if !tokens_at(i, "fn") {
            continue;
        }
        let name: String = chars[i + 2..]
            .iter()
            .map(|c| c.1)
            .skip_while(|c| c.is_whitespace())
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // The body starts at the first `{` before any `;` (a declaration without a body).
        let Some(open) = (i..chars.len()).find(|&j| chars[j].1 == '{' || chars[j].1 == ';') else {
            continue;
        };
        if chars[open].1 == ';' {
            continue;
        }
        let mut depth = 0usize;
        let close = (open..chars.len()).find(|&j| {
            match chars[j].1 {
                '{' => depth += 1,
                '}' => depth -= 1,
                _ => {}
            }
            depth == 0
        });
        if let Some(close) = close {
            out.push((name, chars[i].0 + 1, chars[close].0 - chars[i].0 + 1));
        }
    }
    out
}

#[test]
fn no_function_runs_over_120_lines() {
    let mut long = Vec::new();
    for root in CRATE_ROOTS {
        let mut files = Vec::new();
        rust_files(&repo().join(root), &mut files);
        for file in files {
            let code = code_only(&std::fs::read_to_string(&file).unwrap());
            for (name, line, n) in functions(&code) {
                let key = format!("{}:{name}", rel(&file));
                if n > MAX_FN_LINES && !LONG_FN_ALLOWED.contains(&key.as_str()) {
                    long.push(format!("{}:{line} fn {name}: {n} lines", rel(&file)));
                }
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines:\n{}",
        long.join("\n")
    );
}

#[test]
fn the_readers_see_what_they_should() {
    // Hand-made sources, so a reader that misses a brace, a path or a loop fails here and not
    // by letting a real circle through.
    let code = code_only("fn a() { let s = \"}{\"; let c = '{'; /* } */ // }\n if x { y } }\n");
    assert_eq!(functions(&code), vec![("a".to_string(), 1, 2)]);
    let code = code_only(
        "use crate::{run::plan::{Plan, Job as J}, machine};\nfn f() { super::x::y(); }\n\
         pub(crate) mod tests { use super::*; pub(super) fn g() { self::h(); } }\n\
         fn k() { tests::g(); }",
    );
    let module = vec!["run".to_string(), "job".to_string()];
    let modules: BTreeSet<Vec<String>> = [vec![
        "run".to_string(),
        "job".to_string(),
        "tests".to_string(),
    ]]
    .into_iter()
    .collect();
    let paths: Vec<Vec<String>> = referenced_paths(&code, &module, &modules)
        .into_iter()
        .map(|r| r.path)
        .collect();
    let want: Vec<Vec<String>> = [
        vec!["run", "plan", "Plan"],
        vec!["run", "plan", "Job"],
        vec!["machine"],
        vec!["run", "x", "y"],
        vec!["run", "job", "*"],
        vec!["run", "job", "tests", "h"],
        vec!["run", "job", "tests", "g"],
    ]
    .iter()
    .map(|p| p.iter().map(|s| s.to_string()).collect())
    .collect();
    assert_eq!(paths, want);
    let g: BTreeMap<PathBuf, BTreeSet<PathBuf>> = [("a", "b"), ("b", "c"), ("c", "a"), ("d", "a")]
        .iter()
        .fold(BTreeMap::new(), |mut g, (x, y)| {
            g.entry(PathBuf::from(x))
                .or_insert_with(BTreeSet::new)
                .insert(PathBuf::from(y));
            g.entry(PathBuf::from(y)).or_insert_with(BTreeSet::new);
            g
        });
    let found = circles(&g);
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].len(), 3);
}
