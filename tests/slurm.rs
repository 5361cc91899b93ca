//! Issue 18: a run as a Slurm job array (`bench run --emit slurm`, `bench run-job`,
//! `bench status`, the per-job lock), on the smoke preset with 60-step episodes.
//!
//! The array test needs a Slurm cluster (`scripts/slurm-cluster start`, which `scripts/test`
//! runs). Without `sbatch` on PATH it is skipped with a printed reason, unless `BENCH_SLURM=1`
//! (set by `scripts/test`) says a cluster is expected: then a missing one fails it.

mod common;
use common::{assert_same_csvs, bench, read, run_ok, short_ring, smoke_run, stdout};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn output(cmd: &mut Command) -> (Output, String) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out, text)
}

fn run_err(cmd: &mut Command) -> String {
    let (out, text) = output(cmd);
    assert!(
        !out.status.success(),
        "{cmd:?} succeeded but should not:\n{text}"
    );
    assert_eq!(out.status.code(), Some(1), "{cmd:?}: {text}");
    text
}

fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

fn sbatch_lines(script: &str) -> Vec<&str> {
    script
        .lines()
        .filter(|l| l.starts_with("#SBATCH"))
        .collect()
}

#[test]
fn emit_slurm_writes_the_run_and_an_array_script_and_trains_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("emitted");
    let said = stdout(&run_ok(
        smoke_run("lvm,dreamer", 2, 200, &scenario, &out, &[])
            .args(["--emit", "slurm", "--jobs", "3"])
            .args([
                "--slurm-opt",
                "partition=debug",
                "--slurm-opt",
                "time=00:20:00",
            ]),
    ));
    assert!(said.contains("sbatch"), "{said}");
    assert_eq!(
        files_under(&out),
        ["run.toml", "slurm/README.md", "slurm/array.sbatch"],
        "only the plan and slurm/ (logs/ empty): nothing trained"
    );
    assert!(out.join("slurm/logs").is_dir());
    let script = read(&out.join("slurm/array.sbatch"));
    let logs = out.canonicalize().unwrap().join("slurm/logs/task-%a.log");
    assert_eq!(
        sbatch_lines(&script),
        [
            "#SBATCH --job-name=bench-emitted".to_string(),
            "#SBATCH --array=0-3%3".into(),
            "#SBATCH --ntasks=1".into(),
            "#SBATCH --cpus-per-task=1".into(),
            "#SBATCH --time=00:20:00".into(),
            format!("#SBATCH --output={}", logs.display()),
            "#SBATCH --open-mode=append".into(),
            "#SBATCH --requeue".into(),
            "#SBATCH --signal=B:TERM@120".into(),
            "#SBATCH --partition=debug".into(),
        ]
    );
    assert!(script.contains("run-job"), "{script}");
    let readme = read(&out.join("slurm/README.md"));
    for needle in [
        "sbatch",
        "--array=",
        "bench status",
        "bench report",
        "dreamer/seed-1",
    ] {
        assert!(readme.contains(needle), "slurm/README.md lacks `{needle}`");
    }
    let run: toml::Table = toml::from_str(&read(&out.join("run.toml"))).unwrap();
    assert_eq!(run["plan"]["jobs"].as_array().unwrap().len(), 4);

    // Without --time the estimate applies: at least the start-up allowance, whole 5 minutes.
    let est = tmp.path().join("estimated");
    run_ok(smoke_run("lvm", 1, 200, &scenario, &est, &[]).args(["--emit", "slurm"]));
    let script = read(&est.join("slurm/array.sbatch"));
    let time = sbatch_lines(&script)
        .into_iter()
        .find_map(|l| l.strip_prefix("#SBATCH --time="))
        .expect("a --time line")
        .to_string();
    let parts: Vec<u64> = time.split(':').map(|p| p.parse().unwrap()).collect();
    let secs = parts[0] * 3600 + parts[1] * 60 + parts[2];
    assert!(secs >= 300 && secs.is_multiple_of(300), "--time={time}");
    assert!(script.contains("#SBATCH --array=0-0%1"), "{script}");
}

#[test]
fn emit_slurm_refuses_an_existing_directory_and_bad_options_leaving_all_as_it_was() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("taken");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let err = run_err(smoke_run("lvm", 1, 200, &scenario, &out, &[]).args(["--emit", "slurm"]));
    assert!(
        err.contains("already exists") && err.contains("taken"),
        "{err}"
    );
    assert_eq!(files_under(&out), ["notes.txt"]);
    assert_eq!(read(&out.join("notes.txt")), "mine");

    let fresh = tmp.path().join("fresh");
    let err = run_err(smoke_run("lvm", 1, 200, &scenario, &fresh, &[]).args([
        "--emit",
        "slurm",
        "--slurm-opt",
        "comment=two words",
    ]));
    assert!(err.contains("--slurm-opt `comment=two words`"), "{err}");
    assert!(!fresh.exists(), "a refused option must leave no directory");
    let err =
        run_err(smoke_run("lvm", 1, 200, &scenario, &fresh, &[]).args(["--slurm-opt", "qos=x"]));
    assert!(err.contains("only applies with --emit slurm"), "{err}");
    assert!(!fresh.exists());
}

#[test]
fn run_job_refuses_an_index_out_of_range_and_a_directory_that_is_not_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("run");
    run_ok(smoke_run("lvm,dreamer", 2, 200, &scenario, &out, &[]).args(["--emit", "slurm"]));
    let before = files_under(&out);
    let err = run_err(bench().arg("run-job").arg(&out).args(["--index", "4"]));
    assert!(
        err.contains("--index 4 is out of range") && err.contains("4 jobs"),
        "{err}"
    );
    assert_eq!(
        files_under(&out),
        before,
        "a refused run-job writes nothing"
    );

    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = run_err(bench().arg("run-job").arg(&empty).args(["--index", "0"]));
    assert!(
        err.contains("is not a bench run") && err.contains("run.toml"),
        "{err}"
    );
    assert!(files_under(&empty).is_empty());
    let err = run_err(bench().arg("status").arg(&empty));
    assert!(err.contains("is not a bench run"), "{err}");
    let err = run_err(
        bench()
            .arg("run-job")
            .arg(tmp.path().join("nowhere"))
            .args(["--index", "0"]),
    );
    assert!(err.contains("no such run directory"), "{err}");
}

/// Polls `bench status` until job `index`'s line says `state`.
fn wait_for_state(run: &Path, index: usize, state: &str, child: &mut Child) -> String {
    let start = Instant::now();
    loop {
        let status = stdout(&run_ok(bench().arg("status").arg(run)));
        let line = status
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{index} ")))
            .unwrap_or_default()
            .to_string();
        if line.contains(state) {
            return line;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the job ended before it was `{state}`:\n{status}"
        );
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "job {index} never `{state}`:\n{status}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_second_process_on_a_running_job_is_refused_and_the_first_ends_intact() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("run");
    run_ok(smoke_run("lvm", 1, 300, &scenario, &out, &[]).args(["--emit", "slurm"]));
    // The first process waits after its second update until the refusals have been checked:
    // otherwise a fast machine finishes the job before the second process looks.
    let release = tmp.path().join("release");
    let mut first = bench()
        .arg("run-job")
        .arg(&out)
        .args(["--index", "0"])
        .env(
            "BENCH_FAULT",
            format!("hold-at:update:2:{}", release.display()),
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let line = wait_for_state(&out, 0, "running", &mut first);
    assert!(line.contains(&format!("pid {}", first.id())), "{line}");

    let err = run_err(bench().arg("run-job").arg(&out).args(["--index", "0"]));
    assert!(
        err.contains("lvm/seed-0 is already running")
            && err.contains(&format!("pid {}", first.id())),
        "{err}"
    );
    let err = run_err(smoke_run("lvm", 1, 300, &scenario, &out, &[]).arg("--resume"));
    assert!(
        err.contains("--resume: lvm/seed-0 is already running"),
        "{err}"
    );
    assert!(first.try_wait().unwrap().is_none(), "the hold did not hold");

    std::fs::write(&release, "").unwrap();
    let done = first.wait_with_output().unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let status = stdout(&run_ok(bench().arg("status").arg(&out)));
    assert!(
        status
            .contains("1 done, 0 running, 0 failed, 0 not started; 300 of 300 env steps (100.0 %)"),
        "{status}"
    );
    let curve = read(&out.join("lvm/seed-0/curve.csv"));
    let steps: Vec<u64> = curve
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        steps.len() >= 4 && steps.windows(2).all(|w| w[0] < w[1]),
        "one writer: {steps:?}"
    );
    let again = stdout(&run_ok(
        bench().arg("run-job").arg(&out).args(["--index", "0"]),
    ));
    assert!(
        again.contains("job 0 (lvm/seed-0) is already finished: nothing to do"),
        "{again}"
    );
}

// ----------------------------------------------------------------------------------------
// Against a real Slurm.

fn slurm_available() -> bool {
    let expected = std::env::var("BENCH_SLURM").is_ok_and(|v| v == "1");
    let found = Command::new("sbatch")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found && expected {
        panic!("BENCH_SLURM=1 but `sbatch --version` fails: is scripts/slurm-cluster started and SLURM_CONF exported?");
    }
    if !found {
        eprintln!(
            "skipping the Slurm array test: no `sbatch` on PATH and BENCH_SLURM is not 1 \
             (scripts/test starts a single-node cluster and sets it)"
        );
    }
    found
}

fn sbatch(args: &[&str], script: &Path) -> String {
    let out = run_tool(
        Command::new("sbatch")
            .arg("--parsable")
            .args(args)
            .arg(script),
    );
    out.trim().split(';').next().unwrap().to_string()
}

fn run_tool(cmd: &mut Command) -> String {
    let (out, text) = output(cmd);
    assert!(out.status.success(), "{cmd:?} failed:\n{text}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Waits until no task of array `job` is pending or running.
fn wait_for_array(job: &str, limit: Duration) {
    let start = Instant::now();
    loop {
        let queue = run_tool(Command::new("squeue").args(["-h", "-r", "-j", job, "-o", "%i %T"]));
        if queue.trim().is_empty() {
            return;
        }
        assert!(
            start.elapsed() < limit,
            "array {job} still queued after {limit:?}:\n{queue}"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

#[test]
fn a_slurm_array_ends_as_a_local_run_and_a_cancelled_task_resumes_from_its_checkpoint() {
    if !slurm_available() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let (on_slurm, local) = (tmp.path().join("slurm-run"), tmp.path().join("local-run"));
    let jobs = [
        "lvm/seed-0",
        "lvm/seed-1",
        "dreamer/seed-0",
        "dreamer/seed-1",
    ];
    let steps = 600;
    run_ok(
        smoke_run("lvm,dreamer", 2, steps, &scenario, &on_slurm, &[]).args([
            "--emit",
            "slurm",
            "--slurm-opt",
            "time=00:15:00",
        ]),
    );
    let script = on_slurm.join("slurm/array.sbatch");
    let array = sbatch(&[], &script);

    // Cancel task 0 once it has a checkpoint to resume from, while it still has work left.
    let ckpt = on_slurm.join("lvm/seed-0/checkpoint/manifest.json");
    let start = Instant::now();
    while !ckpt.is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "task 0 wrote no checkpoint in 5 minutes"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    run_tool(Command::new("scancel").arg(format!("{array}_0")));
    wait_for_array(&array, Duration::from_secs(600));
    let status = stdout(&run_ok(bench().arg("status").arg(&on_slurm)));
    let line0 = status.lines().find(|l| l.contains("lvm/seed-0")).unwrap();
    assert!(line0.contains("failed"), "task 0 should have been cut short by scancel (raise the steps if it finished first):\n{status}");
    assert!(
        status.contains("3 done, 0 running, 1 failed, 0 not started"),
        "{status}"
    );

    let again = sbatch(&["--array=0"], &script);
    wait_for_array(&again, Duration::from_secs(300));
    let log = read(&on_slurm.join("slurm/logs/task-0.log"));
    assert!(
        log.contains(&format!("== task {array}_0")) && log.contains(&format!("== task {again}_0")),
        "{log}"
    );
    assert!(
        log.contains("lvm/seed-0: stopped by SIGTERM at env step"),
        "scancel's SIGTERM must checkpoint and stop:\n{log}"
    );
    assert!(
        log.contains("lvm/seed-0: resuming at env step"),
        "the resubmitted task must resume:\n{log}"
    );
    let status = stdout(&run_ok(bench().arg("status").arg(&on_slurm)));
    assert!(
        status.contains(&format!(
            "4 done, 0 running, 0 failed, 0 not started; {0} of {0} env steps (100.0 %)",
            4 * steps
        )),
        "{status}"
    );

    run_ok(smoke_run("lvm,dreamer", 2, steps, &scenario, &local, &[]).args(["--jobs", "2"]));
    let plan = |dir: &Path| {
        toml::from_str::<toml::Table>(&read(&dir.join("run.toml"))).unwrap()["plan"].clone()
    };
    assert_eq!(
        plan(&on_slurm),
        plan(&local),
        "--emit slurm writes the plan bench run writes"
    );
    assert_same_csvs(&on_slurm, &local, &jobs);
}

#[test]
fn sigterm_stops_a_job_at_a_checkpoint_and_the_report_marks_it_interim_until_it_ends() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("run");
    run_ok(smoke_run("lvm", 2, 600, &scenario, &out, &[]).args(["--emit", "slurm"]));
    run_ok(bench().arg("run-job").arg(&out).args(["--index", "0"]));
    let mut second = bench()
        .arg("run-job")
        .arg(&out)
        .args(["--index", "1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let ckpt = out.join("lvm/seed-1/checkpoint/manifest.json");
    let start = Instant::now();
    while !ckpt.is_file() {
        assert!(
            second.try_wait().unwrap().is_none(),
            "job 1 ended before its first checkpoint"
        );
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint in 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    run_tool(Command::new("kill").args(["-TERM", &second.id().to_string()]));
    let stopped = second.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(1), "{err}");
    assert!(
        err.contains("lvm/seed-1: stopped by SIGTERM at env step"),
        "{err}"
    );
    let status = stdout(&run_ok(bench().arg("status").arg(&out)));
    let line = status.lines().find(|l| l.contains("lvm/seed-1")).unwrap();
    assert!(
        line.contains("failed") && line.contains("stopped by SIGTERM"),
        "{status}"
    );
    assert!(
        status.contains("1 done, 0 running, 1 failed, 0 not started"),
        "{status}"
    );

    let (report, text) = output(bench().arg("report").arg(&out));
    assert!(report.status.success(), "{text}");
    assert!(
        text.contains("warning: Partial run: 1 of 2 jobs are unfinished (lvm/seed-1)"),
        "{text}"
    );
    let md = read(&out.join("summary.md"));
    let notice = md
        .lines()
        .find(|l| !l.is_empty() && !l.starts_with("# "))
        .unwrap();
    assert!(
        notice.starts_with("**Partial run: 1 of 2 jobs are unfinished**"),
        "{md}"
    );
    assert!(md.contains("| lvm (interim) | 2 |"), "{md}");
    assert!(
        md.contains("| lvm | 1 (interim) |") && md.contains("| lvm | 0 |"),
        "{md}"
    );

    let resumed = stdout(&run_ok(
        bench().arg("run-job").arg(&out).args(["--index", "1"]),
    ));
    drop(resumed);
    assert!(read(&out.join("lvm/seed-1/job.log")).contains("lvm/seed-1: resuming at env step"));
    let (report, text) = output(bench().arg("report").arg(&out));
    assert!(
        report.status.success() && !text.contains("Partial run"),
        "{text}"
    );
    let md = read(&out.join("summary.md"));
    assert!(
        !md.contains("interim") && !md.contains("Partial run"),
        "{md}"
    );

    // Committed as a reference run is, without its checkpoints, it is still finished: its
    // evaluations say so. Without its final evaluation a job is interim again.
    for seed in 0..2 {
        let job = out.join(format!("lvm/seed-{seed}"));
        for entry in std::fs::read_dir(&job).unwrap() {
            let path = entry.unwrap().path();
            if path
                .file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("checkpoint")
            {
                if path.is_dir() {
                    std::fs::remove_dir_all(&path).unwrap();
                } else {
                    std::fs::remove_file(&path).unwrap();
                }
            }
        }
    }
    let (report, text) = output(bench().arg("report").arg(&out));
    assert!(
        report.status.success() && !text.contains("Partial run"),
        "{text}"
    );
    assert!(!read(&out.join("summary.md")).contains("interim"));
    let status = stdout(&run_ok(bench().arg("status").arg(&out)));
    assert!(status.contains("2 done, 0 running, 0 failed"), "{status}");
    let evals = out.join("lvm/seed-1/eval.csv");
    let rows = read(&evals);
    let kept: Vec<&str> = rows.lines().collect();
    std::fs::write(&evals, kept[..kept.len() - 1].join("\n") + "\n").unwrap();
    let (report, text) = output(bench().arg("report").arg(&out));
    assert!(
        report.status.success()
            && text.contains("warning: Partial run: 1 of 2 jobs are unfinished (lvm/seed-1)"),
        "{text}"
    );
    let status = stdout(&run_ok(bench().arg("status").arg(&out)));
    assert!(status.contains("1 done, 0 running, 1 failed"), "{status}");
}

/// Issue 32's must-reach on the test cluster: a plain `scancel` (SIGTERM, then SIGKILL after
/// the cluster's `KillWait` of 10 s) in the middle of a `cpu`-preset training round (80
/// updates of about half a second each, longer than any grace period) checkpoints after the
/// update in progress, and the resubmitted task ends with the CSVs of an uninterrupted run.
/// Minutes of work at full sizes, so by hand:
/// `cargo test --release --test slurm -- --ignored --nocapture` (`scripts/slurm-cluster start`
/// and its `env` line first).
#[test]
#[ignore = "a cpu-preset job three times over: about 10 minutes on 2 cores"]
fn scancel_inside_a_cpu_preset_training_round_checkpoints_in_the_grace_period_and_resumes_to_the_same_csvs(
) {
    if !slurm_available() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let (on_slurm, local) = (tmp.path().join("slurm-run"), tmp.path().join("local-run"));
    // Prefill to env step 2000, pretraining, the first evaluation and checkpoint at 2500,
    // the first training round at 3000, the last evaluation at 4000.
    let cpu_run = |out: &Path| {
        let mut c = bench();
        c.args(["run", "--preset", "cpu", "--algo", "lvm", "--seeds", "1"])
            .args(["--steps", "4000", "--out"])
            .arg(out);
        c
    };
    run_ok(cpu_run(&on_slurm).args(["--emit", "slurm", "--slurm-opt", "time=00:30:00"]));
    let script = on_slurm.join("slurm/array.sbatch");
    let task_log = on_slurm.join("slurm/logs/task-0.log");
    let array = sbatch(&[], &script);

    // The round starts about a second after the evaluation at 2500 is logged (the checkpoint
    // and ~250 decisions) and lasts about 40 s: 15 s in is well inside it.
    let start = Instant::now();
    while !std::fs::read_to_string(&task_log).is_ok_and(|l| l.contains("eval at env step")) {
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "no evaluation logged in 10 minutes"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    std::thread::sleep(Duration::from_secs(15));
    let cancelled = Instant::now();
    run_tool(Command::new("scancel").arg(format!("{array}_0")));
    wait_for_array(&array, Duration::from_secs(60));
    let gone_after = cancelled.elapsed();
    let log = read(&task_log);
    let stop = log
        .lines()
        .find(|l| l.contains("lvm/seed-0: stopped by SIGTERM"))
        .unwrap_or_else(|| panic!("no checkpointed stop in the task's log:\n{log}"));
    assert!(
        stop.contains("update(s) before the end of its round"),
        "the stop must fall inside the training round:\n{stop}"
    );
    eprintln!("scancel -> task gone in {gone_after:.1?}: {stop}");

    let again = sbatch(&["--array=0"], &script);
    wait_for_array(&again, Duration::from_secs(900));
    let log = read(&task_log);
    assert!(
        log.contains("lvm/seed-0: back in episode") && log.contains("of its round to go"),
        "the resubmitted task must go on inside the round:\n{log}"
    );
    let status = stdout(&run_ok(bench().arg("status").arg(&on_slurm)));
    assert!(status.contains("1 done, 0 running, 0 failed"), "{status}");

    run_ok(&mut cpu_run(&local));
    assert_same_csvs(&on_slurm, &local, &["lvm/seed-0"]);
}
