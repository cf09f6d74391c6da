#include "lbm_cpu.hpp"

#include "kernel.hpp"
#include "simd.hpp"

#include <rheo/errors.hpp>
#include <rheo_lbm/vti.hpp>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>

namespace rheo::lbm {

namespace {
constexpr std::size_t kMinCellsPerExtraThread = 32768;
constexpr std::size_t kGuard = 64;  // floats (one aligned vector block) around each population grid
}  // namespace

// 64-byte aligned float storage (one cache line, one AVX-512 vector).
struct LbmCpu::Buffer {
  float* data = nullptr;
  std::size_t size = 0;
  explicit Buffer(std::size_t n) : size(n) {
    const std::size_t bytes = ((n * sizeof(float) + 63) / 64) * 64;
    data = static_cast<float*>(std::aligned_alloc(64, bytes == 0 ? 64 : bytes));
    if (!data) throw Error("lbm_cpu: cannot allocate " + std::to_string(bytes >> 20) + " MiB");
  }
  ~Buffer() { std::free(data); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
};

std::unique_ptr<LbmCpu> LbmCpu::create(const Config& config, const Context& context) {
  const LbmParams p = parse_lbm_params(config);
  if (p.precision == Precision::FP16)
    config.fail("precision", "lbm_cpu stores populations in fp32 only; fp16 storage is an lbm_cuda "
                             "option: set precision = \"fp32\"");
  return std::make_unique<LbmCpu>(p, context);
}

LbmCpu::LbmCpu(const LbmParams& params, const Context& context)
    : params_(params), grid_(make_grid(params)), log_(context.log) {
  threads_ = context.threads > 0 ? context.threads : omp_get_num_procs();
  q_ = params_.q();
  nxp_ = ((params_.cells[0] + cpu::kWidth - 1) / cpu::kWidth) * cpu::kWidth;
  pop_stride_ = std::size_t(nxp_) * std::size_t(params_.cells[1]) * std::size_t(params_.cells[2]);
  const std::size_t cells = grid_.cells();
  // Population grids with kGuard floats before and after: the row gather reads whole vectors
  // shifted by one cell, so the first and last rows touch one float beyond the grid.
  for (auto& b : pops_) b = std::make_unique<Buffer>(pop_stride_ * std::size_t(q_) + 2 * kGuard);
  for (auto& b : pops_) {
    std::memset(b->data, 0, kGuard * sizeof(float));
    std::memset(b->data + kGuard + pop_stride_ * std::size_t(q_), 0, kGuard * sizeof(float));
  }
  velocity_ = std::make_unique<Buffer>(3 * cells);
  density_ = std::make_unique<Buffer>(cells);
  force_ = std::make_unique<Buffer>(3 * cells);
  scratch_ = std::make_unique<Buffer>(std::size_t(threads_) * cpu::scratch_floats(q_, nxp_));
  std::memset(force_->data, 0, 3 * cells * sizeof(float));
  set_flow(Flow{});
  reset(0);
  if (log_) {
    log_->info(summary_line("lbm_cpu", params_, flow_) + "; " + std::to_string(threads_) + " threads");
    const double mib = double(2 * pop_stride_ * std::size_t(q_) + 7 * cells) * 4.0 / (1 << 20);
    log_->info("lbm_cpu memory: " + std::to_string(int(mib)) + " MiB (two population grids, velocity, density, force)");
  }
}

LbmCpu::~LbmCpu() = default;

void LbmCpu::set_flow(const Flow& flow) {
  check_flow(params_, flow);
  flow_ = flow;
  boundary_ = resolve_boundary(params_, flow_);
  refresh_inlet();
}

void LbmCpu::refresh_inlet() {
  const auto u = inflow_lattice_velocity(params_, flow_);
  if (q_ == 27) equilibrium<D3Q27>(0.0f, u[0], u[1], u[2], inlet_);
  else equilibrium<D3Q19>(0.0f, u[0], u[1], u[2], inlet_);
}

void LbmCpu::reset(std::uint64_t /*seed: the fluid's initial state is deterministic*/) {
  const auto u = inflow_lattice_velocity(params_, flow_);
  const std::size_t cells = grid_.cells();
  const int q = q_;
  float* f = pops_[0]->data + kGuard;
  float* g = pops_[1]->data + kGuard;
  const std::size_t stride = pop_stride_;
  const float* eq = inlet_;
  // Parallel first touch: each thread owns the pages it will stream.
#pragma omp parallel for schedule(static) num_threads(threads_)
  for (std::size_t k = 0; k < stride; ++k)
    for (int i = 0; i < q; ++i) {
      f[std::size_t(i) * stride + k] = eq[i];
      g[std::size_t(i) * stride + k] = eq[i];
    }
  float* v = velocity_->data;
  float* fo = force_->data;
#pragma omp parallel for schedule(static) num_threads(threads_)
  for (std::size_t k = 0; k < cells; ++k) {
    for (int c = 0; c < 3; ++c) {
      v[std::size_t(c) * cells + k] = u[std::size_t(c)];
      fo[std::size_t(c) * cells + k] = 0.0f;
    }
  }
  force_active_ = false;
  density_valid_ = false;
  current_ = 0;
  steps_ = 0;
}

namespace {

template <class VS>
void fill_equilibrium(float* f, std::size_t stride, int nx, int ny, int nz, int nxp, const float* density,
                      const float* velocity, int threads) {
  const std::size_t cells = std::size_t(nx) * std::size_t(ny) * std::size_t(nz);
#pragma omp parallel for collapse(2) schedule(static) num_threads(threads)
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) {
        const std::size_t api = (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nx) + std::size_t(x);
        const std::size_t k = (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nxp) + std::size_t(x);
        float feq[VS::Q];
        const float drho = density ? density[api] - 1.0f : 0.0f;
        equilibrium<VS>(drho, velocity[api], velocity[cells + api], velocity[2 * cells + api], feq);
        for (int i = 0; i < VS::Q; ++i) f[std::size_t(i) * stride + k] = feq[i];
      }
}

template <class VS>
void dispatch(const LbmParams& p, bool force, const cpu::StepArgs& a) {
  using cpu::step_rows;
  const bool les = p.les == LesModel::Smagorinsky;
  switch (p.collision) {
    case CollisionModel::BGK:
      if (les) force ? step_rows<VS, CollisionModel::BGK, LesModel::Smagorinsky, true>(a)
                     : step_rows<VS, CollisionModel::BGK, LesModel::Smagorinsky, false>(a);
      else force ? step_rows<VS, CollisionModel::BGK, LesModel::None, true>(a)
                 : step_rows<VS, CollisionModel::BGK, LesModel::None, false>(a);
      break;
    case CollisionModel::TRT:
      if (les) force ? step_rows<VS, CollisionModel::TRT, LesModel::Smagorinsky, true>(a)
                     : step_rows<VS, CollisionModel::TRT, LesModel::Smagorinsky, false>(a);
      else force ? step_rows<VS, CollisionModel::TRT, LesModel::None, true>(a)
                 : step_rows<VS, CollisionModel::TRT, LesModel::None, false>(a);
      break;
    case CollisionModel::Regularized:
      if (les) force ? step_rows<VS, CollisionModel::Regularized, LesModel::Smagorinsky, true>(a)
                     : step_rows<VS, CollisionModel::Regularized, LesModel::Smagorinsky, false>(a);
      else force ? step_rows<VS, CollisionModel::Regularized, LesModel::None, true>(a)
                 : step_rows<VS, CollisionModel::Regularized, LesModel::None, false>(a);
      break;
  }
}

}  // namespace

void LbmCpu::step() {
  cpu::StepArgs a;
  a.src = pops_[current_]->data + kGuard;
  a.dst = pops_[1 - current_]->data + kGuard;
  a.pop_stride = pop_stride_;
  a.nx = grid_.nx;
  a.ny = grid_.ny;
  a.nz = grid_.nz;
  a.nxp = nxp_;
  a.boundary = boundary_;
  std::memcpy(a.inlet, inlet_, sizeof inlet_);
  a.collision = collision_params(params_);
  a.force = force_active_ ? force_->data : nullptr;
  a.velocity = velocity_->data;
  a.cells = grid_.cells();
  a.scratch = scratch_->data;
  a.scratch_floats_per_thread = cpu::scratch_floats(q_, nxp_);
  // Small grids: one thread. A parallel region costs more than the step there (and, on a
  // shared machine, a descheduled thread stalls every barrier); results do not depend on it.
  a.threads = grid_.cells() < kMinCellsPerExtraThread ? 1 : threads_;
  if (q_ == 27) dispatch<D3Q27>(params_, force_active_, a);
  else dispatch<D3Q19>(params_, force_active_, a);
  current_ = 1 - current_;
  ++steps_;
  density_valid_ = false;
}

bool LbmCpu::set_equilibrium(const float* density, const float* velocity) {
  reset(0);
  const std::size_t cells = grid_.cells();
  if (q_ == 27)
    fill_equilibrium<D3Q27>(pops_[current_]->data + kGuard, pop_stride_, grid_.nx, grid_.ny, grid_.nz, nxp_, density, velocity, threads_);
  else
    fill_equilibrium<D3Q19>(pops_[current_]->data + kGuard, pop_stride_, grid_.nx, grid_.ny, grid_.nz, nxp_, density, velocity, threads_);
  std::memcpy(velocity_->data, velocity, 3 * cells * sizeof(float));
  density_valid_ = false;
  return true;
}

FieldView LbmCpu::velocity() {
  return FieldView{velocity_->data, MemorySpace::Host, 3, grid_.cells()};
}

void LbmCpu::compute_density() {
  if (density_valid_) return;
  const float* f = pops_[current_]->data + kGuard;
  float* rho = density_->data;
  const int nx = grid_.nx, ny = grid_.ny, nz = grid_.nz, nxp = nxp_, q = q_;
  const std::size_t stride = pop_stride_;
  // Collision conserves mass, so rho = 1 + sum of the stored post-collision populations.
#pragma omp parallel for collapse(2) schedule(static) num_threads(threads_)
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) {
        const std::size_t k = (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nxp) + std::size_t(x);
        float s = 0.0f;
        for (int i = 0; i < q; ++i) s += f[std::size_t(i) * stride + k];
        rho[grid_.index(x, y, z)] = 1.0f + s;
      }
  density_valid_ = true;
}

FieldView LbmCpu::density() {
  compute_density();
  return FieldView{density_->data, MemorySpace::Host, 1, grid_.cells()};
}

FieldView LbmCpu::force() {
  force_active_ = true;
  return FieldView{force_->data, MemorySpace::Host, 3, grid_.cells()};
}

void LbmCpu::clear_force() {
  if (!force_active_) return;  // already zero
  std::memset(force_->data, 0, 3 * grid_.cells() * sizeof(float));
  force_active_ = false;
}

float LbmCpu::population(int i, int x, int y, int z) const {
  const std::size_t k = (std::size_t(z) * std::size_t(grid_.ny) + std::size_t(y)) * std::size_t(nxp_) + std::size_t(x);
  return (pops_[current_]->data + kGuard)[std::size_t(i) * pop_stride_ + k];
}

double LbmCpu::total_mass() const {
  const_cast<LbmCpu*>(this)->compute_density();
  double m = 0;
  for (std::size_t k = 0; k < grid_.cells(); ++k) m += double(density_->data[k]);
  return m;
}

void LbmCpu::check_health() {
  const std::size_t cells = grid_.cells();
  const float* v = velocity_->data;
  const double limit2 = params_.watchdog_speed * params_.watchdog_speed;
  // First offending cell in index order, whatever the thread count.
  std::size_t first = std::numeric_limits<std::size_t>::max();
#pragma omp parallel for schedule(static) reduction(min : first) num_threads(threads_)
  for (std::size_t k = 0; k < cells; ++k) {
    const double ux = v[k], uy = v[cells + k], uz = v[2 * cells + k];
    const double s2 = ux * ux + uy * uy + uz * uz;
    if (!(s2 <= limit2) && k < first) first = k;  // also catches NaN
  }
  if (first == std::numeric_limits<std::size_t>::max()) return;
  const int x = int(first % std::size_t(grid_.nx));
  const int y = int((first / std::size_t(grid_.nx)) % std::size_t(grid_.ny));
  const int z = int(first / (std::size_t(grid_.nx) * std::size_t(grid_.ny)));
  const double ux = v[first], uy = v[cells + first], uz = v[2 * cells + first];
  const double s = std::sqrt(ux * ux + uy * uy + uz * uz);
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "lbm_cpu: diverged at step %lld, cell (%d, %d, %d): |u| = %g lattice (%g m/s), "
                "limit watchdog_speed = %g (u = %g, %g, %g)",
                static_cast<long long>(steps_), x, y, z, s, s * grid_.velocity_scale(),
                params_.watchdog_speed, ux, uy, uz);
  throw DivergenceError(buf);
}

std::string LbmCpu::summary() const {
  return summary_line("lbm_cpu", params_, flow_) + "; " + std::to_string(threads_) + " threads";
}

void LbmCpu::write_fields(const std::filesystem::path& file) {
  compute_density();
  write_vti(file, fluid_image(grid_, velocity_->data, density_->data));
}

BenchInfo LbmCpu::bench_info() {
  BenchInfo b;
  // Per cell and step: Q populations read + Q written (non-temporal, no read-for-ownership),
  // the velocity written (3 floats), the force read (3 floats) when a force field is applied.
  b.bytes_per_cell = double(q_) * 4.0 * 2.0 + 12.0 + (force_active_ ? 12.0 : 0.0);
  // Copy bandwidth over arrays of one population grid's size: copy the latest populations into
  // the other grid (which the next step overwrites anyway), each thread its own contiguous
  // chunk with memcpy (glibc uses non-temporal stores at this size: the best copy this machine
  // does). Best of 5, read + write counted.
  const std::size_t n = pop_stride_ * std::size_t(q_);
  const float* src = pops_[current_]->data + kGuard;
  float* dst = pops_[1 - current_]->data + kGuard;
  double best = 0;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel num_threads(threads_)
    {
      const std::size_t t = std::size_t(omp_get_thread_num()), nt = std::size_t(omp_get_num_threads());
      const std::size_t lo = n * t / nt, hi = n * (t + 1) / nt;
      std::memcpy(dst + lo, src + lo, (hi - lo) * sizeof(float));
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best = std::max(best, 2.0 * double(n) * sizeof(float) / s / 1e9);
  }
  b.copy_gbps = best;
  return b;
}

}  // namespace rheo::lbm
