//! `curves_per_seed.png`: one panel per (scenario, label), each seed's evaluation return
//! drawn thin beside the mean over seeds drawn thick, on one y range for every panel, so
//! that a mean hiding a collapsing seed, and spreads across algorithms, can be seen.

use super::analysis::ScenarioStats;
use super::group::Groups;
use super::plot::{decimals, register_font, tick_label, COLOURS, FONT, TICKS};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One panel: its title, each seed's (env step, return), and the mean curve.
pub struct SeedPanel {
    pub title: String,
    pub seeds: Vec<(u64, Vec<(f64, f64)>)>,
    pub mean: Vec<(f64, f64)>,
}

/// Panels per row at most.
const COLUMNS: usize = 4;
const PANEL: (u32, u32) = (420, 330);

/// The panels, in the report's order (scenario, then label), colour by position in it.
pub fn panels(groups: &Groups, scenarios: &[ScenarioStats]) -> Vec<SeedPanel> {
    groups
        .values()
        .map(|g| SeedPanel {
            title: if scenarios.len() > 1 {
                format!("{}: {}", g.scenario, g.label)
            } else {
                g.label.clone()
            },
            seeds: g
                .curves
                .iter()
                .map(|(seed, c)| {
                    let pts = c
                        .iter()
                        .map(|p| (p.env_step as f64, p.return_mean))
                        .collect();
                    (*seed, pts)
                })
                .collect(),
            mean: scenarios
                .iter()
                .filter(|sc| sc.name == g.scenario)
                .flat_map(|sc| sc.algos.iter().filter(|a| a.label == g.label))
                .flat_map(|a| a.return_curve.iter().map(|p| (p.0, p.1)))
                .collect(),
        })
        .collect()
}

/// The grid's (columns, rows) for `n` panels.
pub fn grid(n: usize) -> (usize, usize) {
    let columns = n.clamp(1, COLUMNS);
    (columns, n.div_ceil(columns).max(1))
}

/// The x extent from 0 and the y extent of every panel, padded by 5 %.
fn extent(panels: &[SeedPanel]) -> (f64, (f64, f64)) {
    let points = || {
        panels
            .iter()
            .flat_map(|p| p.seeds.iter().flat_map(|s| s.1.iter()).chain(p.mean.iter()))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let x_max = points().map(|p| p.0).fold(1.0f64, f64::max);
    let (lo, hi) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p.1), hi.max(p.1))
    });
    let y = if lo.is_finite() && hi > lo {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (0.0, 1.0)
    };
    (x_max, y)
}

pub fn write_png(path: &Path, panels: &[SeedPanel]) -> anyhow::Result<()> {
    register_font();
    let (columns, rows) = grid(panels.len());
    let size = (PANEL.0 * columns as u32, PANEL.1 * rows as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("plotting: {e:?}");
    root.fill(&WHITE).map_err(err)?;
    let extent = extent(panels);
    for (i, (area, panel)) in root
        .split_evenly((rows, columns))
        .iter()
        .zip(panels)
        .enumerate()
    {
        draw_panel(area, panel, extent, COLOURS[i % COLOURS.len()])?;
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &SeedPanel,
    (x_max, (y_min, y_max)): (f64, (f64, f64)),
    colour: RGBColor,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("plotting: {e:?}");
    let title = format!(
        "{} ({} seeds, thin; mean, thick)",
        panel.title,
        panel.seeds.len()
    );
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 16))
        .margin(8)
        .margin_right(22)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max, y_min..y_max)
        .map_err(err)?;
    let (xd, yd) = (decimals(0.0, x_max), decimals(y_min, y_max));
    let x_fmt = move |x: &f64| tick_label(*x, xd);
    let y_fmt = move |y: &f64| tick_label(*y, yd);
    chart
        .configure_mesh()
        .x_labels(TICKS / 2)
        .y_labels(TICKS / 2)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .x_desc("env steps")
        .y_desc("evaluation return")
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 13))
        .draw()
        .map_err(err)?;
    for (_, points) in &panel.seeds {
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                colour.mix(0.45).stroke_width(1),
            ))
            .map_err(err)?;
    }
    chart
        .draw_series(LineSeries::new(
            panel.mean.iter().copied(),
            colour.stroke_width(3),
        ))
        .map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_fill_a_grid_of_at_most_four_columns() {
        assert_eq!(grid(1), (1, 1));
        assert_eq!(grid(3), (3, 1));
        assert_eq!(grid(4), (4, 1));
        assert_eq!(grid(11), (4, 3));
        assert_eq!(grid(0), (1, 1));
    }

    #[test]
    fn every_seed_and_the_mean_are_drawn_on_one_y_range() {
        let panel = |title: &str, seeds: Vec<Vec<(f64, f64)>>, mean| SeedPanel {
            title: title.into(),
            seeds: seeds
                .into_iter()
                .enumerate()
                .map(|(s, c)| (s as u64, c))
                .collect(),
            mean,
        };
        let panels = [
            panel(
                "a",
                vec![vec![(0.0, 0.0), (100.0, 50.0)]],
                vec![(0.0, 0.0), (100.0, 50.0)],
            ),
            panel(
                "b",
                vec![
                    vec![(0.0, 10.0), (200.0, 150.0)],
                    vec![(0.0, 10.0), (200.0, 70.0)],
                ],
                vec![(0.0, 10.0), (200.0, 110.0)],
            ),
        ];
        // 0 to 150, padded by 7.5 each side; x from 0 to the last step anywhere.
        assert_eq!(extent(&panels), (200.0, (-7.5, 157.5)));
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("curves_per_seed.png");
        write_png(&path, &panels).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (2 * PANEL.0, PANEL.1));
        // Both panels' lines are drawn in their own colours: pixels of the first colour in
        // the left half only, of the second in the right half only.
        let count = |c: RGBColor, x0: u32, x1: u32| {
            img.enumerate_pixels()
                .filter(|(x, _, p)| (x0..x1).contains(x) && p.0 == [c.0, c.1, c.2])
                .count()
        };
        let half = PANEL.0;
        assert!(count(COLOURS[0], 0, half) > 50, "no mean line in panel a");
        assert_eq!(count(COLOURS[0], half, 2 * half), 0);
        assert!(
            count(COLOURS[1], half, 2 * half) > 50,
            "no mean line in panel b"
        );
    }
}
