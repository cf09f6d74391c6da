#include "rheo_agents/sac.hpp"

#include <rheo/errors.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

namespace fs = std::filesystem;
using namespace rheo::agents;

namespace {

rheo::TaskSpec box_spec(int obs, int act, double lo = -2, double hi = 3) {
  rheo::TaskSpec s;
  for (int i = 0; i < obs; ++i) {
    s.observation.low.push_back(-1);
    s.observation.high.push_back(1);
  }
  for (int i = 0; i < act; ++i) {
    s.action.low.push_back(lo);
    s.action.high.push_back(hi);
  }
  return s;
}

SacParams small_params() {
  SacParams p;
  p.hidden_sizes = {32, 32};
  p.batch_size = 16;
  p.replay_size = 1000;
  p.warmup_steps = 20;
  return p;
}

fs::path temp_dir(const std::string& name) {
  auto d = fs::temp_directory_path() / ("rheo_sac_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

// A deterministic stream of synthetic transitions (the environment is irrelevant here).
struct Feed {
  Feed(Rng r, int o_dim, int a_dim) : rng(r), obs(o_dim), act(a_dim) {}
  Rng rng;
  int obs, act;
  std::int64_t step = 0;
  std::vector<double> o, n, a;
  rheo::Transition next(Sac& agent) {
    o.resize(std::size_t(obs));
    n.resize(std::size_t(obs));
    for (auto& x : o) x = rng.uniform(-1, 1);
    for (auto& x : n) x = rng.uniform(-1, 1);
    a = agent.act(o, true);
    ++step;
    return rheo::Transition{o, a, rng.uniform(-1, 1), n, step % 37 == 0, step % 50 == 0, rheo::Flow{0.5, 0.1}};
  }
};

bool same_arrays(const NpzArchive& x, const NpzArchive& y) {
  if (x.size() != y.size()) return false;
  for (const auto& [k, v] : x) {
    auto it = y.find(k);
    if (it == y.end() || it->second.bytes != v.bytes || it->second.shape != v.shape) return false;
  }
  return true;
}

}  // namespace

TEST(Sac, SchemaDocumentsEveryParameter) {
  const auto s = sac_schema();
  for (const auto& p : s.params()) {
    EXPECT_FALSE(p.doc.empty()) << p.name;
    EXPECT_TRUE(p.default_value.has_value()) << p.name;
  }
  EXPECT_NE(s.find("gamma"), nullptr);
  EXPECT_NE(s.find("warmup_steps"), nullptr);
}

TEST(Sac, SquashedLogProbMatchesTheChangeOfVariables) {
  // log p(a) = log N(u; mean, std) - sum log(1 - tanh(u)^2), computed here in double from the
  // actor's own mean and log-std; float32 networks agree to ~1e-5 relative, 1e-3 absolute is loose.
  Rng rng(5);
  SquashedGaussianActor actor;
  actor.net = Mlp({3, 16, 4}, rng);
  actor.low = {-1, -1};
  actor.high = {1, 1};
  torch::NoGradGuard ng;
  const auto obs = torch::randn({8, 3});
  const auto noise = torch::randn({8, 2});
  const auto [a, logp] = actor.sample(obs, noise);
  const auto out = actor.net.forward(obs).to(torch::kFloat64);
  for (int b = 0; b < 8; ++b) {
    double expect = 0;
    for (int j = 0; j < 2; ++j) {
      const double mean = out[b][j].item<double>();
      const double ls = std::clamp(out[b][2 + j].item<double>(), -20.0, 2.0);
      const double u = mean + std::exp(ls) * noise[b][j].item<double>();
      EXPECT_NEAR(a[b][j].item<double>(), std::tanh(u), 1e-5);
      expect += -0.5 * std::pow((u - mean) / std::exp(ls), 2) - ls - 0.5 * std::log(2 * std::numbers::pi) -
                std::log(1 - std::tanh(u) * std::tanh(u));
    }
    EXPECT_NEAR(logp[b][0].item<double>(), expect, 1e-3) << b;
  }
}

TEST(Sac, ActionsStayInBoundsAndResetIsReproducible) {
  rheo::Context ctx;
  Sac a(small_params(), ctx), b(small_params(), ctx);
  a.setup(box_spec(3, 2));
  b.setup(box_spec(3, 2));
  a.reset(11);
  b.reset(11);
  const std::vector<double> obs{0.1, -0.2, 0.3};
  for (int i = 0; i < 50; ++i) {
    const auto x = a.act(obs, true), y = b.act(obs, true);
    EXPECT_EQ(x, y);
    for (double v : x) {
      EXPECT_GE(v, -2.0);
      EXPECT_LE(v, 3.0);
    }
  }
  EXPECT_EQ(a.act(obs, false), b.act(obs, false));
  b.reset(12);
  EXPECT_NE(a.act(obs, false), b.act(obs, false));  // other seed, other weights
}

TEST(Sac, CriticLearnsDiscountedValueAndRespectsTermination) {
  // Constant reward 1, alpha ~ 0: Q -> 1 / (1 - gamma) = 2 when never terminated (bootstrapped,
  // truncation included), Q -> 1 when every transition is terminal. 0.1 covers the remaining
  // optimisation error after 1500 updates of a small net (the two answers differ by 1).
  for (bool terminal : {false, true}) {
    SacParams p = small_params();
    p.gamma = 0.5;
    p.auto_alpha = false;
    p.initial_alpha = 1e-8;
    p.critic_lr = 3e-3;
    p.tau = 0.05;
    p.warmup_steps = 1 << 30;  // only explicit updates below
    rheo::Context ctx;
    Sac sac(p, ctx);
    sac.setup(box_spec(2, 1));
    sac.reset(3);
    Rng rng(4);
    for (int t = 0; t < 500; ++t) {
      std::vector<double> o{rng.uniform(-1, 1), rng.uniform(-1, 1)}, n{rng.uniform(-1, 1), rng.uniform(-1, 1)};
      std::vector<double> a{rng.uniform(-2, 3)};
      sac.observe(rheo::Transition{o, a, 1.0, n, terminal, !terminal && t % 20 == 19, {}});
    }
    std::map<std::string, double> m;
    for (int i = 0; i < 1500; ++i) m = sac.update();
    EXPECT_NEAR(m.at("q_mean"), terminal ? 1.0 : 2.0, 0.1) << (terminal ? "terminal" : "bootstrapped");
  }
}

TEST(Sac, TemperatureFallsWhenEntropyExceedsItsTarget) {
  SacParams p = small_params();
  p.target_entropy_per_action = -5.0;  // far below a fresh policy's entropy
  rheo::Context ctx;
  Sac sac(p, ctx);
  sac.setup(box_spec(2, 1));
  sac.reset(3);
  Feed feed{Rng(1), 2, 1};
  for (int t = 0; t < 100; ++t) sac.observe(feed.next(sac));
  EXPECT_GT(sac.updates(), 50);
  EXPECT_LT(sac.alpha(), 0.97);  // 80 Adam steps of lr 1e-3 on log alpha: about exp(-0.08)
}

TEST(Sac, CheckpointRoundTripIsBitExactAndContinuesIdentically) {
  // A small ring (replay_size 60 < 150 transitions) so the reload also covers a wrapped buffer.
  SacParams p = small_params();
  p.replay_size = 60;
  rheo::Context ctx;
  Sac a(p, ctx);
  a.setup(box_spec(3, 2));
  a.reset(21);
  Feed fa{Rng(8), 3, 2};
  for (int t = 0; t < 150; ++t) a.observe(fa.next(a));
  const auto dir = temp_dir("ckpt");
  a.save(dir);
  EXPECT_TRUE(fs::exists(dir / "checkpoint.npz"));
  EXPECT_TRUE(fs::exists(dir / "weights.npz"));

  Sac b(p, ctx);
  b.setup(box_spec(3, 2));
  b.reset(999);  // everything is overwritten by load
  b.load(dir);
  EXPECT_TRUE(same_arrays(a.state_arrays(), b.state_arrays()));
  EXPECT_EQ(a.total_steps(), b.total_steps());
  EXPECT_EQ(a.updates(), b.updates());

  Feed fb = fa;  // the same transition stream from here on
  for (int t = 0; t < 40; ++t) {
    const auto ma = a.observe(fa.next(a));
    const auto mb = b.observe(fb.next(b));
    ASSERT_EQ(fa.a, fb.a) << "exploration actions diverged at step " << t;
    ASSERT_EQ(ma, mb) << "update metrics diverged at step " << t;
  }
  EXPECT_TRUE(same_arrays(a.state_arrays(), b.state_arrays()));
  fs::remove_all(dir);
}

TEST(Sac, LoadRefusesAnotherTasksCheckpoint) {
  rheo::Context ctx;
  Sac a(small_params(), ctx), b(small_params(), ctx);
  a.setup(box_spec(3, 2));
  b.setup(box_spec(4, 2));
  const auto dir = temp_dir("mismatch");
  a.save(dir);
  EXPECT_THROW(b.load(dir), rheo::Error);
  EXPECT_THROW(b.load(dir / "nowhere"), rheo::Error);
  fs::remove_all(dir);
}

TEST(Sac, ExportedActorReproducesThePolicy) {
  rheo::Context ctx;
  Sac a(small_params(), ctx);
  a.setup(box_spec(3, 2));
  a.reset(5);
  const auto dir = temp_dir("export");
  a.save(dir);
  const auto actor = load_sac_actor(dir);
  Rng unused(0);
  const std::vector<double> obs{0.3, 0.1, -0.7};
  EXPECT_EQ(actor.act(obs, false, unused), a.act(obs, false));
  fs::remove_all(dir);
}

TEST(Sac, BeginEpisodeRestartsTheStepCountTheBufferRecords) {
  // An episode cut short without terminated/truncated (a diverged fluid) must not run on into
  // the next one's step indices: the flow estimator cuts its windows by them.
  rheo::Context ctx;
  Sac sac(small_params(), ctx);
  sac.setup(box_spec(2, 1));
  const std::vector<double> o{0.1, 0.2}, a{0.5};
  sac.begin_episode(o);
  for (int k = 0; k < 3; ++k) sac.observe(rheo::Transition{o, a, 0.0, o, false, false, {}});
  sac.begin_episode(o);
  sac.observe(rheo::Transition{o, a, 0.0, o, false, false, {}});
  const auto& r = sac.replay();
  EXPECT_EQ(r.episode_step(r.slot(2)), 2);
  EXPECT_EQ(r.episode_step(r.slot(3)), 0);
}

namespace {

// Per parameter tensor: max |manual - reference| <= tolerance * max |reference|, or with
// `norm`, ||manual - reference|| <= tolerance ||reference|| (Frobenius).
void expect_close(const std::vector<torch::Tensor>& manual, const std::vector<torch::Tensor>& reference, double tolerance,
                  const char* what, bool norm = false) {
  ASSERT_EQ(manual.size(), reference.size()) << what;
  for (std::size_t i = 0; i < manual.size(); ++i) {
    ASSERT_EQ(manual[i].sizes(), reference[i].sizes()) << what << " " << i;
    const double scale = norm ? reference[i].norm().item<double>() : reference[i].abs().max().item<double>();
    const double err = norm ? (manual[i] - reference[i]).norm().item<double>()
                            : (manual[i] - reference[i]).abs().max().item<double>();
    EXPECT_GT(scale, 0.0) << what << " tensor " << i << " has an all-zero gradient";
    EXPECT_LE(err, tolerance * scale) << what << " tensor " << i << ": max error " << err << " of " << scale;
  }
}

std::array<SacGradients, 2> gradients_after_some_training(bool bf16_hidden, bool* copies_current = nullptr) {
  SacParams p = small_params();
  p.batch_size = 64;
  p.hidden_sizes = {32, 32, 32};  // two hidden-to-hidden layers (the bf16 ones) per network
  p.log_std_max = 0.5;  // some raw log-stds fall outside the clamp: its zero gradient is covered
  p.bf16_hidden = bf16_hidden;
  rheo::Context ctx;
  Sac sac(p, ctx);
  sac.setup(box_spec(5, 3));
  sac.reset(4);
  Feed feed{Rng(2), 5, 3};
  for (int t = 0; t < 120; ++t) sac.observe(feed.next(sac));  // trained a little: no symmetric state
  if (copies_current) *copies_current = sac.bf16_copies_current();
  return sac.gradients_manual_and_autograd();
}

}  // namespace

TEST(Sac, HandWrittenGradientsMatchAutograd) {
  // The update's hand-written backward pass against libtorch autograd on the same minibatch, for
  // the temperature, the twin critics and the actor (through the critics and the tanh-squashed
  // Gaussian). Both run in float32 with different summation orders, so they agree to rounding:
  // 1e-5 of the largest entry per tensor (float32 eps 1.2e-7 times sums over the batch of 64 and
  // the 32-wide layers, with margin); a wrong term is off by O(1) (a flipped sign: 5x the scale).
  const auto g = gradients_after_some_training(false);
  expect_close(g[0].alpha, g[1].alpha, 1e-5, "alpha");
  expect_close(g[0].critic, g[1].critic, 1e-5, "critic");
  expect_close(g[0].actor, g[1].actor, 1e-5, "actor");
}

TEST(Sac, Bf16HiddenLayersGiveTheFloat32GradientsToBf16Rounding) {
  if (!bf16_gemm_supported()) GTEST_SKIP() << "this CPU has no AVX512-BF16 (bf16_hidden is refused on it)";
  // bf16_hidden rounds the hidden-to-hidden GEMMs' inputs and outputs to bfloat16 (8-bit
  // mantissa, relative rounding 2^-9 = 0.2%). The gradients are sums with much cancellation (over
  // the batch, over the layer width, through ReLU masks), which amplifies that: measured 0.2% to 4%
  // relative (Frobenius) per tensor here, largest in the actor's first layers (two bf16 layers of
  // back-propagation above them). So 10%; a wiring error (wrong weight, missing mask) is O(1).
  // The bfloat16 weight copies must equal the float32 weights rounded after every update (a stale
  // copy would move the gradients by about one Adam step, too little for this tolerance to see).
  bool copies_current = false;
  const auto g = gradients_after_some_training(true, &copies_current);
  EXPECT_TRUE(copies_current) << "a bfloat16 weight copy is stale";
  expect_close(g[0].alpha, g[1].alpha, 1e-2, "alpha", true);
  expect_close(g[0].critic, g[1].critic, 0.1, "critic", true);
  expect_close(g[0].actor, g[1].actor, 0.1, "actor", true);
}

namespace {

// Every learned tensor after `steps` environment steps (updates from step warmup_steps on).
NpzArchive state_after_training(int threads, bool bf16_hidden, std::int64_t batch, int steps) {
  SacParams p = small_params();
  p.batch_size = batch;
  p.threads = threads;
  p.bf16_hidden = bf16_hidden;
  rheo::Context ctx;
  Sac sac(p, ctx);
  sac.setup(box_spec(5, 3));
  sac.reset(9);
  Feed feed{Rng(4), 5, 3};
  for (int t = 0; t < steps; ++t) sac.observe(feed.next(sac));
  return sac.state_arrays();
}

}  // namespace

TEST(Sac, TwoThreadsGiveTheOneThreadNumbersExactly) {
  // The update is split into pairs of jobs whose arithmetic does not depend on which thread runs
  // them (every GEMM single-threaded, the actor's batch halves fixed by the batch size), so
  // threads = 2 must reproduce threads = 1 byte for byte; an odd batch (16 + 17 rows) and a batch
  // of one (an empty first half) included. A race between the two threads would break it.
  for (std::int64_t batch : {33, 1}) {
    const auto one = state_after_training(1, false, batch, 80), two = state_after_training(2, false, batch, 80);
    EXPECT_TRUE(same_arrays(one, two)) << "batch " << batch;
  }
  if (bf16_gemm_supported()) {
    EXPECT_TRUE(same_arrays(state_after_training(1, true, 33, 80), state_after_training(2, true, 33, 80))) << "bf16_hidden";
  }
}
