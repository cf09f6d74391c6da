// Elementwise passes of the SAC update on raw float32 / bfloat16 buffers, each one loop over the
// data (fused: bias + ReLU + bfloat16 copy; ReLU mask + bias-gradient sum + bfloat16 copy; Adam +
// Polyak + bfloat16 copies). Compiled twice (AVX-512 and baseline x86-64) and picked at load time,
// so the library still runs on a CPU without AVX-512. bfloat16 values are raw uint16_t bits,
// rounded to nearest even exactly as c10::BFloat16 and Tensor::to(kBFloat16) (NaN -> 0x7FC0).
#pragma once

#include <cstdint>

namespace rheo::agents::kernels {

using bf16_t = std::uint16_t;

// y[r, j] = relu?(y[r, j] + bias[j]) in place; y16 (when not null) receives bf16(y).
void bias_act(float* y, std::int64_t rows, std::int64_t cols, const float* bias, bool relu, bf16_t* y16);
// y[r, j] = relu?(float(z16[r, j]) + bias[j]); y16 as above.
void bias_act_from_bf16(const bf16_t* z16, float* y, std::int64_t rows, std::int64_t cols, const float* bias, bool relu,
                        bf16_t* y16);
// Backward through a ReLU: g[r, j] = gx[r, j] if act[r, j] > 0 else 0 (gx may alias g, or come as
// bf16 gx16 when gx is null); g16 (not null) receives bf16(g); bias_grad (not null) = column sums
// of g, accumulated in double in `colsum` (cols entries of scratch).
void relu_backward(const float* gx, const bf16_t* gx16, const float* act, float* g, bf16_t* g16, std::int64_t rows,
                   std::int64_t cols, float* bias_grad, double* colsum);
// out[j] = sum over rows of g[r, j] (double accumulation in colsum).
void column_sum(const float* g, std::int64_t rows, std::int64_t cols, float* out, double* colsum);

void to_bf16(const float* x, bf16_t* y, std::int64_t n);
void from_bf16(const bf16_t* x, float* y, std::int64_t n);

// One Adam step (torch.optim.Adam, no weight decay) on n parameters, fused with what follows it:
//   m = beta1 m + (1 - beta1) g;  v = beta2 v + (1 - beta2) g^2  (g = grad + grad2 when grad2)
//   p -= step_size m / (sqrt(v) / bias2_sqrt + eps)
//   p16 = bf16(p)                          when p16
//   target = (1 - tau) target + tau p      when target (the Polyak average, after the step)
//   target16 = bf16(target)                when target16
struct AdamCoefficients {
  float beta1, one_minus_beta1, beta2, one_minus_beta2, step_size, bias2_sqrt, eps;
};
void adam_step(float* p, float* m, float* v, const float* grad, const float* grad2, std::int64_t n,
               const AdamCoefficients& c, bf16_t* p16, float* target, bf16_t* target16, float tau);

}  // namespace rheo::agents::kernels
