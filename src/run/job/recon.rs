//! `recon.png`, like the paper's Fig. 5: real camera frames of an evaluation episode (top
//! row), the world model's reconstructions of them (middle), and its open-loop predictions
//! from the first `CONTEXT` frames and the actions alone (bottom). Each row is labelled on
//! the left, each column with its frame index `t`, and a red bar (with "open loop from t=5")
//! stands before the first column the bottom row predicts without seeing the frame.

use super::eval::Recording;
use anyhow::{Context, Result};
use plotters::prelude::*;
use std::path::Path;

/// Frames the model filters before predicting open loop.
pub const CONTEXT: usize = 5;
/// Frames recorded from the first evaluation episode.
pub const FRAMES: usize = 50;
const COLUMNS: usize = 10;
const GAP: u32 = 6;
/// Left margin for the row labels, and the top band for the frame indices.
const LABEL_W: u32 = 150;
const HEADER_H: u32 = 34;
/// The bar before the first open-loop column.
pub const MARK: [u8; 3] = [220, 20, 60];
const FONT: &str = "recon-sans";

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The embedded DejaVu Sans is a valid TrueType font.
        let _ = plotters::style::register_font(
            FONT,
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// The figure of `rec` (none when nothing was recorded), for `recon.png` and TensorBoard.
pub fn figure(rec: &Recording, agent: &mut dyn agents::Agent) -> Result<Option<image::RgbImage>> {
    if rec.frames == 0 {
        return Ok(None);
    }
    let recon = agent
        .reconstruct(&rec.images, &rec.actions, CONTEXT)
        .context("reconstructing the evaluation frames")?;
    let mut rows: Vec<(&[u8], &str)> = vec![(rec.images.as_slice(), "real")];
    if let Some(r) = &recon {
        rows.push((r.posterior.as_slice(), "reconstructed"));
        rows.push((r.open_loop.as_slice(), "open-loop|prediction"));
    } else {
        log::debug!("the agent has no reconstruction; the figure shows real frames only");
    }
    let stride = (rec.frames / COLUMNS).max(1);
    let picks: Vec<usize> = (0..rec.frames).step_by(stride).take(COLUMNS).collect();
    compose(&rows, &picks, recon.is_some()).map(Some)
}

pub fn save(path: &Path, img: &image::RgbImage) -> Result<()> {
    crate::io::write_atomically(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .with_context(|| format!("writing {}", tmp.display()))
    })
}

fn column_x(c: usize) -> u32 {
    LABEL_W + c as u32 * (64 + GAP)
}

fn row_y(r: usize) -> u32 {
    HEADER_H + r as u32 * (64 + GAP)
}

/// The frames `picks` of each row, with labels; the prediction mark when `predicted`.
fn compose(rows: &[(&[u8], &str)], picks: &[usize], predicted: bool) -> Result<image::RgbImage> {
    let frame_bytes = 64 * 64 * 3;
    let (w, h) = (column_x(picks.len()) - GAP, row_y(rows.len()) - GAP);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let first_open = picks.iter().position(|&t| t >= CONTEXT);
    draw_labels(
        &mut buf,
        (w, h),
        rows,
        picks,
        predicted.then_some(first_open).flatten(),
    )?;
    let mut img = image::RgbImage::from_raw(w, h, buf).context("recon.png buffer")?;
    for (r, (frames, _)) in rows.iter().enumerate() {
        for (c, &t) in picks.iter().enumerate() {
            let f = &frames[t * frame_bytes..(t + 1) * frame_bytes];
            for y in 0..64u32 {
                for x in 0..64u32 {
                    let i = ((y * 64 + x) * 3) as usize;
                    img.put_pixel(
                        column_x(c) + x,
                        row_y(r) + y,
                        image::Rgb([f[i], f[i + 1], f[i + 2]]),
                    );
                }
            }
        }
    }
    if let (true, Some(c)) = (predicted, first_open) {
        // A bar in the gap before the first open-loop frame, over the header and the
        // prediction row.
        let x0 = column_x(c) - GAP / 2 - 1;
        let last = rows.len() - 1;
        for x in x0..x0 + 2 {
            for y in HEADER_H / 2..row_y(last) + 64 {
                img.put_pixel(x, y, image::Rgb(MARK));
            }
        }
    }
    Ok(img)
}

fn draw_labels(
    buf: &mut [u8],
    size: (u32, u32),
    rows: &[(&[u8], &str)],
    picks: &[usize],
    first_open: Option<usize>,
) -> Result<()> {
    register_font();
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    let text = |s: &str, x: u32, y: u32, colour: RGBColor, px: u32| {
        root.draw(&Text::new(
            s.to_string(),
            (x as i32, y as i32),
            (FONT, px).into_font().color(&colour),
        ))
        .map_err(|e| anyhow::anyhow!("drawing recon.png labels: {e}"))
    };
    for (r, (_, label)) in rows.iter().enumerate() {
        for (k, line) in label.split('|').enumerate() {
            text(line, 6, row_y(r) + 20 + 18 * k as u32, BLACK, 16)?;
        }
    }
    for (c, &t) in picks.iter().enumerate() {
        text(
            &format!("t={t}"),
            column_x(c) + 14,
            HEADER_H - 16,
            BLACK,
            13,
        )?;
    }
    if let Some(c) = first_open {
        let red = RGBColor(MARK[0], MARK[1], MARK[2]);
        text(
            &format!("open loop from t={CONTEXT}"),
            column_x(c) + 2,
            2,
            red,
            13,
        )?;
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("drawing recon.png labels: {e}"))
}
