#include "rheo_tasks/pfc.hpp"

#include "rheo_tasks/math.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace rheo::tasks {

namespace {
constexpr std::size_t kCoverBins = 1000;  // path resolution of the coverage metric
}

Schema Pfc::schema() {
  const PfcParams d;
  Schema s;
  s.integer("joints", "1", d.joints, "actuated joints of the body").range(0, 64);
  s.string("path", "circle", "the path: a circle or a polyline").choices({"circle", "polyline"});
  s.reals("circle_centre", "m", {0.0, 0.0}, "circle: centre (x, y)").range(-1e3, 1e3).length(2);
  s.real("circle_radius", "m", 1.0, "circle: radius (the paper: 1 m)").range(1e-3, 1e3);
  s.string("direction", "cw", "circle: travelled clockwise (the paper) or counter-clockwise").choices({"cw", "ccw"});
  s.real("start_angle", "rad", std::numbers::pi, "circle: polar angle of the start point (pi: the upstream side for flow toward +x)")
      .range(-7.0, 7.0);
  s.reals("polyline", "m", {}, "polyline: flat list x0, y0, x1, y1, ... (at least 2 points)").range(-1e3, 1e3);
  s.real("plane_z", "m", d.plane_z, "height of the swimming plane where the body is placed").range(-1e3, 1e3);
  s.real("look_ahead", "m", d.look_ahead, "R_E: range within which the look-ahead point q is taken").range(1e-3, 1e3);
  s.real("reward_delta", "1/m", d.reward_delta, "delta in the reward 1 / (1 + delta d(k))").range(0.0, 1e6);
  s.real("max_cross_track", "m", d.max_cross_track, "terminated when d(k) exceeds this (0: never)").range(0.0, 1e3);
  s.integer("max_steps", "control steps", d.max_steps, "truncation after this many control steps").range(1, 1e7);
  s.real("start_position_noise", "m", d.start_position_noise, "start uniform in a disc of this radius about the path start")
      .range(0.0, 1e3);
  s.real("start_heading_noise", "rad", d.start_heading_noise, "start heading uniform within +- this of the path tangent")
      .range(0.0, 3.2);
  s.real("cover_tolerance", "m", d.cover_tolerance, "the path counts as covered where passed within this cross-track error")
      .range(1e-4, 1e3);
  s.real("rheotaxis_window", "s", d.rheotaxis_window, "the rheotaxis angle is averaged over the last this many seconds")
      .range(0.0, 1e6);
  s.string("flow_state", "oracle", "s_flow: oracle, none (zeros), estimated (zeros for the estimating agent)")
      .choices({"oracle", "none", "estimated"});
  return s;
}

Pfc::Pfc(const Config& c) {
  p_.joints = c.get<int>("joints");
  if (c.get<std::string>("path") == "circle") {
    const auto centre = c.get<std::vector<double>>("circle_centre");
    if (centre.size() != 2) c.fail("circle_centre", "needs 2 numbers [x, y]");
    p_.path = Path::circle({centre[0], centre[1]}, c.get<double>("circle_radius"),
                           c.get<std::string>("direction") == "cw", c.get<double>("start_angle"));
  } else {
    const auto flat = c.get<std::vector<double>>("polyline");
    if (flat.size() < 4 || flat.size() % 2 != 0)
      c.fail("polyline", "needs an even count of at least 4 numbers (x0, y0, x1, y1, ...), got " +
                             std::to_string(flat.size()));
    std::vector<Eigen::Vector2d> pts;
    for (std::size_t i = 0; i < flat.size(); i += 2) pts.emplace_back(flat[i], flat[i + 1]);
    try {
      p_.path = Path::polyline(std::move(pts));
    } catch (const Error& e) {
      c.fail("polyline", e.what());
    }
  }
  p_.plane_z = c.get<double>("plane_z");
  p_.look_ahead = c.get<double>("look_ahead");
  p_.reward_delta = c.get<double>("reward_delta");
  p_.max_cross_track = c.get<double>("max_cross_track");
  p_.max_steps = c.get<int>("max_steps");
  p_.start_position_noise = c.get<double>("start_position_noise");
  p_.start_heading_noise = c.get<double>("start_heading_noise");
  p_.cover_tolerance = c.get<double>("cover_tolerance");
  p_.rheotaxis_window = c.get<double>("rheotaxis_window");
  p_.flow_state = parse_flow_state(c.get<std::string>("flow_state"));
}

Pfc::Pfc(PfcParams params) : p_(std::move(params)) {}

// The observation is ATS's: an ATS policy plugs in.
TaskSpec Pfc::spec() const { return fish_task_spec(p_.joints, p_.max_steps); }

std::vector<double> Pfc::reset(std::uint64_t seed, World& world) {
  Body& body = require_body(world, p_.joints, "pfc");
  const PathPoint start = p_.path.at(0.0);
  Random rng(seed);
  const auto offset = rng.in_disc(p_.start_position_noise);
  const double dh = rng.uniform(-p_.start_heading_noise, p_.start_heading_noise);
  const double heading = std::atan2(start.tangent.y(), start.tangent.x()) + dh;
  place_body_centroid(body, start.point + Eigen::Vector2d(offset[0], offset[1]), p_.plane_z, wrap_angle(heading));
  steps_ = 0;
  sum_cross_ = max_cross_ = 0;
  covered_.assign(kCoverBins, 0);
  last_on_path_.reset();
  heading_log_.clear();
  upstream_ = wrap_angle(world.flow().direction + std::numbers::pi);
  PathPoint closest;
  StepOutcome first = outcome(world, &closest);
  if (closest.distance <= p_.cover_tolerance) last_on_path_ = closest;
  return first.observation;
}

void Pfc::apply_action(std::span<const double> action, World& world) {
  apply_normalised_torques(require_body(world, p_.joints, "pfc"), action);
}

StepOutcome Pfc::outcome(World& world, PathPoint* closest_out) const {
  const RobotState robot = robot_state(require_body(world, p_.joints, "pfc").state());
  const PathPoint closest = p_.path.closest(robot.position);
  const PathPoint q = p_.path.look_ahead(robot.position, p_.look_ahead);
  const FishObservation o = fish_observation(robot, q.point, world.flow(), p_.flow_state);
  StepOutcome out;
  out.observation = o.values;
  out.reward = 1.0 / (1.0 + p_.reward_delta * closest.distance);
  out.terminated = p_.max_cross_track > 0 && closest.distance > p_.max_cross_track;
  out.info = {{"cross_track", closest.distance}, {"path_s", closest.s}, {"q_x", q.point.x()},
              {"q_y", q.point.y()}, {"d", o.d}, {"eta", o.eta}, {"x", robot.position.x()},
              {"y", robot.position.y()}, {"heading", robot.heading}};
  if (closest_out) *closest_out = closest;
  return out;
}

void Pfc::mark_covered(double s0, double s1) {
  const double arc = p_.path.arc_between(s0, s1);
  const double from = arc >= 0 ? s0 : s0 + arc;
  const double bin = p_.path.length() / double(kCoverBins);
  // Whole bins from the one holding `from` to the one holding `from + |arc|`, wrapping on a circle.
  const auto k0 = static_cast<long long>(std::floor(from / bin));
  const auto k1 = static_cast<long long>(std::floor((from + std::abs(arc)) / bin));
  const auto n = static_cast<long long>(kCoverBins);
  for (long long k = k0; k <= k1; ++k) {
    long long i = k;
    if (p_.path.closed()) i = ((k % n) + n) % n;
    covered_[static_cast<std::size_t>(std::clamp(i, 0LL, n - 1))] = 1;
  }
}

StepOutcome Pfc::observe(World& world) {
  PathPoint closest;
  StepOutcome out = outcome(world, &closest);
  ++steps_;
  out.truncated = !out.terminated && steps_ >= p_.max_steps;
  sum_cross_ += closest.distance;
  max_cross_ = std::max(max_cross_, closest.distance);
  if (closest.distance <= p_.cover_tolerance) {
    // Between two consecutive on-path steps the fish passed the path in between.
    mark_covered(last_on_path_ ? last_on_path_->s : closest.s, closest.s);
    last_on_path_ = closest;
  } else {
    last_on_path_.reset();
  }
  heading_log_.emplace_back(world.time(), out.info.at("heading"));
  return out;
}

std::map<std::string, double> Pfc::episode_metrics() const {
  double covered = 0;
  for (char c : covered_) covered += c;
  double sum = 0;
  int n = 0;
  if (!heading_log_.empty()) {
    const double t_end = heading_log_.back().first;
    for (const auto& [t, h] : heading_log_) {
      if (t < t_end - p_.rheotaxis_window - 1e-12) continue;
      sum += std::abs(wrap_angle(h - upstream_));
      ++n;
    }
  }
  return {{"mean_cross_track", steps_ > 0 ? sum_cross_ / steps_ : 0.0},
          {"max_cross_track", max_cross_},
          {"path_covered", covered_.empty() ? 0.0 : covered / double(covered_.size())},
          {"rheotaxis_angle", n > 0 ? sum / n : std::nan("")}};
}

}  // namespace rheo::tasks
