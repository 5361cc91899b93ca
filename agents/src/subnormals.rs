//! Subnormal floats flushed to zero on the CPU. A trained agent's Adam moments decay towards
//! zero through the subnormal range (the reference run's SLAC checkpoint: 13 % of its latent
//! model's Adam state, 31 % of its actor's), and x86 CPUs compute on subnormals through a
//! microcode assist, many times slower than on normal floats: a trained SLAC update cost ~5 %
//! more than a fresh one (docs/performance.md). With flush-to-zero and denormals-are-zero a
//! subnormal result or input is zero instead.

#[allow(unsafe_code)]
mod ffi {
    extern "C" {
        pub fn agents_set_flush_denormal(on: bool) -> bool;
    }
}

/// Flushes subnormals to zero in the calling thread and in every thread it creates from now
/// on: call it first thing in `main`, before libtorch starts its thread pools. Returns false
/// where the CPU has no such mode (then nothing changes).
pub fn flush_to_zero() -> bool {
    // SAFETY: a plain call into libtorch that sets the thread's floating-point control bits;
    // no pointers cross.
    #[allow(unsafe_code)]
    unsafe {
        ffi::agents_set_flush_denormal(true)
    }
}

#[cfg(test)]
mod tests {
    use tch::Tensor;

    /// 1e-30 × 1e-10 = 1e-40, below f32's smallest normal (1.18e-38).
    fn subnormal_product() -> f32 {
        let a = Tensor::from_slice(&[1e-30f32]);
        let b = Tensor::from_slice(&[1e-10f32]);
        (a * b).double_value(&[0]) as f32
    }

    // libtorch has the modes on x86-64 alone.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn a_subnormal_result_is_zero_after_flush_to_zero_and_only_in_threads_that_set_it() {
        // Each test thread starts with the default modes; a new thread is the clean check.
        let before = std::thread::spawn(subnormal_product).join().unwrap();
        assert!(before > 0.0 && before < f32::MIN_POSITIVE, "got {before}");
        let after = std::thread::spawn(|| {
            assert!(super::flush_to_zero(), "no flush-to-zero mode on this CPU");
            let inherited = std::thread::spawn(subnormal_product).join().unwrap();
            (subnormal_product(), inherited)
        })
        .join()
        .unwrap();
        assert_eq!(after, (0.0, 0.0), "a subnormal survived flush-to-zero");
    }
}
