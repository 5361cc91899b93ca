//! The worker pool: every job runs in its own `bench worker` process (its own libtorch
//! thread pool, renderer and memory; one crash cannot take the others down), at most
//! `workers` at a time. Workers report progress on stdout; their logs go to our stderr.
//! A worker exits as soon as its stdin closes, i.e. when this process dies, so killing
//! `bench run` stops the whole run. On Ctrl-C (SIGINT to the whole process group) or a
//! SIGTERM (to the group, or to this process alone: it passes the stop on through the
//! workers' stdin), no further job starts and the running ones stop at a checkpoint
//! (`run::job::stop`), which this process waits for; a second signal ends everything at once.

use crate::logging::LogLevel;
use crate::run::job::progress::Report;
use crate::run::job::stop;
use crate::run::plan::Plan;
use anyhow::{bail, Context, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{BufRead, BufReader, IsTerminal, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

struct Running {
    index: usize,
    child: Child,
    reader: std::thread::JoinHandle<()>,
}

pub struct PoolSettings {
    pub workers: usize,
    pub log_level: LogLevel,
    /// Without a terminal: a progress line in the log this often.
    pub progress_every: Duration,
}

pub fn run_all(
    run_dir: &Path,
    plan: &Plan,
    pending: &[usize],
    settings: &PoolSettings,
) -> Result<()> {
    let (workers, log_level) = (settings.workers, settings.log_level);
    let terminal = std::io::stderr().is_terminal();
    let exe = std::env::current_exe().context("finding the bench executable")?;
    let bars = MultiProgress::with_draw_target(if terminal {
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

    let overall_bar = bars.add(ProgressBar::new_spinner());
    overall_bar.set_style(ProgressStyle::with_template("{msg}").expect("valid template"));
    let mut overall = Overall::new(plan, pending.len(), workers);
    let mut last_line = Instant::now();
    let mut queue: std::collections::VecDeque<usize> = pending.iter().copied().collect();
    let mut running: Vec<Running> = Vec::new();
    let (mut failed, mut stopped_jobs) = (Vec::new(), 0);
    stop::install_stop_handlers()?;
    let mut not_started = None;
    while !queue.is_empty() || !running.is_empty() {
        stop_on_request(&mut queue, &mut not_started, &mut running);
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
            let latest = overall.watch(index);
            let reader = std::thread::spawn(move || follow(stdout, bar, latest));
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
                    overall.ended(r.index);
                    match status.code() {
                        Some(0) => log::info!("{dir}: finished; {}", overall.line(queue.len())),
                        Some(stop::STOPPED_EXIT) => stopped_jobs += 1,
                        _ => {
                            failed.push(format!("{dir} ({status})"));
                            log::error!("{dir}: worker failed ({status}); its error is above");
                        }
                    }
                }
                Ok(None) => still.push(r),
                Err(e) => bail!("waiting for a worker: {e}"),
            }
        }
        running = still;
        let line = overall.line(queue.len());
        overall_bar.set_message(line.clone());
        if !terminal && last_line.elapsed() >= settings.progress_every {
            log::info!("{line}");
            last_line = Instant::now();
        }
    }
    overall_bar.finish_and_clear();
    outcome(not_started, stopped_jobs, &failed, pending.len())
}

/// How the run ended: complete, stopped (`not_started`: the jobs still queued when a stop
/// was asked of it), or with failed jobs.
fn outcome(
    not_started: Option<usize>,
    stopped_jobs: usize,
    failed: &[String],
    pending: usize,
) -> Result<()> {
    match not_started {
        Some(queued) if queued > 0 || stopped_jobs > 0 || !failed.is_empty() => {
            return Err(stopped(stopped_jobs, failed, queued))
        }
        Some(_) => log::info!(
            "{}: every job had ended by then: the run is complete",
            stop::signal_name()
        ),
        None => {}
    }
    let signalled = if stopped_jobs > 0 {
        // Signalled one by one, not through `bench run`: they go on where they stopped.
        format!(
            "{stopped_jobs} job(s) stopped with a checkpoint (a signal reached them, not this \
             run)"
        )
    } else {
        String::new()
    };
    if !failed.is_empty() {
        let also = if signalled.is_empty() {
            signalled
        } else {
            format!(", and {signalled}")
        };
        bail!(
            "{} of {} jobs failed: {}{also}; fix the cause and rerun with --resume",
            failed.len(),
            pending,
            failed.join(", ")
        );
    }
    if !signalled.is_empty() {
        bail!("{signalled}; the same command with --resume continues them");
    }
    Ok(())
}

/// On the first SIGINT or SIGTERM ([`stop`]): no queued job starts (`not_started`: how many
/// were queued); the running ones stop at a checkpoint of their own, the request passed on to
/// them ([`pass_stop_on`]).
fn stop_on_request(
    queue: &mut std::collections::VecDeque<usize>,
    not_started: &mut Option<usize>,
    running: &mut [Running],
) {
    if stop::requested() && not_started.is_none() {
        pass_stop_on(running);
        log::warn!(
            "{}: no further job starts; each running job stops at its next update or episode \
             boundary with a checkpoint (a second signal exits at once)",
            stop::signal_name()
        );
        *not_started = Some(queue.len());
        queue.clear();
    }
}

/// The stop to every running worker, through its stdin: a SIGTERM sent to `bench run` alone
/// (`kill PID`, a batch system signalling the job's first process) does not reach them, and
/// they would train on to their ends while this process said they stop.
fn pass_stop_on(running: &mut [Running]) {
    use std::io::Write;
    let line = stop::pass_on_line();
    for r in running {
        if let Some(stdin) = r.child.stdin.as_mut() {
            // A worker that has just ended has closed its end: nothing to pass on.
            let _ = stdin.write_all(line.as_bytes()).and_then(|_| stdin.flush());
        }
    }
}

fn stopped(jobs_stopped: usize, failed: &[String], queued: usize) -> anyhow::Error {
    let failed = if failed.is_empty() {
        String::new()
    } else {
        format!(", {} failed ({})", failed.len(), failed.join(", "))
    };
    anyhow::anyhow!(
        "stopped by {}: {jobs_stopped} job(s) stopped, each with a checkpoint where it says so \
         above{failed}, {queued} not started; the same command with --resume continues the run",
        stop::signal_name()
    )
}

/// Reads a worker's progress lines into its bar (and the latest into `latest`) until the
/// worker closes stdout.
fn follow(stdout: impl Read, bar: ProgressBar, latest: Arc<Mutex<Option<Report>>>) {
    for line in BufReader::new(stdout).lines() {
        let Ok(line) = line else { break };
        if let Some(r) = Report::parse(&line) {
            *latest.lock().unwrap_or_else(|e| e.into_inner()) = Some(r.clone());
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
/// Also takes the stop `bench run` passes on ([`stop::take_passed_on`]).
pub fn exit_when_parent_dies() {
    std::thread::spawn(|| {
        let mut line = String::new();
        let mut stdin = std::io::stdin().lock();
        loop {
            line.clear();
            match stdin.read_line(&mut line) {
                Ok(0) | Err(_) => {
                    log::warn!("bench run has gone: stopping this worker");
                    crate::process::exit_now(3);
                }
                Ok(_) => {
                    stop::take_passed_on(&line);
                }
            }
        }
    });
}

/// Seconds until the whole run ends: the running jobs' own ETAs (`left`), and `queued` jobs
/// of `per_queued` seconds each shared among `workers`; NaN (unknown) while any running job
/// has no ETA yet or no job length is known for the queue. (`f64::max` drops a NaN: folded
/// in, an unknown job read as one that ends now, and the line said "ETA 0 s".)
fn whole_eta(left: &[f64], queued: usize, per_queued: f64, workers: usize) -> f64 {
    let queued_s = if queued == 0 {
        0.0
    } else {
        queued as f64 * per_queued
    };
    if !queued_s.is_finite() || left.iter().any(|s| !s.is_finite()) {
        return f64::NAN;
    }
    let longest = left.iter().copied().fold(0.0, f64::max);
    if queued == 0 {
        return longest;
    }
    let running_s: f64 = left.iter().sum();
    ((running_s + queued_s) / workers.max(1) as f64).max(longest)
}

/// The overall line: jobs done k of N and the ETA of the whole run, from the running jobs' own
/// ETAs and, for the jobs still queued, the durations of the jobs seen
/// so far (finished, or elapsed + ETA).
struct Overall<'a> {
    plan: &'a Plan,
    total: usize,
    done: usize,
    workers: usize,
    started: Instant,
    /// Latest report per running job.
    running: Vec<(usize, Arc<Mutex<Option<Report>>>)>,
    /// Whole-job durations seen so far, by label (algorithm or variant).
    durations: std::collections::BTreeMap<String, Vec<f64>>,
}

impl<'a> Overall<'a> {
    fn new(plan: &'a Plan, total: usize, workers: usize) -> Overall<'a> {
        Overall {
            plan,
            total,
            done: 0,
            workers,
            started: Instant::now(),
            running: Vec::new(),
            durations: Default::default(),
        }
    }

    fn watch(&mut self, index: usize) -> Arc<Mutex<Option<Report>>> {
        let cell = Arc::new(Mutex::new(None));
        self.running.push((index, cell.clone()));
        cell
    }

    fn latest(cell: &Arc<Mutex<Option<Report>>>) -> Option<Report> {
        cell.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn ended(&mut self, index: usize) {
        if let Some(pos) = self.running.iter().position(|(i, _)| *i == index) {
            let (_, cell) = self.running.remove(pos);
            if let Some(r) = Self::latest(&cell).filter(|r| r.phase == "done") {
                let label = self.plan.jobs[index].label();
                self.durations.entry(label).or_default().push(r.elapsed_s);
            }
        }
        self.done += 1;
    }

    /// `overall: 3 of 15 jobs done, 2 running, 10 queued; ETA 1 h 05 min (...)`.
    fn line(&self, queued: usize) -> String {
        let mut left = Vec::new();
        let mut typical = self.durations.clone();
        for (i, cell) in &self.running {
            let eta = Self::latest(cell).and_then(|r| r.eta_s.map(|e| (e, r.elapsed_s)));
            if let Some((eta, elapsed)) = eta {
                left.push(eta);
                let label = self.plan.jobs[*i].label();
                typical.entry(label).or_default().push(elapsed + eta);
            } else {
                left.push(f64::NAN);
            }
        }
        // A queued job is taken to last as long as the mean job seen so far.
        let all: Vec<f64> = typical.values().flatten().copied().collect();
        let per_queued = if all.is_empty() {
            f64::NAN
        } else {
            all.iter().sum::<f64>() / all.len() as f64
        };
        let eta = whole_eta(&left, queued, per_queued, self.workers);
        format!(
            "overall: {} of {} jobs done, {} running, {queued} queued; elapsed {}, ETA {}",
            self.done,
            self.total,
            self.running.len(),
            crate::run::job::estimate::human(self.started.elapsed().as_secs_f64()),
            if eta.is_finite() {
                crate::run::job::estimate::human(eta)
            } else {
                "unknown until every running job has made updates".into()
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::whole_eta;

    #[test]
    fn the_run_eta_is_unknown_while_a_running_job_has_none() {
        assert!(whole_eta(&[f64::NAN], 0, f64::NAN, 1).is_nan());
        assert!(whole_eta(&[120.0, f64::NAN], 3, 600.0, 2).is_nan());
        assert!(whole_eta(&[120.0], 2, f64::NAN, 2).is_nan());
        // Known: the longest running job, or the work shared among the workers.
        assert_eq!(whole_eta(&[120.0, 60.0], 0, f64::NAN, 2), 120.0);
        assert_eq!(
            whole_eta(&[120.0, 60.0], 2, 600.0, 2),
            (180.0 + 1200.0) / 2.0
        );
        assert_eq!(whole_eta(&[900.0], 1, 10.0, 2), 900.0);
    }
}
