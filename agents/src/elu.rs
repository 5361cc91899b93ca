//! ELU (alpha = 1), the networks' dense activation. bf16 CPU tensors, which only bf16 mixed
//! precision makes, go to the fused kernel in `csrc/elu_bf16.cpp`: libtorch computes their
//! negative branch with Sleef's expm1, and that was over a quarter of a bf16 imagination
//! update. Every other tensor, fp32 included, goes through libtorch's own `elu`, so fp32
//! results are unchanged.

use tch::{Device, Kind, Tensor};

pub fn elu(x: &Tensor) -> Tensor {
    if x.kind() == Kind::BFloat16 && x.device() == Device::Cpu {
        ffi::elu_bf16(x)
    } else {
        x.elu()
    }
}

#[allow(unsafe_code)]
mod ffi {
    use std::ffi::{c_char, c_void, CStr};
    use tch::Tensor;

    extern "C" {
        fn agents_elu_bf16(input: *const c_void, err: *mut c_char, len: usize) -> *mut c_void;
    }

    pub fn elu_bf16(x: &Tensor) -> Tensor {
        let mut err = [0 as c_char; 512];
        // SAFETY: `x.as_ptr()` is tch's handle, a live `at::Tensor*` for the call's length; the
        // shim catches every C++ exception and writes at most `err.len()` bytes, NUL included.
        let out = unsafe { agents_elu_bf16(x.as_ptr().cast(), err.as_mut_ptr(), err.len()) };
        if out.is_null() {
            // SAFETY: on failure the shim wrote a NUL-terminated message into `err`.
            let why = unsafe { CStr::from_ptr(err.as_ptr()) };
            // The Rust side only calls it with bf16 CPU tensors, so this is a broken invariant
            // (as a failing libtorch op is in tch's panicking methods).
            panic!("bf16 ELU failed: {}", why.to_string_lossy());
        }
        // SAFETY: a non-null return is a new `at::Tensor*` that the caller owns, as tch's own.
        unsafe { Tensor::from_ptr(out.cast()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every finite bf16 value from -20 to 8 (all 2^16 bit patterns, filtered), plus the
    /// specials, so that each exponent range of the kernel's polynomial is visited.
    fn bf16_inputs() -> Tensor {
        let all = Tensor::arange_start(-32768, 32768, (Kind::Int16, Device::Cpu))
            .view_dtype(Kind::BFloat16);
        let finite = all
            .isfinite()
            .logical_and(&all.ge(-20.0))
            .logical_and(&all.le(8.0));
        let specials = Tensor::from_slice(&[
            f32::NEG_INFINITY,
            f32::INFINITY,
            -100.0,
            -88.0,
            -0.0,
            0.0,
            -1e-30,
        ])
        .to_kind(Kind::BFloat16);
        Tensor::cat(&[all.masked_select(&finite), specials], 0)
    }

    fn ulps_apart(a: &Tensor, b: &Tensor) -> Tensor {
        // Same-signed bf16 values are ordered like their bit patterns.
        let bits = |t: &Tensor| t.view_dtype(Kind::Int16).to_kind(Kind::Int);
        (bits(a) - bits(b)).abs()
    }

    #[test]
    fn bf16_elu_rounds_to_libtorchs_value_but_for_a_rare_one_ulp_tie() {
        let x = bf16_inputs();
        let ours = elu(&x);
        let libtorch = x.elu();
        assert_eq!(ours.kind(), Kind::BFloat16);
        let apart = ulps_apart(&ours, &libtorch);
        let max = apart.max().int64_value(&[]);
        let differing = apart.gt(0).sum(Kind::Int64).int64_value(&[]);
        let n = x.numel() as i64;
        assert!(max <= 1, "ELU is {max} bf16 ulps from libtorch's at worst");
        assert!(
            differing * 1000 < n,
            "{differing} of {n} values differ from libtorch's"
        );
        // Signed zeros and infinities exactly as libtorch: -0 -> -0, -inf -> -1, inf -> inf.
        let specials = x.narrow(0, n - 7, 7);
        let bits = |t: &Tensor| Vec::<i16>::try_from(t.view_dtype(Kind::Int16)).unwrap();
        assert_eq!(bits(&elu(&specials)), bits(&specials.elu()));
    }

    #[test]
    fn bf16_elu_gradient_is_libtorchs_within_one_ulp() {
        let x = bf16_inputs().set_requires_grad(true);
        let upstream =
            Tensor::randn([x.size()[0]], (Kind::Float, Device::Cpu)).to_kind(Kind::BFloat16);
        let grad = |y: Tensor| {
            let loss = (y * &upstream).sum(Kind::Float);
            let g = Tensor::run_backward(&[loss], &[&x], false, false);
            g[0].detach()
        };
        let ours = grad(elu(&x));
        let libtorch = grad(x.elu());
        // Below -87 the kernel flushes exp(x) to 0 where libtorch gives a subnormal.
        let normal = libtorch.abs().ge(1e-30);
        let apart = ulps_apart(
            &ours.masked_select(&normal),
            &libtorch.masked_select(&normal),
        );
        assert!(apart.max().int64_value(&[]) <= 1);
        let tiny = |t: &Tensor| t.masked_select(&normal.logical_not()).to_kind(Kind::Float);
        assert!(tiny(&ours).allclose(&tiny(&libtorch), 0.0, 1e-30, false));
    }

    #[test]
    fn bf16_elu_propagates_nan_and_takes_any_layout() {
        let x = Tensor::from_slice(&[f32::NAN, -1.0, 2.0, -3.0, 0.5, -0.25])
            .to_kind(Kind::BFloat16)
            .view([2, 3]);
        let strided = x.tr();
        let ours = elu(&strided);
        assert_eq!(ours.size(), vec![3, 2]);
        assert!(ours.get(0).get(0).isnan().int64_value(&[]) == 1);
        let rest = |t: &Tensor| t.to_kind(Kind::Float).flatten(0, 1).narrow(0, 1, 5);
        assert!(rest(&ours).allclose(&rest(&strided.elu()), 1e-2, 0.0, false));
    }

    #[test]
    fn fp32_elu_is_libtorchs_bit_for_bit() {
        let x = Tensor::randn([4096], (Kind::Float, Device::Cpu)) * 4.0;
        assert!(elu(&x).equal(&x.elu()));
    }
}
