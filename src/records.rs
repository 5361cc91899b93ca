//! Every CSV row the project writes or reads, as a serde struct: one definition per file for
//! its columns, its writer and its readers (`results/README.md` lists the columns).
//!
//! Formats that files already on disk fix, and that these definitions keep:
//! - floats in Rust's shortest round-trip form (`{}`: `1`, `0.25`, `NaN`), not the csv
//!   crate's own (`1.0`), so equal values give equal text and runs compare byte for byte;
//! - an absent value (a metric an algorithm lacks) is an empty field, never invented;
//! - columns are only ever appended: readers take the appended ones as `Option`, so files
//!   written before a column existed still read.

use anyhow::{bail, Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::path::Path;

/// A CSV row type: its columns come from its own field names.
pub trait Record: Serialize + DeserializeOwned {
    /// The header, in field order.
    fn columns() -> &'static [&'static str] {
        field_names::<Self>()
    }
}

/// One row of `curve.csv`: a finished training episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    /// Env steps taken in training when the episode ended (action repeats counted).
    pub env_step: u64,
    /// Seconds of training so far, across resumes (the one wall-clock column).
    #[serde(serialize_with = "num")]
    pub wall_time_s: f64,
    pub episode: u64,
    #[serde(rename = "return", serialize_with = "num")]
    pub episode_return: f64,
    pub length: u64,
    #[serde(serialize_with = "num")]
    pub mean_abs_lateral_error_m: f64,
    /// Ended by leaving the road, a collision or the stall rule (1), or by the time limit (0).
    #[serde(with = "zero_one")]
    pub terminated: bool,
}
impl Record for CurveRow {}

/// One row of `eval.csv` (one evaluation point), and the one row of `reeval.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    pub env_step: u64,
    pub episodes: u64,
    #[serde(serialize_with = "num")]
    pub return_mean: f64,
    #[serde(serialize_with = "num")]
    pub return_std: f64,
    #[serde(serialize_with = "num")]
    pub lateral_error_mean_m: f64,
    #[serde(serialize_with = "num")]
    pub lateral_error_std_m: f64,
    /// Episodes that reached the time limit without leaving the road or hitting anything
    /// (the "drives whole episodes" count). Appended; `None` in older files.
    #[serde(default)]
    pub completed: Option<u64>,
    /// The mean over episodes of each one's mean forward speed (a car parked in its lane
    /// completes too). Appended; `None` in older files.
    #[serde(default, serialize_with = "opt_num")]
    pub speed_mean_mps: Option<f64>,
    /// Of the unfinished episodes, those the stall rule ended (the rest left the road or hit
    /// something), so a slow policy's failures read apart from a careless one's. Appended;
    /// `None` in older files.
    #[serde(default)]
    pub stalled: Option<u64>,
}
impl Record for EvalRow {}

/// `train.csv`'s row from the agents' one list of metric names.
macro_rules! define_train_row {
    ($($name:ident),* $(,)?) => {
        /// One row of `train.csv`: the mean of each metric over the updates since the last
        /// row (empty where no update produced it).
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        pub struct TrainRow {
            /// Gradient updates so far (pretraining included).
            pub update: u64,
            pub env_step: u64,
            $(
                #[serde(default, serialize_with = "opt_num")]
                pub $name: Option<f64>,
            )*
        }

        impl TrainRow {
            /// A row of metric values in `agents::Metrics::COLUMNS` order.
            pub fn new(
                update: u64,
                env_step: u64,
                values: [Option<f64>; agents::metrics::COUNT],
            ) -> TrainRow {
                let [$($name),*] = values;
                TrainRow { update, env_step, $($name),* }
            }
        }
    };
}
agents::with_metric_names!(define_train_row);
impl Record for TrainRow {}

/// How an evaluation episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndedBy {
    TimeLimit,
    Stall,
    RoadEdgeOrCollision,
}

/// One row of `reeval-episodes.csv`: one evaluation episode, in evaluation-seed order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    pub episode: u64,
    pub length: u64,
    #[serde(rename = "return", serialize_with = "num")]
    pub episode_return: f64,
    #[serde(serialize_with = "num")]
    pub lateral_error_mean_m: f64,
    #[serde(serialize_with = "num")]
    pub speed_mean_mps: f64,
    /// The episode's start time of day (h), which sets its light.
    #[serde(serialize_with = "num")]
    pub start_hour: f64,
    pub ended_by: EndedBy,
}
impl Record for EpisodeRow {}

/// What a `summary.csv` row measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SummaryMetric {
    FinalReturn,
    #[serde(rename = "final_lateral_error_m")]
    FinalLateralError,
    LateReturnStd,
    EnvStepsPerS,
    UpdatesPerS,
}

/// One row of `summary.csv`: one metric of one algorithm, `--variant` or reference policy on
/// one scenario, across seeds. Fields a row does not have are empty.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    pub scenario: String,
    /// An algorithm, a variant's name (`lvm-one-critic`), or a reference policy
    /// (`lane-follow-controller`, `random-policy`).
    pub algo: String,
    pub metric: SummaryMetric,
    pub seeds: Option<u64>,
    #[serde(serialize_with = "num")]
    pub mean: f64,
    #[serde(default, serialize_with = "opt_num")]
    pub std: Option<f64>,
    #[serde(default, serialize_with = "opt_num")]
    pub iqm: Option<f64>,
    #[serde(default, serialize_with = "opt_num")]
    pub iqm_ci_low: Option<f64>,
    #[serde(default, serialize_with = "opt_num")]
    pub iqm_ci_high: Option<f64>,
    #[serde(default, serialize_with = "opt_num")]
    pub mean_ci_low: Option<f64>,
    #[serde(default, serialize_with = "opt_num")]
    pub mean_ci_high: Option<f64>,
    #[serde(default, serialize_with = "opt_num")]
    pub threshold: Option<f64>,
    #[serde(default)]
    pub seeds_reaching_threshold: Option<u64>,
    #[serde(default, serialize_with = "opt_num")]
    pub median_steps_to_threshold: Option<f64>,
}
impl Record for SummaryRow {}

/// A float as the CSVs write it: Rust's shortest round-trip form (see the module comment).
pub fn num<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(x)
}

/// An optional float: empty when absent.
pub fn opt_num<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match x {
        Some(x) => s.collect_str(x),
        None => s.serialize_none(),
    }
}

/// A flag written as `0` or `1`.
mod zero_one {
    use super::*;

    pub fn serialize<S: Serializer>(x: &bool, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(u8::from(*x))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        match u8::deserialize(d)? {
            0 => Ok(false),
            1 => Ok(true),
            n => Err(serde::de::Error::custom(format!("{n} is not 0 or 1"))),
        }
    }
}

/// The text of one row, newline included: the bytes [`crate::run::job::csv_log::CsvLog`] appends
/// in one write.
pub fn line<R: Record>(row: &R) -> Result<String> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    w.serialize(row).context("formatting a CSV row")?;
    let bytes = w.into_inner().context("formatting a CSV row")?;
    Ok(String::from_utf8(bytes).expect("CSV rows of numbers and names are UTF-8"))
}

/// The header line, newline included.
pub fn header<R: Record>() -> String {
    format!("{}\n", R::columns().join(","))
}

/// A whole file: header and rows.
pub fn text<R: Record>(rows: &[R]) -> Result<String> {
    let mut out = header::<R>();
    for r in rows {
        out.push_str(&line(r)?);
    }
    Ok(out)
}

/// A NaN or ±inf read from a CSV: the report says where, since it cannot summarise it.
#[derive(Clone, Debug, PartialEq)]
pub struct NonFinite {
    pub file: String,
    pub column: String,
    /// 1-based line numbers (the header is line 1).
    pub lines: Vec<u64>,
}

impl std::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let lines: Vec<String> = self.lines.iter().map(u64::to_string).collect();
        write!(
            f,
            "{}: column `{}` is not a finite number (NaN or ±inf) on line{} {}",
            self.file,
            self.column,
            if self.lines.len() == 1 { "" } else { "s" },
            lines.join(", ")
        )
    }
}

/// The rows of a CSV file, read by column name (extra columns are ignored, absent appended
/// ones read as `None`), and the non-finite numbers found in it.
pub struct Table<R> {
    pub rows: Vec<R>,
    pub non_finite: Vec<NonFinite>,
}

/// Reads `path` as rows of `R`. Errors name the file, the line and the reason; a last line
/// without its newline is torn (the writer ends every row with one) and refused, since half
/// a number must not be summarised as a number.
pub fn read<R: Record>(path: &Path) -> Result<Table<R>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    if text.is_empty() {
        bail!("{} is empty", path.display());
    }
    if !text.ends_with('\n') {
        bail!(
            "{} line {}: torn last line (no newline at the end); resume the run with \
             `bench run ... --resume` to cut it back, or delete that line",
            path.display(),
            text.lines().count()
        );
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .with_context(|| format!("{} line 1: unreadable header", path.display()))?
        .clone();
    let mut rows = Vec::new();
    let mut bad: Vec<NonFinite> = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| located(path, e))?;
        let line = record.position().map_or(0, |p| p.line());
        for (column, field) in header.iter().zip(record.iter()) {
            if field.parse::<f64>().is_ok_and(|x| !x.is_finite()) {
                match bad.iter_mut().find(|b| b.column == column) {
                    Some(b) => b.lines.push(line),
                    None => bad.push(NonFinite {
                        file: path.display().to_string(),
                        column: column.to_string(),
                        lines: vec![line],
                    }),
                }
            }
        }
        let row: R = record
            .deserialize(Some(&header))
            .map_err(|e| located(path, e))?;
        rows.push(row);
    }
    Ok(Table {
        rows,
        non_finite: bad,
    })
}

/// A csv error as "FILE line N: reason".
fn located(path: &Path, e: csv::Error) -> anyhow::Error {
    let line = e.position().map(|p| p.line());
    let reason = match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("{len} fields, header has {expected_len}"),
        csv::ErrorKind::Deserialize { err, .. } => match err.field() {
            Some(i) => format!("field {}: {}", i + 1, err.kind()),
            None => err.kind().to_string(),
        },
        _ => e.to_string(),
    };
    match line {
        Some(n) => anyhow::anyhow!("{} line {n}: {reason}", path.display()),
        None => anyhow::anyhow!("{}: {reason}", path.display()),
    }
}

/// The field names of a struct, read from its `Deserialize` impl: a deserializer that only
/// records the names serde asks it for. Called once per type (the names are `'static`).
fn field_names<R: DeserializeOwned>() -> &'static [&'static str] {
    struct Names(Option<&'static [&'static str]>);
    impl<'de> Deserializer<'de> for &mut Names {
        type Error = serde::de::value::Error;
        fn deserialize_any<V: serde::de::Visitor<'de>>(
            self,
            _: V,
        ) -> Result<V::Value, Self::Error> {
            Err(serde::de::Error::custom("a record is a struct"))
        }
        fn deserialize_struct<V: serde::de::Visitor<'de>>(
            self,
            _name: &'static str,
            fields: &'static [&'static str],
            _visitor: V,
        ) -> Result<V::Value, Self::Error> {
            self.0 = Some(fields);
            Err(serde::de::Error::custom("names recorded"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
            byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
            identifier ignored_any
        }
    }
    let mut names = Names(None);
    let _ = R::deserialize(&mut names);
    names
        .0
        .expect("a Record derives Deserialize for a struct with named fields")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval_row() -> EvalRow {
        EvalRow {
            env_step: 200,
            episodes: 2,
            return_mean: 12.5,
            return_std: 0.0,
            lateral_error_mean_m: 1.0,
            lateral_error_std_m: 0.1 + 0.2,
            completed: Some(1),
            speed_mean_mps: Some(5.0),
            stalled: Some(0),
        }
    }

    #[test]
    fn headers_are_the_documented_columns() {
        assert_eq!(
            header::<CurveRow>(),
            "env_step,wall_time_s,episode,return,length,mean_abs_lateral_error_m,terminated\n"
        );
        assert_eq!(
            header::<EvalRow>(),
            "env_step,episodes,return_mean,return_std,lateral_error_mean_m,lateral_error_std_m,\
             completed,speed_mean_mps,stalled\n"
        );
        assert_eq!(
            header::<TrainRow>(),
            "update,env_step,loss_model,loss_recon,loss_reward,loss_kl,loss_actor,\
             loss_critic1,loss_critic2,value_mean,entropy\n"
        );
        assert_eq!(
            header::<SummaryRow>(),
            "scenario,algo,metric,seeds,mean,std,iqm,iqm_ci_low,iqm_ci_high,mean_ci_low,\
             mean_ci_high,threshold,seeds_reaching_threshold,median_steps_to_threshold\n"
        );
        assert_eq!(
            header::<EpisodeRow>(),
            "episode,length,return,lateral_error_mean_m,speed_mean_mps,start_hour,ended_by\n"
        );
    }

    #[test]
    fn floats_keep_the_shortest_round_trip_form_and_absent_values_stay_empty() {
        // The csv crate alone would write `12.5,0.0,1.0,...`: whole floats keep no `.0`.
        assert_eq!(
            line(&eval_row()).unwrap(),
            "200,2,12.5,0,1,0.30000000000000004,1,5,0\n"
        );
        let train = TrainRow::new(
            7,
            100,
            [
                Some(1e-7),
                None,
                None,
                None,
                None,
                None,
                None,
                Some(-3.0),
                None,
            ],
        );
        assert_eq!(line(&train).unwrap(), "7,100,0.0000001,,,,,,,-3,\n");
        let curve = CurveRow {
            env_step: 60,
            wall_time_s: 1.5,
            episode: 0,
            episode_return: f64::NAN,
            length: 60,
            mean_abs_lateral_error_m: 1e21,
            terminated: true,
        };
        assert_eq!(
            line(&curve).unwrap(),
            "60,1.5,0,NaN,60,1000000000000000000000,1\n"
        );
    }

    #[test]
    fn rows_read_back_equal_and_older_files_without_appended_columns_still_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("eval.csv");
        std::fs::write(&path, text(&[eval_row()]).unwrap()).unwrap();
        let t = read::<EvalRow>(&path).unwrap();
        assert_eq!(t.rows, vec![eval_row()]);
        assert!(t.non_finite.is_empty());
        std::fs::write(
            &path,
            "env_step,episodes,return_mean,return_std,lateral_error_mean_m,lateral_error_std_m\n\
             100,2,0,0,1,0\n",
        )
        .unwrap();
        let old = read::<EvalRow>(&path).unwrap().rows;
        assert_eq!(old[0].completed, None);
        assert_eq!(old[0].speed_mean_mps, None);
        assert_eq!(old[0].lateral_error_mean_m, 1.0);
        let train = dir.path().join("train.csv");
        std::fs::write(&train, "update,env_step,loss_model\n3,10,\n").unwrap();
        let rows = read::<TrainRow>(&train).unwrap().rows;
        assert_eq!(
            rows,
            vec![TrainRow::new(3, 10, [None; agents::metrics::COUNT])]
        );
    }

    #[test]
    fn non_finite_numbers_are_reported_by_file_column_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("eval.csv");
        let mut rows = vec![eval_row(), eval_row(), eval_row()];
        rows[0].return_mean = f64::NAN;
        rows[2].return_mean = f64::INFINITY;
        rows[2].speed_mean_mps = Some(f64::NAN);
        std::fs::write(&path, text(&rows).unwrap()).unwrap();
        let t = read::<EvalRow>(&path).unwrap();
        assert_eq!(t.rows.len(), 3);
        assert!(t.rows[0].return_mean.is_nan());
        let columns: Vec<(&str, &[u64])> = t
            .non_finite
            .iter()
            .map(|b| (b.column.as_str(), b.lines.as_slice()))
            .collect();
        assert_eq!(
            columns,
            vec![("return_mean", &[2, 4][..]), ("speed_mean_mps", &[4][..])]
        );
        let text = t.non_finite[0].to_string();
        assert!(
            text.contains("eval.csv") && text.contains("`return_mean`") && text.contains("2, 4"),
            "{text}"
        );
    }

    #[test]
    fn torn_short_and_malformed_rows_are_errors_naming_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("eval.csv");
        let good = text(&[eval_row()]).unwrap();
        std::fs::write(&path, &good[..good.len() - 3]).unwrap();
        let e = read::<EvalRow>(&path).err().unwrap().to_string();
        assert!(e.contains("eval.csv line 2: torn last line"), "{e}");
        std::fs::write(&path, format!("{good}1,2,3\n")).unwrap();
        let e = read::<EvalRow>(&path).err().unwrap().to_string();
        assert!(e.contains("eval.csv line 3: 3 fields, header has 9"), "{e}");
        std::fs::write(&path, good.replace("12.5", "x")).unwrap();
        let e = format!("{:#}", read::<EvalRow>(&path).err().unwrap());
        assert!(e.contains("eval.csv line 2: field 3"), "{e}");
        std::fs::write(&path, "env_step,episodes\n1,2\n").unwrap();
        let e = format!("{:#}", read::<EvalRow>(&path).err().unwrap());
        assert!(e.contains("missing field `return_mean`"), "{e}");
    }
}
