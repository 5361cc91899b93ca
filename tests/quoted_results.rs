//! Numbers quoted in the READMEs come from the committed report files and nothing else: every
//! line between `<!-- quote: PATH -->` and `<!-- /quote -->` must appear verbatim in PATH
//! (relative to the repository root), so a hand-edited or stale figure fails here.

use std::path::{Path, PathBuf};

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

fn check(readme: &Path) -> usize {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join(readme)).unwrap();
    let mut n = 0;
    for (path, lines) in quoted_blocks(&text) {
        let source = std::fs::read_to_string(root.join(&path)).unwrap_or_else(|e| {
            panic!(
                "{}: quotes {path}, which cannot be read: {e}",
                readme.display()
            )
        });
        let source_lines: Vec<&str> = source.lines().map(str::trim).collect();
        for l in lines {
            assert!(
                source_lines.contains(&l.as_str()),
                "{}: the quoted line\n  {l}\nis not in {path}",
                readme.display()
            );
            n += 1;
        }
    }
    n
}

#[test]
fn readme_figures_are_quoted_verbatim_from_committed_reports() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // The top-level README, the reference runs' index and every committed run's write-up.
    let mut readmes = vec![
        PathBuf::from("README.md"),
        PathBuf::from("results/reference/README.md"),
    ];
    for run in std::fs::read_dir(root.join("results/reference")).unwrap() {
        let readme = Path::new("results/reference")
            .join(run.unwrap().file_name())
            .join("README.md");
        if root.join(&readme).is_file() {
            readmes.push(readme);
        }
    }
    let mut quoted = 0;
    for readme in &readmes {
        quoted += check(readme);
    }
    // Once a reference run is committed, the top-level README quotes it.
    let reference = root.join("results/reference/ring-cpu/summary.md");
    if reference.is_file() {
        assert!(
            quoted > 0,
            "results/reference/ring-cpu/summary.md exists but no README quotes it"
        );
    }
}

#[test]
fn quote_blocks_are_read_with_their_source_path() {
    let blocks = quoted_blocks("x\n<!-- quote: a.md -->\n| lvm | 0.2 |\n\n<!-- /quote -->\ny\n");
    assert_eq!(
        blocks,
        vec![("a.md".to_string(), vec!["| lvm | 0.2 |".to_string()])]
    );
}
