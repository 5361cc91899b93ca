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
        let x = unit(u8_images);
        match self {
            PixelScaling::Fixed => x - 0.5,
            PixelScaling::PerFrame => {
                let (std, mean) = std_mean(&x);
                (x - mean) / (std + SPREAD_FLOOR) * FRAME_SPREAD
            }
        }
    }
}

fn unit(u8_images: &Tensor) -> Tensor {
    u8_images.to_kind(Kind::Float) / 255.0
}

/// Each frame's (std, mean) over its C × H × W values, keeping those dims.
fn std_mean(unit_frames: &Tensor) -> (Tensor, Tensor) {
    unit_frames.std_mean_dim(&[-3i64, -2, -1][..], false, true)
}

/// Each of the HWC u8 frames `bytes`' mean and std as `per_frame` computes them, interleaved
/// (mean₀, std₀, mean₁, …). The replay keeps them beside its frames: a frame is sampled
/// some forty times under the `cpu` preset, and this reduction (libtorch's Welford, not
/// vectorised) was about 5 % of every update. Computed frame by frame on the CPU, they are
/// the bits a batch's reduction gives.
pub fn frame_stats(bytes: &[u8], image: crate::spec::ImageSpec) -> Vec<f32> {
    let frames = (bytes.len() / image.len().max(1)) as i64;
    let x = unit(&camera_frames(bytes, &[frames], image, tch::Device::Cpu));
    let (std, mean) = std_mean(&x);
    let stats = Tensor::stack(&[mean.view([frames]), std.view([frames])], 1);
    Vec::<f32>::try_from(stats.flatten(0, -1)).expect("float statistics")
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
    scaling.apply(&camera_frames(bytes, lead, image, device))
}

/// As [`camera_input`], with each frame's statistics from [`frame_stats`] (`stats`, two per
/// frame), so that `per_frame` does not reduce the frames again; empty `stats` (a replay that
/// keeps none) is [`camera_input`].
pub fn camera_input_given(
    bytes: &[u8],
    stats: &[f32],
    lead: &[i64],
    image: crate::spec::ImageSpec,
    scaling: PixelScaling,
    device: tch::Device,
) -> Tensor {
    if stats.is_empty() || scaling != PixelScaling::PerFrame {
        return camera_input(bytes, lead, image, scaling, device);
    }
    // Every value of the tensor below is written only if every frame has its two statistics.
    assert_eq!(
        (bytes.len() % image.len(), stats.len()),
        (0, 2 * bytes.len() / image.len()),
        "camera_input_given: frames and statistics do not match"
    );
    let mut scaled = Tensor::empty([bytes.len() as i64], (Kind::Float, tch::Device::Cpu));
    per_frame_scaled(bytes, stats, image.len(), host_values(&mut scaled), |y| y);
    channels_first(scaled, lead, image).to_device(device)
}

/// As [`camera_input_given`], in `kind`: the bits of casting its f32 result to `kind`. For
/// frames that only feed an encoder under CPU bf16 autocast (SLAC's SAC latents, 1,152 frames
/// an update), the bf16 values are written in the same pass, so the batch's 57 MB of f32 and
/// the encoder's cast of them are never made.
pub fn camera_input_given_as(
    bytes: &[u8],
    stats: &[f32],
    lead: &[i64],
    image: crate::spec::ImageSpec,
    scaling: PixelScaling,
    device: tch::Device,
    kind: Kind,
) -> Tensor {
    let direct = kind == Kind::BFloat16
        && device == tch::Device::Cpu
        && scaling == PixelScaling::PerFrame
        && !stats.is_empty()
        && stats.len() == 2 * bytes.len() / image.len().max(1);
    if !direct {
        return camera_input_given(bytes, stats, lead, image, scaling, device).to_kind(kind);
    }
    let mut scaled = Tensor::empty([bytes.len() as i64], (Kind::BFloat16, tch::Device::Cpu));
    // Round to nearest even, as libtorch's float-to-bf16 cast does (finite values only here).
    per_frame_scaled(bytes, stats, image.len(), host_values(&mut scaled), |y| {
        half::bf16::from_f32(y).to_bits()
    });
    channels_first(scaled, lead, image)
}

/// A host element type of a tensor kind: f32 for `Float`, the bf16 bits (u16) for
/// `BFloat16`.
trait HostElement: Copy + Default {
    const KIND: Kind;
}
impl HostElement for f32 {
    const KIND: Kind = Kind::Float;
}
impl HostElement for u16 {
    const KIND: Kind = Kind::BFloat16;
}

/// The values of a new contiguous CPU tensor of `T`'s kind, to be written in place: a
/// batch's 25 MB then needs no second copy into libtorch.
#[allow(unsafe_code)]
fn host_values<T: HostElement>(t: &mut Tensor) -> &mut [T] {
    assert!(
        t.kind() == T::KIND && t.device() == tch::Device::Cpu && t.is_contiguous(),
        "host_values needs a contiguous CPU tensor of its element's kind"
    );
    let len = t.numel();
    if len == 0 {
        return &mut [];
    }
    // SAFETY: the tensor holds `len` contiguous, aligned elements of T's size on the host
    // (checked above), and the only callers have just made it with `Tensor::empty`, so no
    // other tensor shares its storage; the exclusive borrow of `t` outlives the slice.
    unsafe { std::slice::from_raw_parts_mut(t.data_ptr() as *mut T, len) }
}

/// `per_frame` scaling of HWC frames given their statistics, in one pass on the host, in the
/// frames' own layout. The libtorch chain it stands for (to float, /255, −mean, /(std +
/// floor), ×0.25: [`PixelScaling::apply`]) made five passes over a batch's 6.3 M values
/// (docs/performance.md has the timings). Every value goes through the same f32 operations
/// in the same order, so the bits are the chain's (tested). A frame's 12,288 bytes take only
/// 256 values, so each frame's 256 results are computed once and looked up: the two
/// divisions per value were most of this pass.
fn per_frame_scaled<T: HostElement>(
    bytes: &[u8],
    stats: &[f32],
    frame_len: usize,
    out: &mut [T],
    store: impl Fn(f32) -> T,
) {
    let (floor, spread) = (SPREAD_FLOOR as f32, FRAME_SPREAD as f32);
    let frames = bytes
        .chunks_exact(frame_len)
        .zip(out.chunks_exact_mut(frame_len));
    let mut table = [T::default(); 256];
    for ((frame, scaled), mean_std) in frames.zip(stats.chunks_exact(2)) {
        let (mean, denominator) = (mean_std[0], mean_std[1] + floor);
        for (y, b) in table.iter_mut().zip(0u8..=255) {
            *y = store((f32::from(b) / 255.0 - mean) / denominator * spread);
        }
        for (y, &b) in scaled.iter_mut().zip(frame) {
            *y = table[b as usize];
        }
    }
}

/// HWC u8 frames behind the leading dims `lead` -> u8 [lead.., C, H, W] (a permuted view).
fn camera_frames(
    bytes: &[u8],
    lead: &[i64],
    image: crate::spec::ImageSpec,
    device: tch::Device,
) -> Tensor {
    channels_first(Tensor::from_slice(bytes).to_device(device), lead, image)
}

/// The flat HWC values of frames behind the leading dims `lead` as [lead.., C, H, W], a
/// permuted view: the convolutions see the camera's channels-last layout either way.
fn channels_first(flat: Tensor, lead: &[i64], image: crate::spec::ImageSpec) -> Tensor {
    let (h, w, c) = (
        image.height as i64,
        image.width as i64,
        image.channels as i64,
    );
    let n = lead.len() as i64;
    let shape: Vec<i64> = lead.iter().copied().chain([h, w, c]).collect();
    let order: Vec<i64> = (0..n).chain([n + 2, n, n + 1]).collect();
    flat.view(shape.as_slice()).permute(order.as_slice())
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
    fn stored_frame_statistics_give_the_bits_of_reducing_the_batch() {
        // The replay computes each frame's statistics alone; a batch scaled with them must be
        // the batch `per_frame` scales by reducing it, bit for bit.
        let image = crate::spec::ImageSpec::RGB64;
        let mut bytes = vec![0u8; 6 * image.len()];
        let mut x = 12345u32;
        for (i, b) in bytes.iter_mut().enumerate() {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            // Frames of different brightness and contrast.
            *b = ((x >> 24) as usize % (40 + 40 * (i / image.len()))) as u8;
        }
        // And the extremes: a uniform frame (std 0: the floor alone) and one of 0s and 255s.
        bytes.extend(std::iter::repeat_n(77u8, image.len()));
        bytes.extend((0..image.len()).map(|i| if i % 7 < 3 { 0u8 } else { 255 }));
        let stats: Vec<f32> = bytes
            .chunks_exact(image.len())
            .flat_map(|f| frame_stats(f, image))
            .collect();
        let cpu = tch::Device::Cpu;
        let reduced = camera_input(&bytes, &[2, 4], image, PixelScaling::PerFrame, cpu);
        let given = camera_input_given(&bytes, &stats, &[2, 4], image, PixelScaling::PerFrame, cpu);
        assert_eq!(given.size(), reduced.size());
        // The layout too: a convolution's low bits depend on it.
        assert_eq!(given.stride(), reduced.stride());
        assert!(
            given.equal(&reduced),
            "stored statistics changed the inputs"
        );
        // Written straight in bf16: the bits and the layout of casting the f32 batch.
        let pf = PixelScaling::PerFrame;
        let cast = given.to_kind(Kind::BFloat16);
        let direct = camera_input_given_as(&bytes, &stats, &[2, 4], image, pf, cpu, Kind::BFloat16);
        assert_eq!(
            (direct.kind(), direct.stride()),
            (Kind::BFloat16, cast.stride())
        );
        let bits = |t: &Tensor| t.contiguous().view_dtype(Kind::Int16);
        assert!(
            bits(&direct).equal(&bits(&cast)),
            "bf16 frames differ from the cast"
        );
        let means: Vec<f32> = stats.iter().step_by(2).take(6).copied().collect();
        assert!(means.windows(2).all(|m| m[0] < m[1]), "{means:?}");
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
