// libtorch calls that tch 0.26 does not expose.
// - Autocast on the CPU: tch's `autocast` only sets the CUDA flag (and does nothing without
//   CUDA); libtorch 2.13 has CPU autocast, reached through the calls below. The state is
//   thread-local, as in PyTorch.
// - Loading libtorch_cuda: rustc links with --as-needed, so a tch binary does not keep
//   libtorch_cuda.so as a dependency, and libtorch sees no CUDA device until it is loaded.
// - Flushing subnormal floats to zero on the CPU (`torch.set_flush_denormal`).
#include <ATen/Context.h>
#include <ATen/autocast_mode.h>
#include <ATen/detail/CUDAHooksInterface.h>
#include <dlfcn.h>
#include <cstring>

namespace {
at::DeviceType device_type(int cuda) { return cuda ? at::kCUDA : at::kCPU; }
}

extern "C" {

void agents_autocast_bf16(int cuda, bool enabled) {
  at::autocast::set_autocast_dtype(device_type(cuda), at::kBFloat16);
  at::autocast::set_autocast_enabled(device_type(cuda), enabled);
  if (!enabled) {
    // Cached bf16 copies of the weights are stale once an optimiser has stepped.
    at::autocast::clear_cache();
  }
}

bool agents_autocast_enabled(int cuda) {
  return at::autocast::is_autocast_enabled(device_type(cuda));
}

// Whether the CUDA GPU has bf16 arithmetic (compute capability 8.0 or later, which cuDNN's bf16
// convolutions need): the hooks libtorch_cuda registers answer it, so load that first.
bool agents_cuda_bf16_supported() {
  return at::detail::getCUDAHooks().supportsBFloat16ConvolutionWithCuDNNv8();
}

// Sets (or clears) the calling thread's flush-to-zero and denormals-are-zero modes, as
// `torch.set_flush_denormal` does; threads created afterwards inherit them. Returns false
// where the CPU has no such modes (libtorch then changes nothing).
bool agents_set_flush_denormal(bool on) { return at::globalContext().setFlushDenormal(on); }

// Loads libtorch_cuda.so (found through the binary's rpath, next to libtorch_cpu.so). Returns
// true on success; otherwise writes the loader's reason into `err` (at most `len` bytes).
bool agents_load_libtorch_cuda(char* err, size_t len) {
  if (dlopen("libtorch_cuda.so", RTLD_NOW | RTLD_GLOBAL) != nullptr) {
    return true;
  }
  const char* why = dlerror();
  if (len > 0) {
    std::strncpy(err, why ? why : "unknown dlopen error", len - 1);
    err[len - 1] = '\0';
  }
  return false;
}

}
