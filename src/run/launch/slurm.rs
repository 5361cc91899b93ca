//! `bench run ... --emit slurm`: the run directory as `bench run` makes it (`run.toml` with
//! the plan), plus `slurm/array.sbatch` (one array task per job, each `bench run-job DIR
//! --index $SLURM_ARRAY_TASK_ID`), `slurm/README.md` (how to submit and follow) and
//! `slurm/logs/` (one log per task). Trains nothing. Jobs write only into their own folders
//! (design §9), so Slurm needs nothing from the harness but this script.

use crate::run::plan::args::{Emit, RunArgs};
use crate::run::plan::{Plan, RUN_FILE};
use agents::config::Preset;
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::Path;

pub const SCRIPT: &str = "array.sbatch";

/// Seconds before the time limit at which Slurm sends SIGTERM (`--signal`): the job then
/// checkpoints at its next update or episode boundary (one update and one checkpoint: well
/// inside this grace period at every preset) and exits, and a resubmission continues.
const WARN_BEFORE_LIMIT_S: u64 = 120;

/// Env steps per second of one job of the slowest algorithm at a preset's sizes, evaluations
/// and checkpoints included, on one core: set below what was measured, so that the default
/// `--time` errs long (the measurements belong in docs/cluster.md, not here). paper's is a
/// guess from its networks' size.
fn steps_per_s(preset: Preset) -> f64 {
    match preset {
        Preset::Smoke => 20.0,
        Preset::Cpu => 6.0,
        Preset::Paper => 2.0,
    }
}

/// `--time` for one job: its steps at the rate above with 50 % to spare, plus 5 minutes for
/// start-up and the final evaluation, rounded up to 5 minutes. A rough figure: set
/// `--slurm-opt time=...` from a measured job (`bench report`'s wall h per job).
pub fn time_estimate_s(plan: &Plan) -> u64 {
    let train = 1.5 * plan.harness.steps as f64 / steps_per_s(plan.preset);
    let secs = 300 + train.ceil() as u64;
    secs.div_ceil(300) * 300
}

/// Slurm's `D-HH:MM:SS`.
pub fn slurm_time(secs: u64) -> String {
    let (d, h, m, s) = (secs / 86_400, secs / 3600 % 24, secs / 60 % 60, secs % 60);
    if d > 0 {
        format!("{d}-{h:02}:{m:02}:{s:02}")
    } else {
        format!("{h:02}:{m:02}:{s:02}")
    }
}

/// `#SBATCH` options in order: long name and value (`None` for a flag).
pub type Options = Vec<(String, Option<String>)>;

/// The defaults of a run with `jobs` jobs, at most `at_once` running, logs in `logs`.
pub fn default_options(plan: &Plan, name: &str, at_once: usize, logs: &Path) -> Options {
    let n = plan.jobs.len();
    let mut o: Options = vec![
        ("job-name".into(), Some(name.to_string())),
        ("array".into(), Some(format!("0-{}%{}", n - 1, at_once))),
        ("ntasks".into(), Some("1".into())),
        (
            "cpus-per-task".into(),
            Some(plan.threads_per_job.max(1).to_string()),
        ),
        ("time".into(), Some(slurm_time(time_estimate_s(plan)))),
        (
            "output".into(),
            Some(logs.join("task-%a.log").display().to_string()),
        ),
        // A requeued or resubmitted task appends to its log: one story per job.
        ("open-mode".into(), Some("append".into())),
        ("requeue".into(), None),
        (
            "signal".into(),
            Some(format!("B:TERM@{WARN_BEFORE_LIMIT_S}")),
        ),
    ];
    if plan
        .agents
        .values()
        .any(|c| c.device == agents::device::DeviceChoice::Cuda)
    {
        o.push(("gres".into(), Some("gpu:1".into())));
    }
    o
}

/// Applies `--slurm-opt KEY=VALUE` (or a bare KEY): replaces the default of that name, or
/// adds it. Refuses what would not be one well-formed `#SBATCH` line.
pub fn apply_overrides(mut options: Options, overrides: &[String]) -> Result<Options> {
    for raw in overrides {
        let (key, value) = match raw.split_once('=') {
            Some((k, v)) => (k.trim(), Some(v.trim())),
            None => (raw.trim(), None),
        };
        let key = key.trim_start_matches("--");
        let well_formed = key.len() > 1
            && key.starts_with(|c: char| c.is_ascii_lowercase())
            && key
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
        if !well_formed {
            bail!(
                "--slurm-opt `{raw}`: KEY must be an sbatch long option name in lower case \
                 (partition, account, gres, time, mem, qos...), not `{key}`"
            );
        }
        if let Some(v) = value {
            if v.is_empty()
                || v.chars()
                    .any(|c| c.is_whitespace() || c.is_control() || "\"'#\\$`".contains(c))
            {
                bail!(
                    "--slurm-opt `{raw}`: the value must be non-empty, without spaces, \
                     quotes, `#`, `$`, backslashes or backquotes (it becomes one #SBATCH line)"
                );
            }
        }
        let value = value.map(str::to_string);
        match options.iter_mut().find(|(k, _)| k == key) {
            Some(slot) => slot.1 = value,
            None => options.push((key.to_string(), value)),
        }
    }
    Ok(options)
}

/// The options whose values `bench` can check against the plan: `array` (every task a job
/// of the run: a task past the last job only fails), `time` (a form sbatch reads) and
/// `cpus-per-task` (the jobs' thread count: more leaves cores idle, fewer makes the job's
/// threads contend).
pub fn check_options(options: &Options, plan: &Plan) -> Result<()> {
    let n = plan.jobs.len() as u64;
    for (key, value) in options {
        let Some(v) = value.as_deref() else { continue };
        match key.as_str() {
            "array" => {
                if let Some(bad) = array_indices_past(v, n)? {
                    bail!(
                        "--slurm-opt array={v}: task {bad} is not a job of this run: it has {n} \
                         job(s), indices 0 to {}",
                        n - 1
                    );
                }
            }
            "time" if !is_slurm_time(v) => bail!(
                "--slurm-opt time={v}: not a Slurm time (MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, \
                 D-HH:MM:SS or UNLIMITED)"
            ),
            "cpus-per-task" if v != plan.threads_per_job.max(1).to_string() => bail!(
                "--slurm-opt cpus-per-task={v}: each job of this run uses {} thread(s); set \
                 `--set threads=N` to change both, or leave cpus-per-task out",
                plan.threads_per_job.max(1)
            ),
            _ => {}
        }
    }
    Ok(())
}

/// The first task index of an `--array` value (`0-3`, `1,3`, `0-9:2`, each `%M` capped)
/// that is `n` or past it; an error for a value that is not such a list.
fn array_indices_past(value: &str, n: u64) -> Result<Option<u64>> {
    let list = match value.split_once('%') {
        Some((list, cap)) if cap.parse::<u64>().is_ok_and(|c| c >= 1) => list,
        Some(_) => bail!("--slurm-opt array={value}: `%` must be followed by a count >= 1"),
        None => value,
    };
    let number = |t: &str| {
        t.parse::<u64>()
            .map_err(|_| anyhow::anyhow!("--slurm-opt array={value}: `{t}` is not a task index"))
    };
    let mut past = None;
    for item in list.split(',') {
        let range = item.split_once(':').map_or(item, |(r, _)| r);
        let (first, last) = match range.split_once('-') {
            Some((a, b)) => (number(a)?, number(b)?),
            None => (number(range)?, number(range)?),
        };
        if first > last {
            bail!("--slurm-opt array={value}: the range `{item}` runs backwards");
        }
        if last >= n {
            past = past.or(Some(last.max(first).max(n)));
        }
    }
    Ok(past)
}

fn is_slurm_time(value: &str) -> bool {
    if ["unlimited", "infinite"].contains(&value.to_ascii_lowercase().as_str()) {
        return true;
    }
    let digits = |t: &str| !t.is_empty() && t.len() <= 4 && t.chars().all(|c| c.is_ascii_digit());
    let (days, clock) = match value.split_once('-') {
        Some((d, rest)) => (Some(d), rest),
        None => (None, value),
    };
    let parts: Vec<&str> = clock.split(':').collect();
    days.is_none_or(digits) && parts.len() <= 3 && parts.iter().all(|p| digits(p))
}

/// The array script: `#SBATCH` lines, then the one command each task runs. `exec` makes
/// `bench` the batch step itself, so Slurm's SIGTERM reaches it directly.
pub fn script(options: &Options, bench: &Path, run_dir: &Path) -> String {
    let mut s = String::from(
        "#!/bin/bash\n\
         # Written by `bench run ... --emit slurm`: one array task per job of ../run.toml.\n\
         # Submit with `sbatch` on this file; slurm/README.md says how to follow the run.\n",
    );
    for (k, v) in options {
        match v {
            Some(v) => writeln!(s, "#SBATCH --{k}={v}"),
            None => writeln!(s, "#SBATCH --{k}"),
        }
        .expect("writing to a String");
    }
    let q = |p: &Path| shell_quote(&p.display().to_string());
    write!(
        s,
        "\n# The binary and the run directory must be on a filesystem every node sees, at\n\
         # these paths (docs/cluster.md); BENCH=/other/bench sbatch ... overrides the binary.\n\
         BENCH=${{BENCH:-{}}}\n\
         RUN={}\n\
         # One Mesa rasteriser thread, as `bench run` gives its workers: the same frames.\n\
         export LP_NUM_THREADS=${{LP_NUM_THREADS:-1}}\n\
         echo \"== task ${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}} (job ${{SLURM_JOB_ID}}, \
         restart ${{SLURM_RESTART_COUNT:-0}}) on $(hostname) at $(date -u +%FT%TZ)\"\n\
         exec \"$BENCH\" run-job \"$RUN\" --index \"$SLURM_ARRAY_TASK_ID\"\n",
        q(bench),
        q(run_dir)
    )
    .expect("writing to a String");
    s
}

fn shell_quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

fn readme(plan: &Plan, run_dir: &Path, options: &Options) -> String {
    let d = run_dir.display();
    let script = run_dir.join("slurm").join(SCRIPT);
    let script = script.display();
    let mut s = format!(
        "# Slurm array for `{d}`\n\n\
         {n} jobs, one array task each (the task id is the job's index in `run.toml`); each \
         task runs `bench run-job {d} --index $SLURM_ARRAY_TASK_ID`, which resumes from the \
         job's checkpoint when it has one and does nothing for a finished job.\n\n\
         ## Submit\n\n```sh\nsbatch {script}\n```\n\n\
         The paths in the script are absolute: submit from anywhere, but the binary, `.venv/` \
         (libtorch) and this directory must be on a filesystem every node mounts at the same \
         path (`docs/cluster.md`). Options on the `sbatch` command line override the \
         `#SBATCH` lines: `sbatch --partition=gpu --time=04:00:00 {script}`.\n\n\
         ## Follow\n\n```sh\n\
         squeue --me                         # the array's tasks in the queue\n\
         bench status {d}        # each job: done, running, failed (last log line), not started\n\
         tail -f {d}/slurm/logs/task-0.log    # one log per task, appended across restarts\n\
         ```\n\n\
         ## Failed, cancelled or timed-out tasks\n\n\
         Resubmit just their indices; each continues from its last checkpoint:\n\n\
         ```sh\nsbatch --array=1,3 {script}\n```\n\n\
         A task that would outlive its `--time` gets SIGTERM {warn} s before the limit, writes a \
         checkpoint at its next update or episode boundary and exits: resubmit it (with a longer \
         `--time` if needed). Preempted tasks are requeued (`--requeue`) and continue the same \
         way. One process per job at a time: a duplicate task refuses to start.\n\n\
         ## When every job is done\n\n```sh\nbench report {d}\n```\n\n\
         ## The #SBATCH lines\n\n",
        n = plan.jobs.len(),
        warn = WARN_BEFORE_LIMIT_S,
    );
    for (k, v) in options {
        let _ = writeln!(
            s,
            "- `--{k}{}`",
            v.as_ref().map_or(String::new(), |v| format!("={v}"))
        );
    }
    let _ = writeln!(
        s,
        "\n`--time` is an estimate ({} env steps per job on the `{}` preset); \
         `--slurm-opt time=...` at emit time or `sbatch --time=...` changes it.\n\n\
         ## Jobs\n\n| task | job |\n|---|---|",
        plan.harness.steps, plan.preset
    );
    for (i, j) in plan.jobs.iter().enumerate() {
        let _ = writeln!(s, "| {i} | `{}` |", j.dir);
    }
    s
}

/// `--emit slurm`: a new run directory `out` with `run.toml` and `slurm/`.
pub fn emit(_: Emit, args: &RunArgs, plan: &Plan, out: &Path) -> Result<()> {
    if args.resume {
        bail!(
            "--emit slurm writes a new run directory; to continue {} on Slurm, submit its \
             slurm/{SCRIPT} again (finished jobs are skipped)",
            out.display()
        );
    }
    if out.exists() {
        bail!(
            "output directory {} already exists: --emit slurm writes a new run directory and \
             never overwrites one; choose another --out (an existing run is continued by \
             submitting its slurm/{SCRIPT} again)",
            out.display()
        );
    }
    if args.jobs == Some(0) {
        bail!("--jobs must be >= 1");
    }
    let at_once = args.jobs.unwrap_or(plan.jobs.len()).min(plan.jobs.len());
    // Checked before anything is written, so a bad option leaves no directory behind.
    let probe = apply_overrides(
        default_options(plan, "probe", at_once, Path::new("logs")),
        &args.slurm_opts,
    )?;
    check_options(&probe, plan)?;
    drop(probe);
    let bench = std::env::current_exe()
        .and_then(|p| p.canonicalize())
        .context("finding the bench executable")?;
    super::run_dir::create(out, plan, None)?;
    let written = write_slurm_dir(args, plan, out, at_once, &bench);
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(out);
        return Err(e.context(format!("writing {}/slurm", out.display())));
    }
    let script = out.join("slurm").join(SCRIPT);
    println!(
        "wrote {} ({} jobs, {RUN_FILE}) and {}: submit it with `sbatch {}`; \
         `bench status {}` follows it",
        out.display(),
        plan.jobs.len(),
        script.display(),
        script.display(),
        out.display()
    );
    Ok(())
}

fn write_slurm_dir(
    args: &RunArgs,
    plan: &Plan,
    out: &Path,
    at_once: usize,
    bench: &Path,
) -> Result<()> {
    let run_dir = out
        .canonicalize()
        .with_context(|| format!("resolving {}", out.display()))?;
    let slurm = run_dir.join("slurm");
    let logs = slurm.join("logs");
    // Slurm does not create the folder of `--output`: a missing one loses the task's log.
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let name = format!(
        "bench-{}",
        run_dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
            .replace(
                |c: char| !(c.is_ascii_alphanumeric() || "-_.".contains(c)),
                "_"
            )
    );
    let options = apply_overrides(
        default_options(plan, &name, at_once, &logs),
        &args.slurm_opts,
    )?;
    let script_path = slurm.join(SCRIPT);
    crate::io::write_text_atomically(&script_path, &script(&options, bench, &run_dir))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&script_path, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("making {} executable", script_path.display()))?;
    }
    crate::io::write_text_atomically(&slurm.join("README.md"), &readme(plan, &run_dir, &options))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> Options {
        vec![
            ("array".into(), Some("0-3%4".into())),
            ("time".into(), Some("00:10:00".into())),
            ("requeue".into(), None),
        ]
    }

    #[test]
    fn overrides_replace_defaults_and_add_new_options() {
        let o = apply_overrides(
            opts(),
            &[
                "time=02:00:00".into(),
                "partition=gpu".into(),
                "--gres=gpu:1".into(),
                "exclusive".into(),
            ],
        )
        .unwrap();
        assert_eq!(o[1], ("time".into(), Some("02:00:00".into())));
        assert_eq!(o[3], ("partition".into(), Some("gpu".into())));
        assert_eq!(o[4], ("gres".into(), Some("gpu:1".into())));
        assert_eq!(o[5], ("exclusive".into(), None));
        assert_eq!(o.len(), 6);
    }

    #[test]
    fn malformed_overrides_are_refused() {
        for bad in [
            "p=gpu",
            "Partition=gpu",
            "partition=",
            "comment=a b",
            "x\ny=1",
            "mem=1G\n#SBATCH --x",
        ] {
            let err = apply_overrides(opts(), &[bad.into()])
                .unwrap_err()
                .to_string();
            assert!(err.contains("--slurm-opt"), "{bad}: {err}");
        }
    }

    #[test]
    fn script_has_every_option_then_execs_run_job() {
        let s = script(&opts(), Path::new("/opt/it's/bench"), Path::new("/runs/a"));
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "#!/bin/bash");
        let sbatch: Vec<&str> = lines
            .iter()
            .copied()
            .filter(|l| l.starts_with("#SBATCH"))
            .collect();
        assert_eq!(
            sbatch,
            [
                "#SBATCH --array=0-3%4",
                "#SBATCH --time=00:10:00",
                "#SBATCH --requeue"
            ]
        );
        // sbatch stops reading #SBATCH lines at the first command.
        let first_command = lines
            .iter()
            .position(|l| !l.is_empty() && !l.starts_with('#'))
            .unwrap();
        assert!(
            lines
                .iter()
                .rposition(|l| l.starts_with("#SBATCH"))
                .unwrap()
                < first_command
        );
        assert!(s.contains(r"BENCH=${BENCH:-'/opt/it'\''s/bench'}"), "{s}");
        assert!(s.ends_with("exec \"$BENCH\" run-job \"$RUN\" --index \"$SLURM_ARRAY_TASK_ID\"\n"));
    }

    #[test]
    fn times_are_slurm_durations() {
        assert_eq!(slurm_time(600), "00:10:00");
        assert_eq!(slurm_time(3 * 86_400 + 3723), "3-01:02:03");
    }

    #[test]
    fn array_values_past_the_last_job_and_malformed_times_are_found() {
        assert_eq!(array_indices_past("0-3%4", 4).unwrap(), None);
        assert_eq!(array_indices_past("1,3", 4).unwrap(), None);
        assert_eq!(array_indices_past("0-9:2", 10).unwrap(), None);
        assert_eq!(array_indices_past("0-1", 1).unwrap(), Some(1));
        assert_eq!(array_indices_past("0,7", 4).unwrap(), Some(7));
        assert!(array_indices_past("3-1", 4).is_err());
        assert!(array_indices_past("a-b", 4).is_err());
        assert!(array_indices_past("0-3%0", 4).is_err());
        for ok in ["30", "10:00", "04:00:00", "1-00", "2-12:30:00", "UNLIMITED"] {
            assert!(is_slurm_time(ok), "{ok}");
        }
        for bad in ["abc", "1:2:3:4", "", "1-", "-5", "1h"] {
            assert!(!is_slurm_time(bad), "{bad}");
        }
    }
}
