//! TensorBoard event files of a job, written as it trains (`run.tensorboard`, on by default):
//! one folder per job in the run's one TensorBoard tree, `RUN/tb/JOB` (`JOB` is the job's own
//! folder, `LABEL/seed-K`), so that `tensorboard --logdir RUN/tb` names each run after its
//! job and shows every seed of every algorithm in the same charts (docs/tensorboard.md).
//!
//! Each CSV row becomes one event at its env step, holding every value of the row under its
//! file's group (`train/...`, `eval/...`, `episode/...`), with the CSV's own text parsed back,
//! so the values are the CSV's; each evaluation adds the reconstruction figure
//! (`eval/reconstruction`). An event is one `write` (no user-space buffer), like a CSV row:
//! a live TensorBoard sees it at once, and a kill tears at most the one being written.
//!
//! Resume: a job's events are in env-step order, so the events a resumed job keeps (those at
//! or before its checkpoint's env step: the rows its CSVs keep) are a prefix of its file.
//! When the file holds nothing else it is appended to; otherwise the prefix is copied into a
//! new file that replaces it (written under a name TensorBoard ignores, then renamed; the old
//! one is left empty, see [`retire`]), and the new file starts with a `SessionLog.START` at
//! step 0: a TensorBoard that had read the dropped events discards what it holds for the run
//! and reads the new file afresh, so neither a live view nor a later one shows a point twice.
//!
//! The format: TFRecord framing (length, masked CRC-32C of it, `Event` protobuf, masked CRC-32C
//! of that) of the few messages of TensorFlow's `event.proto` and `summary.proto` written here,
//! declared with prost's derive (no protoc at build time).

use crate::records::{self, CurveRow, EvalRow, Record, TrainRow};
use anyhow::{Context, Result};
use prost::Message;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The run's TensorBoard tree, inside its folder.
pub const TREE: &str = "tb";

/// The messages of TensorFlow's `event.proto` / `summary.proto` that are written here, with
/// their field numbers; readers skip what they do not know, so the subset is a valid file.
pub mod proto {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Event {
        #[prost(double, tag = "1")]
        pub wall_time: f64,
        #[prost(int64, tag = "2")]
        pub step: i64,
        #[prost(oneof = "What", tags = "3, 5, 7")]
        pub what: Option<What>,
    }

    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum What {
        #[prost(string, tag = "3")]
        FileVersion(String),
        #[prost(message, tag = "5")]
        Summary(Summary),
        #[prost(message, tag = "7")]
        SessionLog(SessionLog),
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct SessionLog {
        /// 1: START.
        #[prost(int32, tag = "1")]
        pub status: i32,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Summary {
        #[prost(message, repeated, tag = "1")]
        pub value: Vec<Value>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Value {
        #[prost(string, tag = "1")]
        pub tag: String,
        #[prost(oneof = "Kind", tags = "2, 4")]
        pub kind: Option<Kind>,
    }

    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum Kind {
        #[prost(float, tag = "2")]
        SimpleValue(f32),
        #[prost(message, tag = "4")]
        Image(Image),
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Image {
        #[prost(int32, tag = "1")]
        pub height: i32,
        #[prost(int32, tag = "2")]
        pub width: i32,
        /// 3: RGB.
        #[prost(int32, tag = "3")]
        pub colorspace: i32,
        #[prost(bytes = "vec", tag = "4")]
        pub encoded_image_string: Vec<u8>,
    }
}

/// A CSV row type as TensorBoard shows it: its group, and the columns that are not values
/// to plot (the x axis, and bookkeeping).
pub trait Plotted: Record {
    const GROUP: &'static str;
    const NOT_PLOTTED: &'static [&'static str];
    fn env_step(&self) -> u64;
}

impl Plotted for TrainRow {
    const GROUP: &'static str = "train";
    const NOT_PLOTTED: &'static [&'static str] = &["env_step"];
    fn env_step(&self) -> u64 {
        self.env_step
    }
}

impl Plotted for EvalRow {
    const GROUP: &'static str = "eval";
    const NOT_PLOTTED: &'static [&'static str] = &["env_step"];
    fn env_step(&self) -> u64 {
        self.env_step
    }
}

impl Plotted for CurveRow {
    const GROUP: &'static str = "episode";
    const NOT_PLOTTED: &'static [&'static str] =
        &["env_step", "wall_time_s", "episode", "terminated"];
    fn env_step(&self) -> u64 {
        self.env_step
    }
}

/// The `(tag, value)` pairs of `row`: its CSV fields parsed back (an empty field, a value
/// the algorithm lacks, has none).
pub fn values<R: Plotted>(row: &R) -> Result<Vec<(String, f32)>> {
    let line = records::line(row)?;
    let mut out = Vec::new();
    for (column, field) in R::columns().iter().zip(line.trim_end().split(',')) {
        if field.is_empty() || R::NOT_PLOTTED.contains(column) {
            continue;
        }
        let x: f64 = field
            .parse()
            .with_context(|| format!("{}/{column}: `{field}` is not a number", R::GROUP))?;
        out.push((format!("{}/{column}", R::GROUP), x as f32));
    }
    Ok(out)
}

fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One event as its TFRecord bytes.
pub fn record(event: &proto::Event) -> Vec<u8> {
    let data = event.encode_to_vec();
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(&data);
    out.extend_from_slice(&masked_crc(&data).to_le_bytes());
    out
}

/// The events of a file's bytes with the byte offset each ends at, up to the first torn or
/// corrupt record (a kill mid-write leaves one at the end).
pub fn events(bytes: &[u8]) -> Vec<(proto::Event, usize)> {
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(head) = bytes.get(at..at + 12) {
        let (len, crc) = head.split_at(8);
        if masked_crc(len) != u32::from_le_bytes(crc.try_into().unwrap()) {
            break;
        }
        let n = u64::from_le_bytes(len.try_into().unwrap()) as usize;
        let Some(end) = (at + 12).checked_add(n).filter(|e| e + 4 <= bytes.len()) else {
            break;
        };
        let data = &bytes[at + 12..end];
        let crc = u32::from_le_bytes(bytes[end..end + 4].try_into().unwrap());
        let Ok(event) = proto::Event::decode(data) else {
            break;
        };
        if masked_crc(data) != crc {
            break;
        }
        at = end + 4;
        out.push((event, at));
    }
    out
}

fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

pub fn event(step: u64, what: proto::What) -> proto::Event {
    proto::Event {
        wall_time: now(),
        step: step as i64,
        what: Some(what),
    }
}

/// An event of scalars at `step`.
pub fn scalars(step: u64, values: &[(String, f32)]) -> proto::Event {
    let value = values
        .iter()
        .map(|(tag, x)| proto::Value {
            tag: tag.clone(),
            kind: Some(proto::Kind::SimpleValue(*x)),
        })
        .collect();
    event(step, proto::What::Summary(proto::Summary { value }))
}

/// What every new file starts with: its format version, and a session start at step 0 (the
/// restart a live TensorBoard purges on, see the module comment).
pub fn header() -> Vec<u8> {
    let mut out = record(&event(0, proto::What::FileVersion("brain.Event:2".into())));
    out.extend(record(&event(
        0,
        proto::What::SessionLog(proto::SessionLog { status: 1 }),
    )));
    out
}

/// Whether TensorBoard reads `name` as an event file.
fn is_event_file(name: &str) -> bool {
    name.contains("tfevents")
}

/// The event files of `dir`, oldest name first (TensorBoard reads them in name order).
pub fn event_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    if !dir.is_dir() {
        return Ok(out);
    }
    for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        let path = entry?.path();
        if path
            .file_name()
            .is_some_and(|n| is_event_file(&n.to_string_lossy()))
        {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}

/// A new event file's name in `dir`: named by the time, after every name in `existing` (a
/// live TensorBoard moves on only to a later name).
fn new_file_name(existing: &[PathBuf]) -> String {
    let secs_of = |p: &PathBuf| {
        let name = p.file_name()?.to_string_lossy().into_owned();
        name.split('.').nth(3)?.parse::<u64>().ok()
    };
    let now = now() as u64;
    let after = existing
        .iter()
        .filter_map(secs_of)
        .max()
        .map_or(0, |s| s + 1);
    format!("events.out.tfevents.{:010}.bench", now.max(after))
}

/// Event files that a newer one replaces are emptied rather than deleted: a live TensorBoard
/// (its Python loader) reads a file by name and offset, and on a deleted file it fails on
/// every reload without ever moving on, while an empty one reads as ended and it goes on to the
/// newer file. One that is already empty (emptied a replacement ago, so the reader has moved
/// on) is deleted.
fn retire(files: &[PathBuf]) -> Result<()> {
    for p in files {
        let len = std::fs::metadata(p).map_or(0, |m| m.len());
        let done = if len == 0 {
            std::fs::remove_file(p)
        } else {
            OpenOptions::new()
                .write(true)
                .open(p)
                .and_then(|f| f.set_len(0))
        };
        done.with_context(|| format!("retiring the replaced event file {}", p.display()))?;
    }
    Ok(())
}

/// `bytes` into a new event file of `dir` that replaces the files `old`: written under a name
/// TensorBoard does not read, synced, renamed, and only then are the old ones retired.
pub fn replace_files(dir: &Path, old: &[PathBuf], bytes: &[u8]) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(new_file_name(old));
    let tmp = dir.join(".new-events.tmp");
    let mut f = File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_data())
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("renaming into {}", path.display()))?;
    retire(old)?;
    Ok(path)
}

/// A job's event file, open for appending.
pub struct JobBoard {
    path: PathBuf,
    file: File,
}

impl JobBoard {
    /// The board of job folder `job` of the run in `run_dir`: a fresh one when the job starts
    /// from scratch (`resumed_at` None), else its events through env step `resumed_at`.
    pub fn open(run_dir: &Path, job: &str, resumed_at: Option<u64>) -> Result<JobBoard> {
        let dir = run_dir.join(TREE).join(job);
        let files = event_files(&dir)?;
        // The newest file with events is the job's; any other is a retired one, or one that
        // a replacement cut short by a kill had not retired yet.
        let newest = files
            .iter()
            .rev()
            .find(|p| std::fs::metadata(p).is_ok_and(|m| m.len() > 0));
        let path = match (newest, resumed_at) {
            (Some(newest), Some(step)) => {
                let others: Vec<PathBuf> = files.iter().filter(|p| *p != newest).cloned().collect();
                keep_through(newest, step, &others)?
            }
            _ => replace_files(&dir, &files, &header())?,
        };
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(JobBoard { path, file })
    }

    /// One CSV row's values, as one event at its env step.
    pub fn row<R: Plotted>(&mut self, row: &R) -> Result<()> {
        self.write(&scalars(row.env_step(), &values(row)?))
    }

    /// An image under `tag` at `step`, as PNG.
    pub fn image(&mut self, tag: &str, step: u64, img: &image::RgbImage) -> Result<()> {
        let mut png = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .context("encoding a TensorBoard image")?;
        let image = proto::Image {
            height: img.height() as i32,
            width: img.width() as i32,
            colorspace: 3,
            encoded_image_string: png,
        };
        let value = vec![proto::Value {
            tag: tag.into(),
            kind: Some(proto::Kind::Image(image)),
        }];
        self.write(&event(step, proto::What::Summary(proto::Summary { value })))
    }

    fn write(&mut self, event: &proto::Event) -> Result<()> {
        self.file
            .write_all(&record(event))
            .with_context(|| format!("appending to {}", self.path.display()))
    }

    /// Forces the events to stable storage (before a checkpoint that keeps them).
    pub fn sync(&self) -> Result<()> {
        self.file
            .sync_data()
            .with_context(|| format!("syncing {}", self.path.display()))
    }
}

/// The event file `path` cut back to its events through env step `step` (and its whole
/// records): itself when it holds nothing more, else the new file that replaces it; the
/// `others` are retired either way.
fn keep_through(path: &Path, step: u64, others: &[PathBuf]) -> Result<PathBuf> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let all = events(&bytes);
    let kept = all
        .iter()
        .position(|(e, _)| e.step > step as i64)
        .unwrap_or(all.len());
    let kept_bytes = kept.checked_sub(1).map_or(0, |i| all[i].1);
    if kept_bytes == bytes.len() {
        let stale: Vec<PathBuf> = others
            .iter()
            .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.len() > 0))
            .cloned()
            .collect();
        retire(&stale)?;
        return Ok(path.to_path_buf());
    }
    let mut out = header();
    let mut start = 0;
    for (e, end) in &all[..kept] {
        let summary = matches!(e.what, Some(proto::What::Summary(_)));
        if summary {
            out.extend_from_slice(&bytes[start..*end]);
        }
        start = *end;
    }
    log::info!(
        "{}: {} event(s) and {} byte(s) after env step {step} dropped on resume, as the CSVs \
         are cut back",
        path.display(),
        all.len() - kept,
        bytes.len() - kept_bytes
    );
    let dir = path.parent().context("an event file has a folder")?;
    let mut old = others.to_vec();
    old.push(path.to_path_buf());
    replace_files(dir, &old, &out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar_row(step: u64, x: f64) -> EvalRow {
        EvalRow {
            env_step: step,
            episodes: 2,
            return_mean: x,
            return_std: 0.5,
            lateral_error_mean_m: 0.25,
            lateral_error_std_m: 0.0,
            completed: None,
            speed_mean_mps: Some(3.0),
            stalled: Some(0),
        }
    }

    /// The steps of the one event file of `dir` with events (the others are retired: empty).
    fn steps_in(dir: &Path) -> Vec<i64> {
        let files: Vec<PathBuf> = event_files(dir)
            .unwrap()
            .into_iter()
            .filter(|p| std::fs::metadata(p).unwrap().len() > 0)
            .collect();
        assert_eq!(files.len(), 1, "{files:?}");
        events(&std::fs::read(&files[0]).unwrap())
            .into_iter()
            .filter(|(e, _)| matches!(e.what, Some(proto::What::Summary(_))))
            .map(|(e, _)| e.step)
            .collect()
    }

    #[test]
    fn a_row_gives_its_csv_values_under_its_group_and_leaves_absent_ones_out() {
        let v = values(&scalar_row(300, 0.1)).unwrap();
        let tags: Vec<&str> = v.iter().map(|(t, _)| t.as_str()).collect();
        assert_eq!(
            tags,
            [
                "eval/episodes",
                "eval/return_mean",
                "eval/return_std",
                "eval/lateral_error_mean_m",
                "eval/lateral_error_std_m",
                "eval/speed_mean_mps",
                "eval/stalled"
            ]
        );
        assert_eq!(v[1].1, 0.1f64 as f32);
    }

    #[test]
    fn records_read_back_and_a_torn_or_corrupt_tail_ends_them() {
        let mut bytes = header();
        let one = record(&event(5, proto::What::FileVersion("x".into())));
        bytes.extend(&one);
        let whole = bytes.len();
        assert_eq!(events(&bytes).len(), 3);
        assert_eq!(events(&bytes).last().unwrap().1, whole);
        bytes.extend(&one[..one.len() - 3]);
        assert_eq!(events(&bytes).len(), 3, "a torn record is not read");
        bytes.truncate(whole);
        bytes[whole - 1] ^= 1;
        assert_eq!(events(&bytes).len(), 2, "a corrupt record is not read");
    }

    #[test]
    fn a_resumed_board_keeps_the_events_through_its_checkpoint_only() {
        let run = tempfile::tempdir().unwrap();
        let dir = run.path().join(TREE).join("lvm/seed-0");
        let mut b = JobBoard::open(run.path(), "lvm/seed-0", None).unwrap();
        for s in [100, 200, 300] {
            b.row(&scalar_row(s, s as f64)).unwrap();
        }
        drop(b);
        // Nothing after the checkpoint: appended to in place.
        let before = event_files(&dir).unwrap();
        let mut b = JobBoard::open(run.path(), "lvm/seed-0", Some(300)).unwrap();
        assert_eq!(event_files(&dir).unwrap(), before);
        b.row(&scalar_row(400, 4.0)).unwrap();
        // A torn event at the end, as a kill leaves it.
        let mut f = OpenOptions::new().append(true).open(&before[0]).unwrap();
        f.write_all(&record(&event(9, proto::What::FileVersion("torn".into())))[..7])
            .unwrap();
        drop((b, f));
        assert_eq!(steps_in(&dir), [100, 200, 300, 400]);
        // Resumed at 200: 300, 400 and the torn bytes go; the kept events are in a new file.
        let mut b = JobBoard::open(run.path(), "lvm/seed-0", Some(200)).unwrap();
        b.row(&scalar_row(250, 2.5)).unwrap();
        assert_eq!(steps_in(&dir), [100, 200, 250]);
        let after = event_files(&dir).unwrap();
        assert_eq!(
            after.len(),
            2,
            "the replaced file is kept, empty: {after:?}"
        );
        assert_eq!(
            (&after[0], std::fs::metadata(&after[0]).unwrap().len()),
            (&before[0], 0)
        );
        // From scratch: nothing is kept; the file emptied before is now deleted.
        JobBoard::open(run.path(), "lvm/seed-0", None).unwrap();
        assert_eq!(steps_in(&dir), Vec::<i64>::new());
        assert_eq!(event_files(&dir).unwrap().len(), 2);
        assert!(!before[0].exists());
    }
}
