//! The machine's achievable compute through libtorch, the ceiling `bench perf train` holds
//! its updates against: large fp32 and bf16 matmuls and convolutions, timed on the threads
//! and device asked for. Large on purpose: they show what the kernels can do when per-op
//! overhead and memory traffic do not matter, so an update's share of them says how much of
//! its time goes to anything but arithmetic.

use crate::nets::channels_last;
use std::time::Instant;
use tch::{Device, Kind, Tensor};

/// Counted FLOPs of an update by part, in the order the update runs its parts.
pub type PartFlops = Vec<(&'static str, f64)>;

/// FLOPs of `[m, k] × [k, n]`: one multiply and one add per product term.
pub fn matmul_flops(m: i64, k: i64, n: i64) -> f64 {
    2.0 * (m * k * n) as f64
}

/// FLOPs of a 2-D convolution (or a transposed one, counted on its input grid): every output
/// element of every output channel sums `c_in × kh × kw` products.
pub fn conv_flops(batch: i64, c_in: i64, c_out: i64, kernel: (i64, i64), out: (i64, i64)) -> f64 {
    2.0 * (batch * c_out * out.0 * out.1 * c_in * kernel.0 * kernel.1) as f64
}

/// One kernel's measured rate.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Rate {
    /// What ran, e.g. `matmul 1024x1024x1024 fp32`.
    pub what: String,
    pub gflops: f64,
}

/// The peak rates of one precision: the better of matmul and conv is what an update can hope
/// for, since its time is mostly in those two.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Peak {
    pub fp32_matmul: Rate,
    pub fp32_conv: Rate,
    pub bf16_matmul: Rate,
    pub bf16_conv: Rate,
}

impl Peak {
    pub fn fp32(&self) -> f64 {
        self.fp32_matmul.gflops.max(self.fp32_conv.gflops)
    }
    pub fn bf16(&self) -> f64 {
        self.bf16_matmul.gflops.max(self.bf16_conv.gflops)
    }
}

/// Best of `reps` timings after one untimed call: the peak is what the machine can do, so
/// interruptions by other processes are dropped rather than averaged in.
fn best_seconds(reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..reps.max(1))
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn matmul_rate(kind: Kind, device: Device, size: i64, reps: usize) -> Rate {
    let a = Tensor::randn([size, size], (Kind::Float, device)).to_kind(kind);
    let b = Tensor::randn([size, size], (Kind::Float, device)).to_kind(kind);
    let s = best_seconds(reps, || {
        let _ = a.matmul(&b);
        sync(device);
    });
    Rate {
        what: format!("matmul {size}x{size}x{size} {}", name(kind)),
        gflops: matmul_flops(size, size, size) / s / 1e9,
    }
}

/// A conv shaped like the `cpu` encoder's widest layer, at a batch large enough to keep the
/// kernel busy; bf16 in channels-last, the layout oneDNN's bf16 kernels work in.
fn conv_rate(kind: Kind, device: Device, reps: usize) -> Rate {
    let (batch, c_in, c_out, size, k) = (256, 64, 128, 32, 4);
    let mut x = Tensor::randn([batch, c_in, size, size], (Kind::Float, device)).to_kind(kind);
    let mut w = Tensor::randn([c_out, c_in, k, k], (Kind::Float, device)).to_kind(kind);
    if kind == Kind::BFloat16 {
        x = channels_last(&x);
        w = channels_last(&w);
    }
    let stride = 2;
    let out = (size - k) / stride + 1;
    let s = best_seconds(reps, || {
        let _ = x.conv2d::<&Tensor>(&w, None, [stride, stride], [0, 0], [1, 1], 1);
        sync(device);
    });
    Rate {
        what: format!(
            "conv {batch}x{c_in}x{size}x{size} -> {c_out}, kernel {k}, stride {stride} {}",
            name(kind)
        ),
        gflops: conv_flops(batch, c_in, c_out, (k, k), (out, out)) / s / 1e9,
    }
}

fn name(kind: Kind) -> &'static str {
    match kind {
        Kind::BFloat16 => "bf16",
        _ => "fp32",
    }
}

fn sync(device: Device) {
    if let Device::Cuda(i) = device {
        tch::Cuda::synchronize(i as i64);
    }
}

/// `threads` intra-op threads and one inter-op thread. libtorch takes the inter-op count only
/// once a process, so a second workload in the same process (the peak after an update's
/// timing, or tests) leaves it as the first set it.
pub fn set_threads(threads: i32) {
    tch::set_num_threads(threads);
    if tch::get_num_interop_threads() != 1 {
        tch::set_num_interop_threads(1);
    }
}

/// Measures the four rates on `threads` intra-op threads. `reps` timings of each, the best
/// kept; a matmul of `size`² (1024 takes a few hundred ms a call on one CPU core in fp32).
pub fn measure(threads: i32, device: Device, size: i64, reps: usize) -> Peak {
    set_threads(threads);
    let _grad = tch::no_grad_guard();
    Peak {
        fp32_matmul: matmul_rate(Kind::Float, device, size, reps),
        fp32_conv: conv_rate(Kind::Float, device, reps),
        bf16_matmul: matmul_rate(Kind::BFloat16, device, size, reps),
        bf16_conv: conv_rate(Kind::BFloat16, device, reps),
    }
}

/// The better of one precision's matmul and conv rates, quickly (`reps` timings each, the
/// best kept): the ceiling `bench perf train` holds an update of that precision against.
pub fn measure_peak(bf16: bool, threads: i32, device: Device, size: i64, reps: usize) -> Rate {
    set_threads(threads);
    let _grad = tch::no_grad_guard();
    let kind = if bf16 { Kind::BFloat16 } else { Kind::Float };
    let matmul = matmul_rate(kind, device, size, reps);
    let conv = conv_rate(kind, device, reps);
    if matmul.gflops >= conv.gflops {
        matmul
    } else {
        conv
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::{ConvDecoder, ConvEncoder, GruCell, Mlp};
    use tch::nn;

    #[test]
    fn counted_flops_agree_with_a_hand_count() {
        // [2, 3] × [3, 4]: 8 output elements, each 3 multiplies and 3 adds = 48.
        assert_eq!(matmul_flops(2, 3, 4), 48.0);
        // One 3×3 conv of 2 input channels onto 1 output channel at 2×2 outputs, batch 1:
        // 4 outputs × 18 products × 2 = 144.
        assert_eq!(conv_flops(1, 2, 1, (3, 3), (2, 2)), 144.0);
        // The encoder of depth 4 by hand: 64 -> 31 -> 14 -> 6 -> 2 pixels a side,
        // channels 3 -> 4 -> 8 -> 16 -> 32, kernel 4×4.
        let hand = conv_flops(1, 3, 4, (4, 4), (31, 31))
            + conv_flops(1, 4, 8, (4, 4), (14, 14))
            + conv_flops(1, 8, 16, (4, 4), (6, 6))
            + conv_flops(1, 16, 32, (4, 4), (2, 2));
        let vs = nn::VarStore::new(Device::Cpu);
        let enc = ConvEncoder::new(&(vs.root() / "enc"), 3, 4);
        assert_eq!(enc.flops(), hand);
        assert_eq!(enc.out_dim, 32 * 2 * 2);
        // An MLP 5 -> 7 -> 3 is two matmuls of one row.
        let mlp = Mlp::new(
            &(vs.root() / "mlp"),
            5,
            7,
            1,
            3,
            crate::nets::Activation::Elu,
        );
        assert_eq!(mlp.flops(), matmul_flops(1, 5, 7) + matmul_flops(1, 7, 3));
    }

    #[test]
    fn decoder_and_gru_counts_agree_with_a_hand_count() {
        let vs = nn::VarStore::new(Device::Cpu);
        // Decoder of depth 1 from 6 features: dense 6 -> 32, then transposed convs on
        // 1 -> 5 -> 13 -> 30 -> 64 pixels a side, channels 32 -> 4 -> 2 -> 1 -> 3, kernels
        // 5, 5, 6, 6. A transposed conv's input pixel scatters c_in × k² × c_out products:
        // a conv of its kernel counted on its input grid.
        let hand = matmul_flops(1, 6, 32)
            + conv_flops(1, 32, 4, (5, 5), (1, 1))
            + conv_flops(1, 4, 2, (5, 5), (5, 5))
            + conv_flops(1, 2, 1, (6, 6), (13, 13))
            + conv_flops(1, 1, 3, (6, 6), (30, 30));
        let dec = ConvDecoder::new(&(vs.root() / "dec"), 6, 1, 3);
        assert_eq!(dec.flops(), hand);
        let out = dec.forward(&Tensor::zeros([1, 6], (Kind::Float, Device::Cpu)));
        assert_eq!(
            out.size(),
            [1, 3, 64, 64],
            "the hand count's grid is the decoder's"
        );
        // GRU cell 5 -> 7: three gates, each an input and a recurrent matmul of one row.
        let gru = GruCell::new(&(vs.root() / "gru"), 5, 7);
        assert_eq!(
            gru.flops(),
            3.0 * (matmul_flops(1, 5, 7) + matmul_flops(1, 7, 7))
        );
    }

    #[test]
    fn rates_are_measured_not_assumed() {
        let peak = measure(1, Device::Cpu, 128, 2);
        for r in [
            &peak.fp32_matmul,
            &peak.fp32_conv,
            &peak.bf16_matmul,
            &peak.bf16_conv,
        ] {
            assert!(r.gflops.is_finite() && r.gflops > 0.0, "{r:?}");
        }
        assert!(peak.fp32() >= peak.fp32_conv.gflops);
    }
}
