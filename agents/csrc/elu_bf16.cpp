// ELU (alpha = 1) for bfloat16 CPU tensors, forward and backward, as one autograd function.
//
// Why: under bf16 autocast the imagination's MLPs feed bf16 activations to ELU, and libtorch's
// CPU kernel computes its negative branch with Sleef's expm1, about 7x the cost of its exp: on
// the `cpu` preset, ELU forward and backward were over a quarter of a bf16 imagination update.
// Here the negative branch is expm1 from a short polynomial, good to a few float ulps, far
// inside bf16's rounding step, so the result rounds to the same bf16 value as libtorch's but
// for the rare input whose float result lies within those ulps of a rounding boundary (the
// tests bound how rare; on a Xeon with AVX-512 no bf16 input from -20 to 8 is one). The
// gradient is g * exp(x) for x <= 0, from the saved input, as libtorch computes it.
//
// On x86-64, `target_clones` compiles each loop for x86-64-v4 (AVX-512), v3 (AVX2, FMA) and
// plain x86-64 and picks one when the program loads, so the same binary runs, vectorised, on
// every x86-64 CPU. The three give the same values but for FMA rounding: like bf16 itself,
// results are only promised identical on the same CPU. Elsewhere the compiler's own target
// is used.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/csrc/autograd/custom_function.h>

#include <cstdint>
#include <cstring>
#include <exception>

#if defined(__x86_64__)
#define AGENTS_EACH_X86_64_LEVEL \
  __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define AGENTS_EACH_X86_64_LEVEL
#endif

namespace {

// a ? b : c without a branch: GCC otherwise branches around the costlier side, and then the
// loops below do not vectorise.
inline float select(bool a, float b, float c) {
  uint32_t mask = 0u - uint32_t(a);
  uint32_t bb, cb;
  std::memcpy(&bb, &b, sizeof bb);
  std::memcpy(&cb, &c, sizeof cb);
  uint32_t r = (bb & mask) | (cb & ~mask);
  float f;
  std::memcpy(&f, &r, sizeof f);
  return f;
}

inline float bf16_to_float(uint16_t b) {
  uint32_t u = uint32_t(b) << 16;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// Round to nearest even, NaN kept quiet: c10::BFloat16's own rounding.
inline uint16_t float_to_bf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  uint16_t rounded = uint16_t((u + 0x7FFFu + ((u >> 16) & 1u)) >> 16);
  return f != f ? uint16_t(0x7FC0) : rounded;
}

// exp(x) - 1 and exp(x) for x <= 0 share their work: x = n ln2 + r with |r| <= ln2 / 2 (ln2
// split in two so that r is exact), q = expm1(r) from its Taylor series to degree 7 (error
// below 6e-9), and s = 2^n built in the exponent bits. Then expm1(x) = s q + (s - 1), which
// does not cancel: near 0, n = 0 and it is q itself. Below -87, s would be subnormal; x is
// clamped there, where expm1 is -1 and exp is flushed to 0 (only a gradient can see that).
struct ExpParts {
  float s;
  float q;
};

inline ExpParts exp_parts(float x) {
  float v = select(x < -87.0f, -87.0f, x);
  int n = int(v * 1.44269504f - 0.5f);  // truncation toward 0 of a negative value: a rounding
  float fn = float(n);
  float r = v - fn * 0.693359375f + fn * 2.12194440e-4f;
  float p = 1.0f / 5040.0f;
  p = p * r + 1.0f / 720.0f;
  p = p * r + 1.0f / 120.0f;
  p = p * r + 1.0f / 24.0f;
  p = p * r + 1.0f / 6.0f;
  p = p * r + 0.5f;
  p = p * r + 1.0f;
  uint32_t bits = uint32_t(n + 127) << 23;
  float s;
  std::memcpy(&s, &bits, sizeof s);
  return {s, p * r};
}

// Both branches are computed and one is selected, so that the loops vectorise. As in
// libtorch, a NaN input takes the identity branch (NaN out, the gradient passed through), and
// either zero is its own ELU with slope 1.
inline float elu(float v) {
  ExpParts e = exp_parts(v);
  return select(v < 0.0f, e.s * e.q + (e.s - 1.0f), v);
}

inline float elu_grad(float v, float g) {
  ExpParts e = exp_parts(v);
  float slope = select(v < -87.0f, 0.0f, e.s * e.q + e.s);
  return select(v < 0.0f, g * slope, g);
}

AGENTS_EACH_X86_64_LEVEL
void forward_bf16(const uint16_t* x, uint16_t* y, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    y[i] = float_to_bf16(elu(bf16_to_float(x[i])));
  }
}

AGENTS_EACH_X86_64_LEVEL
void backward_bf16(const uint16_t* x, const uint16_t* g, uint16_t* out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    out[i] = float_to_bf16(elu_grad(bf16_to_float(x[i]), bf16_to_float(g[i])));
  }
}

// Elements per task when libtorch runs more than one intra-op thread.
constexpr int64_t kGrain = 32768;

const uint16_t* bf16_data(const at::Tensor& t) {
  return reinterpret_cast<const uint16_t*>(t.const_data_ptr<at::BFloat16>());
}

uint16_t* bf16_data_mut(at::Tensor& t) {
  return reinterpret_cast<uint16_t*>(t.mutable_data_ptr<at::BFloat16>());
}

void check_input(const at::Tensor& t, const char* what) {
  TORCH_CHECK(t.device().is_cpu() && t.scalar_type() == at::kBFloat16,
              "agents' bf16 ELU takes bfloat16 CPU tensors; its ", what, " is ", t.toString());
}

struct Bf16Elu : public torch::autograd::Function<Bf16Elu> {
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& input) {
    check_input(input, "input");
    at::Tensor x = input.contiguous();
    at::Tensor y = at::empty_like(x, at::MemoryFormat::Contiguous);
    const uint16_t* src = bf16_data(x);
    uint16_t* dst = bf16_data_mut(y);
    at::parallel_for(0, x.numel(), kGrain, [&](int64_t begin, int64_t end) {
      forward_bf16(src + begin, dst + begin, end - begin);
    });
    ctx->save_for_backward({x});
    return y;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    at::Tensor x = ctx->get_saved_variables()[0];
    at::Tensor g = grads[0].to(at::kBFloat16).contiguous();
    check_input(g, "incoming gradient");
    at::Tensor out = at::empty_like(x, at::MemoryFormat::Contiguous);
    const uint16_t* xs = bf16_data(x);
    const uint16_t* gs = bf16_data(g);
    uint16_t* dst = bf16_data_mut(out);
    at::parallel_for(0, x.numel(), kGrain, [&](int64_t begin, int64_t end) {
      backward_bf16(xs + begin, gs + begin, dst + begin, end - begin);
    });
    return {out};
  }
};

void write_error(const char* what, char* err, size_t len) {
  if (len > 0) {
    std::strncpy(err, what, len - 1);
    err[len - 1] = '\0';
  }
}

}  // namespace

extern "C" {

// ELU of a bfloat16 CPU tensor (tch's handle), differentiable. Returns a new handle, or null
// with libtorch's message in `err` (at most `len` bytes): no exception crosses into Rust.
at::Tensor* agents_elu_bf16(const at::Tensor* input, char* err, size_t len) {
  try {
    return new at::Tensor(Bf16Elu::apply(*input));
  } catch (const std::exception& e) {
    write_error(e.what(), err, len);
    return nullptr;
  }
}

}
