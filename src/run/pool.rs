//! The worker pool: every job runs in its own `bench worker` process (its own libtorch
//! thread pool, renderer and memory; one crash cannot take the others down), at most
//! `workers` at a time. Workers report progress on stdout; their logs go to our stderr.
//! A worker exits as soon as its stdin closes, i.e. when this process dies, so killing
//! `bench run` stops the whole run.

use super::plan::Plan;
use super::progress::Report;
use crate::logging::LogLevel;
use anyhow::{bail, Context, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{BufRead, BufReader, IsTerminal, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

struct Running {
    index: usize,
    child: Child,
    reader: std::thread::JoinHandle<()>,
}

pub fn run_all(
    run_dir: &Path,
    plan: &Plan,
    pending: &[usize],
    workers: usize,
    log_level: LogLevel,
) -> Result<()> {
    let exe = std::env::current_exe().context("finding the bench executable")?;
    let bars = MultiProgress::with_draw_target(if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    crate::logging::attach_bars(&bars);
    let style = ProgressStyle::with_template(
        "{prefix:<22} [{bar:30}] {pos:>7}/{len:7} steps  {msg}  eta {eta}",
    )
    .expect("valid template")
    .progress_chars("=> ");

    let mut queue: std::collections::VecDeque<usize> = pending.iter().copied().collect();
    let mut running: Vec<Running> = Vec::new();
    let mut failed: Vec<String> = Vec::new();
    while !queue.is_empty() || !running.is_empty() {
        while running.len() < workers {
            let Some(index) = queue.pop_front() else {
                break;
            };
            let job = &plan.jobs[index];
            let bar = bars.add(ProgressBar::new(plan.harness.steps));
            bar.set_style(style.clone());
            bar.set_prefix(job.dir.clone());
            let mut command = Command::new(&exe);
            // Mesa's software rasterisers start one thread per core in every process; for
            // 64×64 frames they only contend with the other jobs. One each, unless set.
            if std::env::var_os("LP_NUM_THREADS").is_none() {
                command.env("LP_NUM_THREADS", "1");
            }
            let mut child = command
                .arg("--log-level")
                .arg(log_level.name())
                .arg("worker")
                .arg("--run")
                .arg(run_dir)
                .arg("--job")
                .arg(index.to_string())
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()
                .with_context(|| format!("starting the worker of {}", job.dir))?;
            let stdout = child.stdout.take().expect("piped");
            let reader = std::thread::spawn(move || follow(stdout, bar));
            running.push(Running {
                index,
                child,
                reader,
            });
        }
        std::thread::sleep(Duration::from_millis(50));
        let mut still = Vec::new();
        for mut r in running.drain(..) {
            match r.child.try_wait() {
                Ok(Some(status)) => {
                    let _ = r.reader.join();
                    let dir = &plan.jobs[r.index].dir;
                    if status.success() {
                        log::info!("{dir}: finished");
                    } else {
                        failed.push(format!("{dir} ({status})"));
                        log::error!("{dir}: worker failed ({status}); its error is above");
                    }
                }
                Ok(None) => still.push(r),
                Err(e) => bail!("waiting for a worker: {e}"),
            }
        }
        running = still;
    }
    if !failed.is_empty() {
        bail!(
            "{} of {} jobs failed: {}; fix the cause and rerun with --resume",
            failed.len(),
            pending.len(),
            failed.join(", ")
        );
    }
    Ok(())
}

/// Reads a worker's progress lines into its bar until the worker closes stdout.
fn follow(stdout: impl Read, bar: ProgressBar) {
    for line in BufReader::new(stdout).lines() {
        let Ok(line) = line else { break };
        if let Some(r) = Report::parse(&line) {
            bar.set_length(r.total_steps);
            bar.set_position(r.env_step.min(r.total_steps));
            let last = r
                .last_return
                .map_or_else(|| "-".to_string(), |x| format!("{x:.1}"));
            bar.set_message(format!(
                "{:<10} ep {:>4}  {:.2} ep/s  last return {last}",
                r.phase, r.episodes, r.episodes_per_s
            ));
        }
    }
    bar.finish();
}

/// In a worker: exits the process when stdin reaches end-of-file (the parent has gone).
pub fn exit_when_parent_dies() {
    std::thread::spawn(|| {
        let mut buf = [0u8; 64];
        let mut stdin = std::io::stdin();
        loop {
            match stdin.read(&mut buf) {
                Ok(0) | Err(_) => {
                    log::warn!("bench run has gone: stopping this worker");
                    std::process::exit(3);
                }
                Ok(_) => {}
            }
        }
    });
}
