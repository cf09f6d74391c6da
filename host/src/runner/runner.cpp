// run_scene: builds the plugins of a resolved scene and runs [run].mode
// (simulate | train | evaluate | train_estimator), writing the run directory's outputs.
#include "environment.hpp"
#include "outputs.hpp"
#include "runner.hpp"

#include <rheo/errors.hpp>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <numeric>
#include <random>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace rheo::host {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string duration_text(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const auto total = static_cast<long long>(std::llround(s));
  char buf[32];
  if (total >= 3600)
    std::snprintf(buf, sizeof buf, "%lldh%02lldm", total / 3600, (total / 60) % 60);
  else if (total >= 60)
    std::snprintf(buf, sizeof buf, "%lldm%02llds", total / 60, total % 60);
  else
    std::snprintf(buf, sizeof buf, "%llds", total);
  return buf;
}

// Plugin log lines carry the plugin's name (Context::log's contract).
class PrefixLogger : public Logger {
 public:
  PrefixLogger(Logger& inner, std::string prefix) : inner_(inner), prefix_(std::move(prefix)) {}
  void info(const std::string& m) override { inner_.info(prefix_ + m); }
  void warn(const std::string& m) override { inner_.warn(prefix_ + m); }

 private:
  Logger& inner_;
  std::string prefix_;
};

// The scene's plugins. Declaration order fixes destruction order: the agent and the coupler
// (which holds references to the fluid and the body) go first, the fluid last.
struct Plugins {
  std::vector<std::unique_ptr<PrefixLogger>> loggers;
  std::unique_ptr<FluidSolver> fluid;
  std::unique_ptr<Body> body;
  std::unique_ptr<Task> task;
  std::unique_ptr<Coupler> coupler;
  std::unique_ptr<Agent> agent;
};

template <class Role>
std::unique_ptr<Role> make_role(const ResolvedScene& scene, const std::string& section, const Context& base,
                                Logger& log, Plugins& plugins) {
  const Section* s = scene.find(section);
  if (!s || !s->plugin) return nullptr;
  plugins.loggers.push_back(std::make_unique<PrefixLogger>(log, s->plugin->name + ": "));
  Context ctx = base;
  ctx.log = plugins.loggers.back().get();
  return s->plugin->make<Role>(s->config, ctx);
}

struct Settings {
  std::string mode;
  int episodes = 1;
  double control_dt = 0.2, simulation_dt = 0;
  int threads = 1;
  int eval_interval = 0, eval_episodes = 1, checkpoint_interval = 0;
  std::string checkpoint;
  double max_wall_time = 0;
  std::uint64_t seed = 1;
  std::vector<double> speeds, directions;
  bool random_flow = true;
  int fields_interval = 0, surface_interval = 0, trajectory_episodes = 0;
  bool trajectories = true, plots = true;
};

Settings read_settings(const ResolvedScene& scene) {
  Settings s;
  const Config& run = scene.host("run");
  s.mode = run.get<std::string>("mode");
  s.episodes = run.get<int>("episodes");
  s.control_dt = run.get<double>("control_dt");
  s.simulation_dt = run.has("simulation_dt") ? run.get<double>("simulation_dt") : 0.0;
  s.threads = run.get<int>("threads");
  s.eval_interval = run.get<int>("eval_interval");
  s.eval_episodes = run.get<int>("eval_episodes");
  s.checkpoint_interval = run.get<int>("checkpoint_interval");
  s.checkpoint = run.get<std::string>("checkpoint");
  s.max_wall_time = run.get<double>("max_wall_time");
  s.seed = static_cast<std::uint64_t>(scene.host("scene").get<std::int64_t>("seed"));
  const Config& flow = scene.host("flow");
  s.speeds = flow.get<std::vector<double>>("speeds");
  s.directions = flow.get<std::vector<double>>("directions");
  if (s.speeds.empty()) flow.fail("speeds", "needs at least one speed");
  if (s.directions.empty()) flow.fail("directions", "needs at least one direction");
  s.random_flow = flow.get<std::string>("sampling") == "random";
  const Config& out = scene.host("output");
  s.fields_interval = out.get<int>("fields_interval");
  s.surface_interval = out.get<int>("surface_interval");
  s.trajectories = out.get<bool>("trajectories");
  s.plots = out.get<bool>("plots");
  s.trajectory_episodes = out.get<int>("trajectory_episodes");
  return s;
}

// Seed streams below [scene].seed.
enum SeedStream : std::uint64_t { kAgentSeed = 1, kTrainSeeds = 2, kEvalSeeds = 3, kSimulateSeeds = 4 };
constexpr std::uint64_t kFlowStream = 99;

// The episode's background flow: a uniform draw over speeds x directions from the episode's seed,
// or, with sampling = "cycle", combination `index` (speeds fastest).
Flow pick_flow(const Settings& s, std::uint64_t episode_seed, std::int64_t index) {
  const std::size_t ns = s.speeds.size(), nd = s.directions.size();
  std::size_t k;
  if (s.random_flow) {
    std::mt19937_64 rng(derive_seed(episode_seed, kFlowStream));
    const double u = double(rng() >> 11) * 0x1.0p-53;
    k = std::min(ns * nd - 1, static_cast<std::size_t>(u * double(ns * nd)));
  } else {
    k = static_cast<std::size_t>(index) % (ns * nd);
  }
  return Flow{s.directions[k / ns], s.speeds[k % ns]};
}

struct EpisodeResult {
  double ret = 0;
  int length = 0;
  bool terminated = false, truncated = false, diverged = false;
  double wall = 0;
  std::map<std::string, double> metrics;
  std::map<std::string, std::pair<double, int>> agent_metrics;  // sum, count
};

std::string zero_pad(std::int64_t v, int width) {
  std::string s = std::to_string(v);
  return s.size() >= std::size_t(width) ? s : std::string(std::size_t(width) - s.size(), '0') + s;
}

class Runner {
 public:
  Runner(const ResolvedScene& scene, const RunOptions& options, Logger& log)
      : scene_(scene), options_(options), log_(log), s_(read_settings(scene)) {}

  int run();

 private:
  void build(bool with_environment);
  void open_outputs(bool append);
  EpisodeResult run_episode(const std::string& phase, std::uint64_t seed, const Flow& flow, bool explore,
                            bool learn);
  void log_episode(const std::string& phase, std::int64_t phase_index, std::uint64_t seed, const Flow& flow,
                   const EpisodeResult& r);
  void progress(const std::string& phase, std::int64_t done, std::int64_t total, const EpisodeResult& r);
  bool record(std::int64_t global_index) const;
  std::pair<double, double> evaluation_round(std::int64_t round);
  void write_checkpoint(std::int64_t next_episode, std::int64_t eval_rounds);
  void plots();

  int simulate(bool evaluate);
  int train();
  int train_estimator();

  const ResolvedScene& scene_;
  const RunOptions& options_;
  Logger& log_;
  Settings s_;
  Plugins p_;
  std::unique_ptr<Environment> env_;
  TaskSpec spec_;
  std::vector<std::string> metric_keys_;
  std::set<std::string> warned_keys_;

  CsvWriter episodes_csv_, curve_csv_, agent_csv_;
  std::int64_t global_index_ = 0;  // episodes.csv rows so far
  std::int64_t planned_ = 0;       // episodes this run will have in all
  std::int64_t env_steps_ = 0;
  Clock::time_point start_ = Clock::now();
  std::int64_t episodes_this_process_ = 0;
  std::vector<fs::path> recorded_;  // trajectory files written
};

void Runner::build(bool with_environment) {
  const int threads = s_.threads > 0 ? s_.threads : omp_get_num_procs();
  omp_set_num_threads(threads);
  Context base;
  base.run_dir = options_.run_dir;
  base.threads = threads;
  base.quiet = options_.quiet;
  if (!scene_.find("task") || !scene_.find("task")->plugin)
    throw Error(scene_.file.string() + ": the scene has no [task] section; every run needs one (e.g. plugin = \"pendulum\")");
  p_.task = make_role<Task>(scene_, "task", base, log_, p_);
  spec_ = p_.task->spec();
  if (with_environment) {
    p_.fluid = make_role<FluidSolver>(scene_, "fluid", base, log_, p_);
    p_.body = make_role<Body>(scene_, "body", base, log_, p_);
    p_.coupler = make_role<Coupler>(scene_, "coupler", base, log_, p_);
    try {
      env_ = std::make_unique<Environment>(*p_.task, p_.body.get(), p_.fluid.get(), p_.coupler.get(),
                                           s_.control_dt, s_.simulation_dt);
    } catch (const ConfigError&) {
      throw;
    } catch (const Error& e) {
      // Tie the problem to the scene: control_dt problems to the key, the rest to [task].
      const std::string what = e.what();
      if (what.find("control_dt") != std::string::npos) scene_.host("run").fail("control_dt", what);
      throw ConfigError(scene_.find("task")->config.where(), "task", what);
    }
    spec_ = env_->spec();
    if (p_.fluid) log_.info("fluid: " + p_.fluid->summary());
    log_.info("control step " + csv_number(env_->control_dt()) + " s = " + std::to_string(env_->substeps()) +
              " simulation steps of " + csv_number(env_->simulation_dt()) + " s");
  }
  p_.agent = make_role<Agent>(scene_, "agent", base, log_, p_);
  if (p_.agent) {
    p_.agent->setup(spec_);
    p_.agent->reset(derive_seed(s_.seed, kAgentSeed));
  }
  for (const auto& [k, v] : p_.task->episode_metrics()) metric_keys_.push_back(k);
}

void Runner::open_outputs(bool append) {
  std::vector<std::string> header = {"index", "phase", "episode", "seed", "flow_direction", "flow_speed", "return",
                                     "length", "terminated", "truncated", "diverged", "wall_time"};
  header.insert(header.end(), metric_keys_.begin(), metric_keys_.end());
  episodes_csv_.open(options_.run_dir / "episodes.csv", header, append);
  if (s_.trajectories) fs::create_directories(options_.run_dir / "trajectories");
  if (s_.fields_interval > 0 && p_.fluid) fs::create_directories(options_.run_dir / "fields");
  if (s_.surface_interval > 0 && p_.body) fs::create_directories(options_.run_dir / "bodies");
}

bool Runner::record(std::int64_t i) const {
  if (s_.trajectory_episodes == 0) return true;
  const std::int64_t stride = std::max<std::int64_t>(1, (planned_ + s_.trajectory_episodes - 1) / s_.trajectory_episodes);
  return i % stride == 0 || i == planned_ - 1;
}

EpisodeResult Runner::run_episode(const std::string& phase, std::uint64_t seed, const Flow& flow, bool explore,
                                  bool learn) {
  EpisodeResult r;
  const auto t0 = Clock::now();
  const std::int64_t index = global_index_;
  const bool rec = record(index);
  const std::string stem = "episode-" + zero_pad(index, 4);
  const bool use_agent = p_.agent && spec_.action.size() > 0;

  std::ofstream traj;
  std::vector<std::string> info_keys;
  bool header_done = false;
  std::string pending_first_row;
  if (rec && s_.trajectories) {
    recorded_.push_back(options_.run_dir / "trajectories" / (stem + ".csv"));
    traj.open(recorded_.back(), std::ios::trunc);
  }
  auto traj_header = [&] {
    std::ostringstream h;
    h << "t";
    if (Body* b = env_->body()) {
      h << ",x,y,heading";
      for (std::size_t j = 0; j < b->num_joints(); ++j) h << ",joint_" << j;
    }
    for (const auto& n : spec_.action.names) h << ",action_" << n;
    h << ",reward,flow_direction,flow_speed";
    for (const auto& k : info_keys) h << ",info_" << k;
    return h.str();
  };
  auto traj_row = [&](const StepOutcome* out) {
    if (!traj.is_open()) return;
    std::ostringstream row;
    row << csv_number(env_->time());
    if (Body* b = env_->body()) {
      const BodyState st = b->state();
      row << ',' << csv_number(st.root.position.x()) << ',' << csv_number(st.root.position.y()) << ','
          << csv_number(st.heading);
      for (std::size_t j = 0; j < b->num_joints(); ++j)
        row << ',' << (j < st.joint_positions.size() ? csv_number(st.joint_positions[j]) : "");
    }
    for (std::size_t j = 0; j < spec_.action.size(); ++j)
      row << ',' << (out ? csv_number(env_->last_action()[j]) : "");
    row << ',' << (out ? csv_number(out->reward) : "") << ',' << csv_number(flow.direction) << ','
        << csv_number(flow.speed);
    if (out && !header_done) {
      for (const auto& [k, v] : out->info) info_keys.push_back(k);
    }
    for (const auto& k : info_keys) {
      row << ',';
      if (out) {
        auto it = out->info.find(k);
        if (it != out->info.end()) row << csv_number(it->second);
      }
    }
    if (!header_done && !out) {
      pending_first_row = row.str();  // the info columns are known at the first step
      return;
    }
    if (!header_done) {
      traj << traj_header() << '\n';
      if (!pending_first_row.empty()) traj << pending_first_row << std::string(info_keys.size(), ',') << '\n';
      header_done = true;
    }
    traj << row.str() << '\n';
  };
  auto write_vtk = [&](std::int64_t step) {
    if (!rec) return;
    if (p_.fluid && s_.fields_interval > 0 && step % s_.fields_interval == 0)
      p_.fluid->write_fields(options_.run_dir / "fields" / (stem + "-step-" + zero_pad(step, 5) + ".vti"));
    if (p_.body && s_.surface_interval > 0 && step % s_.surface_interval == 0)
      p_.body->write_surface(options_.run_dir / "bodies" / (stem + "-step-" + zero_pad(step, 5) + ".vtp"));
  };

  try {
    std::vector<double> obs = env_->reset(seed, flow);
    if (use_agent) p_.agent->begin_episode(obs);
    traj_row(nullptr);
    write_vtk(0);
    while (true) {
      std::vector<double> action = use_agent ? p_.agent->act(obs, explore) : std::vector<double>{};
      StepOutcome out = env_->step(action);
      ++r.length;
      if (learn) ++env_steps_;  // the learning curve's x axis: training transitions
      r.ret += out.reward;
      traj_row(&out);
      write_vtk(r.length);
      if (learn) {
        Transition t;
        t.observation = obs;
        t.action = action;
        t.reward = out.reward;
        t.next_observation = out.observation;
        t.terminated = out.terminated;
        t.truncated = out.truncated;
        t.flow = flow;
        for (const auto& [k, v] : p_.agent->observe(t)) {
          auto& acc = r.agent_metrics[k];
          acc.first += v;
          acc.second += 1;
        }
      }
      obs = std::move(out.observation);
      if (out.terminated || out.truncated) {
        r.terminated = out.terminated;
        r.truncated = out.truncated;
        break;
      }
    }
  } catch (const DivergenceError& e) {
    r.diverged = true;
    log_.warn(phase + " episode " + std::to_string(index) + " diverged after " + std::to_string(r.length) +
              " control steps: " + e.what());
  }
  if (traj.is_open() && !header_done) {
    // No step completed: write what there is (no info columns are known).
    traj << traj_header() << '\n' << pending_first_row << '\n';
  }
  r.metrics = p_.task->episode_metrics();
  r.wall = seconds_since(t0);
  return r;
}

void Runner::log_episode(const std::string& phase, std::int64_t phase_index, std::uint64_t seed, const Flow& flow,
                         const EpisodeResult& r) {
  std::vector<std::string> row = {std::to_string(global_index_), phase, std::to_string(phase_index),
                                  std::to_string(seed), csv_number(flow.direction), csv_number(flow.speed),
                                  csv_number(r.ret), std::to_string(r.length), r.terminated ? "1" : "0",
                                  r.truncated ? "1" : "0", r.diverged ? "1" : "0", csv_number(r.wall)};
  for (const auto& k : metric_keys_) {
    auto it = r.metrics.find(k);
    row.push_back(it == r.metrics.end() ? "" : csv_number(it->second));
  }
  for (const auto& [k, v] : r.metrics)
    if (std::find(metric_keys_.begin(), metric_keys_.end(), k) == metric_keys_.end() && warned_keys_.insert(k).second)
      log_.warn("task metric '" + k + "' was not declared before the first episode; it is not written to episodes.csv");
  episodes_csv_.row(row);
  ++global_index_;
}

void Runner::progress(const std::string& phase, std::int64_t done, std::int64_t total, const EpisodeResult& r) {
  ++episodes_this_process_;
  if (options_.quiet) return;
  const double elapsed = seconds_since(start_);
  const double rate = double(episodes_this_process_) / std::max(elapsed, 1e-9);
  char buf[256];
  std::snprintf(buf, sizeof buf, "[%s] episode %lld/%lld  return %.4g  length %d%s  |  %.3g episodes/s, ETA %s",
                phase.c_str(), static_cast<long long>(done), static_cast<long long>(total), r.ret, r.length,
                r.diverged ? " (diverged)" : "", rate,
                duration_text(double(std::max<std::int64_t>(0, planned_ - global_index_)) / rate).c_str());
  std::cerr << buf << std::endl;
}

int Runner::simulate(bool evaluate) {
  build(true);
  const bool acts = spec_.action.size() > 0;
  if (acts && !p_.agent)
    throw ConfigError(scene_.find("task")->config.where(), "agent",
                      "the task '" + scene_.find("task")->plugin->name + "' has " + std::to_string(spec_.action.size()) +
                          " actions: add an [agent] section (e.g. plugin = \"sac\", or a scripted controller)");
  if (!acts && p_.agent) log_.warn("the task has no actions; the [agent] is not used");
  if (evaluate) {
    if (!p_.agent) throw Error("mode = \"evaluate\" needs an [agent] to evaluate");
    if (s_.checkpoint.empty())
      scene_.host("run").fail("checkpoint", "mode = \"evaluate\" needs the checkpoint folder of a trained agent");
    fs::path cp = s_.checkpoint;
    if (cp.is_relative() && !fs::exists(cp)) cp = scene_.file.parent_path() / cp;
    if (!fs::exists(cp)) scene_.host("run").fail("checkpoint", "no such folder: " + s_.checkpoint);
    if (fs::exists(cp / "checkpoints" / "latest" / "agent")) cp = cp / "checkpoints" / "latest" / "agent";
    else if (fs::exists(cp / "agent")) cp = cp / "agent";
    log_.info("evaluating the agent from " + cp.string());
    p_.agent->load(cp);
  }
  planned_ = s_.episodes;
  open_outputs(false);
  const std::string phase = evaluate ? "eval" : "simulate";
  const std::uint64_t base = derive_seed(s_.seed, evaluate ? kEvalSeeds : kSimulateSeeds);
  for (std::int64_t i = 0; i < s_.episodes; ++i) {
    const std::uint64_t seed = derive_seed(base, std::uint64_t(i));
    const Flow flow = pick_flow(s_, seed, i);
    const EpisodeResult r = run_episode(phase, seed, flow, false, false);
    log_episode(phase, i, seed, flow, r);
    progress(phase, i + 1, s_.episodes, r);
  }
  plots();
  return 0;
}

std::pair<double, double> Runner::evaluation_round(std::int64_t round) {
  const std::uint64_t base = derive_seed(s_.seed, kEvalSeeds);
  std::vector<double> returns;
  for (int j = 0; j < s_.eval_episodes; ++j) {
    const std::int64_t k = round * s_.eval_episodes + j;
    const std::uint64_t seed = derive_seed(base, std::uint64_t(k));
    const Flow flow = pick_flow(s_, seed, j);
    const EpisodeResult r = run_episode("eval", seed, flow, false, false);
    log_episode("eval", k, seed, flow, r);
    returns.push_back(r.ret);
  }
  const double mean = std::accumulate(returns.begin(), returns.end(), 0.0) / double(returns.size());
  double var = 0;
  for (double x : returns) var += (x - mean) * (x - mean);
  const double sd = returns.size() > 1 ? std::sqrt(var / double(returns.size() - 1)) : 0.0;
  return {mean, sd};
}

void Runner::write_checkpoint(std::int64_t next_episode, std::int64_t eval_rounds) {
  const CheckpointPaths cp(options_.run_dir);
  const fs::path temp = cp.make_temp();
  fs::create_directories(temp / "agent");
  p_.agent->save(temp / "agent");
  RunnerState st;
  st["mode"] = s_.mode;
  st["next_episode"] = std::to_string(next_episode);
  st["eval_rounds"] = std::to_string(eval_rounds);
  st["global_index"] = std::to_string(global_index_);
  st["env_steps"] = std::to_string(env_steps_);
  st["seed"] = std::to_string(s_.seed);
  for (const char* f : {"episodes.csv", "learning_curve.csv", "agent_metrics.csv"}) {
    const fs::path file = options_.run_dir / f;
    st[std::string("bytes_") + f] = std::to_string(fs::exists(file) ? fs::file_size(file) : 0);
  }
  write_state(temp / "runner.txt", st);
  cp.commit(temp);
}

int Runner::train() {
  build(true);
  if (!p_.agent) throw Error("mode = \"train\" needs an [agent] that learns (e.g. plugin = \"sac\")");
  if (spec_.action.size() == 0) throw Error("mode = \"train\": the task has no actions to learn");
  const std::int64_t rounds = s_.eval_interval > 0 ? s_.episodes / s_.eval_interval : 0;
  planned_ = s_.episodes + rounds * s_.eval_episodes;

  std::int64_t first = 0, eval_rounds = 0;
  const CheckpointPaths cp(options_.run_dir);
  bool append = false;
  if (options_.resume) {
    if (auto dir = cp.find()) {
      const RunnerState st = read_state(*dir / "runner.txt");
      if (st.count("mode") && st.at("mode") != "train")
        throw Error("--resume: the checkpoint in " + dir->string() + " was written by mode " + st.at("mode"));
      first = std::stoll(st.at("next_episode"));
      eval_rounds = std::stoll(st.at("eval_rounds"));
      global_index_ = std::stoll(st.at("global_index"));
      env_steps_ = std::stoll(st.at("env_steps"));
      // Drop rows written after the checkpoint: the continued run writes them again.
      for (const char* f : {"episodes.csv", "learning_curve.csv", "agent_metrics.csv"}) {
        const fs::path file = options_.run_dir / f;
        const auto bytes = std::stoull(st.at(std::string("bytes_") + f));
        if (fs::exists(file)) fs::resize_file(file, bytes);
      }
      p_.agent->load(*dir / "agent");
      append = true;
      log_.info("resuming from " + dir->string() + " at training episode " + std::to_string(first));
    } else {
      log_.warn("--resume: no checkpoint in " + cp.root.string() + "; starting from the beginning");
    }
  }
  open_outputs(append);
  curve_csv_.open(options_.run_dir / "learning_curve.csv",
                  {"episode", "env_steps", "train_return", "train_length", "eval_return_mean", "eval_return_std"},
                  append);
  agent_csv_.open(options_.run_dir / "agent_metrics.csv", {"episode", "key", "mean"}, append);

  const std::uint64_t base = derive_seed(s_.seed, kTrainSeeds);
  for (std::int64_t i = first; i < s_.episodes; ++i) {
    const std::uint64_t seed = derive_seed(base, std::uint64_t(i));
    const Flow flow = pick_flow(s_, seed, i);
    const EpisodeResult r = run_episode("train", seed, flow, true, true);
    log_episode("train", i, seed, flow, r);
    for (const auto& [k, acc] : r.agent_metrics)
      agent_csv_.row({std::to_string(i), k, csv_number(acc.first / acc.second)});
    std::string eval_mean, eval_sd;
    if (s_.eval_interval > 0 && (i + 1) % s_.eval_interval == 0) {
      const auto [m, sd] = evaluation_round(eval_rounds++);
      eval_mean = csv_number(m);
      eval_sd = csv_number(sd);
      if (!options_.quiet) std::cerr << "[eval] after training episode " << i + 1 << ": mean return " << m << " (sd " << sd << ")" << std::endl;
    }
    curve_csv_.row({std::to_string(i), std::to_string(env_steps_), csv_number(r.ret), std::to_string(r.length),
                    eval_mean, eval_sd});
    progress("train", i + 1, s_.episodes, r);
    const bool last = i + 1 == s_.episodes;
    const bool out_of_time = s_.max_wall_time > 0 && seconds_since(start_) >= s_.max_wall_time;
    if (last || out_of_time || (s_.checkpoint_interval > 0 && (i + 1) % s_.checkpoint_interval == 0))
      write_checkpoint(i + 1, eval_rounds);
    if (out_of_time && !last) {
      log_.info("stopping after " + std::to_string(i + 1) + " training episodes: max_wall_time reached; continue with "
                "`rheo run --resume " + options_.run_dir.string() + "`");
      break;
    }
  }
  plots();
  return 0;
}

int Runner::train_estimator() {
  build(false);
  if (!p_.agent) throw Error("mode = \"train_estimator\" needs an [agent] (e.g. plugin = \"flow_estimator\")");
  log_.info("training offline");
  const auto metrics = p_.agent->train_offline();
  CsvWriter out;
  out.open(options_.run_dir / "estimator_metrics.csv", {"key", "value"}, false);
  for (const auto& [k, v] : metrics) {
    out.row({k, csv_number(v)});
    log_.info(k + " = " + csv_number(v));
  }
  const CheckpointPaths cp(options_.run_dir);
  const fs::path temp = cp.make_temp();
  fs::create_directories(temp / "agent");
  p_.agent->save(temp / "agent");
  write_state(temp / "runner.txt", {{"mode", s_.mode}});
  cp.commit(temp);
  log_.info("estimator saved in " + (cp.latest / "agent").string());
  return 0;
}

void Runner::plots() {
  if (!s_.plots) return;
  if (!have_gnuplot()) {
    log_.info("plots skipped: gnuplot is not installed (apt-get install gnuplot-nox)");
    return;
  }
  const fs::path dir = options_.run_dir / "plots";
  fs::create_directories(dir);
  std::string error;
  auto quoted = [](const fs::path& p) {
    std::string q(1, '\'');  // appended piecewise: "'" + s + "'" trips GCC 12's false -Wrestrict
    q += p.string();
    q += '\'';
    return q;
  };
  const std::string common = "set terminal pngcairo size 900,600 noenhanced\nset datafile separator ','\nset grid\n"
                             "set key autotitle columnhead\n";
  // Returns of every episode, by phase.
  std::string script = common + "set output " + quoted(dir / "returns.png") +
                       "\nset xlabel 'episode (episodes.csv index)'\nset ylabel 'return'\n"
                       "plot " + quoted(options_.run_dir / "episodes.csv") +
                       " using 1:(strcol(2) eq 'eval' ? 1/0 : $7) with points pt 7 ps 0.5 title 'train / simulate', '' using 1:(strcol(2) eq 'eval' ? $7 : 1/0) with points pt 7 ps 0.7 title 'eval'\n";
  if (!run_gnuplot(script, dir / "returns.gp", error)) log_.warn("plot returns.png failed: " + error);
  if (fs::exists(options_.run_dir / "learning_curve.csv")) {
    script = common + "set output " + quoted(dir / "learning_curve.png") +
             "\nset xlabel 'environment steps'\nset ylabel 'return'\n"
             "plot " + quoted(options_.run_dir / "learning_curve.csv") +
             " using 2:3 with lines lc rgb '#9999cc' title 'train return', '' using 2:5 with linespoints pt 7 lw 2 title 'eval mean return'\n";
    if (!run_gnuplot(script, dir / "learning_curve.gp", error)) log_.warn("plot learning_curve.png failed: " + error);
  }
  if (p_.body && !recorded_.empty()) {
    script = common + "set output " + quoted(dir / "trajectories.png") +
             "\nset size ratio -1\nset xlabel 'x (m)'\nset ylabel 'y (m)'\nplot ";
    const std::size_t n = std::min<std::size_t>(5, recorded_.size());
    for (std::size_t i = recorded_.size() - n; i < recorded_.size(); ++i) {
      script += quoted(recorded_[i]) + " using 2:3 with lines lw 2 title '" + recorded_[i].stem().string() + "'";
      script += i + 1 < recorded_.size() ? ", " : "\n";
    }
    if (!run_gnuplot(script, dir / "trajectories.gp", error)) log_.warn("plot trajectories.png failed: " + error);
  }
}

int Runner::run() {
  if (s_.mode == "simulate") return simulate(false);
  if (s_.mode == "evaluate") return simulate(true);
  if (s_.mode == "train") return train();
  if (s_.mode == "train_estimator") return train_estimator();
  scene_.host("run").fail("mode", "unknown mode '" + s_.mode + "'");
}

}  // namespace

int run_scene(const ResolvedScene& scene, const RunOptions& options, Logger& log) {
  try {
    Runner runner(scene, options, log);
    return runner.run();
  } catch (const std::exception& e) {
    // Results so far are on disk (every CSV row is flushed as it is written).
    std::cerr << error_line(e.what()) << std::endl;
    return 1;
  }
}

}  // namespace rheo::host
