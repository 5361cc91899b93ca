//! Issue 33: what the 20k-step budget does to DreamerV3, measured from the committed runs'
//! CSVs. `results/reference/ring-cpu-dreamerv3/budget.csv` holds, for each algorithm or
//! variant, at four points of the run, the means over its seeds of the world model's
//! reconstruction error, the imagined λ-return its critic is fitted to, and the evaluation's
//! return and completions; its write-up quotes it. This test recomputes the file from the
//! `train.csv`s and `eval.csv`s and fails on any difference; `BENCH_BLESS=1` writes it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const OUT: &str = "results/reference/ring-cpu-dreamerv3/budget.csv";
const MARKS: [u64; 4] = [5_000, 10_000, 15_000, 20_000];

/// (run directory, label, factor that makes its `loss_recon` a sum of squared pixel errors
/// per frame: LVM and Dreamer log a unit-variance Gaussian's ½·SSE, DreamerV3 the SSE).
const SOURCES: &[(&str, &str, f64)] = &[
    ("results/reference/ring-cpu", "lvm", 2.0),
    ("results/reference/ring-cpu", "dreamer", 2.0),
    ("results/reference/ring-cpu-dreamerv3", "dreamerv3", 1.0),
    (
        "results/reference/ring-cpu-dreamerv3-diag",
        "dreamerv3-model-lr6e-4",
        1.0,
    ),
];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A CSV file's rows as maps from its header's names to fields.
fn rows(path: &Path) -> Vec<BTreeMap<String, String>> {
    let mut reader =
        csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = reader.headers().unwrap().clone();
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            header
                .iter()
                .zip(r.iter())
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

fn number(row: &BTreeMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

/// The row whose `env_step` is nearest `mark` (the earlier on a tie), among those that have
/// `key`.
fn nearest<'a>(
    rows: &'a [BTreeMap<String, String>],
    mark: u64,
    key: &str,
) -> &'a BTreeMap<String, String> {
    // `min_by_key` keeps the first of equal keys: the earlier row.
    rows.iter()
        .filter(|r| !r[key].is_empty())
        .min_by_key(|r| (number(r, "env_step") as i64 - mark as i64).abs())
        .unwrap_or_else(|| panic!("no row has {key}"))
}

fn seed_dirs(run: &Path, label: &str) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(run.join(label))
        .unwrap_or_else(|e| panic!("{}/{label}: {e}", run.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("eval.csv").is_file())
        .collect();
    dirs.sort();
    dirs
}

fn table() -> String {
    let mut out = String::from(
        "label,env_step,seeds,recon_sse,imagined_return,eval_return,episodes_completed\n",
    );
    for (run, label, factor) in SOURCES {
        let seeds = seed_dirs(&root().join(run), label);
        assert!(!seeds.is_empty(), "{run}/{label} has no seed");
        for mark in MARKS {
            let mean = |f: &dyn Fn(&Path) -> f64| {
                seeds.iter().map(|s| f(s)).sum::<f64>() / seeds.len() as f64
            };
            let recon = mean(&|s| {
                number(
                    nearest(&rows(&s.join("train.csv")), mark, "loss_recon"),
                    "loss_recon",
                ) * factor
            });
            let imagined = mean(&|s| {
                number(
                    nearest(&rows(&s.join("train.csv")), mark, "value_mean"),
                    "value_mean",
                )
            });
            let ret = mean(&|s| {
                number(
                    nearest(&rows(&s.join("eval.csv")), mark, "return_mean"),
                    "return_mean",
                )
            });
            let completed = mean(&|s| {
                number(
                    nearest(&rows(&s.join("eval.csv")), mark, "completed"),
                    "completed",
                )
            });
            out.push_str(&format!(
                "{label},{mark},{},{recon:.3},{imagined:.3},{ret:.3},{completed:.3}\n",
                seeds.len()
            ));
        }
    }
    out
}

#[test]
fn the_budget_table_is_what_the_committed_csvs_give() {
    let computed = table();
    let path = root().join(OUT);
    if std::env::var("BENCH_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &computed).unwrap();
    }
    let committed = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{OUT}: {e} (BENCH_BLESS=1 writes it)"));
    assert_eq!(
        committed, computed,
        "{OUT} is not what the CSVs give (BENCH_BLESS=1 cargo test --test budget rewrites it)"
    );
}
