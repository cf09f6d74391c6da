#include "rheo_agents/sac.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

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
  s.integer("threads", "1", d.threads, "libtorch intra-op threads (OpenBLAS is pinned to 1)").range(1, 256);
  return s;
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

void Sac::build() {
  set_torch_threads(p_.threads);
  std::vector<std::int64_t> actor_sizes{obs_dim_};
  std::vector<std::int64_t> critic_sizes{obs_dim_ + act_dim_};
  for (auto h : p_.hidden_sizes) {
    actor_sizes.push_back(h);
    critic_sizes.push_back(h);
  }
  actor_sizes.push_back(2 * act_dim_);
  critic_sizes.push_back(1);
  actor_.net = Mlp(actor_sizes, rng_);
  actor_.log_std_min = p_.log_std_min;
  actor_.log_std_max = p_.log_std_max;
  actor_.low = spec_.action.low;
  actor_.high = spec_.action.high;
  critic1_ = Mlp(critic_sizes, rng_);
  critic2_ = Mlp(critic_sizes, rng_);
  target1_ = Mlp(critic_sizes, rng_);
  target2_ = Mlp(critic_sizes, rng_);
  target1_.copy_from(critic1_);
  target2_.copy_from(critic2_);
  log_alpha_ = torch::full({1}, std::log(p_.initial_alpha), torch::kFloat32).requires_grad_(true);
  actor_opt_ = Adam(actor_.net.parameters(), p_.actor_lr);
  auto cp = critic1_.parameters();
  for (auto& t : critic2_.parameters()) cp.push_back(t);
  critic_opt_ = Adam(cp, p_.critic_lr);
  alpha_opt_ = Adam({log_alpha_}, p_.alpha_lr);
  replay_ = ReplayBuffer();  // free the old buffer first: peak memory one buffer, not two
  replay_ = ReplayBuffer(static_cast<std::size_t>(p_.replay_size), static_cast<std::size_t>(obs_dim_),
                         static_cast<std::size_t>(act_dim_));
  total_steps_ = updates_ = episode_step_ = 0;
}

void Sac::reset(std::uint64_t seed) {
  require_setup("reset()");
  rng_.seed(seed);
  build();
}

double Sac::alpha() const { return std::exp(double(log_alpha_.item<float>())); }

torch::Tensor Sac::normal_noise(std::int64_t rows) {
  std::vector<float> v(static_cast<std::size_t>(rows * act_dim_));
  for (auto& x : v) x = static_cast<float>(rng_.normal());
  return torch::from_blob(v.data(), {rows, act_dim_}, torch::kFloat32).clone();
}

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

std::map<std::string, double> Sac::update() {
  require_setup("update()");
  const std::int64_t B = p_.batch_size;
  const auto O = static_cast<std::size_t>(obs_dim_), A = static_cast<std::size_t>(act_dim_);
  auto obs = torch::empty({B, obs_dim_}, torch::kFloat32);
  auto next = torch::empty({B, obs_dim_}, torch::kFloat32);
  auto act = torch::empty({B, act_dim_}, torch::kFloat32);
  auto rew = torch::empty({B, 1}, torch::kFloat32);
  auto not_done = torch::empty({B, 1}, torch::kFloat32);
  {
    float *po = obs.data_ptr<float>(), *pn = next.data_ptr<float>(), *pa = act.data_ptr<float>();
    float *pr = rew.data_ptr<float>(), *pd = not_done.data_ptr<float>();
    for (std::int64_t b = 0; b < B; ++b) {
      const std::size_t s = replay_.slot(rng_.index(replay_.size()));
      const auto row = static_cast<std::size_t>(b);
      std::copy_n(replay_.obs(s), O, po + row * O);
      std::copy_n(replay_.next_obs(s), O, pn + row * O);
      std::copy_n(replay_.action(s), A, pa + row * A);
      pr[row] = replay_.reward(s);
      pd[row] = 1.0f - replay_.terminated(s);  // truncation still bootstraps
    }
  }
  const auto noise_pi = normal_noise(B);
  const auto noise_next = normal_noise(B);

  // Temperature (SB3 order: before the critics, with the current policy's log-probabilities).
  auto [a_pi, logp_pi] = actor_.sample(obs, noise_pi);
  const double target_entropy = p_.target_entropy_per_action * double(act_dim_);
  const double alpha_now = alpha();
  double alpha_loss_value = 0;
  if (p_.auto_alpha) {
    const auto alpha_loss = -(log_alpha_ * (logp_pi.detach() + target_entropy)).mean();
    alpha_opt_.step(torch::autograd::grad({alpha_loss}, {log_alpha_}));
    alpha_loss_value = alpha_loss.item<double>();
  }

  // Critics toward r + gamma (1 - terminated) (min target Q - alpha log pi) at s'.
  torch::Tensor y;
  {
    torch::NoGradGuard no_grad;
    const auto [a_next, logp_next] = actor_.sample(next, noise_next);
    const auto na = torch::cat({next, a_next}, 1);
    const auto q_next = torch::min(target1_.forward(na), target2_.forward(na)) - alpha_now * logp_next;
    y = rew + p_.gamma * not_done * q_next;
  }
  const auto sa = torch::cat({obs, act}, 1);
  const auto q1 = critic1_.forward(sa), q2 = critic2_.forward(sa);
  const auto critic_loss = 0.5 * (torch::mse_loss(q1, y) + torch::mse_loss(q2, y));
  auto critic_params = critic1_.parameters();
  for (auto& t : critic2_.parameters()) critic_params.push_back(t);
  critic_opt_.step(torch::autograd::grad({critic_loss}, critic_params));

  // Actor: minimise alpha log pi - min Q (critic weights not differentiated).
  const auto spi = torch::cat({obs, a_pi}, 1);
  const auto q_pi = torch::min(critic1_.forward(spi), critic2_.forward(spi));
  const auto actor_loss = (alpha_now * logp_pi - q_pi).mean();
  actor_opt_.step(torch::autograd::grad({actor_loss}, actor_.net.parameters()));

  target1_.polyak_from(critic1_, p_.tau);
  target2_.polyak_from(critic2_, p_.tau);
  ++updates_;
  return {{"critic_loss", critic_loss.item<double>()},
          {"actor_loss", actor_loss.item<double>()},
          {"alpha", alpha()},
          {"alpha_loss", alpha_loss_value},
          {"entropy", -logp_pi.mean().item<double>()},
          {"q_mean", q1.mean().item<double>()}};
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
}

}  // namespace rheo::agents
