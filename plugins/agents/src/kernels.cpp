#include "rheo_agents/kernels.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

// Two clones of every loop: AVX-512 (this project's CPU) and the x86-64 baseline, chosen once by
// the dynamic loader (GCC function multiversioning); the build itself stays generic.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define RHEO_CLONES __attribute__((target_clones("arch=x86-64-v4", "default")))
#else
#define RHEO_CLONES
#endif

namespace rheo::agents::kernels {

namespace {

// c10::BFloat16's round_to_nearest_even (NaN -> 0x7FC0), branch-free so that loops vectorise.
inline bf16_t round_bf16(float x) {
  const auto u = std::bit_cast<std::uint32_t>(x);
  const std::uint32_t rounded = (u + 0x7FFFu + ((u >> 16) & 1u)) >> 16;
  return static_cast<bf16_t>(x != x ? 0x7FC0u : rounded);
}

inline float widen_bf16(bf16_t x) { return std::bit_cast<float>(static_cast<std::uint32_t>(x) << 16); }

}  // namespace

RHEO_CLONES void bias_act(float* y, std::int64_t rows, std::int64_t cols, const float* bias, bool relu, bf16_t* y16) {
  for (std::int64_t r = 0; r < rows; ++r) {
    float* row = y + r * cols;
    if (relu) {
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) row[j] = std::max(row[j] + bias[j], 0.0f);
    } else {
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) row[j] += bias[j];
    }
    if (y16) {
      bf16_t* row16 = y16 + r * cols;
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) row16[j] = round_bf16(row[j]);
    }
  }
}

RHEO_CLONES void bias_act_from_bf16(const bf16_t* z16, float* y, std::int64_t rows, std::int64_t cols, const float* bias,
                                    bool relu, bf16_t* y16) {
  for (std::int64_t r = 0; r < rows; ++r) {
    const bf16_t* in = z16 + r * cols;
    float* row = y + r * cols;
    if (relu) {
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) row[j] = std::max(widen_bf16(in[j]) + bias[j], 0.0f);
    } else {
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) row[j] = widen_bf16(in[j]) + bias[j];
    }
    if (y16) {
      bf16_t* row16 = y16 + r * cols;
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) row16[j] = round_bf16(row[j]);
    }
  }
}

RHEO_CLONES void relu_backward(const float* gx, const bf16_t* gx16, const float* act, float* g, bf16_t* g16,
                               std::int64_t rows, std::int64_t cols, float* bias_grad, double* colsum) {
  if (bias_grad) std::fill(colsum, colsum + cols, 0.0);
  for (std::int64_t r = 0; r < rows; ++r) {
    const float* a = act + r * cols;
    float* out = g + r * cols;
    if (gx) {
      const float* in = gx + r * cols;
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) out[j] = a[j] > 0.0f ? in[j] : 0.0f;
    } else {
      const bf16_t* in = gx16 + r * cols;
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) out[j] = a[j] > 0.0f ? widen_bf16(in[j]) : 0.0f;
    }
    if (g16) {
      bf16_t* row16 = g16 + r * cols;
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) row16[j] = round_bf16(out[j]);
    }
    if (bias_grad) {
#pragma omp simd
      for (std::int64_t j = 0; j < cols; ++j) colsum[j] += double(out[j]);
    }
  }
  if (bias_grad)
    for (std::int64_t j = 0; j < cols; ++j) bias_grad[j] = static_cast<float>(colsum[j]);
}

RHEO_CLONES void column_sum(const float* g, std::int64_t rows, std::int64_t cols, float* out, double* colsum) {
  std::fill(colsum, colsum + cols, 0.0);
  for (std::int64_t r = 0; r < rows; ++r) {
    const float* row = g + r * cols;
#pragma omp simd
    for (std::int64_t j = 0; j < cols; ++j) colsum[j] += double(row[j]);
  }
  for (std::int64_t j = 0; j < cols; ++j) out[j] = static_cast<float>(colsum[j]);
}

RHEO_CLONES void to_bf16(const float* x, bf16_t* y, std::int64_t n) {
#pragma omp simd
  for (std::int64_t i = 0; i < n; ++i) y[i] = round_bf16(x[i]);
}

RHEO_CLONES void from_bf16(const bf16_t* x, float* y, std::int64_t n) {
#pragma omp simd
  for (std::int64_t i = 0; i < n; ++i) y[i] = widen_bf16(x[i]);
}

RHEO_CLONES void adam_step(float* p, float* m, float* v, const float* grad, const float* grad2, std::int64_t n,
                           const AdamCoefficients& c, bf16_t* p16, float* target, bf16_t* target16, float tau) {
  const float b1 = c.beta1, nb1 = c.one_minus_beta1, b2 = c.beta2, nb2 = c.one_minus_beta2;
  const float step = c.step_size, bias2_sqrt = c.bias2_sqrt, eps = c.eps, keep = 1.0f - tau;
  // Separate simple loops (measured: 0.4-0.7 ns per element in cache, where one loop with the
  // optional parts as conditions did not vectorise well: 3-8 ns).
  if (grad2) {
#pragma omp simd
    for (std::int64_t i = 0; i < n; ++i) {
      const float g = grad[i] + grad2[i];
      m[i] = b1 * m[i] + nb1 * g;
      v[i] = b2 * v[i] + nb2 * (g * g);
      p[i] -= step * (m[i] / (std::sqrt(v[i]) / bias2_sqrt + eps));
    }
  } else {
#pragma omp simd
    for (std::int64_t i = 0; i < n; ++i) {
      const float g = grad[i];
      m[i] = b1 * m[i] + nb1 * g;
      v[i] = b2 * v[i] + nb2 * (g * g);
      p[i] -= step * (m[i] / (std::sqrt(v[i]) / bias2_sqrt + eps));
    }
  }
  if (p16) {
#pragma omp simd
    for (std::int64_t i = 0; i < n; ++i) p16[i] = round_bf16(p[i]);
  }
  if (target) {
#pragma omp simd
    for (std::int64_t i = 0; i < n; ++i) target[i] = keep * target[i] + tau * p[i];
  }
  if (target16) {
#pragma omp simd
    for (std::int64_t i = 0; i < n; ++i) target16[i] = round_bf16(target[i]);
  }
}

}  // namespace rheo::agents::kernels
