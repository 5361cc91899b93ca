//! Building blocks: dense MLPs, the Dreamer conv encoder and transposed-conv decoder, a GRU
//! cell. Each also reports the multiply-add FLOPs of one forward pass, for `bench perf train`.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::Tensor;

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
            Activation::Elu => x.elu(),
        }
    }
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
        let mut h = x.shallow_clone();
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
    width: i64,
    flops: f64,
}

impl ConvDecoder {
    pub fn new(p: &nn::Path, feat: i64, depth: i64, out_channels: i64) -> ConvDecoder {
        let width = 32 * depth;
        let cfg = nn::ConvTransposeConfig {
            stride: 2,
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
            width,
            flops,
        }
    }

    pub fn forward(&self, feat: &Tensor) -> Tensor {
        let mut h = self.fc.forward(feat).view([-1, self.width, 1, 1]);
        let last = self.deconvs.len() - 1;
        for (i, d) in self.deconvs.iter().enumerate() {
            h = d.forward(&h);
            if i != last {
                h = h.relu();
            }
        }
        h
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
