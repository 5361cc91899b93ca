//! Building blocks: dense MLPs, the Dreamer conv encoder and transposed-conv decoder, a GRU
//! cell. Each also reports the multiply-add FLOPs of one forward pass, for `bench perf train`.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Relu,
    Elu,
}

impl Activation {
    pub fn apply(self, x: &Tensor) -> Tensor {
        match self {
            Activation::Relu => x.relu(),
            Activation::Elu => crate::elu::elu(x),
        }
    }
}

/// Whether `x` is on the CPU with bf16 autocast on: the convolutions then run channels-last
/// (NHWC). oneDNN's bf16 kernels work in that layout and, given NCHW tensors, reorder each
/// activation in and out of every conv, forward and backward (docs/performance.md has the
/// measurement). fp32 keeps the layout it is given (the camera's is channels-last already; the decoder's own is NCHW), so that its
/// results do not change.
fn bf16_cpu_autocast(x: &Tensor) -> bool {
    x.device() == tch::Device::Cpu && crate::precision::autocast_enabled()
}

/// The same [N, C, H, W] tensor, stored channels-last. Differentiable: the gradient passes
/// back in whatever layout it arrives in.
pub(crate) fn channels_last(x: &Tensor) -> Tensor {
    x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
}

/// `layers` hidden dense layers of `units` with an activation, then a linear output.
#[derive(Debug)]
pub struct Mlp {
    hidden: Vec<nn::Linear>,
    out: nn::Linear,
    act: Activation,
    dims: Vec<i64>,
}

impl Mlp {
    /// tch's default initialisation (Kaiming uniform with the ReLU gain).
    pub fn new(
        p: &nn::Path,
        input: i64,
        units: i64,
        layers: usize,
        output: i64,
        act: Activation,
    ) -> Mlp {
        Self::build(p, input, units, layers, output, act, |_, _| {
            Default::default()
        })
    }

    /// Xavier-uniform weights and zero biases, as slac.pytorch initialises every layer. Its
    /// recurrent latent model needs it: with tch's default (variance 2/fan_in, six times
    /// PyTorch's own default) each filtering step amplified the latents, to |z| ≈ 1000 after
    /// eight steps at initialisation.
    pub fn xavier(
        p: &nn::Path,
        input: i64,
        units: i64,
        layers: usize,
        output: i64,
        act: Activation,
    ) -> Mlp {
        Self::build(p, input, units, layers, output, act, |fan_in, fan_out| {
            let bound = (6.0 / (fan_in + fan_out) as f64).sqrt();
            nn::LinearConfig {
                ws_init: nn::Init::Uniform {
                    lo: -bound,
                    up: bound,
                },
                bs_init: Some(nn::Init::Const(0.0)),
                bias: true,
            }
        })
    }

    fn build(
        p: &nn::Path,
        input: i64,
        units: i64,
        layers: usize,
        output: i64,
        act: Activation,
        config: impl Fn(i64, i64) -> nn::LinearConfig,
    ) -> Mlp {
        let mut hidden = Vec::with_capacity(layers);
        let mut dims = vec![input];
        let mut d = input;
        for i in 0..layers {
            hidden.push(nn::linear(p / format!("h{i}"), d, units, config(d, units)));
            d = units;
            dims.push(d);
        }
        dims.push(output);
        Mlp {
            hidden,
            out: nn::linear(p / "out", d, output, config(d, output)),
            act,
            dims,
        }
    }

    /// [N, input] -> [N, output] (any leading dims).
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        for l in &self.hidden {
            h = self.act.apply(&l.forward(&h));
        }
        self.out.forward(&h)
    }

    /// Forward FLOPs for one row (2 per multiply-add).
    pub fn flops(&self) -> f64 {
        self.dims
            .windows(2)
            .map(|w| 2.0 * (w[0] * w[1]) as f64)
            .sum()
    }
}

/// Dreamer's encoder: 4 convs, kernel 4, stride 2, channels d, 2d, 4d, 8d, ReLU.
/// [N, 3, 64, 64] -> [N, 32 d] (8d channels × 2 × 2).
#[derive(Debug)]
pub struct ConvEncoder {
    convs: Vec<nn::Conv2D>,
    flops: f64,
    pub out_dim: i64,
}

impl ConvEncoder {
    pub fn new(p: &nn::Path, in_channels: i64, depth: i64) -> ConvEncoder {
        let cfg = nn::ConvConfig {
            stride: 2,
            ..Default::default()
        };
        let chans = [in_channels, depth, 2 * depth, 4 * depth, 8 * depth];
        let mut size = 64;
        let mut flops = 0.0;
        let convs = (0..4)
            .map(|i| {
                size = (size - 4) / 2 + 1;
                flops += 2.0 * (chans[i] * 16 * chans[i + 1] * size * size) as f64;
                nn::conv2d(p / format!("conv{i}"), chans[i], chans[i + 1], 4, cfg)
            })
            .collect();
        ConvEncoder {
            convs,
            flops,
            out_dim: 8 * depth * size * size,
        }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        // Cast before the layout copy, so that it moves half the bytes (autocast would cast
        // the first conv's input anyway).
        let mut h = if bf16_cpu_autocast(x) {
            channels_last(&x.to_kind(Kind::BFloat16))
        } else {
            x.shallow_clone()
        };
        for c in &self.convs {
            h = c.forward(&h).relu();
        }
        h.flatten(1, -1)
    }

    pub fn flops(&self) -> f64 {
        self.flops
    }
}

/// Dreamer's decoder: dense to 32d, viewed 1×1, then transposed convs kernels 5, 5, 6, 6,
/// stride 2, channels 4d, 2d, d, 3. [N, feat] -> [N, 3, 64, 64] (the image mean).
#[derive(Debug)]
pub struct ConvDecoder {
    fc: nn::Linear,
    deconvs: Vec<nn::ConvTranspose2D>,
    flops: f64,
}

impl ConvDecoder {
    const STRIDE: i64 = 2;

    pub fn new(p: &nn::Path, feat: i64, depth: i64, out_channels: i64) -> ConvDecoder {
        let width = 32 * depth;
        let cfg = nn::ConvTransposeConfig {
            stride: Self::STRIDE,
            ..Default::default()
        };
        let chans = [width, 4 * depth, 2 * depth, depth, out_channels];
        let kernels = [5, 5, 6, 6];
        let mut size = 1;
        let mut flops = 2.0 * (feat * width) as f64;
        let deconvs = (0..4)
            .map(|i| {
                // Each input pixel scatters k×k×Cout multiply-adds per input channel.
                flops +=
                    2.0 * (chans[i] * size * size * kernels[i] * kernels[i] * chans[i + 1]) as f64;
                size = (size - 1) * 2 + kernels[i];
                nn::conv_transpose2d(
                    p / format!("deconv{i}"),
                    chans[i],
                    chans[i + 1],
                    kernels[i],
                    cfg,
                )
            })
            .collect();
        ConvDecoder {
            fc: nn::linear(p / "fc", feat, width, Default::default()),
            deconvs,
            flops,
        }
    }

    pub fn forward(&self, feat: &Tensor) -> Tensor {
        let mut h = Self::from_one_pixel(&self.deconvs[0], &self.fc.forward(feat));
        if bf16_cpu_autocast(&h) {
            h = channels_last(&h);
        }
        let last = self.deconvs.len() - 1;
        for (i, d) in self.deconvs.iter().enumerate().skip(1) {
            // The image comes out in fp32, as the loss that reads it runs: its bias gradient
            // is then an fp32 sum, where a bf16 one first copies the whole gradient to fp32.
            let out = if i == last { Kind::Float } else { h.kind() };
            h = Self::transposed_conv(d, &h.relu(), out);
        }
        h
    }

    /// `deconv.forward(x)` with the bias added outside oneDNN: its bias gradient for
    /// transposed convs runs on a reference kernel (3.5 % of a bf16 `cpu`-preset update in
    /// `perf`), where a broadcast add's gradient is a plain sum.
    fn transposed_conv(deconv: &nn::ConvTranspose2D, x: &Tensor, out: Kind) -> Tensor {
        // As built in `new`: stride 2, no padding, one group, no dilation.
        let h = x.conv_transpose2d(
            &deconv.ws,
            None::<Tensor>,
            [Self::STRIDE; 2],
            [0, 0],
            [0, 0],
            1,
            [1, 1],
        );
        Self::add_bias(h.to_kind(out), deconv.bs.as_ref())
    }

    /// `h + bias` per channel, in h's precision. Under bf16 autocast h is bf16 and the bias
    /// fp32: a mixed add would promote the whole activation to fp32, which the next layer
    /// then casts back (libtorch's profiler: a sixth of a bf16 world-model update went to
    /// those casts and their gradients'). bf16 is what a transposed conv with its bias inside
    /// gives under autocast; in fp32 the cast is a no-op.
    fn add_bias(h: Tensor, bias: Option<&Tensor>) -> Tensor {
        match bias {
            Some(b) => {
                let b = b.view([1, -1, 1, 1]).to_kind(h.kind());
                h + b
            }
            None => h,
        }
    }

    /// The first transposed conv reads a 1×1 input, so it is a matrix product with its own
    /// weights viewed as [in, out·k·k]: the same sums, but oneDNN runs a 1×1-input transposed
    /// conv on a reference kernel that took 5× a matmul's time (fp32) and 35× (bf16).
    fn from_one_pixel(deconv: &nn::ConvTranspose2D, x: &Tensor) -> Tensor {
        let [c_in, c_out, kh, kw] = deconv.ws.size()[..] else {
            unreachable!("a 2-D transposed conv has a 4-D weight")
        };
        let h = x.matmul(&deconv.ws.view([c_in, c_out * kh * kw]));
        Self::add_bias(h.view([-1, c_out, kh, kw]), deconv.bs.as_ref())
    }

    pub fn flops(&self) -> f64 {
        self.flops
    }
}

/// A GRU cell with PyTorch's `GRUCell` parameters and initialisation, on libtorch's fused
/// `gru_cell`. [N, input], [N, hidden] -> [N, hidden].
#[derive(Debug)]
pub struct GruCell {
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Tensor,
    b_hh: Tensor,
    flops: f64,
}

impl GruCell {
    pub fn new(p: &nn::Path, input: i64, hidden: i64) -> GruCell {
        let k = 1.0 / (hidden as f64).sqrt();
        let init = nn::Init::Uniform { lo: -k, up: k };
        GruCell {
            w_ih: p.var("w_ih", &[3 * hidden, input], init),
            w_hh: p.var("w_hh", &[3 * hidden, hidden], init),
            b_ih: p.var("b_ih", &[3 * hidden], init),
            b_hh: p.var("b_hh", &[3 * hidden], init),
            flops: 2.0 * (3 * hidden * (input + hidden)) as f64,
        }
    }

    pub fn forward(&self, x: &Tensor, h: &Tensor) -> Tensor {
        Tensor::gru_cell(
            x,
            h,
            &self.w_ih,
            &self.w_hh,
            Some(&self.b_ih),
            Some(&self.b_hh),
        )
    }

    pub fn flops(&self) -> f64 {
        self.flops
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn the_first_transposed_conv_as_a_matmul_matches_the_conv() {
        let vs = nn::VarStore::new(Device::Cpu);
        let dec = ConvDecoder::new(&vs.root(), 12, 4, 3);
        let x = Tensor::randn([7, 32 * 4], (Kind::Float, Device::Cpu));
        let by_conv = dec.deconvs[0].forward(&x.view([7, 32 * 4, 1, 1]));
        let by_matmul = ConvDecoder::from_one_pixel(&dec.deconvs[0], &x);
        assert_eq!(by_conv.size(), by_matmul.size());
        let diff = (by_conv - by_matmul).abs().max().double_value(&[]);
        assert!(diff < 1e-5, "largest difference {diff}");
    }

    #[test]
    fn under_bf16_the_decoder_stays_in_bf16_inside_and_gives_an_fp32_image() {
        use crate::precision::{AutocastGuard, Precision};
        let vs = nn::VarStore::new(Device::Cpu);
        let dec = ConvDecoder::new(&vs.root(), 12, 4, 3);
        let feat = Tensor::randn([3, 12], (Kind::Float, Device::Cpu));
        let fp32 = dec.forward(&feat);
        let _bf16 = AutocastGuard::new(Precision::Bf16, Device::Cpu);
        let x = Tensor::randn([3, 16, 5, 5], (Kind::Float, Device::Cpu));
        let inner = ConvDecoder::transposed_conv(&dec.deconvs[1], &x, Kind::BFloat16);
        assert_eq!(
            inner.kind(),
            Kind::BFloat16,
            "a mixed add promoted the activation"
        );
        let image = dec.forward(&feat);
        assert_eq!(image.kind(), Kind::Float);
        assert_eq!(image.size(), [3, 3, 64, 64]);
        let err = (&image - &fp32).abs().max().double_value(&[]);
        let scale = fp32.abs().max().double_value(&[]);
        assert!(
            err < 0.05 * scale,
            "bf16 image off by {err} (scale {scale})"
        );
    }

    #[test]
    fn under_bf16_the_convs_run_channels_last_and_fp32_stays_nchw() {
        use crate::precision::{AutocastGuard, Precision};
        let vs = nn::VarStore::new(Device::Cpu);
        let enc = ConvEncoder::new(&(vs.root() / "enc"), 3, 4);
        let dec = ConvDecoder::new(&(vs.root() / "dec"), 12, 4, 3);
        let x = Tensor::rand([2, 3, 64, 64], (Kind::Float, Device::Cpu)) - 0.5;
        let feat = Tensor::randn([2, 12], (Kind::Float, Device::Cpu));
        let (embed32, image32) = (enc.forward(&x), dec.forward(&feat));
        assert!(
            image32.is_contiguous(),
            "fp32 image strides {:?}",
            image32.stride()
        );
        let _bf16 = AutocastGuard::new(Precision::Bf16, Device::Cpu);
        let (embed16, image16) = (enc.forward(&x), dec.forward(&feat));
        let strides = image16.stride();
        assert_eq!(
            strides[1], 1,
            "bf16 image not channels-last: strides {strides:?}"
        );
        let err = (embed16.to_kind(Kind::Float) - &embed32)
            .abs()
            .max()
            .double_value(&[]);
        let scale = embed32.abs().max().double_value(&[]);
        assert!(
            err < 0.05 * scale,
            "bf16 embedding off by {err} (scale {scale})"
        );
    }

    #[test]
    fn the_transposed_convs_with_the_bias_outside_match_the_layers() {
        let vs = nn::VarStore::new(Device::Cpu);
        let dec = ConvDecoder::new(&vs.root(), 12, 4, 3);
        let x = Tensor::randn([5, 16, 5, 5], (Kind::Float, Device::Cpu));
        let by_layer = dec.deconvs[1].forward(&x);
        let outside = ConvDecoder::transposed_conv(&dec.deconvs[1], &x, Kind::Float);
        assert_eq!(by_layer.size(), outside.size());
        let diff = (by_layer - outside).abs().max().double_value(&[]);
        assert!(diff < 1e-5, "largest difference {diff}");
    }
}
