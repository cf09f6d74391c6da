// lbm_cpu: the lattice-Boltzmann FluidSolver on the CPU (OpenMP, SIMD), the reference backend.
#pragma once

#include <rheo/context.hpp>
#include <rheo/fluid.hpp>
#include <rheo_lbm/params.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace rheo::lbm {

class LbmCpu final : public FluidSolver {
 public:
  // Refuses (ConfigError via config.fail) what parse_lbm_params refuses, and fp16 storage.
  static std::unique_ptr<LbmCpu> create(const Config& config, const Context& context);
  LbmCpu(const LbmParams& params, const Context& context);
  ~LbmCpu() override;

  const Grid& grid() const override { return grid_; }
  void set_flow(const Flow& flow) override;
  Flow flow() const override { return flow_; }
  void reset(std::uint64_t seed) override;
  void step() override;
  std::int64_t steps_done() const override { return steps_; }
  FieldView velocity() override;
  FieldView density() override;
  FieldView force() override;
  void clear_force() override;
  void check_health() override;
  std::string summary() const override;
  void write_fields(const std::filesystem::path& file) override;
  BenchInfo bench_info() override;
  bool set_equilibrium(const float* density, const float* velocity) override;

  const LbmParams& params() const { return params_; }
  int threads() const { return threads_; }
  // Shifted post-collision population i of cell (x, y, z) (tests, debugging).
  float population(int i, int x, int y, int z) const;
  // Total mass in lattice units, sum over cells of rho (double accumulation, fixed order).
  double total_mass() const;

 private:
  struct Buffer;
  void refresh_inlet();
  void compute_density();

  LbmParams params_;
  Grid grid_;
  Flow flow_;
  int threads_ = 1;
  int q_ = 19;
  int nxp_ = 0;
  std::size_t pop_stride_ = 0;
  std::unique_ptr<Buffer> pops_[2];
  int current_ = 0;  // pops_[current_] holds the latest post-collision populations
  std::unique_ptr<Buffer> velocity_, density_, force_, scratch_;
  bool density_valid_ = false;
  bool force_active_ = false;  // force() was handed out since the last clear_force()
  BoxBoundary boundary_{};
  float inlet_[27] = {};
  std::int64_t steps_ = 0;
  Logger* log_ = nullptr;
};

}  // namespace rheo::lbm
