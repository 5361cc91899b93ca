//! `bench run --variant NAME=ALGO:KEY=VALUE,...` (issue 16, ablations in one comparison): a
//! variant's jobs beside its algorithm's, its resolved config in run.toml, its own rows in
//! `bench report`, the refusals of bad variants, and `--resume` of a changed definition.

mod common;
use common::{bench, fails_with, read, run_ok, short_ring, smoke_run, without_wall_clock};
use std::path::Path;

const ONE_CRITIC: &str = "lvm-one-critic=lvm:lvm.n_critics=1";

/// `lvm.n_critics` of the config the job's agent saved in its checkpoint: what the worker
/// actually built, not what run.toml asked for.
fn built_critics(job: &Path) -> i64 {
    let cfg: toml::Value =
        toml::from_str(&read(&job.join("checkpoint/agent/config.toml"))).unwrap();
    cfg["lvm"]["n_critics"].as_integer().unwrap()
}

#[test]
fn a_variant_trains_beside_its_algorithm_and_is_reported_as_a_row_of_its_own() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("ablation");
    // A shared key (`lvm.horizon`) reaches the variant too; its own key is applied last.
    let flags = ["--variant", ONE_CRITIC, "--set", "lvm.horizon=3"];
    run_ok(&mut smoke_run("lvm", 1, 100, &scenario, &out, &flags));

    let run: toml::Value = toml::from_str(&read(&out.join("run.toml"))).unwrap();
    let agents = &run["plan"]["agents"];
    let lvm_of = |label: &str, key: &str| agents[label]["lvm"][key].as_integer().unwrap();
    assert_eq!(lvm_of("lvm", "n_critics"), 2);
    assert_eq!(lvm_of("lvm-one-critic", "n_critics"), 1);
    assert_eq!(
        (
            lvm_of("lvm", "horizon"),
            lvm_of("lvm-one-critic", "horizon")
        ),
        (3, 3)
    );
    let jobs = run["plan"]["jobs"].as_array().unwrap();
    assert_eq!(jobs.len(), 2);
    assert_eq!(jobs[0]["dir"].as_str(), Some("lvm/seed-0"));
    assert!(
        jobs[0].get("variant").is_none(),
        "an --algo job is written as before variants existed: {:?}",
        jobs[0]
    );
    assert_eq!(jobs[1]["dir"].as_str(), Some("lvm-one-critic/seed-0"));
    assert_eq!(jobs[1]["algo"].as_str(), Some("lvm"));
    assert_eq!(jobs[1]["variant"].as_str(), Some("lvm-one-critic"));

    // The worker built each job's agent from its own config.
    let (base, variant) = (out.join("lvm/seed-0"), out.join("lvm-one-critic/seed-0"));
    assert_eq!((built_critics(&base), built_critics(&variant)), (2, 1));

    let status = run_ok(bench().arg("status").arg(&out));
    let status = String::from_utf8_lossy(&status.stdout);
    assert!(
        status.contains("lvm-one-critic/seed-0") && status.contains("2 done"),
        "{status}"
    );

    // Distinct hand-made final evaluations, so that a mix-up shows in every table.
    for (job, lateral) in [(&base, 0.5), (&variant, 0.25)] {
        let text = format!(
            "env_step,episodes,return_mean,return_std,lateral_error_mean_m,lateral_error_std_m\n\
             100,2,{},0,{lateral},0\n",
            10.0 / lateral
        );
        std::fs::write(job.join("eval.csv"), text).unwrap();
    }
    run_ok(bench().arg("report").arg(&out));
    let csv = read(&out.join("summary.csv"));
    let row = |label: &str| {
        csv.lines()
            .find(|l| l.starts_with(&format!("ring-short,{label},final_lateral_error_m,")))
            .unwrap_or_else(|| panic!("no {label} row:\n{csv}"))
            .split(',')
            .nth(4)
            .unwrap()
            .to_string()
    };
    assert_eq!(
        (row("lvm"), row("lvm-one-critic")),
        ("0.5".into(), "0.25".into())
    );
    let md = read(&out.join("summary.md"));
    assert!(md.contains("| lvm | 1 | 20.0 ± "), "{md}");
    assert!(md.contains("| lvm-one-critic | 1 | 40.0 ± "), "{md}");
    assert!(
        md.contains("- `lvm-one-critic`: lvm with `lvm.n_critics=1`"),
        "{md}"
    );
    // Table II compares the algorithms as --algo ran them: LVM's cell is lvm's, not the variant's.
    assert!(
        md.contains("| Error [m], this run (`ring-short`) | 0.500 | – | – |"),
        "{md}"
    );
    let svg = read(&out.join("curves.svg"));
    assert!(
        svg.contains("lvm-one-critic"),
        "the legend names the variant"
    );
}

/// Writes a one-point `eval.csv` into `job` whose lateral error is `lateral`.
fn hand_made_eval(job: &Path, lateral: f64) {
    let text = format!(
        "env_step,episodes,return_mean,return_std,lateral_error_mean_m,lateral_error_std_m\n\
         100,2,{},0,{lateral},0\n",
        10.0 / lateral
    );
    std::fs::write(job.join("eval.csv"), text).unwrap();
}

/// The final lateral error in `summary.csv` of each row with `label`.
fn lateral_rows(csv: &str, label: &str) -> Vec<String> {
    csv.lines()
        .filter(|l| l.starts_with(&format!("ring-short,{label},final_lateral_error_m,")))
        .map(|l| l.split(',').nth(4).unwrap().to_string())
        .collect()
}

#[test]
fn report_with_another_run_borrows_the_labels_it_lacks_and_refuses_other_settings() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let ablation = tmp.path().join("ablation");
    run_ok(&mut smoke_run(
        "lvm",
        1,
        100,
        &scenario,
        &ablation,
        &["--variant", ONE_CRITIC],
    ));
    let reference = tmp.path().join("reference");
    run_ok(&mut smoke_run(
        "lvm,dreamer",
        1,
        100,
        &scenario,
        &reference,
        &[],
    ));
    for (job, lateral) in [
        (ablation.join("lvm/seed-0"), 0.5),
        (ablation.join("lvm-one-critic/seed-0"), 0.25),
        (reference.join("lvm/seed-0"), 0.9),
        (reference.join("dreamer/seed-0"), 0.8),
    ] {
        hand_made_eval(&job, lateral);
    }

    run_ok(
        bench()
            .arg("report")
            .arg(&ablation)
            .arg("--with")
            .arg(&reference),
    );
    let csv = read(&ablation.join("summary.csv"));
    // LVM is the ablation run's own; only Dreamer, which it lacks, comes from the reference.
    assert_eq!(lateral_rows(&csv, "lvm"), ["0.5"], "{csv}");
    assert_eq!(lateral_rows(&csv, "lvm-one-critic"), ["0.25"], "{csv}");
    assert_eq!(lateral_rows(&csv, "dreamer"), ["0.8"], "{csv}");
    let md = read(&ablation.join("summary.md"));
    assert!(
        md.contains(&format!(
            "**From another run.** `dreamer` come from `{}`",
            reference.display()
        )),
        "{md}"
    );
    assert!(
        !reference.join("summary.csv").exists(),
        "written into DIR only"
    );

    // A run of another evaluation protocol is refused, naming the setting.
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    let text = read(&reference.join("run.toml"));
    let changed = text.replace("eval_episodes = 2", "eval_episodes = 3");
    assert_ne!(text, changed, "run.toml has no `eval_episodes = 2` line");
    std::fs::write(other.join("run.toml"), changed).unwrap();
    let err = fails_with(
        bench()
            .arg("report")
            .arg(&ablation)
            .arg("--with")
            .arg(&other),
        &[],
    );
    assert!(
        err.contains("its run.eval_episodes is 3") && err.contains("is 2"),
        "{err}"
    );
    // A run with nothing to lend is refused too.
    let err = fails_with(
        bench()
            .arg("report")
            .arg(&reference)
            .arg("--with")
            .arg(&ablation)
            .arg("--with")
            .arg(&ablation),
        &[],
    );
    assert!(err.contains("would add nothing"), "{err}");

    // Tagged, a run lends every job, its own algorithms too, each label ending in `@TAG`.
    let tagged = format!("old={}", ablation.display());
    run_ok(
        bench()
            .arg("report")
            .arg(&reference)
            .arg("--with")
            .arg(&tagged),
    );
    let csv = read(&reference.join("summary.csv"));
    assert_eq!(lateral_rows(&csv, "lvm"), ["0.9"], "{csv}");
    assert_eq!(lateral_rows(&csv, "lvm@old"), ["0.5"], "{csv}");
    assert_eq!(lateral_rows(&csv, "lvm-one-critic@old"), ["0.25"], "{csv}");
    let md = read(&reference.join("summary.md"));
    assert!(
        md.contains("`lvm@old`, `lvm-one-critic@old` come from every job of")
            && md.contains(&format!("--with {tagged}")),
        "{md}"
    );
    assert!(
        md.contains("- `lvm-one-critic@old`: lvm with `lvm.n_critics=1`"),
        "a tagged run's variants are described under their shown names:\n{md}"
    );
    // The same tag twice would give two rows one label.
    let err = fails_with(
        bench()
            .arg("report")
            .arg(&reference)
            .arg("--with")
            .arg(&tagged)
            .arg("--with")
            .arg(&tagged),
        &[],
    );
    assert!(
        err.contains("the label `lvm@old` is already in the report"),
        "{err}"
    );
}

#[test]
fn a_run_of_variants_alone_needs_no_algo_and_a_run_of_nothing_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("variants-only");
    let mut plan = bench();
    plan.args(["run", "--preset", "smoke", "--seeds", "2", "--dry-run"])
        .args(["--variant", ONE_CRITIC, "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out);
    let listed = common::stdout(&run_ok(&mut plan));
    assert!(
        listed.contains("lvm-one-critic/seed-1") && !listed.contains("> lvm/seed-0"),
        "{listed}"
    );
    let err = fails_with(
        bench().args(["run", "--preset", "smoke", "--seeds", "1", "--dry-run"]),
        &["--algo"],
    );
    assert!(!out.exists(), "a dry run writes nothing: {err}");
}

#[test]
fn bad_variants_are_refused_by_name_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("never");
    let refused = |extra: &[&str], needles: &[&str]| {
        let err = fails_with(&mut smoke_run("lvm", 1, 10, &scenario, &out, extra), &[]);
        for n in needles {
            assert!(err.contains(n), "{extra:?}: stderr lacks `{n}`:\n{err}");
        }
        assert!(!out.exists(), "{extra:?} left {}", out.display());
    };
    refused(
        &["--variant", "One_Critic=lvm:lvm.n_critics=1"],
        &["`One_Critic`", "lower-case"],
    );
    refused(
        &["--variant", "x=ppo:lvm.n_critics=1"],
        &["--variant x", "unknown algorithm", "ppo"],
    );
    refused(
        &["--variant", "lvm-x=lvm:lvm.n_critcs=1"],
        &["--variant lvm-x", "lvm.n_critcs"],
    );
    refused(
        &["--variant", "lvm-x=lvm:lvm.n_critics=3"],
        &["--variant lvm-x", "lvm.n_critics", "1 or 2"],
    );
    refused(
        &[
            "--variant",
            ONE_CRITIC,
            "--variant",
            "lvm-one-critic=dreamer:dreamer.n_critics=2",
        ],
        &["`lvm-one-critic` is given twice"],
    );
    refused(
        &["--variant", "dreamer=lvm:lvm.n_critics=1"],
        &["`dreamer` is taken"],
    );
    refused(
        &["--variant", "lvm-same=lvm"],
        &["--variant lvm-same", "no overrides"],
    );
    // A shared key that no algorithm or variant has lists what each one has.
    refused(
        &[
            "--variant",
            "dreamer-two=dreamer:dreamer.n_critics=2",
            "--set",
            "slac.alpha=1",
        ],
        &[
            "unknown key `slac.alpha`",
            "lvm has ",
            "dreamer-two (dreamer) has ",
        ],
    );
}

/// `bench config show --variant` resolves as `bench run` does: a variant whose algorithm is
/// not in --algo takes the shared keys aimed at its sections, and its own after them.
#[test]
fn config_show_prints_a_variant_of_an_algorithm_outside_algo() {
    let shown = run_ok(bench().args([
        "config",
        "show",
        "--preset",
        "smoke",
        "--algo",
        "lvm",
        "--variant",
        "dreamer-two-critics=dreamer:dreamer.n_critics=2",
        "--set",
        "dreamer.horizon=4",
        "--set",
        "model.deter=24",
    ]));
    let text = String::from_utf8_lossy(&shown.stdout);
    let t: toml::Value = toml::from_str(&text).unwrap();
    let d = &t["agents"]["dreamer-two-critics"];
    assert_eq!(d["algo"].as_str(), Some("dreamer"), "{text}");
    assert_eq!(d["dreamer"]["n_critics"].as_integer(), Some(2));
    assert_eq!(d["dreamer"]["horizon"].as_integer(), Some(4));
    assert_eq!(d["model"]["deter"].as_integer(), Some(24));
    assert_eq!(t["agents"]["lvm"]["model"]["deter"].as_integer(), Some(24));
    assert!(t["agents"].get("dreamer").is_none(), "{text}");
}

#[test]
fn resume_refuses_a_changed_variant_and_continues_the_same_one() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("resume");
    run_ok(&mut smoke_run(
        "lvm",
        1,
        1,
        &scenario,
        &out,
        &["--variant", ONE_CRITIC],
    ));
    let before = read(&out.join("run.toml"));
    let curve = out.join("lvm-one-critic/seed-0/curve.csv");
    let rows = without_wall_clock(&read(&curve));

    let changed = "lvm-one-critic=lvm:lvm.n_critics=1,lvm.horizon=3";
    let err = fails_with(
        &mut smoke_run(
            "lvm",
            1,
            1,
            &scenario,
            &out,
            &["--variant", changed, "--resume"],
        ),
        &[],
    );
    assert!(
        err.contains("plan differs") && err.contains("agent configs") && err.contains("variants"),
        "{err}"
    );
    let err = fails_with(
        &mut smoke_run("lvm", 1, 1, &scenario, &out, &["--resume"]),
        &[],
    );
    assert!(
        err.contains("plan differs") && err.contains("jobs"),
        "{err}"
    );
    assert_eq!(
        read(&out.join("run.toml")),
        before,
        "a refused resume writes nothing"
    );

    let same = run_ok(&mut smoke_run(
        "lvm",
        1,
        1,
        &scenario,
        &out,
        &["--variant", ONE_CRITIC, "--resume"],
    ));
    let log = String::from_utf8_lossy(&same.stderr);
    assert!(log.contains("0 of 2 jobs to run"), "{log}");
    assert_eq!(
        without_wall_clock(&read(&curve)),
        rows,
        "a finished variant is not rerun"
    );
}
