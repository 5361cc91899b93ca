//! Issue 17 (the harness as a user meets it) and issue 15's machine record: each test here
//! failed on rev ad42c62. Runs use the smoke preset on a 60-step-episode ring, 200 env steps,
//! so that each takes seconds; one finished two-seed run is shared and copied for damage.

mod common;
use common::{
    bench, fails_with, read, run_ok, short_ring_with, smoke_run, stderr, stdout, without_wall_clock,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

struct Fixture {
    _tmp: tempfile::TempDir,
    scenario: PathBuf,
    run: PathBuf,
    /// The finished run's stderr (no terminal: progress lines in the log).
    log: String,
}

/// One finished two-seed run, shared by the tests that copy and damage it.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let scenario = short_ring_with(tmp.path(), "ring-short.toml", "");
        let run = tmp.path().join("whole");
        let out = run_ok(&mut smoke_run(
            "lvm",
            2,
            200,
            &scenario,
            &run,
            &["--jobs", "1", "--progress-every", "1"],
        ));
        Fixture {
            log: stderr(&out),
            _tmp: tmp,
            scenario,
            run,
        }
    })
}

/// `--resume` of a copy of the fixture's run, as the fixture made it.
fn resume_copy(run: &Path) -> Command {
    smoke_run(
        "lvm",
        2,
        200,
        &fixture().scenario,
        run,
        &["--jobs", "1", "--resume"],
    )
}

fn copy_run(to: &Path) -> PathBuf {
    let status = Command::new("cp")
        .arg("-a")
        .arg(&fixture().run)
        .arg(to)
        .status()
        .unwrap();
    assert!(status.success());
    to.to_path_buf()
}

const CSVS: [&str; 3] = ["curve.csv", "eval.csv", "train.csv"];

fn csvs(run: &Path, job: &str) -> Vec<String> {
    CSVS.iter()
        .map(|c| without_wall_clock(&read(&run.join(job).join(c))))
        .collect()
}

fn finished(run: &Path, job: &str) -> bool {
    std::fs::read_to_string(run.join(job).join("checkpoint/harness.json"))
        .is_ok_and(|t| t.contains("\"finished\": true"))
}

fn truncate(path: &Path, keep: u64) {
    let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    f.set_len(keep).unwrap();
}

// ---- 1 and 2: the render adapter and the machine record ----

#[test]
fn software_vulkan_is_the_default_adapter_and_never_falls_back_silently() {
    let out = run_ok(bench().arg("doctor"));
    let text = stdout(&out);
    assert!(
        text.contains("Cpu") && text.contains("vulkan") && text.contains("software"),
        "doctor did not pick lavapipe on Vulkan:\n{text}"
    );
    assert!(
        text.contains("AMX-BF16"),
        "doctor names no CPU flags:\n{text}"
    );
    // Without Vulkan: a clear error naming the problem and the setting, no OpenGL frames.
    for args in [
        &["sim", "--steps", "5", "--json"][..],
        &["doctor"][..],
        &["perf", "sim", "--steps", "5", "--vec", "2", "--json"][..],
    ] {
        fails_with(
            bench()
                .args(args)
                .env("VK_ICD_FILENAMES", "/nonexistent.json"),
            &["no software Vulkan adapter", "--render-adapter hardware"],
        );
    }
    // A run fails before its output directory exists.
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("novulkan");
    fails_with(
        bench()
            .args(["run", "--algo", "lvm", "--seeds", "1", "--preset", "smoke"])
            .arg("--out")
            .arg(&out_dir)
            .env("VK_ICD_FILENAMES", "/nonexistent.json"),
        &["no software Vulkan adapter", "run.render_adapter=hardware"],
    );
    assert!(!out_dir.exists());
    // Another adapter only when asked for; an unknown choice is refused.
    let hw = bench()
        .args([
            "--render-adapter",
            "hardware",
            "sim",
            "--steps",
            "5",
            "--json",
        ])
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .output()
        .unwrap();
    assert!(!stderr(&hw).contains("panicked"), "{}", stderr(&hw));
    fails_with(
        bench().args(["--render-adapter", "gpu", "doctor"]),
        &["software", "hardware"],
    );
    fails_with(
        bench().arg("doctor").env("BENCH_RENDER_ADAPTER", "fast"),
        &["BENCH_RENDER_ADAPTER"],
    );
}

#[test]
fn run_toml_job_records_and_perf_json_record_the_machine() {
    let f = fixture();
    let run: toml::Value = toml::from_str(&read(&f.run.join("run.toml"))).unwrap();
    let m = &run["machine"];
    assert!(!m["cpu_model"].as_str().unwrap().is_empty());
    for flag in ["amx_bf16", "avx512_bf16"] {
        assert!(m["cpu_flags"][flag].is_bool(), "no {flag} in {m}");
    }
    assert_eq!(m["threads"].as_integer(), Some(1));
    assert_eq!(m["torch_device"].as_str(), Some("cpu"));
    let adapter = &m["render_adapter"];
    assert_eq!(adapter["choice"].as_str(), Some("software"));
    assert_eq!(adapter["backend"].as_str(), Some("vulkan"));
    assert_eq!(adapter["device_type"].as_str(), Some("Cpu"));
    assert!(!adapter["driver"].as_str().unwrap().is_empty());
    assert_eq!(
        run["plan"]["harness"]["render_adapter"].as_str(),
        Some("software")
    );
    let job: toml::Value = toml::from_str(&read(&f.run.join("lvm/seed-0/machine.toml"))).unwrap();
    assert_eq!(
        job["sessions"][0]["render_adapter"]["name"].as_str(),
        adapter["name"].as_str()
    );

    let sim = run_ok(bench().args(["perf", "sim", "--steps", "20", "--vec", "2", "--json"]));
    let train = run_ok(bench().args([
        "perf",
        "train",
        "--B",
        "2",
        "--T",
        "4",
        "--H",
        "2",
        "--reps",
        "1",
        "--warmup",
        "0",
        "--sanity",
        "1",
        "--threads",
        "1",
        "--json",
    ]));
    for out in [sim, train] {
        let v: serde_json::Value = serde_json::from_str(stdout(&out).trim()).unwrap();
        let m = &v["machine"];
        assert!(m["cpu_model"].is_string(), "{v}");
        assert!(m["cpu_flags"]["amx_bf16"].is_boolean(), "{v}");
        assert!(m["cpu_flags"]["avx512_bf16"].is_boolean(), "{v}");
        assert!(m["threads"].is_number(), "{v}");
        assert!(m["torch_device"].is_string(), "{v}");
        assert_eq!(m["render_adapter"]["backend"], "vulkan", "{v}");
    }
}

#[test]
fn report_warns_when_jobs_were_drawn_by_different_adapters() {
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("mixed"));
    let out = run_ok(bench().arg("report").arg(&run));
    assert!(!stderr(&out).contains("render adapter"), "{}", stderr(&out));
    assert!(!read(&run.join("summary.md")).contains("render adapter"));
    let path = run.join("lvm/seed-1/machine.toml");
    let text = read(&path);
    let edited = text.replacen("driver_info = \"", "driver_info = \"Mesa 99.0 ", 1);
    assert_ne!(edited, text);
    std::fs::write(&path, edited).unwrap();
    let out = run_ok(bench().arg("report").arg(&run));
    let err = stderr(&out);
    assert!(
        err.contains("different render adapters") && err.contains("lvm/seed-1"),
        "{err}"
    );
    let md = read(&run.join("summary.md"));
    assert!(
        md.contains("different render adapters") && md.contains("Mesa 99.0"),
        "{md}"
    );
}

#[test]
fn report_names_the_cpus_when_jobs_ran_on_more_than_one() {
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("two-cpus"));
    run_ok(bench().arg("report").arg(&run));
    assert!(!read(&run.join("summary.md")).contains("**Machines:**"));
    let path = run.join("lvm/seed-1/machine.toml");
    let text = read(&path);
    let edited = text.replacen("cpu_model = \"", "cpu_model = \"Other CPU ", 1);
    assert_ne!(edited, text);
    std::fs::write(&path, edited).unwrap();
    run_ok(bench().arg("report").arg(&run));
    let md = read(&run.join("summary.md"));
    let note = md
        .lines()
        .find(|l| l.starts_with("**Machines:**"))
        .unwrap_or_else(|| panic!("no CPU note in {md}"));
    assert!(note.contains("ran on more than one CPU"), "{note}");
    assert!(note.contains("Other CPU "), "{note}");
    assert_eq!(note.matches("`lvm` (1 job)").count(), 2, "{note}");
}

// ---- 3, 5, 6: resume and eval with deleted, torn or damaged job data ----

#[test]
fn a_deleted_checkpoint_is_refused_by_resume_and_restart_reruns_the_job() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("deleted"));
    let before = csvs(&run, "lvm/seed-0");
    std::fs::remove_dir_all(run.join("lvm/seed-0/checkpoint")).unwrap();
    fails_with(
        &mut resume_copy(&run),
        &["lvm/seed-0", "checkpoint is gone", "--restart lvm/seed-0"],
    );
    assert_eq!(
        csvs(&run, "lvm/seed-0"),
        before,
        "resume touched the results"
    );
    // An unknown job is refused; --restart needs --resume.
    fails_with(
        &mut smoke_run(
            "lvm",
            2,
            200,
            &f.scenario,
            &run,
            &["--jobs", "1", "--resume", "--restart", "lvm/seed-7"],
        ),
        &["lvm/seed-7", "lvm/seed-0, lvm/seed-1"],
    );
    fails_with(
        &mut smoke_run(
            "lvm",
            2,
            200,
            &f.scenario,
            &tmp.path().join("x"),
            &["--jobs", "1", "--restart", "lvm/seed-0"],
        ),
        &["--resume"],
    );
    run_ok(&mut smoke_run(
        "lvm",
        2,
        200,
        &f.scenario,
        &run,
        &["--jobs", "1", "--resume", "--restart", "lvm/seed-0"],
    ));
    assert!(finished(&run, "lvm/seed-0"));
    assert_eq!(csvs(&run, "lvm/seed-0"), before, "the rerun differs");
}

/// Issue 32: what marks a job done survives the loss of its checkpoint and its marker: such a
/// job is refused by `--resume` and `run-job` (never rerun over its results) and shown done.
#[test]
fn a_finished_job_without_its_checkpoint_stays_finished() {
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("done"));
    let before = csvs(&run, "lvm/seed-0");
    assert!(run.join("lvm/seed-0/job.done").is_file());
    std::fs::remove_dir_all(run.join("lvm/seed-0/checkpoint")).unwrap();
    std::fs::remove_file(run.join("lvm/seed-0/checkpoint.made")).unwrap();
    fails_with(
        &mut resume_copy(&run),
        &["lvm/seed-0", "finished", "--restart lvm/seed-0"],
    );
    fails_with(
        bench().arg("run-job").arg(&run).args(["--index", "0"]),
        &["lvm/seed-0", "finished", "--restart lvm/seed-0"],
    );
    assert_eq!(csvs(&run, "lvm/seed-0"), before, "its results were touched");
    let status = stdout(&run_ok(bench().arg("status").arg(&run)));
    assert!(status.contains("2 done"), "{status}");
}

/// Issue 32: a report is honest about what it averages: a finished seed whose evaluation at
/// the planned last step is gone makes the report interim, with the seed named; a one-seed
/// std is undefined ("–", empty in summary.csv), never 0; a non-finite threshold is refused.
#[test]
fn a_report_marks_a_missing_final_evaluation_interim_and_a_one_seed_std_undefined() {
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("honest"));
    for t in ["nan", "inf", "-inf"] {
        fails_with(
            bench()
                .arg("report")
                .arg(&run)
                .arg(format!("--threshold={t}")),
            &["--threshold", "finite"],
        );
    }
    // The final evaluation's line deleted, as the torn-line advice says.
    let eval0 = run.join("lvm/seed-0/eval.csv");
    let text = read(&eval0);
    let kept: Vec<&str> = text.lines().collect();
    assert!(kept.last().unwrap().starts_with("200,"), "{text}");
    std::fs::write(&eval0, kept[..kept.len() - 1].join("\n") + "\n").unwrap();
    let out = run_ok(bench().arg("report").arg(&run));
    assert!(
        stderr(&out).contains("lvm/seed-0 (its eval.csv lacks the final evaluation"),
        "{}",
        stderr(&out)
    );
    let md = read(&run.join("summary.md"));
    assert!(md.contains("| lvm (interim) |"), "{md}");

    // One seed: its std is undefined.
    let one = copy_run(&tmp.path().join("one"));
    std::fs::remove_dir_all(one.join("lvm/seed-1")).unwrap();
    run_ok(bench().arg("report").arg(&one));
    let md = read(&one.join("summary.md"));
    let row = md.lines().find(|l| l.starts_with("| lvm")).unwrap();
    assert!(row.contains(" ± – ") && !row.contains("± 0.0"), "{row}");
    let csv = read(&one.join("summary.csv"));
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let std_at = header.iter().position(|h| *h == "std").unwrap();
    let final_return = csv
        .lines()
        .find(|l| l.contains(",lvm,final_return,"))
        .unwrap_or_else(|| panic!("{csv}"));
    assert_eq!(
        final_return.split(',').nth(std_at),
        Some(""),
        "{final_return}"
    );
}

/// Issue 32: sizes and Slurm options that would silently do something else are refused.
#[test]
fn zero_sim_sizes_and_slurm_options_the_run_cannot_use_are_refused() {
    for args in [
        &["sim", "--steps", "5", "--frame-count", "0"][..],
        &["sim", "--steps", "0"],
        &["sim", "--episodes", "0"],
    ] {
        fails_with(bench().args(args), &["0: must be at least 1"]);
    }
    let text = stdout(&run_ok(bench().args(["sim", "--steps", "3"])));
    assert!(
        text.contains("no episode finished within 3 steps"),
        "{text}"
    );
    assert!(!text.contains("NaN"), "{text}");
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    for (opt, needle) in [
        ("array=0-1", "task 1 is not a job of this run"),
        ("time=abc", "not a Slurm time"),
        ("cpus-per-task=64", "each job of this run uses"),
    ] {
        let out = tmp.path().join(opt.replace('=', "-"));
        fails_with(
            smoke_run("lvm", 1, 200, &f.scenario, &out, &["--emit", "slurm"])
                .args(["--slurm-opt", opt]),
            &[opt, needle],
        );
        assert!(!out.exists(), "{opt} left {}", out.display());
    }
    let out = tmp.path().join("fine");
    run_ok(
        smoke_run("lvm", 1, 200, &f.scenario, &out, &["--emit", "slurm"]).args([
            "--slurm-opt",
            "array=0-0%1",
            "--slurm-opt",
            "time=1-00:00:00",
        ]),
    );
}

/// Issue 32: `--dry-run --resume` reads run.toml: it refuses a plan the real resume would
/// refuse (naming the original command) and lists only the jobs a resume would run.
#[test]
fn dry_run_resume_checks_the_plan_and_leaves_out_finished_jobs() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("dry"));
    std::fs::remove_dir_all(run.join("lvm/seed-1")).unwrap();
    let said = stdout(&run_ok(&mut smoke_run(
        "lvm",
        2,
        200,
        &f.scenario,
        &run,
        &["--jobs", "1", "--dry-run", "--resume"],
    )));
    assert!(
        said.contains("1 of 2 jobs are finished and left out") && said.contains("1 jobs into"),
        "{said}"
    );
    assert!(
        said.contains("lvm/seed-1") && !said.contains("-> lvm/seed-0"),
        "{said}"
    );
    fails_with(
        &mut smoke_run(
            "lvm",
            2,
            300,
            &f.scenario,
            &run,
            &["--jobs", "1", "--dry-run", "--resume"],
        ),
        &["differs", "harness schedule", "it was `"],
    );
    fails_with(
        &mut smoke_run(
            "lvm",
            2,
            200,
            &f.scenario,
            &tmp.path().join("none"),
            &["--dry-run", "--resume"],
        ),
        &["nothing to resume"],
    );
    assert!(
        !run.join("lvm/seed-1").exists(),
        "a dry run wrote a job folder"
    );
}

#[test]
fn the_torn_line_advice_works_on_a_finished_run() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("torn"));
    let before = csvs(&run, "lvm/seed-0");
    // Extra bytes after the final checkpoint: resume cuts them back, report works again.
    let eval1 = run.join("lvm/seed-1/eval.csv");
    let mut text = read(&eval1);
    text.push_str("400,2,12");
    std::fs::write(&eval1, text).unwrap();
    // A line cut short (bytes lost): resume names the job and how to rerun it.
    let eval0 = run.join("lvm/seed-0/eval.csv");
    let len = std::fs::metadata(&eval0).unwrap().len();
    truncate(&eval0, len - 7);
    let report = bench().arg("report").arg(&run).output().unwrap();
    let advice = stderr(&report);
    assert!(
        !report.status.success() && advice.contains("--resume"),
        "{advice}"
    );
    fails_with(
        &mut resume_copy(&run),
        &["lvm/seed-0", "eval.csv", "--restart lvm/seed-0"],
    );
    assert!(
        read(&eval1).ends_with('\n'),
        "seed-1's extra line was not cut back"
    );
    run_ok(&mut smoke_run(
        "lvm",
        2,
        200,
        &f.scenario,
        &run,
        &["--jobs", "1", "--resume", "--restart", "lvm/seed-0"],
    ));
    assert_eq!(csvs(&run, "lvm/seed-0"), before);
    run_ok(bench().arg("report").arg(&run));
}

#[test]
fn one_damaged_checkpoint_does_not_stop_resume_or_eval_of_the_healthy_jobs() {
    let tmp = tempfile::tempdir().unwrap();
    let run = copy_run(&tmp.path().join("damaged"));
    let ckpt = run.join("lvm/seed-0/checkpoint/agent/actor.safetensors");
    let mut bytes = std::fs::read(&ckpt).unwrap();
    bytes[3000] ^= 0x10;
    std::fs::write(&ckpt, bytes).unwrap();
    // bench eval evaluates seed-1 after seed-0 fails, then exits non-zero naming seed-0.
    fails_with(
        bench().args(["eval", "--episodes", "1", "--run"]).arg(&run),
        &[
            "lvm/seed-0",
            "corrupted",
            "1 of 2 jobs could not be evaluated",
        ],
    );
    assert!(run.join("lvm/seed-1/reeval.csv").is_file());
    assert!(!run.join("lvm/seed-0/reeval.csv").exists());
    // --resume runs the healthy unfinished job (seed-1, deleted: from scratch), then fails
    // naming the damaged one.
    std::fs::remove_dir_all(run.join("lvm/seed-1")).unwrap();
    fails_with(
        &mut resume_copy(&run),
        &["lvm/seed-0", "corrupted", "1 of 2 jobs were not resumed"],
    );
    assert!(finished(&run, "lvm/seed-1"), "the healthy job did not run");
}

// ---- 4: dead ends after a failed start ----

#[test]
fn a_run_that_fails_before_any_checkpoint_can_be_rerun_corrected() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    if !agents::tch::Cuda::is_available() {
        let out = tmp.path().join("cuda");
        fails_with(
            &mut smoke_run(
                "lvm",
                1,
                200,
                &f.scenario,
                &out,
                &["--jobs", "1", "--device", "cuda"],
            ),
            &["--device cuda", "CUDA"],
        );
        assert!(!out.exists(), "--device cuda left {} behind", out.display());
    } else {
        println!("SKIPPED (--device cuda without CUDA): this machine has CUDA");
    }
    // A setting refused once training starts (the first update): the message says how to
    // go on, and the corrected command is accepted in place of the failed run.
    let out = tmp.path().join("refused");
    fails_with(
        &mut smoke_run(
            "lvm",
            1,
            200,
            &f.scenario,
            &out,
            &[
                "--jobs",
                "1",
                "--set",
                "run.inject_nan_at_update=1",
                "--set",
                "run.inject_nan_into=decoder",
            ],
        ),
        &[
            "decoder",
            "run the corrected command again",
            "replaces the folder",
        ],
    );
    assert!(out.join("run.toml").is_file());
    // --resume with the corrected settings is told the same.
    fails_with(
        &mut smoke_run(
            "lvm",
            1,
            200,
            &f.scenario,
            &out,
            &["--jobs", "1", "--resume"],
        ),
        &["differs", "run the corrected command without --resume"],
    );
    let rerun = run_ok(&mut smoke_run(
        "lvm",
        1,
        200,
        &f.scenario,
        &out,
        &["--jobs", "1"],
    ));
    assert!(
        stderr(&rerun).contains(&format!("replacing the run in {}", out.display())),
        "{}",
        stderr(&rerun)
    );
    assert!(finished(&out, "lvm/seed-0"));
}

// ---- 7: killing the parent ----

#[test]
fn a_worker_whose_parent_is_killed_stops_without_a_panic() {
    use std::io::Read;
    use std::sync::{Arc, Mutex};
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("orphan");
    for attempt in 0..3 {
        // Busy: pretraining (from scratch) or resumed from a checkpoint.
        let resume: &[&str] = if attempt == 0 { &[] } else { &["--resume"] };
        let busy = |log: &str| {
            log.contains("pretraining the model") || log.contains("resuming at env step")
        };
        let mut child = smoke_run(
            "lvm",
            1,
            4000,
            &f.scenario,
            &out,
            &[&["--jobs", "1"], resume].concat(),
        )
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
        // The worker shares the pipe: it reaches end-of-file only when the worker has exited.
        let log = Arc::new(Mutex::new(String::new()));
        let mut pipe = child.stderr.take().unwrap();
        let sink = log.clone();
        let reader = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = pipe.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .unwrap()
                    .push_str(&String::from_utf8_lossy(&buf[..n]));
            }
        });
        let deadline = std::time::Instant::now() + Duration::from_secs(120);
        while !busy(&log.lock().unwrap()) && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        // Into the updates, where libtorch is busy.
        std::thread::sleep(Duration::from_millis(700));
        let _ = Command::new("kill")
            .args(["-KILL", &child.id().to_string()])
            .status();
        child.wait().unwrap();
        let deadline = std::time::Instant::now() + Duration::from_secs(60);
        while !reader.is_finished() {
            assert!(
                std::time::Instant::now() < deadline,
                "the worker did not stop within 60 s of its parent's death"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let err = log.lock().unwrap().clone();
        assert!(busy(&err), "attempt {attempt}: never got going:\n{err}");
        assert!(
            err.contains("bench run has gone") && !err.contains("panicked"),
            "attempt {attempt}:\n{err}"
        );
        assert!(!err.contains("Exception raised from"), "{err}");
    }
}

// ---- 8: panics ----

#[test]
fn zero_sizes_and_a_closed_pipe_are_errors_not_panics() {
    for args in [
        &["perf", "sim", "--vec", "0"][..],
        &["perf", "sim", "--steps", "0"][..],
        &["perf", "train", "--B", "0"][..],
        &["perf", "train", "--T", "0"][..],
        &["perf", "train", "--threads", "0"][..],
        &["perf", "train", "--reps", "0"][..],
    ] {
        let flag = args.iter().find(|a| a.starts_with("--")).unwrap();
        fails_with(bench().args(args), &[flag]);
    }
    // 2,000 job lines overflow the pipe: bench writes after `head` has gone.
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "{} run --algo lvm --seeds 2000 --preset smoke --dry-run | head -1",
            env!("CARGO_BIN_EXE_bench")
        ))
        .output()
        .unwrap();
    let err = stderr(&out);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{err}"
    );
    assert!(stdout(&out).contains("2000 jobs"), "{}", stdout(&out));
}

// ---- 9: time ----

#[test]
fn dry_run_estimates_each_job_and_the_total_and_says_how() {
    let out = run_ok(bench().args([
        "run",
        "--algo",
        "lvm,dreamer,slac",
        "--seeds",
        "5",
        "--preset",
        "cpu",
        "--dry-run",
    ]));
    let text = stdout(&out);
    let job_lines: Vec<&str> = text.lines().filter(|l| l.contains(" -> ")).collect();
    assert_eq!(job_lines.len(), 15, "{text}");
    for l in &job_lines {
        assert!(
            l.contains("  ~") && (l.contains(" min") || l.contains(" h")),
            "{l}"
        );
    }
    assert!(
        text.contains("estimated time:") && text.contains("wall time"),
        "{text}"
    );
    assert!(
        text.contains("measured just now") && text.contains("per update"),
        "{text}"
    );
    // The paper preset: days per job on a CPU, and it says so.
    let out = run_ok(bench().args([
        "run",
        "--algo",
        "lvm",
        "--seeds",
        "1",
        "--preset",
        "paper",
        "--dry-run",
    ]));
    let text = stdout(&out);
    assert!(text.contains("estimated time:"), "{text}");
    let line = text.lines().find(|l| l.contains(" -> ")).unwrap();
    assert!(line.contains(" h ") || line.contains("days"), "{line}");
}

#[test]
fn a_run_without_a_terminal_logs_overall_progress_with_an_eta() {
    let log = &fixture().log;
    let lines: Vec<&str> = log.lines().filter(|l| l.contains("overall:")).collect();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("1 of 2 jobs done") && l.contains("ETA")),
        "{log}"
    );
    // While jobs train, the ETA is a duration, not unknown.
    assert!(
        lines
            .iter()
            .any(|l| l.contains("0 of 2 jobs done") && !l.contains("unknown")),
        "{log}"
    );
}

// ---- 10: evaluation seeds ----

#[test]
fn an_eval_seed_range_smaller_than_eval_episodes_is_refused_at_plan_time() {
    let tmp = tempfile::tempdir().unwrap();
    let one_seed = short_ring_with(
        tmp.path(),
        "one-eval-seed.toml",
        "[seeds]\ntrain_seeds = [0, 999999999]\neval_seeds = [1000000000, 1000000000]",
    );
    fails_with(
        &mut smoke_run(
            "lvm",
            1,
            200,
            &one_seed,
            &tmp.path().join("x"),
            &["--jobs", "1", "--dry-run"],
        ),
        &["eval_seeds", "1 seed", "run.eval_episodes"],
    );
    // Enough seeds for one episode: accepted.
    run_ok(&mut smoke_run(
        "lvm",
        1,
        200,
        &one_seed,
        &tmp.path().join("x"),
        &["--jobs", "1", "--dry-run", "--set", "run.eval_episodes=1"],
    ));
}

// ---- 11: recon.png ----

#[test]
fn recon_png_labels_its_rows_and_marks_where_the_prediction_starts() {
    let img = image::open(fixture().run.join("lvm/seed-0/recon.png"))
        .unwrap()
        .to_rgb8();
    let (w, h) = img.dimensions();
    // A vertical bar of the mark colour, at least one frame tall.
    let mark = image::Rgb([220u8, 20, 60]);
    let bar = (0..w).find(|&x| {
        let run = (0..h).fold((0u32, 0u32), |(best, cur), y| {
            let cur = if *img.get_pixel(x, y) == mark {
                cur + 1
            } else {
                0
            };
            (best.max(cur), cur)
        });
        run.0 >= 64
    });
    let bar = bar.expect("no prediction-start mark in recon.png");
    // Left of the frames: a label margin, mostly white with dark text in each row's band.
    let first_dark_column = (0..w)
        .find(|&x| (0..h).filter(|&y| img.get_pixel(x, y).0[0] < 100).count() > 40)
        .unwrap();
    assert!(first_dark_column < bar);
    for band in 0..3 {
        let (y0, y1) = (h * band / 3, h * (band + 1) / 3);
        let (mut dark, mut all) = (0, 0);
        for y in y0..y1 {
            for x in 0..100.min(w) {
                all += 1;
                dark += u32::from(img.get_pixel(x, y).0.iter().all(|&c| c < 110));
            }
        }
        let share = dark as f64 / all as f64;
        assert!(
            (0.005..0.3).contains(&share),
            "row band {band}: {share:.3} of the label margin is dark"
        );
    }
}

// ---- issue 32, round 3: every setting validated, one plan check ----

/// Issue 32: settings out of their documented range are refused by `bench run` and `bench
/// config show` alike, naming the key, its range and the value; `NaN` and `1e400` are named
/// as non-finite numbers; `config show` prints the ranges; `--set seed` (which each job's
/// own seed overwrote) and a variant that repeats its algorithm's config are refused.
#[test]
fn out_of_range_settings_a_set_seed_and_a_no_op_variant_are_refused() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("never");
    for (set, needle) in [
        ("lvm.actor_lr=-1", "`lvm.actor_lr` must be > 0, got -1"),
        ("lvm.critic_lr=-1", "`lvm.critic_lr` must be > 0"),
        ("model.grad_clip=-1", "`model.grad_clip` must be > 0"),
        ("model.kl_scale=-1", "`model.kl_scale` must be >= 0"),
        ("model.cont_scale=-1", "`model.cont_scale` must be >= 0"),
        ("model.adam_eps=-1", "`model.adam_eps` must be > 0"),
        ("train.train_every=0", "`train.train_every` must be >= 1"),
        (
            "train.updates_per_train=0",
            "`train.updates_per_train` must be >= 1",
        ),
        (
            "model.lr=NaN",
            "`model.lr` must be a finite number, got `NaN`",
        ),
        (
            "model.lr=1e400",
            "`model.lr` must be a finite number, got `1e400`",
        ),
        ("run.eval_every=0", "`run.eval_every` must be >= 1, got 0"),
        ("seed=5", "each job's seed is its own"),
    ] {
        fails_with(
            smoke_run("lvm", 1, 200, &f.scenario, &out, &["--dry-run"]).args(["--set", set]),
            &[needle],
        );
        fails_with(
            bench().args([
                "config", "show", "--algo", "lvm", "--preset", "smoke", "--set", set,
            ]),
            &[needle],
        );
    }
    let shown =
        stdout(&run_ok(bench().args([
            "config", "show", "--algo", "lvm,slac", "--preset", "smoke",
        ])));
    for line in [
        "lr = 0.001  # > 0",
        "tau = 0.005  # in [0, 1]",
        "steps = 400  # >= 1",
    ] {
        assert!(shown.contains(line), "no `{line}` in:\n{shown}");
    }
    toml::from_str::<toml::Value>(&shown).expect("config show stays TOML");
    // A variant with the preset's own value repeats lvm's jobs: refused; one of two keys
    // that changes nothing is said.
    fails_with(
        smoke_run("lvm", 1, 200, &f.scenario, &out, &["--dry-run"])
            .args(["--variant", "x=lvm:lvm.traj_num=4"]),
        &["--variant x", "its config is lvm's"],
    );
    let err = stderr(&run_ok(
        smoke_run("lvm", 1, 200, &f.scenario, &out, &["--dry-run"])
            .args(["--variant", "x=lvm:lvm.traj_num=4,lvm.horizon=3"]),
    ));
    assert!(
        err.contains("`lvm.traj_num=4` is lvm's value already"),
        "{err}"
    );
    assert!(!out.exists());
}

/// Issue 32: `bench run-job`, `bench eval` and `bench run --resume` check a run.toml the same
/// way: a scenario text changed under its old sha256, or another `eval_episodes`, is refused
/// by all three, and nothing of the run is changed.
#[test]
fn run_job_eval_and_resume_refuse_the_same_hand_edited_plans() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, from, to, needle) in [
        (
            "text",
            "max_steps = 60",
            "max_steps = 61",
            "does not match its sha256",
        ),
        (
            "episodes",
            "eval_episodes = 2",
            "eval_episodes = 3",
            "changed after `bench run` wrote it",
        ),
        (
            "seed",
            "seed = 1",
            "seed = 7",
            "changed after `bench run` wrote it",
        ),
    ] {
        let run = copy_run(&tmp.path().join(name));
        std::fs::remove_dir_all(run.join("lvm/seed-1")).unwrap();
        let toml_path = run.join("run.toml");
        let text = read(&toml_path);
        let edited = text.replacen(from, to, 1);
        assert_ne!(edited, text, "{name}: run.toml has no `{from}`");
        std::fs::write(&toml_path, &edited).unwrap();
        let before = csvs(&run, "lvm/seed-0");
        fails_with(&mut resume_copy(&run), &["run.toml", needle]);
        fails_with(
            bench().arg("run-job").arg(&run).args(["--index", "1"]),
            &["run.toml", needle],
        );
        fails_with(
            bench().args(["eval", "--episodes", "1", "--run"]).arg(&run),
            &["run.toml", needle],
        );
        // `bench status` still shows the run, saying why the others refuse it.
        let said = stderr(&run_ok(bench().arg("status").arg(&run)));
        assert!(
            said.contains(needle) && said.contains("refuse this run"),
            "{said}"
        );
        assert_eq!(csvs(&run, "lvm/seed-0"), before, "{name}");
        assert!(!run.join("lvm/seed-1").exists(), "{name}: a job ran");
        assert!(!run.join("lvm/seed-0/reeval.csv").exists(), "{name}");
        assert_eq!(read(&toml_path), edited);
    }
}

/// Issue 32: `--out` a device is refused as not a directory (was: "already exists"), an
/// empty directory takes the run; `threads = 0` says what it resolved to, and a thread count
/// above the cores is said to be kept.
#[test]
fn out_a_device_or_an_empty_directory_and_thread_counts_are_handled_and_said() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    fails_with(
        &mut smoke_run("lvm", 1, 60, &f.scenario, Path::new("/dev/null"), &[]),
        &["--out /dev/null", "not a directory"],
    );
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    run_ok(&mut smoke_run("lvm", 1, 60, &f.scenario, &empty, &[]));
    assert!(empty.join("run.toml").is_file() && empty.join("lvm/seed-0/eval.csv").is_file());
    // `--emit slurm` plans as `bench run` does, without measuring or training anything.
    let emit = |name: &str, threads: &str| {
        let mut c = smoke_run(
            "lvm",
            1,
            60,
            &f.scenario,
            &tmp.path().join(name),
            &["--emit", "slurm"],
        );
        c.args(["--set", &format!("threads={threads}")]);
        c
    };
    let said = stderr(&run_ok(&mut emit("zero", "0")));
    assert!(
        said.contains("threads = 0: ") && said.contains("divided among"),
        "{said}"
    );
    let said = stderr(&run_ok(&mut emit("many", "1024")));
    assert!(
        said.contains("threads = 1024 per job on this machine's"),
        "{said}"
    );
    fails_with(
        &mut emit("too-many", "1025"),
        &["`threads` must be in [0, 1024]", "got 1025"],
    );
}
