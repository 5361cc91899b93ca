// One Adam step over a whole parameter list: the global gradient norm, its clipping and the
// update, each one libtorch call over every tensor (`_foreach_norm`, `_foreach_mul_`,
// `_fused_adam_`) instead of ten small ops per parameter. The optimiser steps of a `cpu`-preset
// update were a tenth of SLAC's latent-model update, mostly per-op overhead and passes over
// the same moments. The update is torch.optim.Adam's (fused=True), without weight decay.
#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <cmath>
#include <cstring>
#include <exception>
#include <vector>

namespace {

void write_error(const char* what, char* err, size_t len) {
  if (len > 0) {
    std::strncpy(err, what, len - 1);
    err[len - 1] = '\0';
  }
}

}  // namespace

extern "C" {

// `params`, `m`, `v`: `n` handles each (tch's). Parameters without a gradient are skipped.
// Writes the pre-clip global L2 norm of the gradients to `norm`; when it is not finite, takes
// no step (the caller reports which gradient is bad). `clip` <= 0: no clipping. Returns false
// with libtorch's message in `err` on an exception (none crosses into Rust).
bool agents_adam_step(const at::Tensor* const* params, const at::Tensor* const* m,
                      const at::Tensor* const* v, size_t n, const at::Tensor* step, double lr,
                      double beta1, double beta2, double eps, double clip, double* norm,
                      char* err, size_t len) {
  try {
    c10::NoGradGuard no_grad;
    std::vector<at::Tensor> ps, gs, ms, vs, steps;
    for (size_t i = 0; i < n; ++i) {
      at::Tensor g = params[i]->grad();
      if (!g.defined()) {
        continue;
      }
      ps.push_back(*params[i]);
      gs.push_back(g);
      ms.push_back(*m[i]);
      vs.push_back(*v[i]);
      steps.push_back(*step);
    }
    *norm = 0.0;
    if (gs.empty()) {
      return true;
    }
    std::vector<at::Tensor> norms = at::_foreach_norm(gs, 2);
    *norm = at::stack(norms).square().sum().sqrt().item<double>();
    if (!std::isfinite(*norm)) {
      return true;
    }
    if (clip > 0.0 && *norm > clip) {
      at::_foreach_mul_(gs, clip / (*norm + 1e-6));
    }
    at::_fused_adam_(ps, gs, ms, vs, {}, steps, lr, beta1, beta2, 0.0, eps, false, false);
    return true;
  } catch (const std::exception& e) {
    write_error(e.what(), err, len);
    return false;
  }
}

}
