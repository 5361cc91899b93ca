//! The world model's observation encoder and decoder: the conv pair for camera images, or an
//! MLP pair for a state vector (the simulator's ground truth, `run.obs = "state"` in the
//! harness), so that LVM and Dreamer can be trained without pixels.
//!
//! State values are symlog-scaled, `sign(x)·ln(1 + |x|)` as DreamerV3 does for vector
//! observations, both as encoder inputs and as decoder targets: the state mixes quantities of
//! very different sizes (speed ≈ 10 m/s beside curvature ≈ 0.02 1/m), and unscaled the
//! squared error of the decoder would be the speed's alone.

use crate::nets::{Activation, ConvDecoder, ConvEncoder, Mlp};
use crate::spec::ObsSpec;
use tch::nn;
use tch::{Device, Tensor};

/// Hidden layers of the state encoder and decoder (width `model.dense_units`).
const STATE_LAYERS: usize = 2;

/// The world model's sizes that its encoder and decoder are built from (`model.*`).
#[derive(Clone, Copy, Debug)]
pub struct CodecSizes {
    /// Size of the model state the decoder reads.
    pub feat: i64,
    /// CNN depth multiplier.
    pub depth: i64,
    pub dense_units: i64,
    pub dense_act: Activation,
}

/// f32 states laid out behind the leading dims `lead` (`[N]` or `[B, T]`) -> symlog float
/// [lead.., D].
pub fn state_input(values: &[f32], lead: &[i64], dim: usize, device: Device) -> Tensor {
    let shape: Vec<i64> = lead.iter().copied().chain([dim as i64]).collect();
    let x = Tensor::from_slice(values)
        .to_device(device)
        .view(shape.as_slice());
    x.sign() * x.abs().log1p()
}

/// Encoder and decoder of one kind of observation.
pub enum ObsCodec {
    /// Camera images [N, C, 64, 64].
    Camera {
        encoder: ConvEncoder,
        decoder: ConvDecoder,
    },
    /// Symlog state vectors [N, D].
    State { encoder: Mlp, decoder: Mlp },
}

impl ObsCodec {
    /// The state pair when the spec has no image, else the conv pair. Creates the encoder's
    /// variables first, then the decoder's (the order the seeded initialisation depends on).
    pub fn new(p: &nn::Path, obs: &ObsSpec, cfg: &CodecSizes) -> ObsCodec {
        let feat = cfg.feat;
        if obs.image.is_empty() {
            let d = obs.state_dim as i64;
            let mlp = |name: &str, input: i64, output: i64| {
                let units = cfg.dense_units;
                Mlp::new(
                    &(p / name),
                    input,
                    units,
                    STATE_LAYERS,
                    output,
                    cfg.dense_act,
                )
            };
            let encoder = mlp("state_encoder", d, cfg.dense_units);
            ObsCodec::State {
                encoder,
                decoder: mlp("state_decoder", feat, d),
            }
        } else {
            let channels = obs.image.channels as i64;
            let encoder = ConvEncoder::new(&(p / "encoder"), channels, cfg.depth);
            ObsCodec::Camera {
                encoder,
                decoder: ConvDecoder::new(&(p / "decoder"), feat, cfg.depth, channels),
            }
        }
    }

    /// Size of an embedding.
    pub fn embed_dim(&self, cfg: &CodecSizes) -> i64 {
        match self {
            ObsCodec::Camera { encoder, .. } => encoder.out_dim,
            ObsCodec::State { .. } => cfg.dense_units,
        }
    }

    /// The network input this codec reads: `image` [N, C, H, W] or `state` [N, D].
    pub fn pick<'a>(&self, image: &'a Tensor, state: &'a Tensor) -> &'a Tensor {
        match self {
            ObsCodec::Camera { .. } => image,
            ObsCodec::State { .. } => state,
        }
    }

    /// [N, ...] observation -> [N, embed].
    pub fn embed(&self, x: &Tensor) -> Tensor {
        match self {
            ObsCodec::Camera { encoder, .. } => encoder.forward(x),
            ObsCodec::State { encoder, .. } => encoder.forward(x),
        }
    }

    /// [N, feat] -> the observation's mean, [N, C, H, W] or [N, D].
    pub fn decode(&self, feat: &Tensor) -> Tensor {
        match self {
            ObsCodec::Camera { decoder, .. } => decoder.forward(feat),
            ObsCodec::State { decoder, .. } => decoder.forward(feat),
        }
    }

    /// Forward FLOPs of encoding and decoding one observation.
    pub fn flops(&self) -> f64 {
        self.encoder_flops() + self.decoder_flops()
    }

    pub fn encoder_flops(&self) -> f64 {
        match self {
            ObsCodec::Camera { encoder, .. } => encoder.flops(),
            ObsCodec::State { encoder, .. } => encoder.flops(),
        }
    }

    pub fn decoder_flops(&self) -> f64 {
        match self {
            ObsCodec::Camera { decoder, .. } => decoder.flops(),
            ObsCodec::State { decoder, .. } => decoder.flops(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symlog_keeps_sign_and_compresses_large_values() {
        let x = state_input(&[0.0, 1.0, -10.0, 0.02], &[1], 4, Device::Cpu);
        let v = Vec::<f32>::try_from(x.view([-1])).unwrap();
        assert_eq!(v[0], 0.0);
        assert!((v[1] - 2f32.ln()).abs() < 1e-6);
        assert!((v[2] + 11f32.ln()).abs() < 1e-5);
        // Small values pass almost unchanged.
        assert!((v[3] - 0.02).abs() < 3e-4);
    }
}
