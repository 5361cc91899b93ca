//! The comparison's rule (results/reference/README.md): LVM and Dreamer differ only in the
//! documented settings, and the evaluation protocol never touches training.

mod common;

use agents::config::{AgentConfig, Algo, Preset};
use common::{bench, read, run_ok, short_ring, smoke_run, without_wall_clock};
use std::collections::BTreeMap;
use std::path::Path;

/// A config as dotted keys, the imagination section (`lvm` or `dreamer`) written
/// `imagination`.
fn flat(cfg: &AgentConfig) -> BTreeMap<String, toml::Value> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, toml::Value>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            other => {
                out.insert(prefix.to_string(), other.clone());
            }
        }
    }
    let tree = toml::Value::try_from(cfg).unwrap();
    let mut out = BTreeMap::new();
    walk("", &tree, &mut out);
    let section = cfg.algo().to_string();
    out.into_iter()
        .filter(|(k, _)| k != "algo")
        .map(|(k, v)| match k.strip_prefix(&format!("{section}.")) {
            Some(rest) => (format!("imagination.{rest}"), v),
            None => (k, v),
        })
        .collect()
}

/// The documented differences: setting -> (LVM, Dreamer) at the `paper` preset.
fn documented() -> BTreeMap<String, (toml::Value, toml::Value)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = read(&root.join("results/reference/README.md"));
    let table = text
        .split("<!-- lvm-dreamer-differences -->")
        .nth(1)
        .and_then(|t| t.split("<!-- /lvm-dreamer-differences -->").next())
        .expect("results/reference/README.md has the differences table");
    let value = |cell: &str| {
        let raw = cell.trim().trim_matches('`');
        toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .map(|mut t| t.remove("v").unwrap())
            .unwrap_or_else(|_| toml::Value::String(raw.to_string()))
    };
    table
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (
                cells[1].trim_matches('`').to_string(),
                (value(cells[2]), value(cells[3])),
            )
        })
        .collect()
}

#[test]
fn lvm_and_dreamer_differ_only_in_the_documented_settings_in_every_preset() {
    let table = documented();
    assert!(table.len() >= 10, "table not read: {table:?}");
    for preset in [Preset::Paper, Preset::Cpu, Preset::Smoke] {
        let lvm = flat(&AgentConfig::preset(Algo::Lvm, preset));
        let dreamer = flat(&AgentConfig::preset(Algo::Dreamer, preset));
        let keys: Vec<&String> = lvm.keys().chain(dreamer.keys()).collect();
        for key in keys {
            let (l, d) = (lvm.get(key), dreamer.get(key));
            if l == d {
                continue;
            }
            let Some((doc_l, doc_d)) = table.get(key) else {
                panic!(
                    "{preset}: `{key}` differs (LVM {l:?}, Dreamer {d:?}) and is not documented"
                );
            };
            if preset == Preset::Paper {
                assert_eq!(
                    (l, d),
                    (Some(doc_l), Some(doc_d)),
                    "`{key}`: the table's values"
                );
            }
        }
    }
    // The shared stabilisers, named in the rule, are the same for both in every preset.
    for preset in [Preset::Paper, Preset::Cpu, Preset::Smoke] {
        let lvm = flat(&AgentConfig::preset(Algo::Lvm, preset));
        let dreamer = flat(&AgentConfig::preset(Algo::Dreamer, preset));
        for key in ["model.use_cont", "imagination.actor.preact_penalty"] {
            assert_eq!(lvm[key], dreamer[key], "{preset}: {key}");
        }
        assert_eq!(lvm["model.use_cont"], toml::Value::Boolean(true));
    }
}

#[test]
fn bench_eval_on_a_checkpoint_reproduces_the_runs_own_evaluation_row() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("run");
    run_ok(&mut smoke_run(
        &agents::Algo::ALL.map(|a| a.to_string()).join(","),
        1,
        300,
        &scenario,
        &out,
        &["--jobs", "1", "--set", "run.eval_episodes=3"],
    ));
    run_ok(bench().args(["eval", "--episodes", "3", "--run"]).arg(&out));
    for algo in &agents::Algo::ALL.map(|a| a.to_string()) {
        let job = out.join(algo).join("seed-0");
        let eval = read(&job.join("eval.csv"));
        let last = eval.lines().last().unwrap();
        let reeval = read(&job.join("reeval.csv"));
        assert_eq!(
            reeval.lines().nth(1),
            Some(last),
            "{algo}: bench eval differs from the run's final evaluation"
        );
    }
}

#[test]
fn the_number_of_evaluation_episodes_does_not_change_training() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for (dir, n) in [(&a, "1"), (&b, "3")] {
        let set = format!("run.eval_episodes={n}");
        run_ok(&mut smoke_run(
            "lvm,dreamer",
            1,
            300,
            &scenario,
            dir,
            &["--jobs", "1", "--set", &set, "--set", "run.eval_every=100"],
        ));
    }
    for algo in ["lvm", "dreamer"] {
        for file in ["train.csv", "curve.csv"] {
            let path = |d: &Path| d.join(algo).join("seed-0").join(file);
            let (x, y) = (read(&path(&a)), read(&path(&b)));
            assert!(x.lines().count() > 3, "{algo} {file} too short to compare");
            assert_eq!(
                without_wall_clock(&x),
                without_wall_clock(&y),
                "{algo} {file}: training depends on the evaluation protocol"
            );
        }
    }
}
