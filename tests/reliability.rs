//! Reliability (issue 7): kills at named and random points, corrupt inputs, numerical guards,
//! adversarial actions in the simulator, full and read-only output. Runs use the smoke preset
//! on a 60-step-episode ring so that each takes seconds. Counts printed with `--nocapture`
//! feed `docs/reliability.md`.

mod common;
use common::{bench, fails_with, read, run_ok, short_ring, smoke_run, stderr};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const JOB: &str = "lvm/seed-0";
const CSVS: [&str; 3] = ["curve.csv", "eval.csv", "train.csv"];

/// Every row complete (the header's field count, a final newline) and every number finite.
fn assert_whole_rows(path: &Path) {
    let text = read(path);
    assert!(text.ends_with('\n'), "{}: torn last line", path.display());
    let mut lines = text.lines();
    let width = lines.next().unwrap().split(',').count();
    for (i, l) in lines.enumerate() {
        let fields: Vec<&str> = l.split(',').collect();
        assert_eq!(
            fields.len(),
            width,
            "{} row {}: `{l}`",
            path.display(),
            i + 1
        );
        for f in fields.iter().filter(|f| !f.is_empty()) {
            let x: f64 = f
                .parse()
                .unwrap_or_else(|_| panic!("{}: `{f}`", path.display()));
            assert!(x.is_finite(), "{}: {l}", path.display());
        }
    }
}

/// `b`'s CSVs of [`JOB`] are whole and the same as `a`'s ([`common::assert_same_csvs`]).
fn assert_same_csvs(a: &Path, b: &Path) {
    for csv in CSVS {
        assert_whole_rows(&b.join(JOB).join(csv));
    }
    common::assert_same_csvs(a, b, &[JOB]);
}

/// The uninterrupted reference run, once per test binary.
fn reference(tmp: &Path, scenario: &Path) -> PathBuf {
    let out = tmp.join("whole");
    run_ok(&mut smoke_run("lvm", 1, 400, scenario, &out, &[]));
    out
}

/// SIGKILLs a process and its children (the workers), children first.
fn kill_tree(pid: u32) {
    let children =
        std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children")).unwrap_or_default();
    for child in children.split_whitespace() {
        let _ = Command::new("kill").args(["-KILL", child]).status();
    }
    let _ = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status();
}

fn finished(out: &Path) -> bool {
    std::fs::read_to_string(out.join(JOB).join("checkpoint/harness.json"))
        .is_ok_and(|t| t.contains("\"finished\": true"))
}

#[test]
fn killed_at_every_named_point_and_at_random_times_a_run_resumes_to_the_same_csvs() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let whole = reference(tmp.path(), &scenario);
    let killed = tmp.path().join("killed");

    // Deterministic kills inside the work: each run dies at its point, the next resumes.
    // The counts are per worker process, from its (re)start.
    // Ordered so that every point is reached: checkpoints fall at the first episode ends
    // after steps 100, 200, 300 and at 400.
    let faults = [
        "update:3",              // in training, before any checkpoint: restart from scratch
        "csv-row:12",            // half a CSV row on disk, after the first checkpoint
        "checkpoint-manifest:1", // a torn manifest in checkpoint.tmp
        "checkpoint-agent:2",    // one checkpoint written, then agent saved, no harness.json
        "checkpoint-swap:1",     // only checkpoint.old and checkpoint.tmp exist
        "update:2",              // resumed from checkpoint.old
        "csv-row:4",
    ];
    let mut kills = 0;
    let mut after_swap = false;
    for fault in faults {
        let resume = killed.exists();
        let mut cmd = smoke_run(
            "lvm",
            1,
            400,
            &scenario,
            &killed,
            if resume { &["--resume"] } else { &[] },
        );
        cmd.env("BENCH_FAULT", format!("kill-at:{fault}"));
        let point = fault.split(':').next().unwrap();
        let err = fails_with(&mut cmd, &[&format!("killing the worker at `{point}`")]);
        if after_swap {
            // The live checkpoint had been moved aside: the previous one is used.
            assert!(
                err.contains("checkpoint.old"),
                "not resumed from checkpoint.old:\n{err}"
            );
        }
        after_swap = point == "checkpoint-swap";
        if after_swap {
            let job = killed.join(JOB);
            assert!(!job.join("checkpoint").exists() && job.join("checkpoint.old").exists());
        }
        kills += 1;
    }
    // Kills at random wall-clock times (the run and its worker, SIGKILL), until one lands
    // after the end; a fixed seed keeps the test reproducible.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut random_kills = 0;
    for _ in 0..4 {
        let mut child = smoke_run("lvm", 1, 400, &scenario, &killed, &["--resume"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(rng.random_range(200..1500)));
        if child.try_wait().unwrap().is_none() {
            kill_tree(child.id());
            random_kills += 1;
        }
        child.wait().unwrap();
        // Let the kernel reap the worker before the next run opens the same files.
        std::thread::sleep(Duration::from_millis(200));
    }
    run_ok(&mut smoke_run(
        "lvm",
        1,
        400,
        &scenario,
        &killed,
        &["--resume"],
    ));
    assert!(finished(&killed));
    assert_same_csvs(&whole, &killed);
    kills += random_kills;
    println!("reliability: {kills} kills survived ({random_kills} at random times), 0 failures");
    assert!(
        random_kills >= 2,
        "too few random kills landed: {random_kills}"
    );
}

/// A finished reference run copied to `name`, for damaging.
fn copy_run(from: &Path, to: &Path) {
    let status = Command::new("cp")
        .arg("-a")
        .arg(from)
        .arg(to)
        .status()
        .unwrap();
    assert!(status.success());
}

/// A checkpoint file (relative), the reason the error must give, and how it is damaged.
type Damage = (&'static str, &'static str, fn(&Path));

fn flip_byte(path: &Path, at: usize) {
    let mut bytes = std::fs::read(path).unwrap();
    let i = at.min(bytes.len() - 1);
    bytes[i] ^= 0x10;
    std::fs::write(path, bytes).unwrap();
}

fn truncate(path: &Path, keep: u64) {
    let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    f.set_len(keep).unwrap();
}

#[test]
fn corrupt_checkpoints_run_files_results_and_csvs_give_clear_errors_or_documented_recovery() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let whole = reference(tmp.path(), &scenario);
    let mut tried = 0;
    let eval = |run: &Path| {
        let mut c = bench();
        c.args(["eval", "--episodes", "1", "--run"]).arg(run);
        c
    };

    // 1. Damaged checkpoints with no previous one: refused, naming the file and the reason.
    let damage: [Damage; 5] = [
        ("agent/replay.bin", "truncated", |p| truncate(p, 100)),
        ("agent/world_model.safetensors", "corrupted", |p| {
            flip_byte(p, 5000)
        }),
        ("agent/rng.json", "missing", |p| {
            std::fs::remove_file(p).unwrap()
        }),
        ("harness.json", "corrupted", |p| flip_byte(p, 40)),
        ("manifest.json", "torn", |p| truncate(p, 30)),
    ];
    for (i, (file, reason, hurt)) in damage.iter().enumerate() {
        let run = tmp.path().join(format!("damaged-{i}"));
        copy_run(&whole, &run);
        hurt(&run.join(JOB).join("checkpoint").join(file));
        let needle = if *reason == "missing" {
            "rng.json"
        } else {
            file
        };
        fails_with(&mut eval(&run), &["no intact checkpoint", needle, reason]);
        // --resume refuses too, and says how to start over.
        fails_with(
            &mut smoke_run("lvm", 1, 400, &scenario, &run, &["--resume"]),
            &[needle, "delete the job folder"],
        );
        tried += 1;
    }

    // 2. A damaged newest checkpoint with an intact previous one: the previous one is used.
    let run = tmp.path().join("fallback");
    copy_run(&whole, &run);
    let job = run.join(JOB);
    copy_run(&job.join("checkpoint"), &job.join("checkpoint.old"));
    flip_byte(&job.join("checkpoint/agent/actor.safetensors"), 3000);
    let out = run_ok(&mut eval(&run));
    let err = stderr(&out);
    assert!(
        err.contains("damaged") && err.contains("checkpoint.old"),
        "{err}"
    );
    tried += 1;

    // 3. run.toml edited to another algorithm: resume and eval refuse it (its LVM sections do
    // not belong to a Dreamer config, which the typed configs refuse as they read the file).
    let run = tmp.path().join("edited");
    copy_run(&whole, &run);
    let toml_path = run.join("run.toml");
    let text = read(&toml_path);
    assert!(text.contains("algo = \"lvm\""));
    std::fs::write(
        &toml_path,
        text.replace("algo = \"lvm\"", "algo = \"dreamer\""),
    )
    .unwrap();
    fails_with(
        &mut smoke_run("lvm", 1, 400, &scenario, &run, &["--resume"]),
        &["run.toml", "unknown field `lvm`"],
    );
    fails_with(&mut eval(&run), &["run.toml", "unknown field `lvm`"]);
    tried += 1;
    // ... or edited inside the algorithm's config: its plan digest no longer matches, and
    // without the digest (a run.toml written before it), the checkpoint's own config disagrees.
    let run = tmp.path().join("edited-config");
    copy_run(&whole, &run);
    let toml_path = run.join("run.toml");
    let text = read(&toml_path);
    let edited = text.replacen("lambda = 0.95", "lambda = 0.5", 1);
    assert_ne!(edited, text, "run.toml has no lambda to edit");
    std::fs::write(&toml_path, &edited).unwrap();
    fails_with(
        &mut eval(&run),
        &["run.toml", "changed after `bench run` wrote it"],
    );
    let undigested: String = edited
        .lines()
        .filter(|l| !l.starts_with("plan_sha256"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(undigested, edited, "run.toml has no plan_sha256");
    std::fs::write(&toml_path, undigested).unwrap();
    fails_with(&mut eval(&run), &["config.toml", "another config"]);
    tried += 1;
    // ... or torn: a parse error naming the file.
    truncate(&toml_path, 200);
    fails_with(&mut eval(&run), &["run.toml"]);
    tried += 1;

    // 4. The results directory of another scenario: resume refuses to mix them.
    fails_with(
        &mut smoke_run("lvm", 1, 400, Path::new("oval"), &whole, &["--resume"]),
        &["differs", "scenarios"],
    );
    tried += 1;

    // 5. A CSV cut below what the checkpoint recorded (a torn last line): resume refuses.
    let run = tmp.path().join("torn-csv");
    let mut child = smoke_run("lvm", 1, 400, &scenario, &run, &[])
        .env("BENCH_FAULT", "kill-at:update:6")
        .output()
        .unwrap();
    assert!(!child.status.success());
    let curve = run.join(JOB).join("curve.csv");
    let len = std::fs::metadata(&curve).unwrap().len();
    truncate(&curve, len.min(60));
    fails_with(
        &mut smoke_run("lvm", 1, 400, &scenario, &run, &["--resume"]),
        &["curve.csv", "bytes but the checkpoint recorded"],
    );
    tried += 1;
    // A torn last line after the checkpoint (what a kill leaves) is the documented
    // recovery: cut back on resume (see the kill test); here checked in `bench report`,
    // which reads finished runs and must not take half a row for a number.
    let run = tmp.path().join("torn-report");
    copy_run(&whole, &run);
    let eval_csv = run.join(JOB).join("eval.csv");
    let len = std::fs::metadata(&eval_csv).unwrap().len();
    truncate(&eval_csv, len - 7);
    child = bench().arg("report").arg(&run).output().unwrap();
    let err = stderr(&child);
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !child.status.success(),
        "a torn eval.csv was summarised:\n{err}"
    );
    assert!(err.contains("eval.csv"), "{err}");
    tried += 1;

    println!("reliability: {tried} corrupt inputs tried, 0 failures");
}

#[test]
fn a_nan_at_update_n_stops_the_job_naming_the_component_or_is_skipped() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let stop = tmp.path().join("stop");
    let inject = [
        "--set",
        "run.inject_nan_at_update=20",
        "--set",
        "run.inject_nan_into=critic2",
    ];
    let err = fails_with(
        &mut smoke_run("lvm", 1, 400, &scenario, &stop, &inject),
        &["non-finite loss", "critic2", "keeps its last checkpoint"],
    );
    assert!(
        err.contains("updates 19..=20") || err.contains("update 20"),
        "{err}"
    );
    // The last checkpoint is intact, from before the NaN, and its rows are finite.
    let job = stop.join(JOB);
    let harness: serde_json::Value =
        serde_json::from_str(&read(&job.join("checkpoint/harness.json"))).unwrap();
    let updates = harness["counters"]["updates"].as_u64().unwrap();
    assert!((1..20).contains(&updates), "checkpoint at update {updates}");
    for csv in CSVS {
        assert_whole_rows(&job.join(csv));
    }
    bench()
        .args(["eval", "--episodes", "1", "--run"])
        .arg(&stop)
        .output()
        .map(|o| assert!(o.status.success(), "{}", stderr(&o)))
        .unwrap();

    let skip = tmp.path().join("skip");
    let out = run_ok(&mut smoke_run(
        "lvm",
        1,
        400,
        &scenario,
        &skip,
        &[&inject[..], &["--set", "run.on_nonfinite=skip"]].concat(),
    ));
    let err = stderr(&out);
    assert!(
        err.contains("update 20 skipped") && err.contains("critic2"),
        "{err}"
    );
    let job = skip.join(JOB);
    let harness: serde_json::Value =
        serde_json::from_str(&read(&job.join("checkpoint/harness.json"))).unwrap();
    assert_eq!(harness["counters"]["skipped_updates"].as_u64(), Some(1));
    for csv in CSVS {
        assert_whole_rows(&job.join(csv));
    }
    // A component the agent does not have is a clear error at the injection.
    fails_with(
        &mut smoke_run(
            "lvm",
            1,
            400,
            &scenario,
            &tmp.path().join("bad"),
            &[
                "--set",
                "run.inject_nan_at_update=1",
                "--set",
                "run.inject_nan_into=decoder",
            ],
        ),
        &["decoder", "world_model"],
    );
}

/// Whether the segment `a`→`b` (planar) meets the box `o` (centre, heading, length × depth).
fn segment_meets_box(a: [f64; 2], b: [f64; 2], o: &sim::world::Building) -> bool {
    let (c, s) = (o.heading.cos(), o.heading.sin());
    let local = |p: [f64; 2]| {
        let (dx, dy) = (p[0] - o.centre[0], p[1] - o.centre[1]);
        [dx * c + dy * s, -dx * s + dy * c]
    };
    let (p, q) = (local(a), local(b));
    let half = [o.length / 2.0, o.depth / 2.0];
    // Slab test on [0, 1] along p + t (q − p).
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..2 {
        let d = q[k] - p[k];
        if d.abs() < 1e-12 {
            if p[k].abs() > half[k] {
                return false;
            }
        } else {
            let (mut ta, mut tb) = ((-half[k] - p[k]) / d, (half[k] - p[k]) / d);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// The car's planar position (the render world's x and −z).
fn planar(car: &sim::env::Car) -> [f64; 2] {
    let t = car.camera_view().body_translation;
    [t[0] as f64, -t[2] as f64]
}

/// The kinds of action sequence, by index.
const PATTERNS: [&str; 7] = [
    "uniform beyond the bounds",
    "extremes",
    "alternating signs every step",
    "full throttle straight",
    "huge magnitudes",
    "NaN at a random step",
    "±inf at a random step",
];

/// Action `t` of a sequence of `pattern` (`bad_at`: the step of a NaN / ±inf).
fn adversarial_action(
    pattern: usize,
    t: usize,
    bad_at: usize,
    rng: &mut ChaCha8Rng,
) -> sim::env::Action {
    let sign = |t: usize| if t.is_multiple_of(2) { 1.0 } else { -1.0 };
    let (accel, steer) = match pattern {
        0 => (rng.random_range(-20.0..20.0), rng.random_range(-2.0..2.0)),
        1 => (
            if rng.random::<bool>() { 1e3 } else { -1e3 },
            if rng.random::<bool>() { 1e3 } else { -1e3 },
        ),
        2 => (5.0 * sign(t), 1.0 * sign(t)),
        3 => (1e6, 0.0),
        4 => (f64::MAX * sign(t / 3), -f64::MAX * sign(t)),
        5 if t == bad_at => (f64::NAN, rng.random_range(-1.0..1.0)),
        6 if t == bad_at => {
            let inf = if rng.random::<bool>() {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            };
            if rng.random::<bool>() {
                (inf, 0.0)
            } else {
                (0.5, inf)
            }
        }
        _ => (rng.random_range(-3.0..3.0), rng.random_range(-0.5..0.5)),
    };
    sim::env::Action { accel, steer }
}

#[test]
fn ten_thousand_adversarial_action_sequences_on_every_shipped_scenario() {
    let names = sim::scenario::registered_names();
    assert!(names.len() >= 2, "scenarios: {names:?}");
    // The tunnelling check itself: a 4 × 2 m box at (10, 0) turned 90°.
    let probe = sim::world::Building {
        centre: [10.0, 0.0],
        heading: std::f64::consts::FRAC_PI_2,
        length: 4.0,
        depth: 2.0,
        height: 3.0,
        colour: [0.5; 3],
    };
    assert!(
        segment_meets_box([5.0, 0.0], [15.0, 0.0], &probe),
        "through it"
    );
    assert!(
        segment_meets_box([10.5, 1.5], [10.6, 1.6], &probe),
        "inside it"
    );
    assert!(
        !segment_meets_box([5.0, 2.5], [15.0, 2.5], &probe),
        "beside it"
    );
    assert!(
        !segment_meets_box([11.5, -3.0], [11.5, 3.0], &probe),
        "past its depth"
    );
    const SEQUENCES: usize = 10_000;
    const MAX_LEN: usize = 40;
    let per_scenario = SEQUENCES.div_ceil(names.len());
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut sequences, mut steps, mut rejected, mut collisions) = (0usize, 0usize, 0usize, 0usize);
    for name in &names {
        let loaded = sim::scenario::load(name).unwrap();
        let world = sim::env::World::new(&loaded.scenario);
        let boxes = world.solid_boxes();
        let mut car = sim::env::Car::new(world);
        for k in 0..per_scenario {
            let pattern = k % PATTERNS.len();
            let bad_at = rng.random_range(0..MAX_LEN / 2);
            let info = car.reset(rng.random());
            assert!(
                info.numbers().iter().all(|(_, v)| v.is_finite()),
                "{name}: reset"
            );
            let mut at = planar(&car);
            for t in 0..MAX_LEN {
                let action = adversarial_action(pattern, t, bad_at, &mut rng);
                let finite = action.accel.is_finite() && action.steer.is_finite();
                let before = *car.info();
                match car.advance(&action) {
                    Err(sim::env::EnvError::InvalidAction { .. }) if !finite => {
                        assert_eq!(
                            *car.info(),
                            before,
                            "{name}: a refused action moved the car"
                        );
                        rejected += 1;
                        continue;
                    }
                    Err(e) => panic!("{name}, {}: step {t}: {e}", PATTERNS[pattern]),
                    Ok(_) if !finite => panic!("{name}: {action:?} was accepted"),
                    Ok((reward, terminated, truncated)) => {
                        steps += 1;
                        let info = *car.info();
                        assert!(reward.is_finite(), "{name}: reward {reward}");
                        for (field, v) in info.numbers() {
                            assert!(
                                v.is_finite(),
                                "{name}, {}: {field} = {v}",
                                PATTERNS[pattern]
                            );
                        }
                        // No tunnelling: a path into or through a box ends in a collision.
                        let now = planar(&car);
                        if let Some(b) = boxes.iter().find(|b| segment_meets_box(at, now, b)) {
                            assert!(
                                info.collision && terminated,
                                "{name}, {}: the car crossed a box at {:?} without a collision \
                                 (from {at:?} to {now:?})",
                                PATTERNS[pattern],
                                b.centre
                            );
                        }
                        collisions += usize::from(info.collision);
                        at = now;
                        if terminated || truncated {
                            break;
                        }
                    }
                }
            }
            sequences += 1;
        }
    }
    println!(
        "reliability: {sequences} adversarial action sequences, {steps} steps over {} scenarios, \
         {rejected} non-finite actions rejected, {collisions} collisions, 0 failures",
        names.len()
    );
    assert!(rejected > 0 && sequences >= SEQUENCES);
}

#[test]
fn rendered_steps_under_adversarial_actions_stay_finite() {
    use sim::env::Env;
    sim::render::prepare_headless_environment();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut steps = 0;
    for name in ["ring", "ring-night"] {
        let loaded = sim::scenario::load(name).unwrap();
        let mut env = sim::DrivingEnv::new(&loaded.scenario).expect("headless rendering");
        let mut k = 0;
        while steps < 150 * (1 + usize::from(name != "ring")) {
            let pattern = k % PATTERNS.len();
            env.reset(rng.random()).unwrap();
            for t in 0..30 {
                let action = adversarial_action(pattern, t, 5, &mut rng);
                match env.step(&action) {
                    Ok(step) => {
                        steps += 1;
                        assert_eq!(step.obs.image.len(), 64 * 64 * 3);
                        assert!(step.obs.state.iter().all(|x| x.is_finite()));
                        assert!(step.reward.is_finite());
                        if step.terminated || step.truncated {
                            break;
                        }
                    }
                    Err(sim::env::EnvError::InvalidAction { .. }) => {
                        assert!(!(action.accel.is_finite() && action.steer.is_finite()));
                    }
                    Err(e) => panic!("{name}: {e}"),
                }
            }
            k += 1;
        }
    }
    println!("reliability: {steps} rendered adversarial steps, 0 failures");
}

/// A tmpfs mounted for one test (root only); unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    /// `None`, with a message saying why, where mounting is not permitted.
    fn mount(dir: &Path, options: &str) -> Option<Tmpfs> {
        std::fs::create_dir_all(dir).unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .output();
        match out {
            Ok(o) if o.status.success() => Some(Tmpfs(dir.to_path_buf())),
            Ok(o) => {
                eprintln!(
                    "SKIPPED (full and read-only tmpfs cases): mount -t tmpfs is not permitted \
                     here: {}",
                    stderr(&o).trim()
                );
                None
            }
            Err(e) => {
                eprintln!("SKIPPED (full and read-only tmpfs cases): no mount command: {e}");
                None
            }
        }
    }

    fn remount(&self, options: &str) {
        let status = Command::new("mount")
            .args(["-o", &format!("remount,{options}")])
            .arg(&self.0)
            .status()
            .unwrap();
        assert!(status.success(), "remount {options}");
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// Every file under `dir` with its bytes, for before/after comparisons.
fn contents(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_full_or_read_only_output_fails_clearly_and_damages_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let mut cases = 0;

    // A file where the output directory should be.
    let file = tmp.path().join("file.txt");
    std::fs::write(&file, "mine").unwrap();
    fails_with(
        &mut smoke_run("lvm", 1, 400, &scenario, &file.join("run"), &[]),
        &["creating", "file.txt/run", "Not a directory"],
    );
    assert_eq!(read(&file), "mine");
    // A directory nobody may create files in, even root.
    fails_with(
        &mut smoke_run(
            "lvm",
            1,
            400,
            &scenario,
            Path::new("/proc/bench-results"),
            &[],
        ),
        &["/proc/bench-results"],
    );
    cases += 2;

    // Read-only: refused at the start, nothing left behind.
    if let Some(ro) = Tmpfs::mount(&tmp.path().join("ro"), "size=1m,ro") {
        fails_with(
            &mut smoke_run("lvm", 1, 400, &scenario, &ro.0.join("run"), &[]),
            &["ro/run", "Read-only file system"],
        );
        cases += 1;
    }
    // Too full for run.toml: refused at the start, and the half-made folder removed.
    if let Some(tiny) = Tmpfs::mount(&tmp.path().join("tiny"), "size=4k") {
        let out = tiny.0.join("run");
        fails_with(
            &mut smoke_run("lvm", 1, 400, &scenario, &out, &[]),
            &["run.toml", "No space left on device"],
        );
        assert!(!out.exists(), "a failed start left {}", out.display());
        cases += 1;
    }
    // Full at the first checkpoint: the job fails naming the file; what was written before
    // is intact, and once there is room `--resume` ends with the uninterrupted run's CSVs.
    if let Some(small) = Tmpfs::mount(&tmp.path().join("small"), "size=600k") {
        let out = small.0.join("run");
        fails_with(
            &mut smoke_run("lvm", 1, 400, &scenario, &out, &[]),
            &["checkpoint", "No space left on device"],
        );
        let run_toml: toml::Table = toml::from_str(&read(&out.join("run.toml"))).unwrap();
        assert!(run_toml.contains_key("plan"));
        // Read-only now: resume refuses and changes nothing.
        let before = contents(&out);
        small.remount("ro");
        fails_with(
            &mut smoke_run("lvm", 1, 400, &scenario, &out, &["--resume"]),
            &["Read-only file system"],
        );
        small.remount("rw,size=64m");
        assert_eq!(before, contents(&out), "a refused resume changed files");
        run_ok(&mut smoke_run(
            "lvm",
            1,
            400,
            &scenario,
            &out,
            &["--resume"],
        ));
        let whole = reference(tmp.path(), &scenario);
        assert_same_csvs(&whole, &out);
        cases += 2;
    }
    println!("reliability: {cases} full or read-only output cases, 0 failures");
}

const EXTREMES: [&str; 15] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "18446744073709551616",
    "4294967297",
    "\"\"",
    "[]",
    "{}",
    "true",
    "\"x\"",
    "1e-300",
];
/// Without the huge magnitudes: a road of 4.3e9 m makes validation run for minutes (see
/// `issue_7_a_road_of_4e9_m_is_validated_in_bounded_time`), which would stall this loop.
const SCENARIO_EXTREMES: [&str; 11] = [
    "0", "-1", "nan", "inf", "-inf", "\"\"", "[]", "{}", "true", "\"x\"", "1e-300",
];

/// Found by `seeded_mutation_fuzzing_of_the_parsers_finds_no_panic`: the shipped oval with
/// `straight_m = 4294967297` does not finish validating (`bench scenarios validate` > 20 s;
/// the self-overlap check walks the centre line at a fixed spacing). A fix belongs in `sim`
/// (an upper bound on road lengths in `validate`): laps are now limited to 20 km.
#[test]
fn issue_7_a_road_of_4e9_m_is_validated_in_bounded_time() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = read(&root.join("scenarios/oval.toml"));
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("straight_m"))
        .unwrap();
    let huge = text.replace(line, "straight_m = 4294967297");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(sim::Scenario::from_toml(&huge, "huge.toml").is_err());
    });
    let refused = rx
        .recv_timeout(Duration::from_secs(5))
        .expect("validation of a 4.3e9 m straight still running after 5 s");
    assert!(
        refused,
        "a 4.3e9 m straight should be refused as out of range"
    );
}

/// Structure-aware mutations of a seed text: token swaps for extreme values, cut lines,
/// duplicated lines, flipped bytes.
fn mutate(seed: &str, extremes: &[&str], rng: &mut ChaCha8Rng) -> String {
    let mut lines: Vec<String> = seed.lines().map(str::to_string).collect();
    for _ in 0..rng.random_range(1..4) {
        if lines.is_empty() {
            lines.push(String::new());
        }
        let i = rng.random_range(0..lines.len());
        match rng.random_range(0..5) {
            0 => {
                // Replace a value after `=` (TOML) or after the key (`--set k=v`).
                if let Some((k, _)) = lines[i].split_once('=') {
                    lines[i] = format!("{k}= {}", extremes[rng.random_range(0..extremes.len())]);
                }
            }
            1 => {
                lines.remove(i);
            }
            2 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            3 => {
                let mut bytes = lines[i].clone().into_bytes();
                if !bytes.is_empty() {
                    let j = rng.random_range(0..bytes.len());
                    bytes[j] = rng.random_range(0x20..0x7f);
                }
                lines[i] = String::from_utf8_lossy(&bytes).into_owned();
            }
            _ => {
                let cut = rng.random_range(0..=lines[i].len());
                let cut = (0..=cut)
                    .rev()
                    .find(|&c| lines[i].is_char_boundary(c))
                    .unwrap();
                lines[i].truncate(cut);
            }
        }
    }
    lines.join("\n")
}

/// A stable-toolchain stand-in for `scripts/fuzz`, short enough for CI: seeded mutations of
/// the shipped scenarios, of `--set` lists and of `bench run` command lines, each parser
/// under `catch_unwind`. Any panic is a failure (and belongs in `fuzz_regressions`).
#[test]
fn seeded_mutation_fuzzing_of_the_parsers_finds_no_panic() {
    use agents::config::{AgentConfig, Algo, Preset};
    use clap::Parser;
    // Inputs per target (about a second each); RELIABILITY_FUZZ_ITERS runs longer locally.
    let iterations: usize = std::env::var("RELIABILITY_FUZZ_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenarios: Vec<String> = std::fs::read_dir(root.join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| read(&p))
        .collect();
    let sets = "model.deter=64\nlvm.traj_num=8\ntrain.batch=4\nslac.gamma=0.9\nseed=3\n\
                run.eval_every=1000\nrun.action_repeat=2\nrun.on_nonfinite=skip\n\
                run.inject_nan_at_update=7\nrun.inject_nan_into=actor";
    let args = "run\n--algo\nlvm,dreamer,slac\n--seeds\n5\n--preset\nsmoke\n--steps\n100\n\
                --scenario\nring\n--set\nmodel.deter=64\n--set\nrun.log_every=5\n--jobs\n2";
    let mut counts = [0usize; 3];
    let mut panics = Vec::new();
    for (target, count) in counts.iter_mut().enumerate() {
        for _ in 0..iterations {
            let input = match target {
                0 => mutate(
                    &scenarios[rng.random_range(0..scenarios.len())],
                    &SCENARIO_EXTREMES,
                    &mut rng,
                ),
                1 => mutate(sets, &EXTREMES, &mut rng),
                _ => mutate(args, &EXTREMES, &mut rng),
            };
            if let Some(trace) = std::env::var_os("RELIABILITY_FUZZ_TRACE") {
                std::fs::write(trace, &input).unwrap();
            }
            let outcome = std::panic::catch_unwind(|| match target {
                0 => {
                    let _ = sim::Scenario::from_toml(&input, "fuzz.toml");
                }
                1 => {
                    let lines: Vec<&str> = input.lines().collect();
                    for algo in Algo::ALL {
                        if let Ok(cfg) =
                            AgentConfig::preset(algo, Preset::Smoke).with_overrides(&lines)
                        {
                            let _ = cfg.validate();
                        }
                    }
                    let owned: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                    let (harness, _) = bench::run::plan::split_overrides(&owned);
                    if let Ok(h) = bench::run::plan::HarnessConfig::preset(Preset::Smoke)
                        .with_overrides(&harness)
                    {
                        let _ = h.validate();
                    }
                }
                _ => {
                    let argv = std::iter::once("bench").chain(input.lines());
                    if let Ok(cli) = bench::Cli::try_parse_from(argv) {
                        if let bench::Command::Run(run) = cli.command {
                            let _ = bench::run::resolve_plan(&run);
                        }
                    }
                }
            });
            if outcome.is_err() {
                panics.push((target, input));
            }
            *count += 1;
        }
    }
    println!(
        "reliability: seeded mutation fuzzing: {} scenario, {} --set, {} command-line inputs, \
         {} panics",
        counts[0],
        counts[1],
        counts[2],
        panics.len()
    );
    assert!(
        panics.is_empty(),
        "parser panics on: {:#?}",
        &panics[..panics.len().min(3)]
    );
}

/// Kills a held process tree when a test fails before releasing it (else it waits forever).
struct KillOnDrop(u32);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        kill_tree(self.0);
    }
}

/// Waits until `bench status` shows job 0 of `run` running (its lock held), while `child`
/// lives.
fn wait_until_running(run: &Path, child: &mut std::process::Child) {
    let start = std::time::Instant::now();
    loop {
        if run.join("run.toml").is_file() {
            let status = common::stdout(&run_ok(bench().arg("status").arg(run)));
            if status.contains(" 1 running") {
                return;
            }
        }
        assert!(child.try_wait().unwrap().is_none(), "the held run ended");
        assert!(start.elapsed() < Duration::from_secs(120), "never running");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Issue 32: a run directory being written (a job's lock held by `bench run-job`, or a
/// `bench run` holding the run's lock) is never replaced, deleted or resumed by another
/// command, even before any checkpoint exists; once no process owns it, it is replaced and
/// the message names the directory.
#[test]
fn a_run_being_written_is_never_replaced_or_deleted_by_another_command() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let no_checkpoint = ["--set", "run.checkpoint_every=1000"];
    for by_run_job in [true, false] {
        let out = tmp.path().join(format!("held-{by_run_job}"));
        let release = tmp.path().join(format!("release-{by_run_job}"));
        let hold = format!("hold-at:update:1:{}", release.display());
        let mut first = if by_run_job {
            run_ok(
                smoke_run("lvm", 1, 300, &scenario, &out, &no_checkpoint).args(["--emit", "slurm"]),
            );
            let mut c = bench();
            c.arg("run-job").arg(&out).args(["--index", "0"]);
            c
        } else {
            smoke_run("lvm", 1, 300, &scenario, &out, &no_checkpoint)
        };
        let mut first = first
            .env("BENCH_FAULT", &hold)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let guard = KillOnDrop(first.id());
        wait_until_running(&out, &mut first);
        assert!(!out.join(JOB).join("checkpoint.made").exists());
        let run_toml = read(&out.join("run.toml"));
        let owner = if by_run_job {
            "job lvm/seed-0"
        } else {
            "another bench run"
        };
        fails_with(
            &mut smoke_run("dreamer", 1, 300, &scenario, &out, &no_checkpoint),
            &["being written by", owner, &out.display().to_string()],
        );
        fails_with(
            smoke_run("lvm", 1, 300, &scenario, &out, &no_checkpoint).args([
                "--resume",
                "--restart",
                JOB,
            ]),
            &[if by_run_job {
                "the job is running"
            } else {
                "being written by another bench run"
            }],
        );
        assert_eq!(read(&out.join("run.toml")), run_toml, "run.toml replaced");
        assert!(first.try_wait().unwrap().is_none(), "the hold did not hold");
        std::fs::write(&release, "").unwrap();
        let done = first.wait_with_output().unwrap();
        std::mem::forget(guard);
        assert!(
            done.status.success(),
            "{}",
            String::from_utf8_lossy(&done.stderr)
        );
        assert!(finished(&out), "the first run's job is not finished");
        assert!(read(&out.join(JOB).join("eval.csv")).lines().count() > 1);
    }
    // No process owns it and no job wrote a checkpoint: replaced, and the message says where.
    let out = tmp.path().join("idle");
    run_ok(smoke_run("lvm", 1, 300, &scenario, &out, &no_checkpoint).args(["--emit", "slurm"]));
    let err = stderr(&run_ok(&mut smoke_run(
        "dreamer",
        1,
        200,
        &scenario,
        &out,
        &[],
    )));
    assert!(
        err.contains(&format!("replacing the run in {}", out.display())),
        "{err}"
    );
    assert!(out.join("dreamer/seed-0/eval.csv").is_file());
    assert!(!out.join(JOB).exists());
}

/// `bench run` of [`JOB`], 400 steps, held after its second round of updates until `release`
/// exists, its stderr into `log`; returns once it is held there.
fn held_run(scenario: &Path, out: &Path, release: &Path, log: &Path) -> std::process::Child {
    held_run_at("update:2", scenario, out, release, log)
}

/// [`held_run`], held at fault point `at` (`POINT:N`).
fn held_run_at(
    at: &str,
    scenario: &Path,
    out: &Path,
    release: &Path,
    log: &Path,
) -> std::process::Child {
    let mut child = smoke_run("lvm", 1, 400, scenario, out, &[])
        .env("BENCH_FAULT", format!("hold-at:{at}:{}", release.display()))
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(log)
        .unwrap_or_default()
        .contains("holding at")
    {
        if child.try_wait().unwrap().is_some() || start.elapsed() > Duration::from_secs(120) {
            kill_tree(child.id());
            panic!("never held:\n{}", read(log));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child
}

/// Holds a run, sends it `signal`, releases it, and checks that the job stopped with a
/// checkpoint by `name`, that the run said `run_said` and called nothing failed, and that
/// `--resume` ends with the CSVs of the uninterrupted run `whole`.
fn stop_held_run_and_resume(
    signal: impl FnOnce(&std::process::Child),
    name: &str,
    run_said: &str,
    scenario: &Path,
    whole: &Path,
    dir: &Path,
) {
    let out = dir.join("stopped");
    let release = dir.join("release");
    let log = dir.join("stopped.log");
    let run = held_run(scenario, &out, &release, &log);
    let guard = KillOnDrop(run.id());
    signal(&run);
    std::thread::sleep(Duration::from_millis(300));
    std::fs::write(&release, "").unwrap();
    let done = run.wait_with_output().unwrap();
    std::mem::forget(guard);
    let err = read(&log);
    assert!(!done.status.success(), "{err}");
    assert!(
        err.contains(&format!("lvm/seed-0: stopped by {name} at env step"))
            && err.contains("after writing a checkpoint")
            && err.contains(run_said)
            && err.contains("--resume")
            && !err.contains("failed"),
        "{err}"
    );
    assert!(out.join(JOB).join("checkpoint").is_dir() && !finished(&out));
    run_ok(smoke_run("lvm", 1, 400, scenario, &out, &[]).arg("--resume"));
    assert_same_csvs(whole, &out);
}

/// SIGINT to `bench run` and each of its workers, as a terminal's Ctrl-C sends it to the
/// whole foreground process group.
fn interrupt_group(child: &std::process::Child) {
    signal_group(child, "-INT");
}

/// The child processes of `pid` (`bench run`'s workers).
fn children(pid: u32) -> Vec<String> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

/// SIGTERM to the one process `pid`.
fn sigterm(pid: &str) {
    let status = Command::new("kill").args(["-TERM", pid]).status().unwrap();
    assert!(status.success(), "kill -TERM {pid}");
}

/// `signal` (`-INT`, `-TERM`) to `bench run` and each of its workers.
fn signal_group(child: &std::process::Child, signal: &str) {
    let pid = child.id();
    let workers = children(pid);
    assert!(!workers.is_empty(), "bench run has no worker");
    for target in workers
        .iter()
        .map(String::as_str)
        .chain([pid.to_string().as_str()])
    {
        let status = Command::new("kill")
            .args([signal, target])
            .status()
            .unwrap();
        assert!(status.success(), "kill {signal} {target}");
    }
}

/// Issue 32: Ctrl-C (SIGINT to `bench run` and its workers) does what SIGTERM does: the job
/// checkpoints at its next episode boundary, says what it saved, the run exits non-zero and
/// `--resume` ends with the CSVs of an uninterrupted run; a second SIGINT exits at once.
#[test]
fn ctrl_c_checkpoints_says_so_and_resumes_to_the_same_csvs_and_twice_exits_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let whole = reference(tmp.path(), &scenario);

    stop_held_run_and_resume(
        interrupt_group,
        "SIGINT",
        "stopped by SIGINT: 1 job(s) stopped",
        &scenario,
        &whole,
        tmp.path(),
    );

    // A second SIGINT: out at once, with a signal's exit status, whatever the job was doing.
    let out = tmp.path().join("twice");
    let never = tmp.path().join("never");
    let mut run = held_run(&scenario, &out, &never, &tmp.path().join("twice.log"));
    let guard = KillOnDrop(run.id());
    interrupt_group(&run);
    std::thread::sleep(Duration::from_millis(300));
    interrupt_group(&run);
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = run.try_wait().unwrap() {
            break status;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "a second SIGINT did not end a held run"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    std::mem::forget(guard);
    assert_eq!(status.code(), Some(130), "{status}");
}

/// A SIGTERM to `bench run` alone (`kill PID`; a batch system signalling a job's first
/// process), not to its process group: `bench run` passes the stop on to its workers, so the
/// running job checkpoints and stops as if it had the signal itself, and `--resume` ends with
/// the CSVs of an uninterrupted run. (Before, the message said the jobs stop while the worker,
/// which never had the signal, trained on to its end.)
#[test]
fn a_sigterm_to_bench_run_alone_reaches_its_workers() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let whole = reference(tmp.path(), &scenario);
    let to_bench_run_alone = |run: &std::process::Child| sigterm(&run.id().to_string());
    stop_held_run_and_resume(
        to_bench_run_alone,
        "SIGTERM",
        "stopped by SIGTERM: 1 job(s) stopped",
        &scenario,
        &whole,
        tmp.path(),
    );
}

/// A SIGTERM to a worker alone (an operator's `kill` of one job): that job stops with a
/// checkpoint, and `bench run` reports it as stopped, with the way on, not as a failed
/// worker (it used to log "worker failed" and "1 of 1 jobs failed"); `--resume` ends with the
/// CSVs of an uninterrupted run.
#[test]
fn a_sigterm_to_a_worker_alone_is_a_stop_not_a_failure() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let whole = reference(tmp.path(), &scenario);
    let to_the_worker_alone = |run: &std::process::Child| {
        let workers = children(run.id());
        sigterm(workers.first().expect("bench run has no worker"));
    };
    stop_held_run_and_resume(
        to_the_worker_alone,
        "SIGTERM",
        "1 job(s) stopped with a checkpoint (a signal reached them, not this run)",
        &scenario,
        &whole,
        tmp.path(),
    );
}

/// Issue 32: a stop ends a job at its next update boundary, in the middle of a round too (of
/// the pretraining, or of training in the middle of an episode, whose decisions the resumed
/// job replays): it says where, and `--resume` ends with an uninterrupted run's CSVs. This is
/// what Slurm's grace period needs: one update and one checkpoint, however long the round.
#[test]
fn a_stop_inside_a_round_checkpoints_after_that_update_and_resumes_to_the_same_csvs() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let whole = reference(tmp.path(), &scenario);
    // The smoke preset pretrains with 2 updates, then trains in rounds of 2: the first update
    // is the pretraining's, the third the first training round's.
    for (at, said) in [
        (1, "1 update(s) before the end of the pretraining"),
        (3, "1 update(s) before the end of its round"),
    ] {
        let out = tmp.path().join(format!("cut-{at}"));
        let release = tmp.path().join(format!("release-{at}"));
        let log = tmp.path().join(format!("cut-{at}.log"));
        let fault = format!("round-update:{at}");
        let run = held_run_at(&fault, &scenario, &out, &release, &log);
        let guard = KillOnDrop(run.id());
        signal_group(&run, "-TERM");
        std::thread::sleep(Duration::from_millis(300));
        std::fs::write(&release, "").unwrap();
        let done = run.wait_with_output().unwrap();
        std::mem::forget(guard);
        let err = read(&log);
        assert!(!done.status.success(), "{err}");
        assert!(
            err.contains("lvm/seed-0: stopped by SIGTERM at env step")
                && err.contains(&format!("after update {at} ("))
                && err.contains(&format!("{said}) after writing a checkpoint there")),
            "{err}"
        );
        let harness = read(&out.join(JOB).join("checkpoint/harness.json"));
        assert!(harness.contains("\"round\""), "{harness}");
        assert_eq!(harness.contains("\"mid_episode\""), at == 3, "{harness}");
        let resumed = stderr(&run_ok(
            smoke_run("lvm", 1, 400, &scenario, &out, &[]).arg("--resume"),
        ));
        if at == 3 {
            assert!(resumed.contains("back in episode"), "{resumed}");
        }
        assert_same_csvs(&whole, &out);
    }
}

/// Issue 32: `bench eval` while a run is training says that it evaluates a live job's latest
/// checkpoint (and which env step that is), not its final policy; once the run has ended it
/// says nothing of the kind, and `reeval.csv` names the final step.
#[test]
fn bench_eval_during_a_run_says_it_evaluates_the_latest_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let out = tmp.path().join("live");
    let release = tmp.path().join("release");
    // Held at update 36, past the checkpoint at the first episode end after env step 200.
    let mut first = smoke_run("lvm", 1, 400, &scenario, &out, &[])
        .env(
            "BENCH_FAULT",
            format!("hold-at:update:36:{}", release.display()),
        )
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let guard = KillOnDrop(first.id());
    let start = std::time::Instant::now();
    while !out.join(JOB).join("checkpoint.made").exists() {
        assert!(first.try_wait().unwrap().is_none(), "the held run ended");
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(100));
    }
    let eval = || {
        let mut c = bench();
        c.args(["eval", "--episodes", "1", "--run"]).arg(&out);
        c
    };
    let said = stderr(&run_ok(&mut eval()));
    assert!(
        said.contains("the run is live") && said.contains("latest checkpoint, at env step"),
        "{said}"
    );
    let step_of = |csv: &str| -> u64 {
        let mut rows = csv::Reader::from_reader(csv.as_bytes());
        let headers = rows.headers().unwrap().clone();
        let at = headers.iter().position(|h| h == "env_step").unwrap();
        rows.records().next().unwrap().unwrap()[at].parse().unwrap()
    };
    let live_step = step_of(&read(&out.join(JOB).join("reeval.csv")));
    assert!(live_step < 400, "{live_step}");
    assert!(
        said.contains(&format!("at env step {live_step} of 400")),
        "{said}"
    );
    std::fs::write(&release, "").unwrap();
    assert!(first.wait().unwrap().success());
    std::mem::forget(guard);
    let said = stderr(&run_ok(&mut eval()));
    assert!(!said.contains("the run is live"), "{said}");
    assert!(step_of(&read(&out.join(JOB).join("reeval.csv"))) >= 400);
}
