//! `curves.png` and `curves.svg`: evaluation return and mean absolute lateral error against
//! env steps, one line per algorithm (mean over seeds) with its 95 % bootstrap CI band, and
//! the reference policies as dashed horizontal lines. One legend for every panel, in a strip
//! below them, so it never hides a curve: an algorithm keeps its colour in every panel. Tick
//! labels carry the decimals their step needs (`2000`, not `2000.0`). Text is drawn with an
//! embedded font (DejaVu Sans through ab_glyph), so no system fonts are needed.

use super::analysis::{Curve, ScenarioStats};
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One algorithm's curve: x, mean, CI low, CI high.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64, f64, f64)>,
}

pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// (label, y) horizontal reference lines.
    pub references: Vec<(String, f64)>,
}

pub(super) const FONT: &str = "sans-serif";
const SIZE: (u32, u32) = (1400, 600);
/// Height of the legend strip under the panels.
const LEGEND_H: u32 = 44;
/// Tick labels per axis at most (plotters' default, set explicitly because the label
/// decimals are chosen from the same ticks).
pub(super) const TICKS: usize = 11;
pub(super) const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

pub(super) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The embedded DejaVu Sans is a valid TrueType font.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

pub fn write_png(path: &Path, panels: &[Panel]) -> anyhow::Result<()> {
    register_font();
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    draw(&root, panels)?;
    root.present()
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

pub fn write_svg(path: &Path, panels: &[Panel]) -> anyhow::Result<()> {
    register_font();
    let root = SVGBackend::new(path, SIZE).into_drawing_area();
    draw(&root, panels)?;
    root.present()
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

/// The curves' panels: per scenario, the evaluation return and the mean absolute lateral
/// error, with the reference policies' figures as horizontal lines.
pub fn panels(scenarios: &[ScenarioStats]) -> Vec<Panel> {
    let mut panels = Vec::new();
    for sc in scenarios.iter().filter(|sc| !sc.algos.is_empty()) {
        let series = |f: fn(&super::analysis::AlgoStats) -> &Curve| {
            sc.algos
                .iter()
                .map(|a| Series {
                    label: a.label.clone(),
                    points: f(a).clone(),
                })
                .collect()
        };
        panels.push(Panel {
            title: format!("{}: evaluation return", sc.name),
            y_label: "return".into(),
            series: series(|a| &a.return_curve),
            references: sc
                .references
                .iter()
                .map(|r| (r.policy.label().to_string(), r.return_mean))
                .collect(),
        });
        panels.push(Panel {
            title: format!("{}: mean |lateral error|", sc.name),
            y_label: "m".into(),
            series: series(|a| &a.lateral_curve),
            references: sc
                .references
                .iter()
                .map(|r| (r.policy.label().to_string(), r.lateral_mean_m))
                .collect(),
        });
    }
    panels
}

/// What the legend lists: every series label (in order of first appearance, which also
/// picks its colour) and every reference label.
struct Legend {
    series: Vec<String>,
    references: Vec<String>,
}

impl Legend {
    fn of(panels: &[Panel]) -> Legend {
        let mut legend = Legend {
            series: Vec::new(),
            references: Vec::new(),
        };
        for p in panels {
            for s in &p.series {
                if !legend.series.contains(&s.label) {
                    legend.series.push(s.label.clone());
                }
            }
            for (r, _) in &p.references {
                if !legend.references.contains(r) {
                    legend.references.push(r.clone());
                }
            }
        }
        legend
    }

    fn colour(&self, label: &str) -> RGBColor {
        let i = self.series.iter().position(|l| l == label).unwrap_or(0);
        COLOURS[i % COLOURS.len()]
    }

    /// The first reference is drawn darker than the rest.
    fn grey(j: usize) -> RGBColor {
        if j == 0 {
            RGBColor(60, 60, 60)
        } else {
            RGBColor(150, 150, 150)
        }
    }
}

/// Decimals a tick label needs: the fewest that write every tick of the axis exactly (up
/// to float noise), the same for all of them.
pub(super) fn decimals(lo: f64, hi: f64) -> usize {
    let ticks = RangedCoordf64::from(lo..hi).key_points(TICKS);
    (0..=6)
        .find(|&d| {
            let scale = 10f64.powi(d as i32);
            ticks
                .iter()
                .all(|t| ((t * scale).round() / scale - t).abs() <= 1e-9 * t.abs().max(1.0))
        })
        .unwrap_or(6)
}

/// A tick label with `digits` decimals; never "-0".
pub(super) fn tick_label(x: f64, digits: usize) -> String {
    let text = format!("{x:.digits$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, panels: &[Panel]) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("plotting: {e:?}");
    root.fill(&WHITE).map_err(err)?;
    let (plots, strip) = root.split_vertically(SIZE.1 - LEGEND_H);
    let legend = Legend::of(panels);
    let areas = plots.split_evenly((1, panels.len().max(1)));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel, &legend)?;
    }
    draw_legend(&strip, &legend).map_err(err)
}

/// The data's x extent (from 0) and y extent, padded by 5 %.
fn extent(panel: &Panel) -> (f64, (f64, f64)) {
    let xs = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let ys = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().flat_map(|p| [p.1, p.2, p.3]))
        .chain(panel.references.iter().map(|r| r.1))
        .filter(|y| y.is_finite());
    let (x_max, (y_min, y_max)) = (
        xs.fold(1.0f64, f64::max),
        ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        }),
    );
    let y = if y_min.is_finite() && y_max > y_min {
        let pad = 0.05 * (y_max - y_min);
        (y_min - pad, y_max + pad)
    } else if y_min.is_finite() {
        (y_min - 1.0, y_min + 1.0)
    } else {
        (0.0, 1.0)
    };
    (x_max, y)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    legend: &Legend,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("plotting: {e:?}");
    let (x_max, (y_min, y_max)) = extent(panel);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 22))
        .margin(12)
        // Room for the last x tick's label, centred on the right edge.
        .margin_right(28)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, y_min..y_max)
        .map_err(err)?;
    let (xd, yd) = (decimals(0.0, x_max), decimals(y_min, y_max));
    let x_fmt = move |x: &f64| tick_label(*x, xd);
    let y_fmt = move |y: &f64| tick_label(*y, yd);
    chart
        .configure_mesh()
        .x_labels(TICKS)
        .y_labels(TICKS)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .x_desc("env steps")
        .y_desc(panel.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .draw()
        .map_err(err)?;
    for s in &panel.series {
        let colour = legend.colour(&s.label);
        let band: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|p| (p.0, p.3))
            .chain(s.points.iter().rev().map(|p| (p.0, p.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.2).filled(),
            )))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))
            .map_err(err)?;
    }
    for (label, y) in &panel.references {
        let j = legend
            .references
            .iter()
            .position(|r| r == label)
            .unwrap_or(0);
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, *y), (x_max, *y)],
                6,
                4,
                Legend::grey(j).stroke_width(1),
            ))
            .map_err(err)?;
    }
    Ok(())
}

/// One row of legend entries, centred in `strip`: a line sample (solid for a series, dashed
/// grey for a reference), then its label.
fn draw_legend<DB: DrawingBackend>(
    strip: &DrawingArea<DB, Shift>,
    legend: &Legend,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = TextStyle::from((FONT, 15).into_font());
    let entries: Vec<(&str, ShapeStyle, bool)> = legend
        .series
        .iter()
        .map(|l| (l.as_str(), legend.colour(l).stroke_width(2), false))
        .chain(
            legend
                .references
                .iter()
                .enumerate()
                .map(|(j, l)| (l.as_str(), Legend::grey(j).stroke_width(1), true)),
        )
        .collect();
    const SAMPLE: i32 = 26;
    const GAP: i32 = 28;
    let mut widths = Vec::new();
    for (label, _, _) in &entries {
        widths.push(strip.estimate_text_size(label, &font)?.0 as i32);
    }
    let total: i32 = widths.iter().map(|w| SAMPLE + 6 + w + GAP).sum::<i32>() - GAP;
    let (w, h) = strip.dim_in_pixel();
    let (mut x, y) = (((w as i32 - total) / 2).max(4), h as i32 / 2);
    for ((label, style, dashed), width) in entries.iter().zip(widths) {
        if *dashed {
            for k in (0..SAMPLE).step_by(10) {
                strip.draw(&PathElement::new(
                    vec![(x + k, y), (x + (k + 6).min(SAMPLE), y)],
                    *style,
                ))?;
            }
        } else {
            strip.draw(&PathElement::new(vec![(x, y), (x + SAMPLE, y)], *style))?;
        }
        strip.draw(&Text::new(
            label.to_string(),
            (x + SAMPLE + 6, y),
            font.pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
        x += SAMPLE + 6 + width + GAP;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(title: &str, labels: &[&str], x_max: f64) -> Panel {
        Panel {
            title: title.into(),
            y_label: "return".into(),
            series: labels
                .iter()
                .map(|l| Series {
                    label: l.to_string(),
                    points: vec![(0.0, 0.0, -1.0, 1.0), (x_max, 1000.0, 900.0, 1100.0)],
                })
                .collect(),
            references: vec![("lane-follow controller".into(), 980.0)],
        }
    }

    #[test]
    fn tick_labels_carry_only_the_decimals_their_step_needs() {
        assert_eq!(decimals(0.0, 20_000.0), 0);
        assert_eq!(tick_label(2000.0, decimals(0.0, 20_000.0)), "2000");
        assert_eq!(decimals(0.0, 2.6), 1);
        assert_eq!(decimals(0.1, 0.35), 2);
        assert_eq!(tick_label(-0.0001, 2), "0.00");
    }

    #[test]
    fn an_algorithm_keeps_its_colour_in_every_panel() {
        let panels = [
            panel("a", &["lvm", "slac"], 10.0),
            panel("b", &["dreamer", "slac"], 10.0),
        ];
        let legend = Legend::of(&panels);
        assert_eq!(legend.series, ["lvm", "slac", "dreamer"]);
        assert_eq!(legend.colour("slac"), COLOURS[1]);
        assert_eq!(legend.references, ["lane-follow controller"]);
    }

    /// Every `<text ... y="Y" ...>CONTENT</text>` of an SVG: (y, trimmed content).
    fn texts(svg: &str) -> Vec<(f64, String)> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let y = t.split(" y=\"").nth(1)?.split('"').next()?.parse().ok()?;
                let content = t.split_once('>')?.1.split("</text>").next()?.trim();
                Some((y, content.to_string()))
            })
            .collect()
    }

    #[test]
    fn the_legend_sits_below_the_axes_and_the_ticks_have_no_needless_decimals() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("curves.svg");
        write_svg(
            &path,
            &[panel(
                "ring: evaluation return",
                &["lvm", "dreamer"],
                20_000.0,
            )],
        )
        .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let texts = texts(&svg);
        let ys = |label: &str| -> Vec<f64> {
            texts.iter().filter(|t| t.1 == label).map(|t| t.0).collect()
        };
        let (axis, entry) = (ys("env steps"), ys("lvm"));
        assert!(axis.len() == 1 && entry.len() == 1, "{texts:?}");
        // Below the x axis's own description, so outside every panel's data.
        assert!(entry[0] > axis[0], "{entry:?} vs {axis:?}");
        let labels: Vec<&str> = texts.iter().map(|t| t.1.as_str()).collect();
        assert!(labels.contains(&"2000"), "x ticks: {labels:?}");
        assert!(labels.contains(&"1000"), "y ticks: {labels:?}");
        assert!(
            !labels.iter().any(|l| l.ends_with(".0")),
            "needless decimals: {labels:?}"
        );
    }
}
