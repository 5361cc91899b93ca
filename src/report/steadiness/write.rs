//! The steadiness section of `summary.md` (the measures with their CIs, the paired
//! comparisons with their p-values, and one sentence per measure made from those figures)
//! and `steadiness.csv`.

use super::super::interim::Interim;
use super::super::stats;
use super::super::summary::fmt;
use super::{paired, Comparison, Estimate, LabelSteadiness, Measure, ScenarioSteadiness, Window};
use crate::records::{self, Record};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

impl Measure {
    /// The column heading in both tables.
    fn heading(self) -> &'static str {
        match self {
            Measure::LateStd => "late return std",
            Measure::StdOverMean => "late std ÷ late mean return",
            Measure::DropsAll => "drops, all",
            Measure::DropsSecondHalf => "drops, second half",
            Measure::DropsLastQuarter => "drops, last quarter",
            Measure::LateCompletion => "late episodes completed",
        }
    }

    /// Decimals of a value of the measure (a mean over seeds).
    fn digits(self) -> usize {
        match self {
            Measure::LateStd => 1,
            Measure::StdOverMean => 3,
            Measure::LateCompletion => 1,
            _ => 2,
        }
    }

    /// A value as the tables show it: completion as a percentage.
    fn shown(self, x: f64) -> String {
        let x = if self == Measure::LateCompletion {
            100.0 * x
        } else {
            x
        };
        fmt(x, self.digits())
    }

    fn window(self) -> Option<usize> {
        match self {
            Measure::DropsAll => Some(0),
            Measure::DropsSecondHalf => Some(1),
            Measure::DropsLastQuarter => Some(2),
            _ => None,
        }
    }
}

fn estimate_text(m: Measure, e: &Estimate) -> String {
    format!(
        "{} [{}, {}]",
        m.shown(e.mean),
        m.shown(e.ci.0),
        m.shown(e.ci.1)
    )
}

/// A label's cell for `m` in the measures table.
fn measure_cell(l: &LabelSteadiness, m: Measure) -> String {
    let e = l.estimate(m);
    if let Some(w) = m.window() {
        return format!("{} ({} per seed)", l.total_drops(w), estimate_text(m, e));
    }
    if m == Measure::LateCompletion {
        return match l.late_completed() {
            Some((c, n)) => format!("{c}/{n}: {} %", estimate_text(m, e)),
            None => "–".into(),
        };
    }
    estimate_text(m, e)
}

fn p_text(p: f64) -> String {
    if p.is_finite() && p < 0.001 {
        "< 0.001".into()
    } else {
        fmt(p, 3)
    }
}

/// A comparison's cell: seeds `a` is steadier on – seeds `b` is, the ties, the sign test's p.
fn comparison_cell(c: &Comparison) -> String {
    let tied = match c.tied {
        0 => String::new(),
        t => format!(", {t} tied"),
    };
    format!(
        "{}–{}{tied}, p {}",
        c.a_steadier,
        c.b_steadier,
        p_text(c.sign_test_p)
    )
}

/// The whole section, for every scenario; `steps`: the jobs' length.
pub fn markdown(scenarios: &[ScenarioSteadiness], steps: u64, interim: &Interim) -> String {
    let mut md = String::new();
    // Writing into a String cannot fail.
    let _ = write_section(&mut md, scenarios, steps, interim);
    md
}

fn write_section(
    md: &mut String,
    scenarios: &[ScenarioSteadiness],
    steps: u64,
    interim: &Interim,
) -> std::fmt::Result {
    writeln!(md, "## Steadiness\n")?;
    writeln!(
        md,
        "The paper's claim measured several ways, each per seed from its `eval.csv`, then \
         the mean over seeds with a 95 % percentile bootstrap CI over seeds ({} resamples, \
         fixed seeds). *Late* is the last quarter of the run: the evaluations at or after {} \
         env steps. *Late return std*: the sample std of a seed's late evaluation returns; \
         *÷ late mean return*: that std over their mean. *Drops*: consecutive evaluations \
         whose return falls by more than {} % of the earlier one, in the whole run, in its \
         second half (the later evaluation at or after {} env steps) and in its last quarter; \
         the total over seeds, then the mean per seed. *Late episodes completed*: over every \
         seed's late evaluations, then the mean of the seeds' rates. Lower is steadier, except \
         for completion. `steadiness.csv` holds every figure, each seed's among them.\n",
        stats::BOOTSTRAP_REPS,
        Window::late_from(steps),
        fmt(100.0 * super::DROP_FRACTION, 0),
        steps.div_ceil(2),
    )?;
    write_measures(md, scenarios, interim)?;
    if scenarios.iter().all(|sc| sc.labels.len() < 2) {
        return writeln!(md);
    }
    writeln!(
        md,
        "\nEvery two of them, seed by seed on the seeds both have (the same seed trains on the \
         same episode seeds): on how many seeds the first is the steadier – on how many the \
         second is, the seeds where they are level, and the two-sided exact sign test's p on \
         the seeds not level. With n such seeds no p can be below 2/2^n ({}). \
         `steadiness.csv` adds the mean difference and a paired permutation test's p (every \
         sign flip of the differences up to {} seeds).\n",
        p_floors(scenarios),
        paired::EXACT_UP_TO,
    )?;
    write_comparisons(md, scenarios)?;
    writeln!(md, "\nIn words, from the figures above:\n")?;
    for sc in scenarios.iter().filter(|sc| sc.labels.len() >= 2) {
        for m in Measure::ALL {
            writeln!(md, "- {}", sentence(sc, m))?;
        }
    }
    writeln!(md)
}

/// The smallest sign-test p of each number of shared seeds the comparisons have.
fn p_floors(scenarios: &[ScenarioSteadiness]) -> String {
    let mut counts: Vec<usize> = scenarios
        .iter()
        .flat_map(|sc| sc.comparisons.iter().map(|c| c.seeds))
        .filter(|n| *n > 0)
        .collect();
    counts.sort_unstable();
    counts.dedup();
    let floors: Vec<String> = counts
        .iter()
        .map(|n| format!("{} for {n}", p_text(paired::sign_test_p(*n as u64, 0))))
        .collect();
    floors.join(", ")
}

fn write_measures(
    md: &mut String,
    scenarios: &[ScenarioSteadiness],
    interim: &Interim,
) -> std::fmt::Result {
    let headings: Vec<&str> = Measure::ALL.iter().map(|m| m.heading()).collect();
    writeln!(
        md,
        "| scenario | algorithm | seeds | {} |",
        headings.join(" | ")
    )?;
    writeln!(md, "|---|---|---|{}", "---|".repeat(headings.len()))?;
    for sc in scenarios {
        for l in &sc.labels {
            let cells: Vec<String> = Measure::ALL.iter().map(|m| measure_cell(l, *m)).collect();
            writeln!(
                md,
                "| {} | {}{} | {} | {} |",
                sc.scenario,
                l.label,
                interim.group_mark(&sc.scenario, &l.label),
                l.seeds.len(),
                cells.join(" | ")
            )?;
        }
    }
    Ok(())
}

fn write_comparisons(md: &mut String, scenarios: &[ScenarioSteadiness]) -> std::fmt::Result {
    let headings: Vec<&str> = Measure::ALL.iter().map(|m| m.heading()).collect();
    writeln!(
        md,
        "| scenario | algorithm | against | seeds | {} |",
        headings.join(" | ")
    )?;
    writeln!(md, "|---|---|---|---|{}", "---|".repeat(headings.len()))?;
    for sc in scenarios {
        for pair in sc.comparisons.chunks(Measure::ALL.len()) {
            let first = &pair[0];
            let cells: Vec<String> = pair.iter().map(comparison_cell).collect();
            writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                sc.scenario,
                first.a,
                first.b,
                first.seeds,
                cells.join(" | ")
            )?;
        }
    }
    Ok(())
}

/// Which label is the steadiest on `m`, by how much against the next, whether their CIs
/// overlap, and how the two compare seed by seed.
fn sentence(sc: &ScenarioSteadiness, m: Measure) -> String {
    let mut ranked: Vec<&LabelSteadiness> = sc
        .labels
        .iter()
        .filter(|l| l.estimate(m).mean.is_finite())
        .collect();
    let key = |l: &LabelSteadiness| {
        let v = l.estimate(m).mean;
        if m.lower_is_steadier() {
            v
        } else {
            -v
        }
    };
    ranked.sort_by(|a, b| key(a).total_cmp(&key(b)));
    let unit = if m == Measure::LateCompletion {
        " %"
    } else {
        ""
    };
    let title = format!(
        "**{}** (`{}`, {} is steadier)",
        m.heading(),
        sc.scenario,
        if m.lower_is_steadier() {
            "lower"
        } else {
            "higher"
        }
    );
    let [best, next, ..] = ranked[..] else {
        return format!("{title}: fewer than two algorithms have a value; nothing to compare.");
    };
    let values: Vec<String> = ranked
        .iter()
        .map(|l| format!("`{}` {}{unit}", l.label, estimate_text(m, l.estimate(m))))
        .collect();
    let (b, n) = (best.estimate(m), next.estimate(m));
    let gap = (b.mean - n.mean).abs();
    let by = if gap == 0.0 {
        format!("`{}` and `{}` are level", best.label, next.label)
    } else {
        let how = match m {
            Measure::LateStd | Measure::StdOverMean => format!(
                "{} ({} %) lower",
                m.shown(gap),
                fmt(100.0 * gap / n.mean, 0)
            ),
            Measure::LateCompletion => format!("{} percentage points higher", m.shown(gap)),
            _ => format!("{} fewer per seed", m.shown(gap)),
        };
        format!(
            "`{}` is the steadiest, {how} than the next, `{}`",
            best.label, next.label
        )
    };
    let overlap = if b.ci.0 <= n.ci.1 && n.ci.0 <= b.ci.1 {
        "overlap"
    } else {
        "do not overlap"
    };
    let pairs = sc
        .comparison(&best.label, &next.label, m)
        .map_or(String::new(), |c| {
            let (w, l) = if c.a == best.label {
                (c.a_steadier, c.b_steadier)
            } else {
                (c.b_steadier, c.a_steadier)
            };
            let level = match c.tied {
                0 => String::new(),
                t => format!(", level on {t}"),
            };
            format!(
                "; seed by seed `{}` is the steadier on {w} of {} seeds, `{}` on {l}{level} (sign \
             test p {}, permutation p {})",
                best.label,
                c.seeds,
                next.label,
                p_text(c.sign_test_p),
                p_text(c.permutation_p)
            )
        });
    format!(
        "{title}: {}. {by}; their 95 % CIs {overlap}{pairs}.",
        values.join(", ")
    )
}

/// One row of `steadiness.csv`: a label's measure across seeds (`seed` and `against` empty),
/// one seed's value (`seed` set), or a comparison of two labels (`against` set: `value` is
/// the mean of `algo` minus `against` over the seeds both have).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteadinessRow {
    pub scenario: String,
    pub algo: String,
    pub seed: Option<u64>,
    pub against: Option<String>,
    pub measure: String,
    pub seeds: Option<u64>,
    #[serde(default, serialize_with = "records::opt_num")]
    pub value: Option<f64>,
    #[serde(default, serialize_with = "records::opt_num")]
    pub ci_low: Option<f64>,
    #[serde(default, serialize_with = "records::opt_num")]
    pub ci_high: Option<f64>,
    /// Drops counted, or late episodes completed.
    pub total: Option<u64>,
    /// Late episodes evaluated (completion).
    pub of: Option<u64>,
    /// Seeds on which `algo` is the steadier, `against` is, and neither.
    pub steadier: Option<u64>,
    pub less_steady: Option<u64>,
    pub tied: Option<u64>,
    #[serde(default, serialize_with = "records::opt_num")]
    pub sign_test_p: Option<f64>,
    #[serde(default, serialize_with = "records::opt_num")]
    pub permutation_p: Option<f64>,
}
impl Record for SteadinessRow {}

fn finite(x: f64) -> Option<f64> {
    Some(x).filter(|x| x.is_finite())
}

impl SteadinessRow {
    fn blank(scenario: &str, algo: &str, m: Measure) -> SteadinessRow {
        SteadinessRow {
            scenario: scenario.into(),
            algo: algo.into(),
            seed: None,
            against: None,
            measure: m.csv_name().into(),
            seeds: None,
            value: None,
            ci_low: None,
            ci_high: None,
            total: None,
            of: None,
            steadier: None,
            less_steady: None,
            tied: None,
            sign_test_p: None,
            permutation_p: None,
        }
    }
}

/// A label's rows: each measure across seeds, then each seed's.
fn label_rows(scenario: &str, l: &LabelSteadiness, rows: &mut Vec<SteadinessRow>) {
    for m in Measure::ALL {
        let e = l.estimate(m);
        let (total, of) = match (m.window(), l.late_completed()) {
            (Some(w), _) => (Some(l.total_drops(w)), None),
            (None, Some((c, n))) if m == Measure::LateCompletion => (Some(c), Some(n)),
            _ => (None, None),
        };
        rows.push(SteadinessRow {
            seeds: Some(e.seeds as u64),
            value: finite(e.mean),
            ci_low: finite(e.ci.0),
            ci_high: finite(e.ci.1),
            total,
            of,
            ..SteadinessRow::blank(scenario, &l.label, m)
        });
    }
    for s in &l.seeds {
        for m in Measure::ALL {
            let (total, of) = match (m.window(), s.late_completed) {
                (Some(w), _) => (Some(s.drops[w]), None),
                (None, Some((c, n))) if m == Measure::LateCompletion => (Some(c), Some(n)),
                _ => (None, None),
            };
            rows.push(SteadinessRow {
                seed: Some(s.seed),
                value: finite(m.of(s)),
                total,
                of,
                ..SteadinessRow::blank(scenario, &l.label, m)
            });
        }
    }
}

pub fn csv(scenarios: &[ScenarioSteadiness]) -> anyhow::Result<String> {
    let mut rows = Vec::new();
    for sc in scenarios {
        for l in &sc.labels {
            label_rows(&sc.scenario, l, &mut rows);
        }
        for c in &sc.comparisons {
            rows.push(SteadinessRow {
                against: Some(c.b.clone()),
                seeds: Some(c.seeds as u64),
                value: finite(c.mean_difference),
                steadier: Some(c.a_steadier),
                less_steady: Some(c.b_steadier),
                tied: Some(c.tied),
                sign_test_p: finite(c.sign_test_p),
                permutation_p: finite(c.permutation_p),
                ..SteadinessRow::blank(&sc.scenario, &c.a, c.measure)
            });
        }
    }
    records::text(&rows)
}

#[cfg(test)]
mod tests {
    use super::super::super::group::tests::{group_of, point};
    use super::super::super::group::Groups;
    use super::super::analyse;
    use super::*;

    /// Two labels of three seeds on a 400-step run: `a`'s late returns 100 and 110 on every
    /// seed (std √50), `b`'s 100 and 120 (std √200), so `a` is steadier on all three; `b`
    /// drops from 100 to 50 on seed 0 at step 200 (in the first half).
    fn two_labels() -> Vec<ScenarioSteadiness> {
        let seed = |late: f64, early: f64, completed| {
            vec![
                point(100, 100.0, Some(0)),
                point(200, early, Some(0)),
                point(300, 100.0, Some(completed)),
                point(400, late, Some(completed)),
            ]
        };
        let mut a = group_of(vec![seed(110.0, 100.0, 20); 3]);
        let mut b = group_of(vec![
            seed(120.0, 50.0, 10),
            seed(120.0, 100.0, 10),
            seed(120.0, 100.0, 10),
        ]);
        a.label = "a".into();
        b.label = "b".into();
        let mut groups = Groups::new();
        groups.insert(("ring".into(), "a".into()), a);
        groups.insert(("ring".into(), "b".into()), b);
        analyse(&groups, 400)
    }

    #[test]
    fn the_section_says_which_is_steadier_and_by_how_much_from_the_figures() {
        let md = markdown(&two_labels(), 400, &Interim::none());
        // √200 − √50 = √50 = 7.07..., half of b's 14.14.
        assert!(
            md.contains(
                "- **late return std** (`ring`, lower is steadier): `a` 7.1 [7.1, 7.1], `b` \
                 14.1 [14.1, 14.1]. `a` is the steadiest, 7.1 (50 %) lower than the next, `b`; \
                 their 95 % CIs do not overlap; seed by seed `a` is the steadier on 3 of 3 \
                 seeds, `b` on 0 (sign test p 0.250, permutation p 0.250)."
            ),
            "{md}"
        );
        assert!(
            md.contains(
                "| ring | a | b | 3 | 3–0, p 0.250 | 3–0, p 0.250 | 1–0, 2 tied, p 1.000 |"
            ),
            "{md}"
        );
        assert!(md.contains("| ring | b | 3 | 14.1 [14.1, 14.1] |"), "{md}");
        assert!(
            md.contains("| 1 (0.33 [0.00, 1.00] per seed) | 0 (0.00 [0.00, 0.00] per seed) |"),
            "{md}"
        );
        assert!(md.contains("| 60/120: 50.0 [50.0, 50.0] % |"), "{md}");
        assert!(
            md.contains("`a` is the steadiest, 50.0 percentage points higher than the next"),
            "{md}"
        );
        assert!(
            md.contains("no p can be below 2/2^n (0.250 for 3)."),
            "{md}"
        );
    }

    #[test]
    fn steadiness_csv_holds_the_measures_each_seed_and_the_pairs() {
        let text = csv(&two_labels()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        // Per label: 6 measures across seeds + 3 seeds × 6; then 6 comparisons.
        assert_eq!(lines.len(), 1 + 2 * (6 + 18) + 6, "{text}");
        assert_eq!(
            lines[0],
            "scenario,algo,seed,against,measure,seeds,value,ci_low,ci_high,total,of,steadier,\
             less_steady,tied,sign_test_p,permutation_p"
        );
        assert!(
            text.contains("\nring,b,,,drops_all,3,0.3333333333333333,0,1,1,,,,,,\n"),
            "{text}"
        );
        assert!(
            text.contains("\nring,b,0,,drops_all,,1,,,1,,,,,,\n"),
            "{text}"
        );
        assert!(
            text.contains("\nring,a,,,late_completion_rate,3,1,1,1,120,120,,,,,\n"),
            "{text}"
        );
        assert!(
            text.contains("\nring,a,,b,late_completion_rate,3,0.5,,,,,3,0,0,0.25,0.25\n"),
            "{text}"
        );
    }
}
