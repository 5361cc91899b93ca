// CPU autocast for the agents crate. tch 0.26's `autocast` only sets the CUDA flag (and does
// nothing without CUDA); libtorch 2.13 has CPU autocast, reached through these three calls.
// The state is thread-local, as in PyTorch.
#include <ATen/autocast_mode.h>

extern "C" {

void agents_autocast_cpu_bf16(bool enabled) {
  at::autocast::set_autocast_dtype(at::kCPU, at::kBFloat16);
  at::autocast::set_autocast_enabled(at::kCPU, enabled);
  if (!enabled) {
    // Cached bf16 copies of the weights are stale once an optimiser has stepped.
    at::autocast::clear_cache();
  }
}

bool agents_autocast_cpu_enabled() {
  return at::autocast::is_autocast_enabled(at::kCPU);
}

}
