#include "rheo_agents/sac.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <functional>
#include <numbers>

#include <thread>

namespace rheo::agents {

Schema sac_schema() {
  const SacParams d;
  Schema s;
  s.integers("hidden_sizes", "1", d.hidden_sizes, "hidden layer widths of actor and critics (ReLU)").range(1, 4096);
  s.real("actor_lr", "1", d.actor_lr, "Adam learning rate of the actor (paper: 3e-4)").range(1e-7, 1.0);
  s.real("critic_lr", "1", d.critic_lr, "Adam learning rate of the twin critics (paper: 1e-3)").range(1e-7, 1.0);
  s.real("alpha_lr", "1", d.alpha_lr, "Adam learning rate of log(alpha), the temperature (paper: 1e-3)").range(1e-7, 1.0);
  s.real("gamma", "1", d.gamma, "discount factor (paper: 0.9; Pendulum reference: 0.99)").range(0.0, 1.0);
  s.real("tau", "1", d.tau, "Polyak factor of the target critics per update").range(1e-6, 1.0);
  s.integer("batch_size", "transitions", d.batch_size, "minibatch size per update").range(1, 65536);
  s.integer("replay_size", "transitions", d.replay_size, "replay buffer capacity (the latest are kept)").range(1, 1e8);
  s.integer("warmup_steps", "steps", d.warmup_steps, "first steps with uniform random actions and no updates").range(0, 1e9);
  s.integer("updates_per_step", "1", d.updates_per_step, "gradient updates per environment step after warm-up").range(0, 1000);
  s.real("initial_alpha", "1", d.initial_alpha, "initial entropy temperature").range(1e-8, 1e3);
  s.boolean("auto_alpha", d.auto_alpha, "learn alpha toward the target entropy (false: alpha fixed at initial_alpha)");
  s.real("target_entropy_per_action", "nats", d.target_entropy_per_action, "target entropy = this x dim(A) (SAC: -1)").range(-100.0, 100.0);
  s.real("log_std_min", "1", d.log_std_min, "lower clamp of the policy's log standard deviation").range(-50.0, 0.0);
  s.real("log_std_max", "1", d.log_std_max, "upper clamp of the policy's log standard deviation").range(-10.0, 10.0);
  s.integer("threads", "1", d.threads, "threads of the update: 2 (or more) runs its job pairs on a helper thread, each GEMM single-threaded; same numbers as 1").range(1, 256);
  s.boolean("bf16_hidden", d.bf16_hidden, "hidden-to-hidden GEMMs of the update in bfloat16 (fp32 accumulation, oneDNN; needs AVX512-BF16); parameters stay float32");
  return s;
}

bool bf16_gemm_supported() {
#if defined(__x86_64__) && defined(__GNUC__)
  return __builtin_cpu_supports("avx512bf16");
#else
  return false;
#endif
}

SacParams sac_params(const Config& c) {
  SacParams p;
  p.hidden_sizes = c.get<std::vector<std::int64_t>>("hidden_sizes");
  if (p.hidden_sizes.empty()) c.fail("hidden_sizes", "needs at least one hidden layer");
  p.actor_lr = c.get<double>("actor_lr");
  p.critic_lr = c.get<double>("critic_lr");
  p.alpha_lr = c.get<double>("alpha_lr");
  p.gamma = c.get<double>("gamma");
  p.tau = c.get<double>("tau");
  p.batch_size = c.get<std::int64_t>("batch_size");
  p.replay_size = c.get<std::int64_t>("replay_size");
  p.warmup_steps = c.get<std::int64_t>("warmup_steps");
  p.updates_per_step = c.get<std::int64_t>("updates_per_step");
  p.initial_alpha = c.get<double>("initial_alpha");
  p.auto_alpha = c.get<bool>("auto_alpha");
  p.target_entropy_per_action = c.get<double>("target_entropy_per_action");
  p.log_std_min = c.get<double>("log_std_min");
  p.log_std_max = c.get<double>("log_std_max");
  if (p.log_std_min >= p.log_std_max)
    c.fail("log_std_max", "must exceed log_std_min (" + std::to_string(p.log_std_min) + ")");
  if (p.batch_size > p.replay_size)
    c.fail("batch_size", "exceeds replay_size (" + std::to_string(p.replay_size) + "): no batch could ever be drawn");
  p.threads = c.get<int>("threads");
  p.bf16_hidden = c.get<bool>("bf16_hidden");
  if (p.bf16_hidden && !bf16_gemm_supported())
    c.fail("bf16_hidden", "this CPU has no AVX512-BF16 instructions: bfloat16 GEMMs would be emulated, slower than float32");
  return p;
}

// ---------------------------------------------------------------------------------------------
// Policy

std::pair<torch::Tensor, torch::Tensor> SquashedGaussianActor::sample(const torch::Tensor& obs,
                                                                      const torch::Tensor& noise) const {
  const auto out = net.forward(obs);
  const auto parts = out.chunk(2, 1);
  const auto mean = parts[0];
  const auto log_std = parts[1].clamp(log_std_min, log_std_max);
  const auto u = mean + log_std.exp() * noise;
  const auto a = torch::tanh(u);
  // log N(u; mean, std) with (u - mean) / std = noise, minus log|d tanh(u)/du| in the stable form
  // log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)).
  const double half_log_2pi = 0.5 * std::log(2.0 * std::numbers::pi);
  auto log_prob = (-0.5 * noise.pow(2) - log_std - half_log_2pi).sum(1, true);
  log_prob = log_prob - (2.0 * (std::log(2.0) - u - torch::nn::functional::softplus(-2.0 * u))).sum(1, true);
  return {a, log_prob};
}

torch::Tensor SquashedGaussianActor::deterministic(const torch::Tensor& obs) const {
  return torch::tanh(net.forward(obs).chunk(2, 1)[0]);
}

std::vector<double> SquashedGaussianActor::to_env(const torch::Tensor& normalized) const {
  const auto a = normalized.to(torch::kFloat64).contiguous();
  const double* p = a.data_ptr<double>();
  std::vector<double> out(low.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = std::clamp(low[i] + (p[i] + 1.0) * 0.5 * (high[i] - low[i]), low[i], high[i]);
  return out;
}

std::vector<double> SquashedGaussianActor::to_normalized(std::span<const double> env_action) const {
  std::vector<double> out(low.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = std::clamp(2.0 * (env_action[i] - low[i]) / (high[i] - low[i]) - 1.0, -1.0, 1.0);
  return out;
}

std::vector<double> SquashedGaussianActor::act(std::span<const double> observation, bool explore, Rng& rng) const {
  torch::NoGradGuard no_grad;
  std::vector<float> o(observation.begin(), observation.end());
  const auto obs = torch::from_blob(o.data(), {1, static_cast<std::int64_t>(o.size())}, torch::kFloat32);
  if (!explore) return to_env(deterministic(obs)[0]);
  std::vector<float> eps(low.size());
  for (auto& e : eps) e = static_cast<float>(rng.normal());
  const auto noise = torch::from_blob(eps.data(), {1, static_cast<std::int64_t>(eps.size())}, torch::kFloat32);
  return to_env(sample(obs, noise).first[0]);
}

SquashedGaussianActor load_sac_actor(const std::filesystem::path& dir) {
  const auto file = dir / "weights.npz";
  if (!std::filesystem::exists(file))
    throw Error("no sac checkpoint in '" + dir.string() + "': " + file.filename().string() + " is missing");
  const auto a = read_npz(file);
  const auto fmt = require(a, "meta.format", file).string();
  if (fmt != "rheo-sac-1") throw Error(file.string() + ": format '" + fmt + "', expected rheo-sac-1");
  SquashedGaussianActor actor;
  auto sizes = require(a, "meta.actor_sizes", file).int64s();
  Rng unused(0);
  actor.net = Mlp(sizes, unused);
  actor.net.load(a, "actor", file.string());
  actor.low = require(a, "meta.action_low", file).doubles();
  actor.high = require(a, "meta.action_high", file).doubles();
  const auto clamp = require(a, "meta.log_std_clamp", file).doubles();
  actor.log_std_min = clamp.at(0);
  actor.log_std_max = clamp.at(1);
  return actor;
}

// ---------------------------------------------------------------------------------------------
// Agent

Sac::Sac(SacParams params, const Context& context) : p_(std::move(params)), context_(context) {}

void Sac::setup(const TaskSpec& spec) {
  if (spec.action.size() == 0) throw Error("sac: the task has no actions to learn");
  if (spec.observation.size() == 0) throw Error("sac: the task has no observations");
  for (std::size_t i = 0; i < spec.action.size(); ++i)
    if (!std::isfinite(spec.action.low[i]) || !std::isfinite(spec.action.high[i]) ||
        spec.action.high[i] <= spec.action.low[i])
      throw Error("sac: action " + std::to_string(i) + " needs finite bounds with low < high");
  spec_ = spec;
  obs_dim_ = static_cast<std::int64_t>(spec.observation.size());
  act_dim_ = static_cast<std::int64_t>(spec.action.size());
  is_setup_ = true;
  reset(1);
}

void Sac::require_setup(const char* what) const {
  if (!is_setup_) throw Error(std::string("sac: ") + what + " before setup(): the task's spaces are not known yet");
}

namespace {

// Parameter count of an MLP of `sizes`.
std::int64_t parameter_count(const std::vector<std::int64_t>& sizes) {
  std::int64_t n = 0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) n += sizes[l + 1] * sizes[l] + sizes[l + 1];
  return n;
}

// Two MLPs of `sizes` in one flat buffer, layer by layer: weight l [2, out, in], then bias l [2, out].
TwinParams twin_storage(const std::vector<std::int64_t>& sizes) {
  TwinParams t;
  t.flat = torch::zeros({2 * parameter_count(sizes)}, torch::kFloat32);
  std::int64_t offset = 0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    const std::int64_t out = sizes[l + 1], in = sizes[l];
    t.weight.push_back(t.flat.narrow(0, offset, 2 * out * in).view({2, out, in}));
    offset += 2 * out * in;
    t.bias.push_back(t.flat.narrow(0, offset, 2 * out).view({2, out}));
    offset += 2 * out;
  }
  return t;
}

// Member `which` (0 or 1) of a twin as an Mlp sharing its storage.
Mlp twin_member(const std::vector<std::int64_t>& sizes, const TwinParams& t, std::int64_t which) {
  std::vector<torch::Tensor> w, b;
  for (std::size_t l = 0; l < t.weight.size(); ++l) {
    w.push_back(t.weight[l][which]);
    b.push_back(t.bias[l][which]);
  }
  return Mlp(sizes, w, b);
}

// Numerically stable log(1 + e^x).
double softplus(double x) { return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); }
double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

torch::Tensor zeros(std::initializer_list<std::int64_t> shape) { return torch::zeros(shape, torch::kFloat32); }

kernels::bf16_t* bf16_data(const torch::Tensor& t) {
  return t.defined() ? reinterpret_cast<kernels::bf16_t*>(t.data_ptr()) : nullptr;
}
float* f32(const torch::Tensor& t) { return t.data_ptr<float>(); }

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}


}  // namespace

void Sac::build() {
  torch::NoGradGuard no_grad;
  // Each GEMM of the update runs on one thread, inside the update's own jobs (run_pair), so
  // OpenBLAS's pool and libtorch's OpenMP pool both stay at one thread.
  set_torch_threads(1);
  if (p_.threads > 1 && !pair_) pair_ = std::make_unique<JobPair>();
  if (p_.threads < 2) pair_.reset();
  std::vector<std::int64_t> actor_sizes{obs_dim_};
  std::vector<std::int64_t> critic_sizes{obs_dim_ + act_dim_};
  for (auto h : p_.hidden_sizes) {
    actor_sizes.push_back(h);
    critic_sizes.push_back(h);
  }
  actor_sizes.push_back(2 * act_dim_);
  critic_sizes.push_back(1);
  // Initial values drawn in the same order as separate networks (actor, critic 1, critic 2, the
  // two targets' own draws, which the copies then overwrite), then moved into flat storage.
  const Mlp actor_init(actor_sizes, rng_);
  const Mlp critic1_init(critic_sizes, rng_), critic2_init(critic_sizes, rng_);
  const Mlp target1_init(critic_sizes, rng_), target2_init(critic_sizes, rng_);
  (void)target1_init;
  (void)target2_init;
  const std::size_t L = actor_sizes.size() - 1;

  actor_flat_ = torch::zeros({parameter_count(actor_sizes)}, torch::kFloat32);
  for (auto& g : actor_grad_) g = torch::zeros_like(actor_flat_);
  actor_view_ = MlpView{};
  actor_grad_view_ = {};
  actor_weight16_.clear();
  actor_segments_.clear();
  std::int64_t offset = 0;
  for (std::size_t l = 0; l < L; ++l) {
    const std::int64_t out = actor_sizes[l + 1], in = actor_sizes[l];
    actor_view_.w.push_back(actor_flat_.narrow(0, offset, out * in).view({out, in}));
    for (int h = 0; h < 2; ++h) actor_grad_view_[h].w.push_back(actor_grad_[h].narrow(0, offset, out * in).view({out, in}));
    torch::Tensor w16;
    if (is_bf16_layer(l, L)) {
      w16 = torch::zeros({out, in}, torch::kBFloat16);
      actor_weight16_.push_back(w16);
    }
    actor_view_.w16.push_back(w16);
    actor_segments_.push_back({offset, out * in, bf16_data(w16), nullptr});
    offset += out * in;
    actor_view_.b.push_back(actor_flat_.narrow(0, offset, out));
    for (int h = 0; h < 2; ++h) actor_grad_view_[h].b.push_back(actor_grad_[h].narrow(0, offset, out));
    actor_segments_.push_back({offset, out, nullptr, nullptr});
    offset += out;
  }
  actor_.net = Mlp(actor_sizes, actor_view_.w, actor_view_.b);
  actor_.net.copy_from(actor_init);
  actor_.log_std_min = p_.log_std_min;
  actor_.log_std_max = p_.log_std_max;
  actor_.low = spec_.action.low;
  actor_.high = spec_.action.high;

  critics_ = twin_storage(critic_sizes);
  targets_ = twin_storage(critic_sizes);
  critic_grads_ = twin_storage(critic_sizes);
  critic1_ = twin_member(critic_sizes, critics_, 0);
  critic2_ = twin_member(critic_sizes, critics_, 1);
  target1_ = twin_member(critic_sizes, targets_, 0);
  target2_ = twin_member(critic_sizes, targets_, 1);
  critic1_.copy_from(critic1_init);
  critic2_.copy_from(critic2_init);
  targets_.flat.copy_(critics_.flat);
  for (TwinParams* t : {&critics_, &targets_})
    for (std::size_t l = 0; l < L; ++l)
      t->weight16.push_back(is_bf16_layer(l, L) ? torch::zeros({2, critic_sizes[l + 1], critic_sizes[l]}, torch::kBFloat16)
                                                : torch::Tensor());
  for (int c = 0; c < 2; ++c) {
    critic_view_[c] = target_view_[c] = critic_grad_view_[c] = MlpView{};
    critic_segments_[c].clear();
    for (std::size_t l = 0; l < L; ++l) {
      const bool half = is_bf16_layer(l, L);
      critic_view_[c].w.push_back(critics_.weight[l][c]);
      critic_view_[c].b.push_back(critics_.bias[l][c]);
      critic_view_[c].w16.push_back(half ? critics_.weight16[l][c] : torch::Tensor());
      target_view_[c].w.push_back(targets_.weight[l][c]);
      target_view_[c].b.push_back(targets_.bias[l][c]);
      target_view_[c].w16.push_back(half ? targets_.weight16[l][c] : torch::Tensor());
      critic_grad_view_[c].w.push_back(critic_grads_.weight[l][c]);
      critic_grad_view_[c].b.push_back(critic_grads_.bias[l][c]);
      // The targets share the critics' layout, so a stretch has the same offset in both.
      critic_segments_[c].push_back({offset_in(critics_.flat, critics_.weight[l][c]), critics_.weight[l][c].numel(),
                                     bf16_data(critic_view_[c].w16[l]), bf16_data(target_view_[c].w16[l])});
      critic_segments_[c].push_back(
          {offset_in(critics_.flat, critics_.bias[l][c]), critics_.bias[l][c].numel(), nullptr, nullptr});
    }
  }
  for (MlpView* v : {&actor_view_, &critic_view_[0], &critic_view_[1], &target_view_[0], &target_view_[1]})
    for (std::size_t l = 0; l < L; ++l) {
      v->wt.push_back(v->w[l].t());
      v->w16t.push_back(v->w16[l].defined() ? v->w16[l].t() : torch::Tensor());
    }

  log_alpha_ = torch::full({1}, std::log(p_.initial_alpha), torch::kFloat32).requires_grad_(true);
  actor_opt_ = Adam(actor_flat_, actor_.net.parameters(), p_.actor_lr);
  auto cp = critic1_.parameters();
  for (auto& t : critic2_.parameters()) cp.push_back(t);
  critic_opt_ = Adam(critics_.flat, cp, p_.critic_lr);
  alpha_opt_ = Adam(log_alpha_, {log_alpha_}, p_.alpha_lr);

  build_workspace(actor_sizes, critic_sizes);
  refresh_bf16();

  replay_ = ReplayBuffer();  // free the old buffer first: peak memory one buffer, not two
  replay_ = ReplayBuffer(static_cast<std::size_t>(p_.replay_size), static_cast<std::size_t>(obs_dim_),
                         static_cast<std::size_t>(act_dim_));
  total_steps_ = updates_ = episode_step_ = 0;
}

void Sac::build_workspace(const std::vector<std::int64_t>& actor_sizes, const std::vector<std::int64_t>& critic_sizes) {
  const std::int64_t B = p_.batch_size, O = obs_dim_, A = act_dim_;
  const auto bf16 = torch::kBFloat16;
  ws_ = SacWorkspace{};
  ws_.batch = B;
  ws_.actor_in = zeros({2 * B, O});
  ws_.noise = zeros({2 * B, A});
  ws_.log_prob = zeros({2 * B});
  ws_.critic_in = zeros({B, O + A});
  ws_.target_in = zeros({B, O + A});
  ws_.policy_in = zeros({B, O + A});
  ws_.reward = zeros({B});
  ws_.not_done = zeros({B});
  ws_.target = zeros({B});
  ws_.alpha_grad = zeros({1});
  auto widest = [](const std::vector<std::int64_t>& sizes) { return *std::max_element(sizes.begin(), sizes.end()); };
  auto make_pass = [&](const std::vector<std::int64_t>& sizes, bool backward) {
    const std::size_t L = sizes.size() - 1;
    MlpPass m;
    m.act.resize(L);
    m.act16.resize(L);
    m.z16.resize(L);
    m.gx16.resize(L);
    m.gw16.resize(L);
    m.grad.resize(L + 1);
    m.grad16.resize(L + 1);
    for (std::size_t k = 1; k < L; ++k) m.act[k] = zeros({B, sizes[k]});
    m.out = zeros({B, sizes[L]});
    if (backward)
      for (std::size_t k = 1; k <= L; ++k) m.grad[k] = zeros({B, sizes[k]});
    for (std::size_t l = 0; l < L; ++l) {
      if (!is_bf16_layer(l, L)) continue;
      m.act16[l] = torch::zeros({B, sizes[l]}, bf16);
      m.z16[l] = torch::zeros({B, sizes[l + 1]}, bf16);
      if (backward) {
        m.grad16[l + 1] = torch::zeros({B, sizes[l + 1]}, bf16);
        m.gx16[l] = torch::zeros({B, sizes[l]}, bf16);
        m.gw16[l] = torch::zeros({sizes[l + 1], sizes[l]}, bf16);
      }
    }
    m.colsum.assign(static_cast<std::size_t>(widest(sizes)), 0.0);
    return m;
  };
  ws_.actor[0] = make_pass(actor_sizes, true);
  ws_.actor[1] = make_pass(actor_sizes, false);
  for (int c = 0; c < 2; ++c) {
    ws_.critic[c] = make_pass(critic_sizes, true);
    ws_.dq_da[c] = zeros({B, A});
    ws_.actor_rows[c] = ws_.actor_in.narrow(0, c * B, B);
  }
  // Row halves of the actor's pass on s, each with its own weight-gradient and sum scratch, so
  // that the two halves of its backward pass can run at once.
  const std::int64_t half0 = B / 2;
  for (int h = 0; h < 2; ++h) {
    const std::int64_t r0 = h == 0 ? 0 : half0, n = h == 0 ? half0 : B - half0;
    auto rows = [&](const torch::Tensor& t) { return t.defined() ? t.narrow(0, r0, n) : t; };
    const MlpPass& full = ws_.actor[0];
    MlpPass v;
    for (const auto& t : full.act) v.act.push_back(rows(t));
    for (const auto& t : full.act16) v.act16.push_back(rows(t));
    for (const auto& t : full.grad) v.grad.push_back(rows(t));
    for (const auto& t : full.grad16) v.grad16.push_back(rows(t));
    for (const auto& t : full.gx16) v.gx16.push_back(rows(t));
    for (const auto& t : full.gw16) v.gw16.push_back(t.defined() ? torch::zeros_like(t) : t);
    v.z16.resize(full.z16.size());
    v.out = rows(full.out);
    v.colsum = full.colsum;
    ws_.actor_half[h] = std::move(v);
    ws_.half_rows[h] = ws_.actor_in.narrow(0, r0, n);
  }
}

void Sac::reset(std::uint64_t seed) {
  require_setup("reset()");
  rng_.seed(seed);
  build();
}

double Sac::alpha() const { return std::exp(double(log_alpha_.item<float>())); }

std::vector<double> Sac::act(std::span<const double> observation, bool explore) {
  require_setup("act()");
  if (static_cast<std::int64_t>(observation.size()) != obs_dim_)
    throw Error("sac: observation of " + std::to_string(observation.size()) + " numbers, the task declared " +
                std::to_string(obs_dim_));
  if (explore && total_steps_ < p_.warmup_steps) {
    std::vector<double> a(static_cast<std::size_t>(act_dim_));
    for (std::size_t i = 0; i < a.size(); ++i) a[i] = rng_.uniform(spec_.action.low[i], spec_.action.high[i]);
    return a;
  }
  return actor_.act(observation, explore, rng_);
}

std::map<std::string, double> Sac::observe(const Transition& t) {
  require_setup("observe()");
  if (static_cast<std::int64_t>(t.observation.size()) != obs_dim_ ||
      static_cast<std::int64_t>(t.next_observation.size()) != obs_dim_ ||
      static_cast<std::int64_t>(t.action.size()) != act_dim_)
    throw Error("sac: transition sizes do not match the task's spaces");
  const auto a = actor_.to_normalized(t.action);
  replay_.add(t.observation.data(), a.data(), t.reward, t.next_observation.data(), t.terminated, t.truncated,
              t.flow.direction, t.flow.speed, episode_step_);
  ++total_steps_;
  episode_step_ = (t.terminated || t.truncated) ? 0 : episode_step_ + 1;
  std::map<std::string, double> metrics;
  if (total_steps_ >= p_.warmup_steps && replay_.size() >= static_cast<std::size_t>(p_.batch_size))
    for (std::int64_t i = 0; i < p_.updates_per_step; ++i) metrics = update();
  return metrics;
}

// ---------------------------------------------------------------------------------------------
// The update: hand-written forward and backward passes on the preallocated workspace. Each step
// is the matching autograd computation of the SB3 formulation (gradients_manual_and_autograd()
// keeps that formulation and a test compares the two). The work is split into pairs of
// independent jobs (the two halves of the actor's batch, the two critics), which run on two
// threads when `threads` > 1; every GEMM is single-threaded, so the numbers do not depend on it.

double Sac::clock() const { return profile_ ? now_ms() : 0.0; }

void Sac::add_kind(int work, double since_ms) {
  if (profile_) kind_ms_[std::this_thread::get_id() == caller_ ? 0 : 1][static_cast<std::size_t>(work)] += now_ms() - since_ms;
}

void Sac::add_phase(int phase, double since_ms) {
  if (profile_) profile_->phase_ms[phase] += now_ms() - since_ms;
}

template <class Job>
void Sac::run_pair(Job&& job) {
  if (!pair_) {
    job(0);
    job(1);
    return;
  }
  pair_->run(std::function<void(int)>(job));
}

void Sac::draw_batch() {
  const double t0 = clock();
  const std::int64_t B = ws_.batch;
  const auto O = static_cast<std::size_t>(obs_dim_), A = static_cast<std::size_t>(act_dim_);
  const std::size_t W = O + A;
  float* actor_in = ws_.actor_in.data_ptr<float>();
  float *critic_in = ws_.critic_in.data_ptr<float>(), *target_in = ws_.target_in.data_ptr<float>();
  float *policy_in = ws_.policy_in.data_ptr<float>(), *reward = ws_.reward.data_ptr<float>();
  float* not_done = ws_.not_done.data_ptr<float>();
  const auto rows = static_cast<std::size_t>(B);
  for (std::size_t b = 0; b < rows; ++b) {
    const std::size_t s = replay_.slot(rng_.index(replay_.size()));
    std::copy_n(replay_.obs(s), O, actor_in + b * O);
    std::copy_n(replay_.next_obs(s), O, actor_in + (rows + b) * O);
    std::copy_n(replay_.obs(s), O, critic_in + b * W);
    std::copy_n(replay_.action(s), A, critic_in + b * W + O);
    std::copy_n(replay_.obs(s), O, policy_in + b * W);
    std::copy_n(replay_.next_obs(s), O, target_in + b * W);
    reward[b] = replay_.reward(s);
    not_done[b] = 1.0f - replay_.terminated(s);  // truncation still bootstraps
  }
  // Noise for s, then for s' (each row-major [B, A]).
  float* noise = ws_.noise.data_ptr<float>();
  for (std::int64_t i = 0; i < 2 * B * act_dim_; ++i) noise[i] = static_cast<float>(rng_.normal());
  add_kind(SacProfile::sample, t0);
}

bool Sac::is_bf16_layer(std::size_t layer, std::size_t layers) const {
  // Hidden-to-hidden layers only: the first sees raw observations and the last gives Q values
  // and log-stds, whose rounding to 8 bits would show directly in the losses.
  return p_.bf16_hidden && layer > 0 && layer + 1 < layers;
}

void Sac::mlp_forward(const MlpView& net, const torch::Tensor& input, MlpPass& pass) {
  const std::size_t L = net.w.size();
  const std::int64_t rows = input.size(0);
  for (std::size_t l = 0; l < L; ++l) {
    const bool last = l + 1 == L;
    torch::Tensor& y = last ? pass.out : pass.act[l + 1];
    // The next layer's bfloat16 input is written by this layer's epilogue, not by a copy.
    kernels::bf16_t* y16 = !last && is_bf16_layer(l + 1, L) ? bf16_data(pass.act16[l + 1]) : nullptr;
    double t0 = clock();
    if (is_bf16_layer(l, L)) {
      at::mm_out(pass.z16[l], pass.act16[l], net.w16t[l]);
      add_kind(SacProfile::gemm_bf16, t0);
      t0 = clock();
      kernels::bias_act_from_bf16(bf16_data(pass.z16[l]), f32(y), rows, y.size(1), f32(net.b[l]), !last, y16);
    } else {
      at::mm_out(y, l == 0 ? input : pass.act[l], net.wt[l]);
      add_kind(SacProfile::gemm_f32, t0);
      t0 = clock();
      kernels::bias_act(f32(y), rows, y.size(1), f32(net.b[l]), !last, y16);
    }
    add_kind(SacProfile::epilogue, t0);
  }
}

void Sac::mlp_backward(const MlpView& net, const torch::Tensor& input, MlpPass& pass, MlpView* grads,
                       torch::Tensor input_grad, std::int64_t col0) {
  const std::size_t L = net.w.size();
  const std::int64_t rows = input.size(0);
  double t0 = clock();
  if (grads) kernels::column_sum(f32(pass.grad[L]), rows, pass.grad[L].size(1), f32(grads->b[L - 1]), pass.colsum.data());
  add_kind(SacProfile::epilogue, t0);
  for (std::size_t l = L; l-- > 0;) {
    const bool half = is_bf16_layer(l, L);
    const torch::Tensor& g = pass.grad[l + 1];
    if (grads) {
      t0 = clock();
      if (half) {
        at::mm_out(pass.gw16[l], pass.grad16[l + 1].t(), pass.act16[l]);
        add_kind(SacProfile::gemm_bf16, t0);
        t0 = clock();
        kernels::from_bf16(bf16_data(pass.gw16[l]), f32(grads->w[l]), grads->w[l].numel());
        add_kind(SacProfile::grad_convert, t0);
      } else {
        at::mm_out(grads->w[l], g.t(), l == 0 ? input : pass.act[l]);
        add_kind(SacProfile::gemm_f32, t0);
      }
    }
    if (l > 0) {
      // Input gradient, then through the ReLU below (fused with the bias-gradient sum of layer
      // l - 1 and, when that layer is bfloat16, the bfloat16 copy its GEMMs take).
      kernels::bf16_t* g16 = is_bf16_layer(l - 1, L) ? bf16_data(pass.grad16[l]) : nullptr;
      float* bias_grad = grads ? f32(grads->b[l - 1]) : nullptr;
      float* gl = f32(pass.grad[l]);
      t0 = clock();
      if (half) {
        at::mm_out(pass.gx16[l], pass.grad16[l + 1], net.w16[l]);
        add_kind(SacProfile::gemm_bf16, t0);
        t0 = clock();
        kernels::relu_backward(nullptr, bf16_data(pass.gx16[l]), f32(pass.act[l]), gl, g16, rows, pass.grad[l].size(1),
                               bias_grad, pass.colsum.data());
      } else {
        at::mm_out(pass.grad[l], g, net.w[l]);
        add_kind(SacProfile::gemm_f32, t0);
        t0 = clock();
        kernels::relu_backward(gl, nullptr, f32(pass.act[l]), gl, g16, rows, pass.grad[l].size(1), bias_grad,
                               pass.colsum.data());
      }
      add_kind(SacProfile::epilogue, t0);
    } else if (input_grad.defined()) {
      t0 = clock();
      at::mm_out(input_grad, g, net.w[0].narrow(1, col0, input_grad.size(1)));
      add_kind(SacProfile::gemm_f32, t0);
    }
  }
}

void Sac::actor_forward_rows(int k) {
  mlp_forward(actor_view_, ws_.actor_rows[k], ws_.actor[k]);
  // The tanh-squashed Gaussian sample and its log-probability (SquashedGaussianActor::sample).
  const double t0 = clock();
  const std::int64_t B = ws_.batch, A = act_dim_, W = obs_dim_ + act_dim_;
  const float* out = f32(ws_.actor[k].out);
  const float* noise = f32(ws_.noise) + k * B * A;
  float* log_prob = f32(ws_.log_prob) + k * B;
  float* actions = f32(k == 0 ? ws_.policy_in : ws_.target_in) + obs_dim_;
  const double half_log_2pi = 0.5 * std::log(2.0 * std::numbers::pi), log2 = std::log(2.0);
  for (std::int64_t r = 0; r < B; ++r) {
    double lp = 0;
    for (std::int64_t j = 0; j < A; ++j) {
      const double mean = out[r * 2 * A + j];
      const double log_std = std::clamp(double(out[r * 2 * A + A + j]), actor_.log_std_min, actor_.log_std_max);
      const double n = noise[r * A + j];
      const double u = mean + std::exp(log_std) * n;
      lp += -0.5 * n * n - log_std - half_log_2pi - 2.0 * (log2 - u - softplus(-2.0 * u));
      actions[r * W + j] = static_cast<float>(std::tanh(u));
    }
    log_prob[r] = static_cast<float>(lp);
  }
  add_kind(SacProfile::squash, t0);
}

double Sac::alpha_gradient(double target_entropy) {
  // loss = -mean(log_alpha (log pi + target entropy)); d loss / d log_alpha = -mean(log pi + H).
  const float* log_prob = ws_.log_prob.data_ptr<float>();
  double mean = 0;
  for (std::int64_t b = 0; b < ws_.batch; ++b) mean += double(log_prob[b]) + target_entropy;
  mean /= double(ws_.batch);
  ws_.alpha_grad.data_ptr<float>()[0] = static_cast<float>(-mean);
  return -double(log_alpha_.data_ptr<float>()[0]) * mean;
}

void Sac::critic_target(double alpha_now) {
  // y = r + gamma (1 - terminated) (min(Q1', Q2')(s', a') - alpha log pi(a'|s')); the targets'
  // outputs are in ws_.critic[c].out.
  const std::int64_t B = ws_.batch;
  const float *q1 = f32(ws_.critic[0].out), *q2 = f32(ws_.critic[1].out);
  const float *reward = ws_.reward.data_ptr<float>(), *not_done = ws_.not_done.data_ptr<float>();
  const float* log_prob = ws_.log_prob.data_ptr<float>();
  float* y = ws_.target.data_ptr<float>();
  for (std::int64_t b = 0; b < B; ++b) {
    const double q_next = std::min(q1[b], q2[b]) - alpha_now * double(log_prob[B + b]);
    y[b] = static_cast<float>(double(reward[b]) + p_.gamma * double(not_done[b]) * q_next);
  }
}

void Sac::critic_job(int c, bool step, const kernels::AdamCoefficients& adam) {
  // loss = (mse(Q1, y) + mse(Q2, y)) / 2, so d loss / d Q_c = (Q_c - y) / B: each critic's
  // gradient needs only its own Q, so the two critics are independent jobs.
  MlpPass& pass = ws_.critic[c];
  const std::size_t L = critic_view_[c].w.size();
  const std::int64_t B = ws_.batch;
  mlp_forward(critic_view_[c], ws_.critic_in, pass);
  double t0 = clock();
  {
    const float *q = f32(pass.out), *y = f32(ws_.target);
    float* grad_q = f32(pass.grad[L]);
    double squares = 0, q_sum = 0;
    for (std::int64_t b = 0; b < B; ++b) {
      const double d = double(q[b]) - double(y[b]);
      squares += d * d;
      q_sum += q[b];
      grad_q[b] = static_cast<float>(d / double(B));
    }
    ws_.critic_sq_err[static_cast<std::size_t>(c)] = squares;
    if (c == 0) ws_.q1_sum = q_sum;
  }
  add_kind(SacProfile::squash, t0);
  mlp_backward(critic_view_[c], ws_.critic_in, pass, &critic_grad_view_[c], torch::Tensor(), 0);
  if (step) {
    // Adam on this critic's stretches of the flat buffer, then (same loop) the Polyak average of
    // its target and the bfloat16 copies of both. SB3 averages the targets after the actor's
    // step; the actor's step touches neither critics nor targets, so the result is the same.
    t0 = clock();
    float *p = f32(critics_.flat), *m = critic_opt_.m_flat(), *v = critic_opt_.v_flat();
    const float* g = f32(critic_grads_.flat);
    float* target = f32(targets_.flat);
    for (const auto& s : critic_segments_[static_cast<std::size_t>(c)])
      kernels::adam_step(p + s.offset, m + s.offset, v + s.offset, g + s.offset, nullptr, s.length, adam, s.param16,
                         target + s.offset, s.target16, static_cast<float>(p_.tau));
    add_kind(SacProfile::adam, t0);
  }
  // For the actor's loss: Q_c(s, a_pi) (the critic just updated, as SB3) and d Q_c / d a_pi for
  // every row, by back-propagating a unit output gradient; the actor's job weights them.
  mlp_forward(critic_view_[c], ws_.policy_in, pass);
  std::fill_n(f32(pass.grad[L]), pass.grad[L].numel(), 1.0f);
  mlp_backward(critic_view_[c], ws_.policy_in, pass, nullptr, ws_.dq_da[c], obs_dim_);
}

void Sac::actor_backward_half(int h, double alpha_now) {
  // loss = mean(alpha log pi(a|s) - min(Q1, Q2)(s, a)), a = tanh(mean + std noise): through the
  // min of the critics to a, then through the squashed Gaussian and the actor's layers, for the
  // rows of this half; its parameter gradients go to actor_grad_[h] (Adam adds the two).
  MlpPass& pass = ws_.actor_half[h];
  const std::int64_t B = ws_.batch, A = act_dim_, rows = pass.out.size(0), r0 = h == 0 ? 0 : B / 2;
  const std::size_t L = actor_view_.w.size();
  if (rows == 0) {  // batch of one: the first half is empty
    actor_grad_[static_cast<std::size_t>(h)].zero_();
    ws_.actor_loss[static_cast<std::size_t>(h)] = 0;
    return;
  }
  const double t0 = clock();
  const float *q1 = f32(ws_.critic[0].out), *q2 = f32(ws_.critic[1].out);
  const float *dq1 = f32(ws_.dq_da[0]), *dq2 = f32(ws_.dq_da[1]);
  const float* out = f32(ws_.actor[0].out);
  const float* noise = f32(ws_.noise);
  const float* log_prob = f32(ws_.log_prob);
  float* grad_out = f32(pass.grad[L]);
  const double inv_b = 1.0 / double(B), grad_log_prob = alpha_now * inv_b;
  double loss = 0;
  for (std::int64_t b = r0; b < r0 + rows; ++b) {
    loss += alpha_now * double(log_prob[b]) - double(std::min(q1[b], q2[b]));
    // d min / d q: to the smaller one, half each on a tie (as torch::min).
    const double w1 = q1[b] < q2[b] ? 1.0 : (q1[b] == q2[b] ? 0.5 : 0.0);
    float* grad_row = grad_out + (b - r0) * 2 * A;
    for (std::int64_t j = 0; j < A; ++j) {
      const double grad_a = -inv_b * (w1 * double(dq1[b * A + j]) + (1.0 - w1) * double(dq2[b * A + j]));
      const double mean = out[b * 2 * A + j], raw_log_std = out[b * 2 * A + A + j];
      const double log_std = std::clamp(raw_log_std, actor_.log_std_min, actor_.log_std_max);
      const double std_dev = std::exp(log_std), n = noise[b * A + j];
      const double u = mean + std_dev * n, a = std::tanh(u);
      // d log pi / d u = -d/du 2 (log 2 - u - softplus(-2u)) = 2 - 4 sigmoid(-2u).
      const double grad_u = grad_a * (1.0 - a * a) + grad_log_prob * (2.0 - 4.0 * sigmoid(-2.0 * u));
      grad_row[j] = static_cast<float>(grad_u);
      const bool inside = raw_log_std >= actor_.log_std_min && raw_log_std <= actor_.log_std_max;  // clamp's gradient
      grad_row[A + j] = inside ? static_cast<float>(grad_u * std_dev * n - grad_log_prob) : 0.0f;
    }
  }
  ws_.actor_loss[static_cast<std::size_t>(h)] = loss;
  add_kind(SacProfile::squash, t0);
  mlp_backward(actor_view_, ws_.half_rows[h], pass, &actor_grad_view_[h], torch::Tensor(), 0);
}

void Sac::actor_adam_half(int h, const kernels::AdamCoefficients& adam) {
  const double t0 = clock();
  float *p = f32(actor_flat_), *m = actor_opt_.m_flat(), *v = actor_opt_.v_flat();
  const float *g0 = f32(actor_grad_[0]), *g1 = f32(actor_grad_[1]);
  for (const auto& s : actor_segments_) {
    const std::int64_t first = h == 0 ? 0 : s.length / 2, n = h == 0 ? s.length / 2 : s.length - s.length / 2;
    const std::int64_t o = s.offset + first;
    kernels::adam_step(p + o, m + o, v + o, g0 + o, g1 + o, n, adam, s.param16 ? s.param16 + first : nullptr, nullptr,
                       nullptr, 0.0f);
  }
  add_kind(SacProfile::adam, t0);
}

void Sac::update_phases(bool step, double alpha_now, double* alpha_loss, double* critic_loss, double* q_mean,
                        double* actor_loss) {
  if (profile_) {
    kind_ms_ = {};
    caller_ = std::this_thread::get_id();
  }
  double t = clock();
  draw_batch();
  add_phase(SacProfile::draw, t);

  t = clock();
  run_pair([this](int k) { actor_forward_rows(k); });
  add_phase(SacProfile::actor_forward, t);

  // Temperature (SB3 order: before the critics, with the current policy's log-probabilities);
  // the losses below use alpha from before this step.
  t = clock();
  const double loss_alpha = alpha_gradient(p_.target_entropy_per_action * double(act_dim_));
  *alpha_loss = p_.auto_alpha ? loss_alpha : 0.0;
  if (step && p_.auto_alpha) {
    const auto c = alpha_opt_.begin_flat_step();
    kernels::adam_step(log_alpha_.data_ptr<float>(), alpha_opt_.m_flat(), alpha_opt_.v_flat(), f32(ws_.alpha_grad),
                       nullptr, 1, c, nullptr, nullptr, nullptr, 0.0f);
  }
  add_phase(SacProfile::alpha, t);

  t = clock();
  run_pair([this](int c) { mlp_forward(target_view_[c], ws_.target_in, ws_.critic[c]); });
  critic_target(alpha_now);
  add_phase(SacProfile::target_forward, t);

  t = clock();
  const kernels::AdamCoefficients critic_step = step ? critic_opt_.begin_flat_step() : kernels::AdamCoefficients{};
  run_pair([&](int c) { critic_job(c, step, critic_step); });
  *critic_loss = 0.5 * (ws_.critic_sq_err[0] + ws_.critic_sq_err[1]) / double(ws_.batch);
  *q_mean = ws_.q1_sum / double(ws_.batch);
  add_phase(SacProfile::critics, t);

  t = clock();
  run_pair([&](int h) { actor_backward_half(h, alpha_now); });
  *actor_loss = (ws_.actor_loss[0] + ws_.actor_loss[1]) / double(ws_.batch);
  add_phase(SacProfile::actor_backward, t);

  if (step) {
    t = clock();
    const auto actor_step = actor_opt_.begin_flat_step();
    run_pair([&](int h) { actor_adam_half(h, actor_step); });
    add_phase(SacProfile::actor_adam, t);
  }
  if (profile_) {
    for (const auto& per_thread : kind_ms_)
      for (std::size_t k = 0; k < per_thread.size(); ++k) profile_->kind_ms[k] += per_thread[k];
    ++profile_->updates;
  }
}

void Sac::refresh_bf16() {
  if (!p_.bf16_hidden) return;
  for (std::size_t l = 0; l < actor_view_.w.size(); ++l)
    if (actor_view_.w16[l].defined())
      kernels::to_bf16(f32(actor_view_.w[l]), bf16_data(actor_view_.w16[l]), actor_view_.w[l].numel());
  for (TwinParams* t : {&critics_, &targets_})
    for (std::size_t l = 0; l < t->weight.size(); ++l)
      if (t->weight16[l].defined()) kernels::to_bf16(f32(t->weight[l]), bf16_data(t->weight16[l]), t->weight[l].numel());
}

bool Sac::bf16_copies_current() const {
  auto same = [](const torch::Tensor& copy, const torch::Tensor& source) {
    return copy.defined() && torch::equal(copy, source.to(torch::kBFloat16));
  };
  for (std::size_t l = 0; l < actor_view_.w.size(); ++l)
    if (is_bf16_layer(l, actor_view_.w.size()) && !same(actor_view_.w16[l], actor_view_.w[l])) return false;
  for (const TwinParams* t : {&critics_, &targets_})
    for (std::size_t l = 0; l < t->weight.size(); ++l)
      if (is_bf16_layer(l, t->weight.size()) && !same(t->weight16[l], t->weight[l])) return false;
  return true;
}

std::map<std::string, double> Sac::update() {
  require_setup("update()");
  torch::NoGradGuard no_grad;
  const double alpha_now = alpha();
  double alpha_loss = 0, critic_loss = 0, q_mean = 0, actor_loss = 0;
  update_phases(true, alpha_now, &alpha_loss, &critic_loss, &q_mean, &actor_loss);
  ++updates_;
  double entropy = 0;
  const float* log_prob = ws_.log_prob.data_ptr<float>();
  for (std::int64_t b = 0; b < ws_.batch; ++b) entropy -= double(log_prob[b]);
  return {{"critic_loss", critic_loss},
          {"actor_loss", actor_loss},
          {"alpha", alpha()},
          {"alpha_loss", alpha_loss},
          {"entropy", entropy / double(ws_.batch)},
          {"q_mean", q_mean}};
}

std::array<SacGradients, 2> Sac::gradients_manual_and_autograd() {
  require_setup("gradients_manual_and_autograd()");
  std::array<SacGradients, 2> out;
  const double target_entropy = p_.target_entropy_per_action * double(act_dim_);
  const double alpha_now = alpha();
  {
    torch::NoGradGuard no_grad;
    double unused[4];
    update_phases(false, alpha_now, &unused[0], &unused[1], &unused[2], &unused[3]);
    out[0].alpha.push_back(ws_.alpha_grad.clone());
    for (std::int64_t c = 0; c < 2; ++c)
      for (std::size_t l = 0; l < critic_grads_.weight.size(); ++l) {
        out[0].critic.push_back(critic_grads_.weight[l][c].clone());
        out[0].critic.push_back(critic_grads_.bias[l][c].clone());
      }
    for (std::size_t l = 0; l < actor_view_.w.size(); ++l) {
      out[0].actor.push_back(actor_grad_view_[0].w[l] + actor_grad_view_[1].w[l]);
      out[0].actor.push_back(actor_grad_view_[0].b[l] + actor_grad_view_[1].b[l]);
    }
  }
  // The reference: the SB3 formulation on fresh leaf copies of the parameters, by autograd.
  auto leaves = [](const Mlp& net) {
    std::vector<torch::Tensor> w, b;
    for (std::size_t l = 0; l < net.weights().size(); ++l) {
      w.push_back(net.weights()[l].detach().clone().requires_grad_(true));
      b.push_back(net.biases()[l].detach().clone().requires_grad_(true));
    }
    return Mlp(net.sizes(), w, b);
  };
  SquashedGaussianActor actor = actor_;
  actor.net = leaves(actor_.net);
  const Mlp c1 = leaves(critic1_), c2 = leaves(critic2_), t1 = leaves(target1_), t2 = leaves(target2_);
  const auto log_alpha = log_alpha_.detach().clone().requires_grad_(true);
  const std::int64_t B = ws_.batch;
  const auto obs = ws_.actor_in.narrow(0, 0, B), next = ws_.actor_in.narrow(0, B, B);
  const auto act = ws_.critic_in.narrow(1, obs_dim_, act_dim_);
  const auto rew = ws_.reward.unsqueeze(1), not_done = ws_.not_done.unsqueeze(1);
  const auto noise_pi = ws_.noise.narrow(0, 0, B), noise_next = ws_.noise.narrow(0, B, B);

  auto [a_pi, logp_pi] = actor.sample(obs, noise_pi);
  const auto alpha_loss = -(log_alpha * (logp_pi.detach() + target_entropy)).mean();
  out[1].alpha = torch::autograd::grad({alpha_loss}, {log_alpha});
  torch::Tensor y;
  {
    torch::NoGradGuard no_grad;
    const auto [a_next, logp_next] = actor.sample(next, noise_next);
    const auto na = torch::cat({next, a_next}, 1);
    y = rew + p_.gamma * not_done * (torch::min(t1.forward(na), t2.forward(na)) - alpha_now * logp_next);
  }
  const auto sa = torch::cat({obs, act}, 1);
  const auto critic_loss = 0.5 * (torch::mse_loss(c1.forward(sa), y) + torch::mse_loss(c2.forward(sa), y));
  auto critic_params = c1.parameters();
  for (auto& t : c2.parameters()) critic_params.push_back(t);
  out[1].critic = torch::autograd::grad({critic_loss}, critic_params);
  const auto spi = torch::cat({obs, a_pi}, 1);
  const auto actor_loss = (alpha_now * logp_pi - torch::min(c1.forward(spi), c2.forward(spi))).mean();
  out[1].actor = torch::autograd::grad({actor_loss}, actor.net.parameters());
  return out;
}

// ---------------------------------------------------------------------------------------------
// Checkpoints

NpzArchive Sac::state_arrays() const {
  NpzArchive a;
  actor_.net.save(a, "actor");
  critic1_.save(a, "critic1");
  critic2_.save(a, "critic2");
  target1_.save(a, "target1");
  target2_.save(a, "target2");
  a["log_alpha"] = to_npy(log_alpha_);
  actor_opt_.save(a, "adam.actor");
  critic_opt_.save(a, "adam.critic");
  alpha_opt_.save(a, "adam.alpha");
  a["meta.format"] = NpyArray::from_string("rheo-sac-1");
  a["meta.actor_sizes"] = NpyArray::from_int64s(actor_.net.sizes(), {static_cast<std::int64_t>(actor_.net.sizes().size())});
  a["meta.critic_sizes"] = NpyArray::from_int64s(critic1_.sizes(), {static_cast<std::int64_t>(critic1_.sizes().size())});
  a["meta.action_low"] = NpyArray::from_doubles(actor_.low, {act_dim_});
  a["meta.action_high"] = NpyArray::from_doubles(actor_.high, {act_dim_});
  a["meta.log_std_clamp"] = NpyArray::from_doubles({actor_.log_std_min, actor_.log_std_max}, {2});
  return a;
}

void Sac::save(const std::filesystem::path& dir) const {
  require_setup("save()");
  std::filesystem::create_directories(dir);
  NpzArchive a = state_arrays();
  // Python-readable export: the learned networks and their layout, without optimiser or buffer.
  write_npz(dir / "weights.npz", a);
  replay_.save(a, "replay");
  a["rng"] = NpyArray::from_string(rng_.state());
  a["counters"] = NpyArray::from_int64s({total_steps_, updates_, episode_step_}, {3});
  write_npz(dir / "checkpoint.npz", a);
}

void Sac::load(const std::filesystem::path& dir) {
  require_setup("load()");
  const auto file = dir / "checkpoint.npz";
  const auto a = read_npz(file);
  const std::string f = file.string();
  const auto fmt = require(a, "meta.format", file).string();
  if (fmt != "rheo-sac-1") throw Error(f + ": format '" + fmt + "', expected rheo-sac-1");
  if (require(a, "meta.actor_sizes", file).int64s() != actor_.net.sizes() ||
      require(a, "meta.critic_sizes", file).int64s() != critic1_.sizes())
    throw Error(f + ": network sizes differ from this scene's task and hidden_sizes");
  actor_.net.load(a, "actor", f);
  critic1_.load(a, "critic1", f);
  critic2_.load(a, "critic2", f);
  target1_.load(a, "target1", f);
  target2_.load(a, "target2", f);
  copy_from_npy(log_alpha_, require(a, "log_alpha", file), f + ":log_alpha");
  actor_opt_.load(a, "adam.actor", f);
  critic_opt_.load(a, "adam.critic", f);
  alpha_opt_.load(a, "adam.alpha", f);
  replay_.load(a, "replay", f);
  rng_.set_state(require(a, "rng", file).string());
  const auto c = require(a, "counters", file).int64s();
  if (c.size() != 3) throw Error(f + ": corrupt counters");
  total_steps_ = c[0];
  updates_ = c[1];
  episode_step_ = c[2];
  refresh_bf16();
}

}  // namespace rheo::agents
