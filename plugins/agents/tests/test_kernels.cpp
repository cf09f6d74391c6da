// The fused loops of the SAC update against the libtorch operations they replace.
#include "rheo_agents/job_pair.hpp"
#include "rheo_agents/kernels.hpp"
#include "rheo_agents/nn.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <vector>

using namespace rheo::agents;
using kernels::bf16_t;

namespace {

std::vector<bf16_t> torch_bf16(const torch::Tensor& x) {
  const auto y = x.to(torch::kBFloat16).contiguous();
  std::vector<bf16_t> out(static_cast<std::size_t>(y.numel()));
  std::memcpy(out.data(), y.data_ptr(), out.size() * sizeof(bf16_t));
  return out;
}

torch::Tensor widen(const std::vector<bf16_t>& x, std::vector<std::int64_t> shape) {
  auto t = torch::empty(shape, torch::kBFloat16);
  std::memcpy(t.data_ptr(), x.data(), x.size() * sizeof(bf16_t));
  return t.to(torch::kFloat32);
}

}  // namespace

TEST(Kernels, Bf16RoundingIsLibtorchsBitForBit) {
  // Round to nearest even, ties included: every float whose low 16 bits are exactly 0x8000 is a
  // tie; plus random values over many binades, signed zeros, infinities, NaN and denormals.
  torch::manual_seed(3);
  auto x = torch::randn({4096}) * torch::exp(torch::randn({4096}) * 20);
  std::vector<float> extra{0.0f, -0.0f, std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                           std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::denorm_min(), 1e-40f,
                           std::numeric_limits<float>::max(), -std::numeric_limits<float>::max()};
  for (std::uint32_t hi = 0x3F80; hi < 0x3F80 + 64; ++hi) {  // ties with even and odd upper halves
    const std::uint32_t bits = (hi << 16) | 0x8000u;
    float f;
    std::memcpy(&f, &bits, 4);
    extra.push_back(f);
  }
  x = torch::cat({x, torch::tensor(extra)});
  std::vector<bf16_t> ours(static_cast<std::size_t>(x.numel()));
  kernels::to_bf16(x.data_ptr<float>(), ours.data(), x.numel());
  // NaN: any NaN pattern (c10's scalar conversion gives 0x7FC0, its AVX-512 one 0xFFFF).
  const auto theirs = torch_bf16(x);
  for (std::size_t i = 0; i < ours.size(); ++i) {
    const float xi = x[static_cast<std::int64_t>(i)].item<float>();
    if (std::isnan(xi))
      EXPECT_TRUE((ours[i] & 0x7F80u) == 0x7F80u && (ours[i] & 0x7Fu) != 0) << "NaN must stay NaN";
    else
      EXPECT_EQ(ours[i], theirs[i]) << "element " << i << " = " << xi;
  }
  std::vector<float> back(ours.size());
  kernels::from_bf16(ours.data(), back.data(), x.numel());
  const auto expect = x.to(torch::kBFloat16).to(torch::kFloat32);
  EXPECT_TRUE(torch::equal(torch::from_blob(back.data(), {x.numel()}).isnan(), expect.isnan()));
  const auto finite = ~expect.isnan();
  EXPECT_TRUE(torch::equal(torch::from_blob(back.data(), {x.numel()}).masked_select(finite), expect.masked_select(finite)));
}

TEST(Kernels, BiasReluAndItsBackwardMatchLibtorch) {
  // Exact: the same single float operations (add, max, select), no reassociation; the bias
  // gradient is a sum over 37 rows, accumulated in double here and by sum() in float (1e-6 rel).
  torch::manual_seed(4);
  const std::int64_t rows = 37, cols = 45;
  const auto z = torch::randn({rows, cols}), b = torch::randn({cols});
  auto y = z.clone();
  std::vector<bf16_t> y16(static_cast<std::size_t>(rows * cols));
  kernels::bias_act(y.data_ptr<float>(), rows, cols, b.data_ptr<float>(), true, y16.data());
  const auto expect = torch::relu(z + b);
  EXPECT_TRUE(torch::equal(y, expect));
  EXPECT_EQ(y16, torch_bf16(expect));
  auto linear = z.clone();
  kernels::bias_act(linear.data_ptr<float>(), rows, cols, b.data_ptr<float>(), false, nullptr);
  EXPECT_TRUE(torch::equal(linear, z + b));
  // From a bfloat16 GEMM output.
  const auto z16 = torch_bf16(z);
  auto y2 = torch::empty({rows, cols});
  kernels::bias_act_from_bf16(z16.data(), y2.data_ptr<float>(), rows, cols, b.data_ptr<float>(), true, nullptr);
  EXPECT_TRUE(torch::equal(y2, torch::relu(widen(z16, {rows, cols}) + b)));

  const auto gx = torch::randn({rows, cols});
  auto g = torch::empty({rows, cols}), gb = torch::empty({cols});
  std::vector<bf16_t> g16(static_cast<std::size_t>(rows * cols));
  std::vector<double> colsum(static_cast<std::size_t>(cols));
  kernels::relu_backward(gx.data_ptr<float>(), nullptr, y.data_ptr<float>(), g.data_ptr<float>(), g16.data(), rows, cols,
                         gb.data_ptr<float>(), colsum.data());
  const auto g_expect = torch::threshold_backward(gx, y, 0);
  EXPECT_TRUE(torch::equal(g, g_expect));
  EXPECT_EQ(g16, torch_bf16(g_expect));
  EXPECT_TRUE(torch::allclose(gb, g_expect.sum(0), 1e-6, 1e-6));
  // In place (gx aliasing g), as the update calls it.
  auto inplace = gx.clone();
  kernels::relu_backward(inplace.data_ptr<float>(), nullptr, y.data_ptr<float>(), inplace.data_ptr<float>(), nullptr, rows,
                         cols, nullptr, nullptr);
  EXPECT_TRUE(torch::equal(inplace, g_expect));
  auto colsum_out = torch::empty({cols});
  kernels::column_sum(gx.data_ptr<float>(), rows, cols, colsum_out.data_ptr<float>(), colsum.data());
  EXPECT_TRUE(torch::allclose(colsum_out, gx.sum(0), 1e-6, 1e-6));
}

TEST(Kernels, FusedAdamAndPolyakMatchTheTensorVersion) {
  // 20 steps of the fused loop against Adam::step_flat (libtorch tensor operations) and the
  // Polyak average as tensor operations. The two round differently at most where the tensor
  // version multiplies before it adds (or fuses): a few float32 ulps per step, so 1e-6 relative.
  torch::manual_seed(5);
  const std::int64_t n = 1000;
  auto p_ref = torch::randn({n}), p = p_ref.clone(), t_ref = torch::randn({n}), t = t_ref.clone();
  Adam ref(p_ref, {p_ref}, 1e-2), fused(p, {p}, 1e-2);
  std::vector<bf16_t> p16(n), t16(n);
  const float tau = 0.05f;
  for (int step = 0; step < 20; ++step) {
    const auto g = torch::randn({n}), g2 = torch::randn({n});
    ref.step_flat(g + g2);
    t_ref.mul_(1.0 - tau).add_(p_ref, tau);
    const auto c = fused.begin_flat_step();
    kernels::adam_step(p.data_ptr<float>(), fused.m_flat(), fused.v_flat(), g.data_ptr<float>(), g2.data_ptr<float>(), n, c,
                       p16.data(), t.data_ptr<float>(), t16.data(), tau);
  }
  EXPECT_EQ(ref.steps(), fused.steps());
  EXPECT_TRUE(torch::allclose(p, p_ref, 1e-6, 1e-6)) << (p - p_ref).abs().max().item<double>();
  EXPECT_TRUE(torch::allclose(t, t_ref, 1e-6, 1e-6)) << (t - t_ref).abs().max().item<double>();
  EXPECT_EQ(p16, torch_bf16(p));
  EXPECT_EQ(t16, torch_bf16(t));
}

TEST(JobPair, RunsEachJobExactlyOnceAndPassesExceptionsOn) {
  JobPair pair;
  std::atomic<int> count[2] = {0, 0};
  for (int r = 0; r < 2000; ++r) pair.run([&](int k) { count[k].fetch_add(1); });
  EXPECT_EQ(count[0].load(), 2000);
  EXPECT_EQ(count[1].load(), 2000);
  // Results written by either thread are visible after run() returns.
  std::vector<double> out(2);
  for (int r = 0; r < 200; ++r) {
    pair.run([&](int k) {
      double s = 0;
      for (int i = 0; i < 20000; ++i) s += std::sqrt(double(i + r + k));
      out[static_cast<std::size_t>(k)] = s;
    });
    double e0 = 0, e1 = 0;
    for (int i = 0; i < 20000; ++i) {
      e0 += std::sqrt(double(i + r));
      e1 += std::sqrt(double(i + r + 1));
    }
    ASSERT_EQ(out[0], e0);
    ASSERT_EQ(out[1], e1);
  }
  EXPECT_THROW(pair.run([](int k) {
    if (k == 1) throw std::runtime_error("job 1 failed");
  }),
               std::runtime_error);
  pair.run([&](int k) { count[k].fetch_add(1); });  // still usable afterwards
  EXPECT_EQ(count[0].load() + count[1].load(), 4002);
}
