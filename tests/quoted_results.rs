//! Figures in the write-ups are held to the committed report files by meaning, not by text:
//!
//! - A block between `<!-- quote: PATH -->` and `<!-- /quote -->` quotes tables of PATH. Each
//!   quoted table must have the header of a table in PATH, and each quoted row is looked up
//!   there by its row key (the fewest leading cells that tell that table's rows apart) and
//!   compared column by column; so a row pasted under the wrong header, or a stale figure,
//!   fails. A line of the block that is not a table must appear verbatim in PATH.
//! - An inline marker right after a number, `0.408<!-- v: PATH | ROW | COLUMN -->`, says
//!   where the number comes from: in a markdown PATH, the cell of the one table whose header
//!   holds COLUMN and whose row key is ROW (leading cells joined by `, `, e.g. `lvm, 3`); in
//!   a CSV, the column COLUMN of the row whose leading fields are ROW, rounded to the digits
//!   quoted. `COLUMN #K` picks the K-th column of that name (a header can repeat one), and a
//!   fourth field `| N` the N-th number in the cell (`0.408 [0.300, 0.516]`: 1 to 3).
//! - `<!-- mean: PATH | ROW; ROW; ... | COLUMN -->` is the mean over those rows' cells,
//!   rounded to the digits quoted.
//!
//! PATH is relative to the repository root, or, when it starts with `./` or `../`, to the
//! write-up's own folder. In the write-ups of `HELD_WHOLE` every figure must carry a marker.

use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A markdown or CSV table: its header and its rows, as trimmed cells.
#[derive(Debug, Clone, PartialEq)]
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// The fewest leading cells that tell every row apart (the whole row if none do).
    fn key_len(&self) -> usize {
        let width = self.header.len();
        (1..=width)
            .find(|&k| {
                let mut keys: Vec<&[String]> =
                    self.rows.iter().map(|r| &r[..k.min(r.len())]).collect();
                let n = keys.len();
                keys.sort();
                keys.dedup();
                keys.len() == n
            })
            .unwrap_or(width)
    }

    /// The columns named `name`, the `nth` of them when a header repeats it.
    fn column(&self, name: &str, nth: usize) -> Option<usize> {
        self.header
            .iter()
            .enumerate()
            .filter(|(_, h)| h.as_str() == name)
            .map(|(i, _)| i)
            .nth(nth)
    }

    fn row(&self, key: &[String]) -> Option<&Vec<String>> {
        self.rows
            .iter()
            .find(|r| r.len() >= key.len() && r[..key.len()] == *key)
    }
}

fn cells(line: &str) -> Vec<String> {
    let t = line.trim().trim_start_matches('|').trim_end_matches('|');
    t.split('|').map(|c| c.trim().to_string()).collect()
}

fn is_separator(line: &str) -> bool {
    let t = line.trim();
    t.starts_with('|') && t.chars().all(|c| matches!(c, '|' | '-' | ':' | ' '))
}

/// Every markdown table in `text`: a `|` line, a `|---|` line, then `|` lines.
fn markdown_tables(text: &str) -> Vec<Table> {
    let lines: Vec<&str> = text.lines().collect();
    let mut tables = Vec::new();
    let mut i = 0;
    while i + 1 < lines.len() {
        if lines[i].trim().starts_with('|') && is_separator(lines[i + 1]) {
            let header = cells(lines[i]);
            let mut rows = Vec::new();
            i += 2;
            while i < lines.len() && lines[i].trim().starts_with('|') {
                rows.push(cells(lines[i]));
                i += 1;
            }
            tables.push(Table { header, rows });
        } else {
            i += 1;
        }
    }
    tables
}

fn csv_table(text: &str) -> Table {
    let mut lines = text.lines();
    let split = |l: &str| l.split(',').map(|c| c.trim().to_string()).collect();
    let header = split(lines.next().unwrap_or(""));
    Table {
        header,
        rows: lines.filter(|l| !l.is_empty()).map(split).collect(),
    }
}

/// A marker's PATH as a path from the repository root.
fn resolve_path(readme: &str, path: &str) -> String {
    if path.starts_with("./") || path.starts_with("../") {
        let dir = Path::new(readme).parent().unwrap_or(Path::new(""));
        dir.join(path).display().to_string()
    } else {
        path.to_string()
    }
}

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn tables_of(path: &str) -> Vec<Table> {
    let text = read(path);
    if path.ends_with(".csv") {
        vec![csv_table(&text)]
    } else {
        markdown_tables(&text)
    }
}

/// The numbers in a cell, in order (`0: -0.059, 1: +0.2` gives 0, -0.059, 1, +0.2).
fn numbers(cell: &str) -> Vec<String> {
    let cell = cell.replace('−', "-");
    let mut out = Vec::new();
    let mut cur = String::new();
    let chars: Vec<char> = cell.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        let next_digit = chars.get(i + 1).is_some_and(|d| d.is_ascii_digit());
        let starts_sign = (c == '-' || c == '+') && cur.is_empty() && next_digit;
        let continues = c.is_ascii_digit() || (c == '.' && !cur.is_empty() && next_digit);
        if starts_sign || continues {
            cur.push(c);
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn decimals(number: &str) -> usize {
    number.split_once('.').map_or(0, |(_, f)| f.len())
}

/// The number `text` ends with (the one an inline marker follows).
fn trailing_number(text: &str) -> Option<String> {
    let found = numbers(text);
    let last = found.last()?;
    text.replace('−', "-")
        .ends_with(last.as_str())
        .then(|| last.clone())
}

/// One inline reference: which file, which rows, which column, which number in the cell.
#[derive(Debug, PartialEq)]
struct Reference {
    path: String,
    rows: Vec<Vec<String>>,
    column: String,
    nth_column: usize,
    nth_number: usize,
    mean: bool,
}

fn parse_reference(body: &str, mean: bool) -> Reference {
    let fields: Vec<&str> = body.split('|').map(str::trim).collect();
    assert!(
        (3..=4).contains(&fields.len()),
        "a marker needs PATH | ROW | COLUMN [| N]: `{body}`"
    );
    let rows = fields[1]
        .split(';')
        .map(|r| r.split(',').map(|c| c.trim().to_string()).collect())
        .collect();
    let (column, nth_column) = match fields[2].rsplit_once(" #") {
        Some((name, k)) if k.parse::<usize>().is_ok() => (name.to_string(), k.parse().unwrap()),
        _ => (fields[2].to_string(), 1),
    };
    let nth_number = fields
        .get(3)
        .map_or(1, |n| n.parse().expect("N is a number"));
    Reference {
        path: fields[0].to_string(),
        rows,
        column,
        nth_column,
        nth_number,
        mean,
    }
}

/// The cell a row key and column name point at: exactly one table may hold both.
fn lookup(tables: &[Table], r: &Reference, key: &[String]) -> Result<String, String> {
    // A row label may hold `, ` itself (`Error [m], paper (Webots ring)`): then the whole
    // ROW is its one key cell.
    let whole = [key.join(", ")];
    let hits: Vec<String> = tables
        .iter()
        .filter_map(|t| {
            let col = t.column(&r.column, r.nth_column - 1)?;
            let row = [key, &whole[..]]
                .into_iter()
                .filter(|k| k.len() >= t.key_len())
                .find_map(|k| t.row(k))?;
            row.get(col).cloned()
        })
        .collect();
    match hits.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(format!(
            "no table in {} has row `{}` and column `{}`",
            r.path,
            key.join(", "),
            r.column
        )),
        _ => Err(format!(
            "{} tables in {} have row `{}` and column `{}`: name the column more closely",
            hits.len(),
            r.path,
            key.join(", "),
            r.column
        )),
    }
}

/// The number the reference gives, formatted as `quoted` is.
fn resolve(r: &Reference, quoted: &str) -> Result<String, String> {
    let tables = tables_of(&r.path);
    let csv = r.path.ends_with(".csv");
    let mut values = Vec::new();
    for key in &r.rows {
        let cell = lookup(&tables, r, key)?;
        let found = numbers(&cell);
        let n = found.get(r.nth_number - 1).cloned().ok_or(format!(
            "the cell `{cell}` (row `{}`, column `{}` of {}) has no number {}",
            key.join(", "),
            r.column,
            r.path,
            r.nth_number
        ))?;
        values.push(n);
    }
    if !r.mean && !csv {
        return Ok(values.remove(0));
    }
    let parsed: Vec<f64> = values.iter().map(|v| v.parse::<f64>().unwrap()).collect();
    let value = if r.mean {
        parsed.iter().sum::<f64>() / parsed.len() as f64
    } else {
        parsed[0]
    };
    Ok(format!("{value:.*}", decimals(quoted)))
}

/// `text` without fenced code and code spans (a marker shown as an example is none), keeping
/// the backticks inside comments (a row label may hold some).
fn without_code(text: &str) -> String {
    let mut out = String::new();
    let mut fence = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fence = !fence;
            out.push('\n');
            continue;
        }
        if fence {
            out.push('\n');
            continue;
        }
        let (mut code, mut comment) = (false, false);
        let mut rest = line;
        while let Some(c) = rest.chars().next() {
            if !code && rest.starts_with("<!--") {
                comment = true;
            } else if comment && rest.starts_with("-->") {
                comment = false;
            }
            if c == '`' && !comment {
                code = !code;
                out.push(' ');
            } else if !code {
                out.push(c);
            }
            rest = &rest[c.len_utf8()..];
        }
        out.push('\n');
    }
    out
}

/// Checks every inline marker of `text`; returns how many it checked.
fn check_inline(readme: &str, text: &str) -> usize {
    let stripped = without_code(text);
    let text = stripped.as_str();
    let mut n = 0;
    for (kind, mean) in [("<!-- v:", false), ("<!-- mean:", true)] {
        let mut rest = text;
        let mut before = String::new();
        while let Some(at) = rest.find(kind) {
            before.push_str(&rest[..at]);
            let after = &rest[at + kind.len()..];
            let end = after
                .find("-->")
                .unwrap_or_else(|| panic!("{readme}: an unclosed marker"));
            let mut r = parse_reference(&after[..end], mean);
            r.path = resolve_path(readme, &r.path);
            let quoted = trailing_number(&before).unwrap_or_else(|| {
                panic!("{readme}: the marker `{}` follows no number", &after[..end])
            });
            let expected = resolve(&r, &quoted).unwrap_or_else(|e| panic!("{readme}: {e}"));
            assert_eq!(
                quoted.trim_start_matches('+'),
                expected.trim_start_matches('+'),
                "{readme}: the quoted {quoted} is {expected} in {} (row `{}`, column `{}`)",
                r.path,
                r.rows
                    .iter()
                    .map(|k| k.join(", "))
                    .collect::<Vec<_>>()
                    .join("; "),
                r.column
            );
            before.push_str(&rest[at..at + kind.len() + end + 3]);
            rest = &after[end + 3..];
            n += 1;
        }
    }
    n
}

fn quoted_blocks(text: &str) -> Vec<(String, Vec<String>)> {
    let mut blocks = Vec::new();
    let mut open: Option<(String, Vec<String>)> = None;
    for line in text.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("<!-- quote:") {
            assert!(open.is_none(), "nested quote block at `{t}`");
            let path = rest.trim_end_matches("-->").trim().to_string();
            open = Some((path, Vec::new()));
        } else if t == "<!-- /quote -->" {
            blocks.push(
                open.take()
                    .expect("`<!-- /quote -->` without an opening marker"),
            );
        } else if let Some((_, lines)) = &mut open {
            if !t.is_empty() {
                lines.push(t.to_string());
            }
        }
    }
    assert!(open.is_none(), "a quote block is never closed");
    blocks
}

/// A quoted table against its source: same header, each row found by its key, each cell equal.
fn check_table(quoted: &Table, sources: &[Table], path: &str) -> Result<usize, String> {
    let same: Vec<&Table> = sources
        .iter()
        .filter(|t| t.header == quoted.header)
        .collect();
    if same.is_empty() {
        return Err(format!(
            "no table in {path} has the header\n  | {} |",
            quoted.header.join(" | ")
        ));
    }
    for row in &quoted.rows {
        let source = same
            .iter()
            .find_map(|t| t.row(&row[..t.key_len().min(row.len())]));
        let Some(source) = source else {
            return Err(format!(
                "the row `{}` is in no table of {path} with that header",
                row.join(" | ")
            ));
        };
        for (i, (q, s)) in row.iter().zip(source).enumerate() {
            if q != s {
                return Err(format!(
                    "row `{}`, column `{}`: quoted `{q}`, {path} has `{s}`",
                    row[0], quoted.header[i]
                ));
            }
        }
        if row.len() != source.len() {
            return Err(format!(
                "row `{}` has {} cells, {path}'s {}",
                row[0],
                row.len(),
                source.len()
            ));
        }
    }
    Ok(quoted.rows.iter().map(Vec::len).sum())
}

fn check_blocks(readme: &str, text: &str) -> usize {
    let mut n = 0;
    for (path, lines) in quoted_blocks(text) {
        let path = resolve_path(readme, &path);
        let source = read(&path);
        let sources = markdown_tables(&source);
        let source_lines: Vec<&str> = source.lines().map(str::trim).collect();
        let block = lines.join("\n");
        for table in markdown_tables(&block) {
            n += check_table(&table, &sources, &path).unwrap_or_else(|e| panic!("{readme}: {e}"));
        }
        for l in lines.iter().filter(|l| !l.starts_with('|')) {
            assert!(
                source_lines.contains(&l.as_str()),
                "{readme}: the quoted line\n  {l}\nis not in {path}"
            );
            n += 1;
        }
    }
    n
}

/// The write-ups whose every figure is held: a decimal with three or more places, or with two
/// and a unit of metres (`0.25 m`, `12.45 m/s`), in prose must carry a marker. Settings and
/// thresholds (`0.2 m`, `0.05 s`) and versions are not figures; code spans and quoted blocks
/// are checked as quotes. A figure from outside the tree carries `<!-- not committed -->` or
/// `<!-- git: REV -->` instead (a run in git history), and its sentence says so.
const HELD_WHOLE: &[&str] = &[
    "README.md",
    "results/reference/ring-cpu/README.md",
    "results/reference/ring-cpu-fp32/README.md",
    "results/reference/ring-cpu-ablations/README.md",
    "results/reference/ring-cpu-ablations2/README.md",
    "results/reference/ring-cpu-dreamerv3/README.md",
];

/// `text` with code fences, quote blocks, code spans and comments blanked out, line by line.
fn prose(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let (mut fence, mut quote) = (false, false);
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with("```") {
            fence = !fence;
        } else if t.starts_with("<!-- quote:") {
            quote = true;
        } else if t == "<!-- /quote -->" {
            quote = false;
        } else if !fence && !quote {
            let spans: Vec<&str> = line.split('`').step_by(2).collect();
            out.push(spans.join(" "));
        }
    }
    out
}

/// The figures of `line` that no marker follows.
fn unmarked_figures(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let bytes = line.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        if !line.is_char_boundary(i) {
            i += 1;
            continue;
        }
        if line[i..].starts_with("<!--") {
            i += line[i..].find("-->").map_or(bytes.len() - i, |e| e + 3);
            continue;
        }
        let starts = bytes[i].is_ascii_digit()
            && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric() && bytes[i - 1] != b'.');
        if !starts {
            i += 1;
            continue;
        }
        let mut end = i;
        while end < bytes.len() && (bytes[end].is_ascii_digit() || bytes[end] == b'.') {
            end += 1;
        }
        let number = &line[i..end];
        let rest = &line[end..];
        let places = decimals(number);
        let metres = rest.starts_with(" m")
            && rest[2..]
                .chars()
                .next()
                .is_none_or(|c| !c.is_alphabetic() || c == '/');
        let figure = number.matches('.').count() == 1 && (places >= 3 || (places == 2 && metres));
        let marked = ["<!-- v:", "<!-- mean:", "<!-- not committed", "<!-- git:"]
            .iter()
            .any(|m| rest.starts_with(m));
        if figure && !marked {
            out.push(number.to_string());
        }
        i = end;
    }
    out
}

#[test]
fn every_figure_of_the_held_write_ups_carries_a_marker() {
    for readme in HELD_WHOLE {
        let text = read(readme);
        let bare: Vec<String> = prose(&text)
            .iter()
            .flat_map(|l| unmarked_figures(l))
            .collect();
        assert!(
            bare.is_empty(),
            "{readme}: figures without a marker naming their source: {bare:?}"
        );
    }
}

#[test]
fn the_readme_stays_a_short_guide() {
    // The README is a user's guide; history and measurements go to docs/.
    let lines = read("README.md").lines().count();
    assert!(
        lines < 220,
        "README.md has {lines} lines; keep it under 220"
    );
}

#[test]
fn a_bare_figure_is_found_and_a_setting_is_not() {
    assert_eq!(
        unmarked_figures("LVM ends at 0.248 m, Dreamer at 13.71 m/s"),
        ["0.248", "13.71"]
    );
    assert!(unmarked_figures("under 0.2 m at 0.05 s, PyTorch 2.13, rev 1.89").is_empty());
    assert!(unmarked_figures("0.248<!-- v: a.md | lvm | e --> m").is_empty());
    assert_eq!(
        without_code("a `0.1<!-- v: X -->` b 0.2<!-- v: s.md | `ring` | c -->\n"),
        "a    b 0.2<!-- v: s.md | `ring` | c -->\n"
    );
    assert!(
        unmarked_figures("0.126<!-- git: 3716796 --> m, 0.309<!-- not committed --> m").is_empty()
    );
    assert_eq!(
        prose("a\n```\n0.123\n```\n`0.456` b 0.789\n"),
        ["a", "  b 0.789"]
    );
}

/// The write-ups: the top-level README, docs/, and every README under results/.
fn write_ups() -> Vec<PathBuf> {
    let mut out = vec![PathBuf::from("README.md")];
    let mut dirs = vec![PathBuf::from("docs"), PathBuf::from("results")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(root().join(&dir)).unwrap() {
            let name = dir.join(entry.unwrap().file_name());
            let full = root().join(&name);
            if full.is_dir() {
                dirs.push(name);
            } else if name.extension().is_some_and(|e| e == "md")
                && (dir.starts_with("docs") || name.ends_with("README.md"))
            {
                out.push(name);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn write_up_figures_match_the_committed_reports_by_row_and_column() {
    let mut quoted = 0;
    for readme in write_ups() {
        let name = readme.display().to_string();
        let text = read(&name);
        quoted += check_blocks(&name, &text) + check_inline(&name, &text);
    }
    // Once a reference run is committed, the write-ups quote it.
    if root()
        .join("results/reference/ring-cpu/summary.md")
        .is_file()
    {
        assert!(
            quoted > 0,
            "results/reference/ring-cpu/summary.md exists but nothing quotes it"
        );
    }
}

const SUMMARY: &str = "\
| algorithm | seeds | error |
|---|---|---|
| dreamer | 5 | 0.372 [0.284, 0.529] |
| lvm | 5 | 0.248 [0.210, 0.277] |

| algorithm | seed | error |
|---|---|---|
| dreamer | 3 | 0.345 |
| lvm | 2 | 0.210 |
| lvm | 3 | 0.209 |
";

#[test]
fn a_per_seed_row_under_the_across_seeds_header_fails() {
    let sources = markdown_tables(SUMMARY);
    assert_eq!(sources[0].key_len(), 1);
    assert_eq!(sources[1].key_len(), 2);
    let good = &markdown_tables(
        "| algorithm | seeds | error |\n|---|---|---|\n| lvm | 5 | 0.248 [0.210, 0.277] |\n",
    )[0];
    assert_eq!(check_table(good, &sources, "s.md"), Ok(3));
    let pasted =
        &markdown_tables("| algorithm | seeds | error |\n|---|---|---|\n| lvm | 3 | 0.209 |\n")[0];
    let err = check_table(pasted, &sources, "s.md").unwrap_err();
    assert!(err.contains("column `seeds`"), "{err}");
    let unknown =
        &markdown_tables("| algorithm | n | error |\n|---|---|---|\n| lvm | 5 | 0.248 |\n")[0];
    assert!(check_table(unknown, &sources, "s.md").is_err());
}

#[test]
fn an_inline_reference_finds_its_cell_by_row_and_column() {
    let tables = markdown_tables(SUMMARY);
    let r = parse_reference(" s.md | lvm | error | 3 ", false);
    assert_eq!(r.nth_number, 3);
    assert_eq!(
        lookup(&tables, &r, &r.rows[0]).unwrap(),
        "0.248 [0.210, 0.277]"
    );
    assert_eq!(numbers("0.248 [0.210, 0.277]")[2], "0.277");
    assert_eq!(
        numbers("0: -0.059, 1: +0.245"),
        ["0", "-0.059", "1", "+0.245"]
    );
    assert_eq!(numbers("51/60 / 48/60"), ["51", "60", "48", "60"]);
    // Both tables have an `lvm` row and an `error` column; the key `lvm, 3` names one.
    let per_seed = parse_reference("s.md | lvm, 3 | error", false);
    assert_eq!(
        lookup(&tables, &per_seed, &per_seed.rows[0]).unwrap(),
        "0.209"
    );
    assert!(lookup(&tables, &r, &["slac".to_string()]).is_err());
    assert_eq!(trailing_number("LVM's 0.248"), Some("0.248".to_string()));
    assert_eq!(trailing_number("LVM's 0.248 m"), None);
    let twice = parse_reference("s.md | lvm | IQM [95 % CI] #2", false);
    assert_eq!(
        (twice.column.as_str(), twice.nth_column),
        ("IQM [95 % CI]", 2)
    );
}

#[test]
fn quote_blocks_are_read_with_their_source_path() {
    let blocks = quoted_blocks("x\n<!-- quote: a.md -->\n| lvm | 0.2 |\n\n<!-- /quote -->\ny\n");
    assert_eq!(
        blocks,
        vec![("a.md".to_string(), vec!["| lvm | 0.2 |".to_string()])]
    );
}
