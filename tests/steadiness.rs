//! Issue 33: `bench report`'s steadiness figures, on a copy of the committed 5-seed run,
//! recomputed here from each seed's `eval.csv` by this file's own code, and held to the
//! issue's table; with `--with`, the other run's labels join the tables and keep their figures.

mod common;

use common::{bench, read, run_ok};
use std::collections::BTreeMap;
use std::path::Path;

/// The fp32 reference run, on which the issue's table was measured.
const REFERENCE: &str = "results/reference/ring-cpu-fp32";
/// The reference run at the default precision, whose report carries the fp32 run beside it.
const CURRENT: &str = "results/reference/ring-cpu";
const ABLATIONS: &str = "results/reference/ring-cpu-ablations";
/// The 5-seed DreamerV3 run, reported beside the current reference run.
const DREAMERV3: &str = "results/reference/ring-cpu-dreamerv3";
const STEPS: u64 = 20_000;

/// A copy of a committed run without its figures (the report writes them anew).
fn copy_run(from: &str, to: &Path) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join(from);
    let mut dirs = vec![std::path::PathBuf::new()];
    while let Some(rel) = dirs.pop() {
        std::fs::create_dir_all(to.join(&rel)).unwrap();
        for entry in std::fs::read_dir(src.join(&rel)).unwrap() {
            let name = rel.join(entry.unwrap().file_name());
            if src.join(&name).is_dir() {
                dirs.push(name);
            } else if name.extension().is_some_and(|e| e == "csv" || e == "toml") {
                std::fs::copy(src.join(&name), to.join(&name)).unwrap();
            }
        }
    }
    assert!(read(&to.join("run.toml")).contains(&format!("steps = {STEPS}\n")));
}

/// `steadiness.csv` as maps from its header's names to fields, one per row.
fn rows(text: &str) -> Vec<BTreeMap<String, String>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

/// The row of `algo`'s `measure`: across seeds (`seed` None) or one seed's.
fn value<'a>(
    rows: &'a [BTreeMap<String, String>],
    algo: &str,
    seed: Option<u64>,
    measure: &str,
) -> &'a BTreeMap<String, String> {
    let seed = seed.map_or(String::new(), |s| s.to_string());
    rows.iter()
        .find(|r| {
            r["algo"] == algo
                && r["seed"] == seed
                && r["against"].is_empty()
                && r["measure"] == measure
        })
        .unwrap_or_else(|| panic!("no row {algo} {seed} {measure}"))
}

fn num(row: &BTreeMap<String, String>, column: &str) -> f64 {
    row[column]
        .parse()
        .unwrap_or_else(|_| panic!("{column} of {row:?}"))
}

/// One seed's figures, from its `eval.csv`: (late std, late std ÷ late mean, drops in the
/// whole run, drops in the last quarter, late completed, late episodes).
fn recompute(eval_csv: &str) -> (f64, f64, u64, u64, u64, u64) {
    let evals: Vec<(u64, f64, u64, u64)> = eval_csv
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[2].parse().unwrap(),
                f[6].parse().unwrap(),
                f[1].parse().unwrap(),
            )
        })
        .collect();
    let late: Vec<&(u64, f64, u64, u64)> = evals
        .iter()
        .filter(|e| e.0 as f64 >= 0.75 * STEPS as f64)
        .collect();
    let n = late.len() as f64;
    let mean = late.iter().map(|e| e.1).sum::<f64>() / n;
    let std = (late.iter().map(|e| (e.1 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let drop = |w: &&[(u64, f64, u64, u64)]| w[1].1 < 0.7 * w[0].1;
    let all = evals.windows(2).filter(drop).count() as u64;
    let after = evals
        .windows(2)
        .filter(|w| w[1].0 as f64 >= 0.75 * STEPS as f64)
        .filter(drop)
        .count() as u64;
    let completed = late.iter().map(|e| e.2).sum();
    let episodes = late.iter().map(|e| e.3).sum();
    (std, std / mean, all, after, completed, episodes)
}

/// [`recompute`] of one seed's `eval.csv`, checked against that seed's rows of the report's
/// `steadiness.csv` (labelled `label`); returns the recomputed figures.
fn assert_seed_rows_recomputed(
    rows: &[BTreeMap<String, String>],
    label: &str,
    seed: u64,
    eval_csv: &str,
) -> (f64, f64, u64, u64, u64, u64) {
    let (std, r, all, late, c, e) = recompute(eval_csv);
    let here = |m| num(value(rows, label, Some(seed), m), "value");
    assert!(
        (here("late_return_std") - std).abs() < 1e-9,
        "{label} {seed}"
    );
    assert!(
        (here("late_std_over_mean") - r).abs() < 1e-12,
        "{label} {seed}"
    );
    assert_eq!(here("drops_all"), all as f64, "{label} {seed}");
    assert_eq!(here("drops_last_quarter"), late as f64, "{label} {seed}");
    assert_eq!(
        here("late_completion_rate"),
        c as f64 / e as f64,
        "{label} {seed}"
    );
    (std, r, all, late, c, e)
}

#[test]
fn steadiness_figures_match_a_recomputation_and_the_issue_table() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("ref");
    copy_run(REFERENCE, &run);
    run_ok(bench().arg("report").arg(&run));
    let rows = rows(&read(&run.join("steadiness.csv")));
    // The issue's table: late std, std ÷ mean, drops all / in the last quarter, completed.
    let issue = [
        ("lvm", 122.4, 0.176, 1, 0, 281),
        ("dreamer", 89.8, 0.181, 3, 1, 258),
        ("slac", 126.6, 0.287, 5, 3, 220),
    ];
    for (algo, late_std, ratio, drops, late_drops, completed) in issue {
        let mut stds = Vec::new();
        let mut ratios = Vec::new();
        let (mut d_all, mut d_late, mut c_sum, mut e_sum) = (0, 0, 0, 0);
        for seed in 0..5u64 {
            let eval = read(&run.join(format!("{algo}/seed-{seed}/eval.csv")));
            let (std, r, all, late, c, e) = assert_seed_rows_recomputed(&rows, algo, seed, &eval);
            stds.push(std);
            ratios.push(r);
            (d_all, d_late, c_sum, e_sum) = (d_all + all, d_late + late, c_sum + c, e_sum + e);
        }
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let across = |m| value(&rows, algo, None, m);
        assert!((num(across("late_return_std"), "value") - mean(&stds)).abs() < 1e-9);
        assert_eq!(
            format!("{:.1}", mean(&stds)),
            format!("{late_std:.1}"),
            "{algo}"
        );
        assert_eq!(
            format!("{:.3}", mean(&ratios)),
            format!("{ratio:.3}"),
            "{algo}"
        );
        assert_eq!((d_all, d_late), (drops, late_drops), "{algo}");
        assert_eq!(num(across("drops_all"), "total"), drops as f64);
        assert_eq!(
            num(across("drops_last_quarter"), "total"),
            late_drops as f64
        );
        assert_eq!((c_sum, e_sum), (completed, 300), "{algo}");
        let done = across("late_completion_rate");
        assert_eq!(
            (num(done, "total"), num(done, "of")),
            (completed as f64, 300.0)
        );
        // The CI of the mean over seeds holds the mean.
        let s = across("late_return_std");
        assert!(num(s, "ci_low") < mean(&stds) && mean(&stds) < num(s, "ci_high"));
    }
    // The paired comparisons: LVM completes more late episodes than SLAC on all five seeds.
    let pair = rows
        .iter()
        .find(|r| {
            r["algo"] == "lvm" && r["against"] == "slac" && r["measure"] == "late_completion_rate"
        })
        .unwrap();
    assert_eq!(
        (pair["steadier"].as_str(), pair["less_steady"].as_str()),
        ("5", "0")
    );
    assert_eq!(pair["sign_test_p"], "0.0625");
    let md = read(&run.join("summary.md"));
    assert!(md.contains("## Steadiness\n"), "{md}");
    assert!(
        md.contains("| ring | lvm | 5 | 122.4 ["),
        "the measures table: {md}"
    );
    assert!(
        md.contains("| ring | lvm | slac | 5 |"),
        "the paired table: {md}"
    );
    assert!(md.contains("- **late return std** (`ring`, lower is steadier): `dreamer` 89.8"));
    let png = image::open(run.join("curves_per_seed.png")).unwrap();
    assert_eq!(png.width(), 3 * 420, "one panel per algorithm");
}

/// Every per-seed and across-seed steadiness figure of the committed report in `report`
/// for each (run, algorithm, label) of `jobs` is the recomputation from that run's
/// `eval.csv`s.
fn assert_report_holds_recomputed_figures(report: &str, jobs: &[(&str, &str, String)]) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rows = rows(&read(&root.join(report).join("steadiness.csv")));
    for (run, algo, label) in jobs {
        let mut stds = Vec::new();
        for seed in 0..5u64 {
            let eval = read(&root.join(run).join(format!("{algo}/seed-{seed}/eval.csv")));
            let (std, ..) = assert_seed_rows_recomputed(&rows, label, seed, &eval);
            stds.push(std);
        }
        let mean = stds.iter().sum::<f64>() / stds.len() as f64;
        let across = num(value(&rows, label, None, "late_return_std"), "value");
        assert!(
            (across - mean).abs() < 1e-9,
            "{label}: {across} against {mean}"
        );
    }
}

/// The committed report of the current reference run: its own algorithms, and the fp32
/// run's rows beside them (`@fp32`), each that run's recomputed figures.
#[test]
fn the_committed_reference_report_holds_the_recomputed_figures_of_both_runs() {
    let mut jobs = Vec::new();
    for (run, tag) in [(CURRENT, ""), (REFERENCE, "@fp32")] {
        for algo in ["lvm", "dreamer", "slac"] {
            jobs.push((run, algo, format!("{algo}{tag}")));
        }
    }
    assert_report_holds_recomputed_figures(CURRENT, &jobs);
}

/// The DreamerV3 run's report: DreamerV3's own rows and the reference run's three
/// algorithms, lent untagged (`--with`).
#[test]
fn the_committed_dreamerv3_report_holds_the_recomputed_figures_of_all_four() {
    let mut jobs = vec![(DREAMERV3, "dreamerv3", "dreamerv3".to_string())];
    for algo in ["lvm", "dreamer", "slac"] {
        jobs.push((CURRENT, algo, algo.to_string()));
    }
    assert_report_holds_recomputed_figures(DREAMERV3, &jobs);
}

#[test]
fn with_another_run_its_labels_join_the_tables_and_keep_their_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let (run, with) = (tmp.path().join("ablations"), tmp.path().join("ref"));
    copy_run(ABLATIONS, &run);
    copy_run(REFERENCE, &with);
    run_ok(bench().arg("report").arg(&with));
    run_ok(bench().arg("report").arg(&run).arg("--with").arg(&with));
    let joined = rows(&read(&run.join("steadiness.csv")));
    let alone = rows(&read(&with.join("steadiness.csv")));
    for algo in ["lvm", "lvm-k1", "dreamer-two-critics", "slac"] {
        assert!(joined.iter().any(|r| r["algo"] == algo), "{algo} missing");
    }
    // The borrowed label's figures are its own run's.
    for measure in ["late_return_std", "drops_all", "late_completion_rate"] {
        let (j, a) = (
            value(&joined, "lvm", None, measure),
            value(&alone, "lvm", None, measure),
        );
        assert_eq!(
            (&j["value"], &j["total"]),
            (&a["value"], &a["total"]),
            "{measure}"
        );
    }
    // A variant against its algorithm on the three seeds both have.
    let pair = joined
        .iter()
        .find(|r| {
            r["measure"] == "late_return_std"
                && ((r["algo"] == "lvm" && r["against"] == "lvm-k1")
                    || (r["algo"] == "lvm-k1" && r["against"] == "lvm"))
        })
        .unwrap();
    assert_eq!(pair["seeds"], "3");
    let md = read(&run.join("summary.md"));
    assert!(md.contains("| ring | lvm-k1 | 3 |"), "{md}");
}
