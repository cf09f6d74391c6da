// lbm_cuda_bench: the issue-4 benchmark table in one process (the same measurement as
// `rheo bench fluid`: warm-up, time N steps to a synchronize, bench_info()), plus launch-shape
// variants for tuning. One JSON object per case on stdout, a table on stderr.
//
//   lbm_cuda_bench [--steps N] [--blocks 128,256,512] [--regs 0,64,80,...] [--mapping 0,1,2,3] [--planes 0,2,8]
//                  [--set KEY=VALUE]... [--flow SPEED,DIRECTION] [--case NAME]...
// Every (block, register budget) pair is run that the build has (kernels.hpp: budget_built(),
// block * registers <= 65536); register budget 0 (the default, with any block list) is the
// plugin's own default launch shape (default_launch_shape()), run once per case. --mapping: the
// step's thread mapping (aa_step.hpp StepMapping: 0 row-aligned, 1 warp vote, 2 warp vote with the
// rim forms inline, 3 z columns), each run for every shape; without it the plugin's default
// (default_step_mapping()). --planes: planes per thread of the z-columns mapping (0: the plugin's
// choice), each run for every shape of mapping 3 (the other mappings once); the table's map column
// reads 3/<planes> (3/a: the plugin's choice). --set: a fluid schema key on top of every selected
// case's own (e.g. boundary_x_min=periodic, sponge_cells=0: which faces cost what); the table's case
// column then ends in '*'. --flow: the inflow (m/s, radians; default 0.3,0.4, the paper's range).
#include "device_info.hpp"
#include "lbm_cuda.hpp"

#include <rheo_lbm/params.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace {

using rheo::Value;
using Overrides = std::vector<std::pair<std::string, Value>>;

struct Case {
  std::string name;
  std::vector<std::int64_t> cells;
  Overrides overrides;  // on top of the shared schema's defaults (regularized + Smagorinsky)
  bool force = false;   // hand out and fill the force field (the coupled configuration)
  bool fields = false;  // a consumer of velocity(): every step writes density and velocity
  // A coupler's split step without the coupler (the fluid's share of ibm's coupled step): 1 = each
  // step as step_outside(box) + step(), box of 2200 cells at the grid's centre (the paper fish's
  // ~2175); 2 = the same with the coupler's two cross-stream waits (an empty high-priority stream
  // waits for the fluid's last step, the box's pass waits for it).
  int split = 0;
};

// --mapping value meaning "the plugin's default mapping" (no set_step_mapping call).
constexpr unsigned kPluginMapping = 99;

class StderrLogger : public rheo::Logger {
 public:
  void info(const std::string& m) override { std::fprintf(stderr, "  %s\n", m.c_str()); }
  void warn(const std::string& m) override { std::fprintf(stderr, "  warning: %s\n", m.c_str()); }
};

std::vector<Case> all_cases() {
  const std::vector<std::int64_t> big{256, 256, 256}, paper{200, 200, 50};
  const std::pair<std::string, Value> fp16{"precision", std::string("fp16")};
  const std::pair<std::string, Value> q27{"velocity_set", std::string("D3Q27")};
  const std::pair<std::string, Value> reg{"collision", std::string("regularized")};
  // Plain BGK without LES at a viscosity it is stable at: FluidX3D's SRT figures are for this.
  const Overrides bgk{{"collision", std::string("bgk")}, {"les", std::string("none")}, {"viscosity", 1e-3}};
  Overrides bgk_fp16 = bgk;
  bgk_fp16.push_back(fp16);
  // A periodic box (FluidX3D's benchmark setup: no open faces, so no absorbing layer and no
  // outflow rule; the wrap still takes the general forms on the six faces' cells).
  Overrides periodic;
  for (const char* face : {"boundary_x_min", "boundary_x_max", "boundary_y_min", "boundary_y_max", "boundary_z_min", "boundary_z_max"})
    periodic.push_back({face, std::string("periodic")});
  const auto with = [](Overrides a, const Overrides& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
  };
  // "les": the shared schema's default model (BGK + Smagorinsky, absorbing layer at open faces).
  return {
      {"d3q19_fp32_les_256", big, {}, false, false},
      {"d3q19_fp32_les_force_256", big, {}, true, false},
      {"d3q19_fp16_les_256", big, {fp16}, false, false},
      {"d3q27_fp32_les_256", big, {q27}, false, false},
      {"d3q19_fp32_bgk_256", big, bgk, false, false},
      {"d3q19_fp32_reg_les_256", big, {reg}, false, false},
      {"d3q19_fp32_les_paper", paper, {}, false, false},
      {"d3q19_fp32_les_force_paper", paper, {}, true, false},
      {"d3q19_fp32_les_force_fields_paper", paper, {}, true, true},
      {"d3q19_fp16_les_paper", paper, {fp16}, false, false},
      {"d3q19_fp16_les_force_fields_paper", paper, {fp16}, true, true},
      {"d3q27_fp32_les_paper", paper, {q27}, false, false},
      {"d3q19_fp32_les_force_fields_256", big, {}, true, true},
      {"d3q27_fp16_les_256", big, {q27, fp16}, false, false},
      {"d3q19_fp16_bgk_256", big, bgk_fp16, false, false},  // FluidX3D's FP16S figure is plain SRT
      {"d3q19_fp32_les_periodic_256", big, periodic, false, false},
      {"d3q19_fp32_bgk_periodic_256", big, with(bgk, periodic), false, false},
      {"d3q19_fp16_les_periodic_256", big, with({fp16}, periodic), false, false},
      {"d3q19_fp16_bgk_periodic_256", big, with(bgk_fp16, periodic), false, false},
      {"d3q19_fp32_les_force_periodic_256", big, periodic, true, false},
      // Open faces without the absorbing layer: what of the open box's cost is the layer's.
      {"d3q19_fp32_les_nosponge_256", big, {{"sponge_cells", std::int64_t(0)}}, false, false},
      {"d3q19_fp16_les_nosponge_256", big, {fp16, {"sponge_cells", std::int64_t(0)}}, false, false},
      {"d3q19_fp32_les_force_fields_paper_split", paper, {}, true, true, 1},
      {"d3q19_fp32_les_force_fields_paper_split_events", paper, {}, true, true, 2},
  };
}

// A --set value: an integer, else a number, else the string itself (what the schema key takes).
Value parse_value(const std::string& v) {
  char* end = nullptr;
  const long long i = std::strtoll(v.c_str(), &end, 10);
  if (!v.empty() && *end == '\0') return std::int64_t(i);
  const double d = std::strtod(v.c_str(), &end);
  if (!v.empty() && *end == '\0') return d;
  return v;
}

struct Extra {
  Overrides set;       // --set
  double speed = 0.3;  // --flow: the paper's training range; lattice 0.06 at dx 0.02, dt 0.004
  double direction = 0.4;
};

double run_case(const Case& c, const Extra& extra, int steps, unsigned block, unsigned regs, double& copy_gbps,
                double& bytes_per_cell, unsigned mapping, unsigned planes, rheo::lbm_cuda::LaunchShape& used,
                unsigned& used_mapping, StderrLogger* log) {
  Overrides o = c.overrides;
  o.insert(o.end(), extra.set.begin(), extra.set.end());
  o.push_back({"cells", c.cells});
  o.push_back({"max_speed", 0.6});
  const rheo::Config config = rheo::lbm::make_lbm_config(o);
  rheo::Context ctx;
  ctx.log = log;  // the solver's summary line, once per case
  ctx.quiet = true;
  rheo::lbm_cuda::LbmCuda fluid(config, ctx);
  if (regs != 0) fluid.set_launch_shape(block, regs, planes);
  if (mapping != kPluginMapping) fluid.set_step_mapping(rheo::lbm_cuda::StepMapping(mapping));
  rheo::Flow flow;
  flow.speed = extra.speed;
  flow.direction = extra.direction;
  fluid.set_flow(flow);
  fluid.reset(1);
  const std::size_t n = fluid.grid().cells();
  if (c.force) {
    // Random small force density everywhere: the kernel reads it at every cell anyway.
    std::vector<float> F(3 * n);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> d(-1e-5f, 1e-5f);
    for (float& v : F) v = d(rng);
    const rheo::FieldView view = fluid.force();
    RHEO_CUDA_CHECK(cudaMemcpy(view.data, F.data(), F.size() * sizeof(float), cudaMemcpyHostToDevice));
  }
  if (c.fields) (void)fluid.velocity();
  cudaStream_t side = nullptr;
  cudaEvent_t ready = nullptr, done = nullptr;
  if (c.split == 2) {
    int least = 0, greatest = 0;
    RHEO_CUDA_CHECK(cudaDeviceGetStreamPriorityRange(&least, &greatest));
    RHEO_CUDA_CHECK(cudaStreamCreateWithPriority(&side, cudaStreamNonBlocking, greatest));
    RHEO_CUDA_CHECK(cudaEventCreateWithFlags(&ready, cudaEventDisableTiming));
    RHEO_CUDA_CHECK(cudaEventCreateWithFlags(&done, cudaEventDisableTiming));
  }
  const auto fluid_stream = static_cast<cudaStream_t>(fluid.stream());
  const std::int64_t* g = c.cells.data();
  rheo::CellBox box;  // 22 x 10 x 10 cells at the centre
  for (int a = 0; a < 3; ++a) {
    const int half = a == 0 ? 11 : 5;
    box.lo[a] = int(g[a] / 2) - half;
    box.hi[a] = int(g[a] / 2) + half;
  }
  const auto step = [&] {
    if (c.split == 0) return fluid.step();
    if (side) {
      RHEO_CUDA_CHECK(cudaEventRecord(ready, fluid_stream));
      RHEO_CUDA_CHECK(cudaStreamWaitEvent(side, ready, 0));
    }
    if (!fluid.step_outside(box)) throw rheo::Error("step_outside refused the split");
    if (side) {
      RHEO_CUDA_CHECK(cudaEventRecord(done, side));
      RHEO_CUDA_CHECK(cudaStreamWaitEvent(fluid_stream, done, 0));
    }
    fluid.step();
  };
  const int warmup = 20;
  for (int s = 0; s < warmup; ++s) step();
  fluid.synchronize();
  const auto t0 = std::chrono::steady_clock::now();
  for (int s = 0; s < steps; ++s) step();
  fluid.synchronize();
  if (side) {
    RHEO_CUDA_CHECK(cudaStreamDestroy(side));
    RHEO_CUDA_CHECK(cudaEventDestroy(ready));
    RHEO_CUDA_CHECK(cudaEventDestroy(done));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fluid.check_health();
  used = fluid.launch_shape();
  used_mapping = unsigned(fluid.step_mapping());
  const rheo::BenchInfo info = fluid.bench_info();
  copy_gbps = info.copy_gbps;
  bytes_per_cell = info.bytes_per_cell;
  return double(n) * steps / seconds / 1e6;
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 500;
  std::vector<unsigned> blocks{256};
  std::vector<unsigned> regs{0};
  std::vector<unsigned> mappings{kPluginMapping};
  std::vector<unsigned> planes_list{0};
  std::vector<std::string> only;
  Extra extra;
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    if (a == "--steps" && k + 1 < argc) steps = std::atoi(argv[++k]);
    else if (a == "--case" && k + 1 < argc) only.push_back(argv[++k]);
    else if (a == "--set" && k + 1 < argc && std::strchr(argv[k + 1], '=')) {
      const std::string kv = argv[++k];
      const std::size_t eq = kv.find('=');
      extra.set.push_back({kv.substr(0, eq), parse_value(kv.substr(eq + 1))});
    } else if (a == "--flow" && k + 1 < argc && std::sscanf(argv[k + 1], "%lf,%lf", &extra.speed, &extra.direction) == 2) {
      ++k;
    }
    else if ((a == "--blocks" || a == "--regs" || a == "--mapping" || a == "--planes") && k + 1 < argc) {
      std::vector<unsigned>& list =
          a == "--blocks" ? blocks : (a == "--regs" ? regs : (a == "--mapping" ? mappings : planes_list));
      list.clear();
      std::string s = argv[++k];
      for (std::size_t p = 0; p < s.size();) {
        const std::size_t q = s.find(',', p);
        list.push_back(unsigned(std::stoul(s.substr(p, q - p))));
        p = q == std::string::npos ? s.size() : q + 1;
      }
    } else {
      std::fprintf(stderr,
                   "usage: lbm_cuda_bench [--steps N] [--blocks B1,B2] [--regs R1,R2] [--mapping 0,1,2,3] [--planes P1,P2] "
                   "[--set KEY=VALUE]... [--flow SPEED,DIRECTION] [--case NAME]...\n");
      return a == "--help" ? 0 : 1;
    }
  }
  StderrLogger log;
  try {
    const rheo::lbm_cuda::DeviceSummary dev = rheo::lbm_cuda::device_summary();
    std::fprintf(stderr, "device %s, %d SMs, L2 %d MB\n", dev.name.c_str(), dev.multiprocessors, dev.l2_bytes >> 20);
    std::fprintf(stderr, "%-36s %5s %4s %10s %8s %9s %8s %4s\n", "case", "block", "regs", "MLUPS", "B/cell",
                 "copy GB/s", "fraction", "map");
    for (const Case& c : all_cases()) {
      if (!only.empty() && std::find(only.begin(), only.end(), c.name) == only.end()) continue;
      bool first = true;
      for (unsigned mapping : mappings)
      for (unsigned r : regs)
        for (std::size_t b = 0; b < blocks.size(); ++b)
        for (std::size_t pl = 0; pl < planes_list.size(); ++pl) {
          const unsigned block = blocks[b];
          const bool columns = mapping == unsigned(rheo::lbm_cuda::StepMapping::ZColumns);
          const unsigned planes = columns && r != 0 ? planes_list[pl] : 0;
          if (r == 0 && b > 0) continue;              // the default shape: once
          if ((!columns || r == 0) && pl > 0) continue;  // planes matter to mapping 3 only
          if (r != 0 && block * r > 65536u) continue;  // one block would not fit a multiprocessor
          double copy = 0, bytes = 0;
          double mlups = 0;
          rheo::lbm_cuda::LaunchShape used;
          unsigned used_mapping = 0;
          try {
            if (mapping >= rheo::lbm_cuda::kStepMappings && mapping != kPluginMapping)
              throw rheo::Error("mapping must be 0 (row-aligned), 1 (warp vote), 2 (warp vote, rim forms inline) or 3 (z columns)");
            mlups = run_case(c, extra, steps, block, r, copy, bytes, mapping, planes, used, used_mapping,
                             first ? &log : nullptr);
          } catch (const rheo::Error& e) {  // a budget this build does not have
            std::fprintf(stderr, "%-36s %5u %4u skipped: %s\n", c.name.c_str(), block, r, e.what());
            continue;
          }
          first = false;
          const double fraction = mlups * 1e6 * bytes / (copy * 1e9);
          const std::string map_label =
              used_mapping == unsigned(rheo::lbm_cuda::StepMapping::ZColumns)
                  ? std::to_string(used_mapping) + "/" + (used.planes == 0 ? std::string("a") : std::to_string(used.planes))
                  : std::to_string(used_mapping);
          const std::string label = c.name + (extra.set.empty() ? "" : "*");
          std::fprintf(stderr, "%-36s %5u %4u %10.0f %8.0f %9.0f %8.3f %4s%s\n", label.c_str(), used.block,
                       used.max_registers, mlups, bytes, copy, fraction, map_label.c_str(), r == 0 ? " default" : "");
          std::printf("{\"case\":\"%s\",\"plugin\":\"lbm_cuda\",\"device\":\"%s\",\"cells\":[%lld,%lld,%lld],\"steps\":%d,"
                      "\"block\":%u,\"max_registers\":%u,\"mlups\":%.1f,\"bytes_per_cell\":%.1f,\"copy_gbps\":%.1f,"
                      "\"roofline_fraction\":%.4f,\"mapping\":\"%s\",\"planes\":%u,\"default_shape\":%s}\n",
                      label.c_str(), dev.name.c_str(), static_cast<long long>(c.cells[0]),
                      static_cast<long long>(c.cells[1]), static_cast<long long>(c.cells[2]), steps, used.block,
                      used.max_registers, mlups, bytes, copy, fraction,
                      rheo::lbm_cuda::mapping_name(rheo::lbm_cuda::StepMapping(used_mapping)), used.planes,
                      r == 0 ? "true" : "false");
          std::fflush(stdout);
        }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
