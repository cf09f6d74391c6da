// lee_station: hold station in the lee of an obstacle, at `lee_distance` downstream of it.
#include <rheo/plugin.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <random>

namespace {

double wrap(double a) {  // into [-pi, pi)
  const double two_pi = 2 * std::numbers::pi;
  double r = std::fmod(a + std::numbers::pi, two_pi);
  if (r < 0) r += two_pi;
  return r - std::numbers::pi;
}

class LeeStation : public rheo::Task {
 public:
  static rheo::Schema schema() {
    rheo::Schema s;
    s.integer("joints", "1", 4, "actuated joints of the body").range(1, 64);
    s.reals("obstacle", "m", {0.0, 0.0}, "obstacle centre (x, y)").range(-1e3, 1e3);
    s.real("lee_distance", "m", 0.3, "station distance downstream of the obstacle").range(0.0, 100.0);
    s.real("plane_z", "m", 0.0, "height of the swimming plane").range(-1e3, 1e3);
    s.real("start_radius", "m", 0.1, "start uniform in a disc of this radius about the station").range(0.0, 10.0);
    s.real("give_up_distance", "m", 0.6, "terminated beyond this distance from the station").range(0.01, 100.0);
    s.real("reward_delta", "1/m", 18.0, "reward 1 / (1 + delta d)").range(0.0, 1e6);
    s.integer("max_steps", "control steps", 100, "truncation").range(1, 10000000);
    return s;
  }

  explicit LeeStation(const rheo::Config& c)
      : joints_(c.get<int>("joints")),
        obstacle_(c.get<std::vector<double>>("obstacle")),
        lee_(c.get<double>("lee_distance")),
        z_(c.get<double>("plane_z")),
        start_radius_(c.get<double>("start_radius")),
        give_up_(c.get<double>("give_up_distance")),
        delta_(c.get<double>("reward_delta")),
        max_steps_(c.get<int>("max_steps")) {
    if (obstacle_.size() != 2) c.fail("obstacle", "needs 2 numbers [x, y]");
    if (start_radius_ >= give_up_) c.fail("start_radius", "must be below give_up_distance");
  }

  rheo::TaskSpec spec() const override {
    rheo::TaskSpec s;
    const double inf = std::numeric_limits<double>::infinity();
    auto add = [&](std::string n, double lo, double hi) {
      s.observation.names.push_back(std::move(n));
      s.observation.low.push_back(lo);
      s.observation.high.push_back(hi);
    };
    add("d", 0, inf);
    add("eta", -std::numbers::pi, std::numbers::pi);
    add("dtheta_flow", -std::numbers::pi, std::numbers::pi);
    for (int j = 0; j < joints_; ++j) add("theta_joint_" + std::to_string(j), -std::numbers::pi, std::numbers::pi);
    for (int j = 0; j < joints_; ++j) {
      s.action.low.push_back(-1);
      s.action.high.push_back(1);
      s.action.names.push_back("torque_" + std::to_string(j));
    }
    s.needs_body = true;
    s.needs_fluid = true;
    s.max_steps = max_steps_;
    return s;
  }

  std::vector<double> reset(std::uint64_t seed, rheo::World& world) override {
    rheo::Body& body = checked_body(world);
    // The station sits downstream: the flow moves toward flow().direction.
    const rheo::Flow f = world.flow();
    station_x_ = obstacle_[0] + lee_ * std::cos(f.direction);
    station_y_ = obstacle_[1] + lee_ * std::sin(f.direction);
    std::mt19937_64 rng(seed);  // every draw from the seed: same seed, same episode
    auto uniform = [&] { return double(rng() >> 11) * 0x1.0p-53; };
    const double r = start_radius_ * std::sqrt(uniform());
    const double phi = 2 * std::numbers::pi * uniform();
    // Start facing upstream, into the flow.
    body.set_root_pose({station_x_ + r * std::cos(phi), station_y_ + r * std::sin(phi), z_},
                       wrap(f.direction + std::numbers::pi));
    steps_ = 0;
    return observation(world).observation;
  }

  void apply_action(std::span<const double> a, rheo::World& world) override {
    rheo::Body& body = checked_body(world);
    const std::vector<double> limit = body.effort_limits();
    std::vector<double> tau(a.size());
    for (std::size_t j = 0; j < a.size(); ++j) tau[j] = std::clamp(a[j], -1.0, 1.0) * limit[j];
    body.set_joint_torques(tau);
  }

  rheo::StepOutcome observe(rheo::World& world) override {
    rheo::StepOutcome out = observation(world);
    ++steps_;
    const double d = out.observation[0];
    out.reward = 1.0 / (1.0 + delta_ * d);
    out.terminated = d > give_up_;
    out.truncated = !out.terminated && steps_ >= max_steps_;
    sum_d_ = steps_ == 1 ? d : sum_d_ + d;
    return out;
  }

  std::map<std::string, double> episode_metrics() const override {
    return {{"mean_distance", steps_ > 0 ? sum_d_ / steps_ : 0.0}};
  }

 private:
  rheo::Body& checked_body(rheo::World& world) const {
    rheo::Body* b = world.body();
    if (!b) throw rheo::Error("lee_station: the scene has no [body]");
    if (b->num_joints() != std::size_t(joints_))
      throw rheo::Error("lee_station: joints = " + std::to_string(joints_) + " but the body has " +
                        std::to_string(b->num_joints()));
    return *b;
  }

  rheo::StepOutcome observation(rheo::World& world) const {
    const rheo::BodyState st = checked_body(world).state();
    const double dx = station_x_ - st.root.position.x(), dy = station_y_ - st.root.position.y();
    rheo::StepOutcome out;
    const double d = std::hypot(dx, dy);
    out.observation = {d, d > 0 ? wrap(std::atan2(dy, dx) - st.heading) : 0.0,
                       wrap(world.flow().direction - st.heading)};
    for (double q : st.joint_positions) out.observation.push_back(wrap(q));
    out.info = {{"d", d}, {"x", st.root.position.x()}, {"y", st.root.position.y()}};
    return out;
  }

  int joints_;
  std::vector<double> obstacle_;
  double lee_, z_, start_radius_, give_up_, delta_;
  int max_steps_;
  double station_x_ = 0, station_y_ = 0, sum_d_ = 0;
  int steps_ = 0;
};

void register_plugins(rheo::Registry& r) {
  r.add<rheo::Task>("lee_station", "hold station in the lee of an obstacle", LeeStation::schema(),
                    [](const rheo::Config& c, const rheo::Context&) { return std::make_unique<LeeStation>(c); });
}

}  // namespace

RHEO_PLUGIN_LIBRARY(register_plugins)
