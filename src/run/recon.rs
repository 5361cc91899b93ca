//! `recon.png`, like the paper's Fig. 5: real camera frames of an evaluation episode (top
//! row), the world model's reconstructions of them (middle), and its open-loop predictions
//! from the first `CONTEXT` frames and the actions alone (bottom).

use super::eval::Recording;
use anyhow::{Context, Result};
use std::path::Path;

/// Frames the model filters before predicting open loop.
pub const CONTEXT: usize = 5;
/// Frames recorded from the first evaluation episode.
pub const FRAMES: usize = 50;
const COLUMNS: usize = 10;
const GAP: u32 = 2;

pub fn write(path: &Path, rec: &Recording, agent: &mut dyn agents::Agent) -> Result<()> {
    let frame_bytes = 64 * 64 * 3;
    if rec.frames == 0 {
        return Ok(());
    }
    let recon = agent
        .reconstruct(&rec.images, &rec.actions, CONTEXT)
        .context("reconstructing the evaluation frames")?;
    let mut rows: Vec<&[u8]> = vec![&rec.images];
    if let Some(r) = &recon {
        rows.push(&r.posterior);
        rows.push(&r.open_loop);
    } else {
        log::info!(
            "{}: the agent has no reconstruction; only real frames",
            path.display()
        );
    }
    let stride = (rec.frames / COLUMNS).max(1);
    let picks: Vec<usize> = (0..rec.frames).step_by(stride).take(COLUMNS).collect();
    let (w, h) = (
        picks.len() as u32 * (64 + GAP) - GAP,
        rows.len() as u32 * (64 + GAP) - GAP,
    );
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    for (r, frames) in rows.iter().enumerate() {
        for (c, &t) in picks.iter().enumerate() {
            let f = &frames[t * frame_bytes..(t + 1) * frame_bytes];
            for y in 0..64u32 {
                for x in 0..64u32 {
                    let i = ((y * 64 + x) * 3) as usize;
                    img.put_pixel(
                        c as u32 * (64 + GAP) + x,
                        r as u32 * (64 + GAP) + y,
                        image::Rgb([f[i], f[i + 1], f[i + 2]]),
                    );
                }
            }
        }
    }
    crate::io::write_atomically(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .with_context(|| format!("writing {}", tmp.display()))
    })
}
