//! How camera bytes become network inputs and reconstruction targets, for every agent.
//!
//! `fixed` is Dreamer's and SLAC's scaling, x/255 − 0.5. Under it a dawn or dusk frame is a
//! dim one: the lane markings differ from the asphalt by a few hundredths, the image loss
//! hardly sees them, and trained policies slowed down or left the road in exactly those
//! evaluation episodes (`reeval-episodes.csv` of the first reference run). `per_frame`
//! standardises each frame by its own mean and spread, as a camera's automatic gain does, so
//! the markings carry the same weight at any hour; the frame's overall brightness is lost,
//! which the driving task does not need.

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PixelScaling {
    /// x/255 − 0.5: values in [−0.5, 0.5].
    #[default]
    Fixed,
    /// (x − mean) / (std + 1/255) · 0.25 per frame: spread 0.25 (about that of a daylight frame
    /// under `fixed`), so the image loss keeps its scale against the reward and KL terms.
    PerFrame,
}

/// The spread a `per_frame` frame is scaled to.
const FRAME_SPREAD: f64 = 0.25;
/// Keeps a uniform frame (all one colour) from being divided by zero.
const SPREAD_FLOOR: f64 = 1.0 / 255.0;

impl PixelScaling {
    /// u8 frames [..., C, H, W] -> float of the same shape.
    pub fn apply(self, u8_images: &Tensor) -> Tensor {
        let x = u8_images.to_kind(Kind::Float) / 255.0;
        match self {
            PixelScaling::Fixed => x - 0.5,
            PixelScaling::PerFrame => {
                let frame_dims = [-3i64, -2, -1];
                let (std, mean) = x.std_mean_dim(&frame_dims[..], false, true);
                (x - mean) / (std + SPREAD_FLOOR) * FRAME_SPREAD
            }
        }
    }
}

/// Camera bytes to network input: HWC u8 frames laid out behind the leading dims `lead`
/// (`[N]` frames, or `[B, T]` sequences) -> float [lead.., C, H, W], scaled by `scaling`.
/// Every agent's acting, training batches and reconstructions go through here.
pub fn camera_input(
    bytes: &[u8],
    lead: &[i64],
    image: crate::spec::ImageSpec,
    scaling: PixelScaling,
    device: tch::Device,
) -> Tensor {
    let (h, w, c) = (
        image.height as i64,
        image.width as i64,
        image.channels as i64,
    );
    let n = lead.len() as i64;
    let shape: Vec<i64> = lead.iter().copied().chain([h, w, c]).collect();
    let channels_first: Vec<i64> = (0..n).chain([n + 2, n, n + 1]).collect();
    let frames = Tensor::from_slice(bytes)
        .to_device(device)
        .view(shape.as_slice())
        .permute(channels_first.as_slice());
    scaling.apply(&frames)
}

/// Decoder output [T, C, H, W] float -> T×H×W×C u8, read as `fixed` pixels (a `per_frame`
/// model's frames come out contrast-stretched, as the model sees them).
pub fn decoded_to_u8(images: &Tensor) -> crate::error::Result<Vec<u8>> {
    let u8s = ((images + 0.5).clamp(0.0, 1.0) * 255.0)
        .round()
        .to_kind(Kind::Uint8)
        .permute([0, 2, 3, 1])
        .contiguous()
        .to_device(tch::Device::Cpu)
        .view([-1]);
    Ok(Vec::<u8>::try_from(&u8s)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(values: &[u8]) -> Tensor {
        // One frame of 1 channel, 1 × n pixels.
        Tensor::from_slice(values).view([1, 1, 1, values.len() as i64])
    }

    fn values(t: &Tensor) -> Vec<f32> {
        Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()
    }

    #[test]
    fn fixed_maps_bytes_to_minus_half_to_half() {
        let v = values(&PixelScaling::Fixed.apply(&frame(&[0, 255, 51])));
        assert_eq!(v[0], -0.5);
        assert_eq!(v[1], 0.5);
        assert!((v[2] - (0.2 - 0.5)).abs() < 1e-6);
    }

    #[test]
    fn per_frame_gives_a_dim_frame_the_contrast_of_a_bright_one() {
        // The same pattern at a fifth of the brightness: identical inputs after scaling,
        // up to the floor on the spread.
        let bright = values(&PixelScaling::PerFrame.apply(&frame(&[50, 250, 50, 250])));
        let dim = values(&PixelScaling::PerFrame.apply(&frame(&[10, 50, 10, 50])));
        // Pixels at ±std around the mean: ±0.25 · std / (std + floor).
        let s_bright = 100.0 / 255.0;
        let expect = 0.25 * s_bright / (s_bright + 1.0 / 255.0);
        assert!((bright[1] - expect as f32).abs() < 1e-5, "{bright:?}");
        assert!((bright[0] + expect as f32).abs() < 1e-5, "{bright:?}");
        for (b, d) in bright.iter().zip(&dim) {
            assert!((b - d).abs() < 0.02, "bright {bright:?} dim {dim:?}");
        }
        // Under the fixed scaling the dim frame's contrast is five times smaller.
        let fixed = values(&PixelScaling::Fixed.apply(&frame(&[10, 50, 10, 50])));
        assert!((fixed[1] - fixed[0] - 40.0 / 255.0).abs() < 1e-6);
    }

    #[test]
    fn per_frame_scales_each_frame_of_a_batch_on_its_own() {
        let two = Tensor::from_slice(&[0u8, 100, 0, 200]).view([2, 1, 1, 2]);
        let v = values(&PixelScaling::PerFrame.apply(&two));
        // Both frames are (low, high) pairs: the same output despite different contrast.
        assert!(
            (v[0] - v[2]).abs() < 0.01 && (v[1] - v[3]).abs() < 0.01,
            "{v:?}"
        );
        assert!(v[0] < 0.0 && v[1] > 0.0);
        let uniform = values(&PixelScaling::PerFrame.apply(&frame(&[80, 80, 80])));
        assert!(uniform.iter().all(|x| *x == 0.0), "{uniform:?}");
    }
}
