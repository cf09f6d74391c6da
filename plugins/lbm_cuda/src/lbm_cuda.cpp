#include "lbm_cuda.hpp"

#include "device_info.hpp"

#include <rheo/gpu_partition.hpp>
#include <rheo_lbm/vti.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <type_traits>
#include <vector>

namespace rheo::lbm_cuda {

namespace {

std::string gib(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f GiB", bytes / double(1ull << 30));
  return buf;
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// Calls fn(VS{}, S* populations) for the configured velocity set and storage.
template <class Fn>
void dispatch(const lbm::LbmParams& p, float* f32, __half* f16, Fn&& fn) {
  const bool q27 = p.velocity_set == lbm::VelocitySetKind::D3Q27;
  if (p.precision == lbm::Precision::FP16) {
    if (q27) fn(lbm::D3Q27{}, f16);
    else fn(lbm::D3Q19{}, f16);
  } else {
    if (q27) fn(lbm::D3Q27{}, f32);
    else fn(lbm::D3Q19{}, f32);
  }
}

// RHEO_GPU_PARTITION_SCOPE (with RHEO_GPU_PARTITION set): which launches the fluid's SMs take.
enum class PartitionScope { Outside, All };
PartitionScope partition_scope() {
  const char* v = std::getenv("RHEO_GPU_PARTITION_SCOPE");
  if (!v || !*v || std::strcmp(v, "outside") == 0) return PartitionScope::Outside;
  if (std::strcmp(v, "all") == 0) return PartitionScope::All;
  throw Error(std::string("RHEO_GPU_PARTITION_SCOPE=") + v +
              ": expected 'outside' (the split step's outside half on the fluid's SMs, the default) or 'all' (every step)");
}

// RHEO_CUDA_PDL: 1 or unset, step kernels by programmatic dependent launch; 0, plain launches
// (for comparison).
bool programmatic_launch() {
  const char* v = std::getenv("RHEO_CUDA_PDL");
  if (!v || !*v || std::strcmp(v, "1") == 0) return true;
  if (std::strcmp(v, "0") == 0) return false;
  throw Error(std::string("RHEO_CUDA_PDL=") + v + ": expected 1 (programmatic dependent launch, the default) or 0 (plain launches)");
}

}  // namespace

LbmCuda::LbmCuda(const Config& config, const Context& context) : log_(context.log) {
  const std::string why = gpu_unavailable_reason();
  if (!why.empty())
    config.fail("plugin", "lbm_cuda needs a CUDA GPU, but " + why +
                              ". Use plugin = \"lbm_cpu\" instead: the same keys and physics on the CPU");
  params_ = lbm::parse_lbm_params(config);
  grid_ = lbm::make_grid(params_);
  collision_ = lbm::collision_params(params_);

  const std::size_t cells = params_.cell_count();
  // The step kernels index populations with 32 bits (one integer add per access).
  const std::size_t populations = cells * std::size_t(params_.q());
  if (populations >= (std::size_t(1) << 32))
    config.fail("cells", "gives " + std::to_string(cells) + " cells x " + std::to_string(params_.q()) + " = " +
                             std::to_string(populations) +
                             " populations; lbm_cuda indexes populations with 32 bits (at most 4294967295: " +
                             std::to_string((std::size_t(1) << 32) / std::size_t(params_.q())) + " cells with " +
                             std::to_string(params_.q()) + " velocities)");
  // The step kernel maps blockIdx.y to z and divides plane indices in 32 bits (step_impl.cuh).
  const std::int64_t plane = std::int64_t(grid_.nx) * std::int64_t(grid_.ny);
  if (plane >= (std::int64_t(1) << 24) || grid_.nz > 65535)
    config.fail("cells", "gives planes of " + std::to_string(plane) + " cells and " + std::to_string(grid_.nz) +
                             " planes; lbm_cuda needs cells[0] * cells[1] < 16777216 and cells[2] <= 65535");
  const std::size_t storage = params_.precision == lbm::Precision::FP16 ? 2 : 4;
  const double needed = double(cells) * (double(params_.q()) * double(storage) + 7.0 * 4.0);
  const DeviceSummary device = device_summary();
  device_name_ = device.name;
  std::size_t free_bytes = 0, total_bytes = 0;
  RHEO_CUDA_CHECK(cudaMemGetInfo(&free_bytes, &total_bytes));
  if (needed > double(free_bytes))
    config.fail("cells", "needs " + gib(needed) + " of GPU memory (populations, force, fields); '" +
                             device_name_ + "' has " + gib(double(free_bytes)) + " free");


  // The GPU partition (rheo/gpu_partition.hpp; each fluid made reads the switches): a stream in
  // a green context of the SMs the coupler's group leaves. Scope "outside" (default): only the
  // outside half of a split step runs there, while a coupler works on its own SMs (step_outside()
  // makes the stream at the first split); every other launch keeps the whole GPU. "all": every
  // launch.
  if (partition_scope() == PartitionScope::All && gpu_partition::enabled()) {
    stream_ = gpu_partition::stream(gpu_partition::Role::Fluid, 0);
    partitioned_ = true;
  } else {
    RHEO_CUDA_CHECK(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking));
  }
  programmatic_ = programmatic_launch();
  if (params_.precision == lbm::Precision::FP16) f16_.resize(cells * std::size_t(params_.q()));
  else f32_.resize(cells * std::size_t(params_.q()));
  force_.resize(3 * cells);
  density_.resize(cells);
  velocity_.resize(3 * cells);
  edge_fields_.resize(4 * 2 * std::size_t(grid_.ny) * std::size_t(grid_.nz));  // 4 * edge_fields_count(box_)
  health_.resize(1);

  set_flow(Flow{});
  reset(0);
  if (log_) log_->info(summary());
}

LbmCuda::~LbmCuda() {
  // Errors here mean a dead context; nothing is left to report them to.
  for (cudaStream_t s : {outside_stream_, stream_})
    if (s) {
      cudaStreamSynchronize(s);
      cudaStreamDestroy(s);
    }
  for (cudaEvent_t e : {outside_begin_, outside_end_})
    if (e) cudaEventDestroy(e);
}

template <class S>
StepArgs<S> LbmCuda::args(S* f) const {
  StepArgs<S> a;
  a.f = f;
  a.force = force_.data();
  a.density = density_.data();
  a.velocity = velocity_.data();
  a.edge_fields = edge_fields_.data();
  a.cells = unsigned(params_.cell_count());
  a.nx_magic = plane_divisor_magic(unsigned(grid_.nx));
  a.all_fields = fields_every_step_;
  a.mapping = step_mapping();
  a.box = box_;
  a.collision = collision_;
  for (int i = 0; i < 27; ++i) a.inlet[i] = inlet_[i];
  if (params_.q() == 27) set_interior_bases<lbm::D3Q27>(a);
  else set_interior_bases<lbm::D3Q19>(a);
  set_sponge_layer(a);
  return a;
}

void LbmCuda::set_flow(const Flow& flow) {
  lbm::check_flow(params_, flow);
  flow_ = flow;
  box_ = lbm::resolve_boundary(params_, flow);
  const std::array<float, 3> u = lbm::inflow_lattice_velocity(params_, flow);
  for (int a = 0; a < 3; ++a) inflow_[a] = u[a];
  upload_inflow();
}

void LbmCuda::upload_inflow() {
  // The inlet populations: the shifted equilibrium at rho = 1 and the inflow velocity.
  for (float& v : inlet_) v = 0.0f;
  if (params_.velocity_set == lbm::VelocitySetKind::D3Q27)
    lbm::equilibrium<lbm::D3Q27, float>(0.0f, inflow_[0], inflow_[1], inflow_[2], inlet_);
  else
    lbm::equilibrium<lbm::D3Q19, float>(0.0f, inflow_[0], inflow_[1], inflow_[2], inlet_);
}

void LbmCuda::reset(std::uint64_t /*seed: the fluid has no randomness*/) {
  steps_ = 0;
  outside_done_ = false;  // a half-done split step is dropped with the state
  RHEO_CUDA_CHECK(cudaMemsetAsync(force_.data(), 0, force_.bytes(), stream_));
  dispatch(params_, f32_.data(), f16_.data(), [&](auto vs, auto* f) {
    using VS = decltype(vs);
    using S = std::remove_pointer_t<decltype(f)>;
    launch_init<VS, S>(args(f), inlet_, 1.0f, inflow_, stream_);
  });
  fields_current_ = true;
}

bool LbmCuda::set_equilibrium(const float* density, const float* velocity) {
  if (!velocity) throw Error("lbm_cuda: set_equilibrium needs a velocity field");
  const std::size_t cells = params_.cell_count();
  RHEO_CUDA_CHECK(cudaMemcpyAsync(velocity_.data(), velocity, velocity_.bytes(), cudaMemcpyHostToDevice, stream_));
  if (density) {
    RHEO_CUDA_CHECK(cudaMemcpyAsync(density_.data(), density, density_.bytes(), cudaMemcpyHostToDevice, stream_));
  } else {
    const std::vector<float> ones(cells, 1.0f);
    RHEO_CUDA_CHECK(cudaMemcpyAsync(density_.data(), ones.data(), density_.bytes(), cudaMemcpyHostToDevice, stream_));
    RHEO_CUDA_CHECK(cudaStreamSynchronize(stream_));  // `ones` dies here
  }
  steps_ = 0;
  outside_done_ = false;
  RHEO_CUDA_CHECK(cudaMemsetAsync(force_.data(), 0, force_.bytes(), stream_));
  dispatch(params_, f32_.data(), f16_.data(), [&](auto vs, auto* f) {
    using VS = decltype(vs);
    using S = std::remove_pointer_t<decltype(f)>;
    launch_equilibrium<VS, S>(args(f), stream_);
  });
  // The caller's arrays may be pageable and die after return: finish the copies first.
  RHEO_CUDA_CHECK(cudaStreamSynchronize(stream_));
  fields_current_ = true;
  return true;
}

void LbmCuda::step() {
  StepVariant v;
  v.collision = params_.collision;
  v.les = params_.les;
  v.force = force_used_;
  v.pull = steps_ % 2 == 0;
  const bool second_half = outside_done_;
  outside_done_ = false;
  dispatch(params_, f32_.data(), f16_.data(), [&](auto vs, auto* f) {
    using VS = decltype(vs);
    using S = std::remove_pointer_t<decltype(f)>;
    StepArgs<S> a = args(f);
    if (second_half) {  // the cells inside the region (the region pass); step_outside() did the rest
      a.region = region_;
      a.region_pass = true;
    }
    launch_step<VS, S>(a, v, split_shape(second_half), stream_);
  });
  ++steps_;
  fields_current_ = fields_every_step_;
  edge_fields_written_ = !fields_every_step_ && edge_fields_in(params_.q(), v.force);
}

bool LbmCuda::step_outside(const CellBox& box) {
  // Only with the force field (the region kernels are built for it: a split is for couplers), and
  // one half-step at a time.
  if (!force_used_ || outside_done_) return false;
  StepRegion r;
  const int n[3] = {grid_.nx, grid_.ny, grid_.nz};
  for (int a = 0; a < 3; ++a) {
    r.lo[a] = std::clamp(box.lo[a], 0, n[a]);
    r.hi[a] = std::clamp(box.hi[a], 0, n[a]);
  }
  if (step_region_cells(r) == 0) r = StepRegion{};  // nothing inside: this launch takes every cell
  if (!outside_partition_tried_) {  // once per fluid: the partition is made or known unavailable
    outside_partition_tried_ = true;
    if (!partitioned_ && partition_scope() == PartitionScope::Outside && gpu_partition::enabled()) {
      outside_stream_ = gpu_partition::stream(gpu_partition::Role::Fluid, 0);
      RHEO_CUDA_CHECK(cudaEventCreateWithFlags(&outside_begin_, cudaEventDisableTiming));
      outside_end_ = gpu_partition::create_event(outside_stream_, cudaEventDisableTiming);
    }
  }
  StepVariant v;
  v.collision = params_.collision;
  v.les = params_.les;
  v.force = true;
  v.pull = steps_ % 2 == 0;
  dispatch(params_, f32_.data(), f16_.data(), [&](auto vs, auto* f) {
    using VS = decltype(vs);
    using S = std::remove_pointer_t<decltype(f)>;
    StepArgs<S> a = args(f);
    a.region = r;  // skipped by the step kernel
    if (!outside_stream_) return launch_step<VS, S>(a, v, split_shape(true), stream_);
    // The partition's fluid SMs, in stream_'s order: after its last launch, before its next.
    RHEO_CUDA_CHECK(cudaEventRecord(outside_begin_, stream_));
    RHEO_CUDA_CHECK(cudaStreamWaitEvent(outside_stream_, outside_begin_, 0));
    launch_step<VS, S>(a, v, split_shape(true), outside_stream_);
    RHEO_CUDA_CHECK(cudaEventRecord(outside_end_, outside_stream_));
    RHEO_CUDA_CHECK(cudaStreamWaitEvent(stream_, outside_end_, 0));
  });
  region_ = r;
  outside_done_ = true;
  return true;
}

void LbmCuda::ensure_fields() {
  if (fields_current_) return;
  const bool layout_o = steps_ % 2 == 0;
  dispatch(params_, f32_.data(), f16_.data(), [&](auto vs, auto* f) {
    using VS = decltype(vs);
    using S = std::remove_pointer_t<decltype(f)>;
    StepArgs<S> a = args(f);
    if (!edge_fields_written_) a.edge_fields = nullptr;  // the boundary cells' fields are in place
    launch_fields<VS, S>(a, layout_o, force_used_, stream_);
  });
  fields_current_ = true;
}

FieldView LbmCuda::velocity() {
  fields_every_step_ = true;
  ensure_fields();
  return FieldView{velocity_.data(), MemorySpace::Device, 3, params_.cell_count()};
}

FieldView LbmCuda::density() {
  fields_every_step_ = true;
  ensure_fields();
  return FieldView{density_.data(), MemorySpace::Device, 1, params_.cell_count()};
}

FieldView LbmCuda::force() {
  force_used_ = true;
  return FieldView{force_.data(), MemorySpace::Device, 3, params_.cell_count()};
}

void LbmCuda::clear_force() {
  RHEO_CUDA_CHECK(cudaMemsetAsync(force_.data(), 0, force_.bytes(), stream_));
}

void LbmCuda::check_health() {
  ensure_fields();
  RHEO_CUDA_CHECK(cudaMemsetAsync(health_.data(), 0, sizeof(unsigned long long), stream_));
  launch_health(density_.data(), velocity_.data(), unsigned(params_.cell_count()), health_.data(), stream_);
  unsigned long long key = 0;
  RHEO_CUDA_CHECK(cudaMemcpyAsync(&key, health_.data(), sizeof key, cudaMemcpyDeviceToHost, stream_));
  RHEO_CUDA_CHECK(cudaStreamSynchronize(stream_));
  const auto bits = static_cast<std::uint32_t>(key >> 32);
  const auto cell = static_cast<std::uint32_t>(key & 0xffffffffu);
  float speed2 = 0;
  static_assert(sizeof speed2 == sizeof bits);
  std::memcpy(&speed2, &bits, sizeof speed2);
  const double speed = std::sqrt(double(speed2));
  if (std::isfinite(speed) && speed <= params_.watchdog_speed) return;
  const int x = int(cell % unsigned(grid_.nx));
  const int y = int((cell / unsigned(grid_.nx)) % unsigned(grid_.ny));
  const int z = int(cell / (unsigned(grid_.nx) * unsigned(grid_.ny)));
  const std::string where = "cell (" + std::to_string(x) + ", " + std::to_string(y) + ", " +
                            std::to_string(z) + ")";
  if (!std::isfinite(speed))
    throw DivergenceError("lbm_cuda: diverged at step " + std::to_string(steps_) +
                          ": non-finite velocity or density at " + where);
  throw DivergenceError("lbm_cuda: diverged at step " + std::to_string(steps_) + ": |u| = " +
                        fmt(speed) + " (lattice units, " + fmt(speed * grid_.velocity_scale()) +
                        " m/s) at " + where + " exceeds watchdog_speed " + fmt(params_.watchdog_speed));
}

std::string LbmCuda::summary() const {
  return lbm::summary_line("lbm_cuda", params_, flow_) + "; device " + device_name_;
}

void LbmCuda::write_fields(const std::filesystem::path& file) {
  ensure_fields();
  const std::size_t cells = params_.cell_count();
  std::vector<float> velocity(3 * cells), density(cells);
  RHEO_CUDA_CHECK(cudaMemcpyAsync(velocity.data(), velocity_.data(), velocity_.bytes(),
                                  cudaMemcpyDeviceToHost, stream_));
  RHEO_CUDA_CHECK(cudaMemcpyAsync(density.data(), density_.data(), density_.bytes(),
                                  cudaMemcpyDeviceToHost, stream_));
  RHEO_CUDA_CHECK(cudaStreamSynchronize(stream_));
  lbm::write_vti(file, lbm::fluid_image(grid_, velocity.data(), density.data()));
}

void LbmCuda::synchronize() { RHEO_CUDA_CHECK(cudaStreamSynchronize(stream_)); }

void LbmCuda::set_step_mapping(StepMapping mapping) {
  const int q = params_.q();
  const bool fp16 = params_.precision == lbm::Precision::FP16;
  if (unsigned(mapping) >= kStepMappings)
    throw Error("lbm_cuda: thread mapping " + std::to_string(unsigned(mapping)) +
                " does not exist (0 row-aligned, 1 warp vote, 2 warp vote with inline rim forms, 3 z columns)");
  // Built for this model with and without the force field (the default mapping may differ).
  const bool built = mapping_built(q, fp16, false, params_.collision, params_.les, mapping) &&
                     mapping_built(q, fp16, true, params_.collision, params_.les, mapping);
  if (!built)
    throw Error(std::string("lbm_cuda: this build has only the default thread mapping for this model and not ") +
                mapping_name(mapping) +
                " (-DRHEO_CUDA_REGISTER_SWEEP=ON builds row_aligned, warp_vote_inline and z_columns for D3Q19 "
                "BGK + Smagorinsky, -DRHEO_CUDA_CANDIDATES=ON z_columns at 96 and 128 registers)");
  mapping_ = mapping;
  mapping_set_ = true;
}

StepMapping LbmCuda::step_mapping() const {
  if (mapping_set_) return mapping_;
  return default_step_mapping(params_.q(), params_.precision == lbm::Precision::FP16, force_used_);
}

LaunchShape LbmCuda::launch_shape() const {
  LaunchShape shape = shape_set_ ? shape_
                                 : default_launch_shape(params_.q(), params_.precision == lbm::Precision::FP16, force_used_);
  shape.programmatic = programmatic_;
  return shape;
}

LaunchShape LbmCuda::split_shape(bool split) const {
  LaunchShape shape = launch_shape();
  // A split step's halves by plain launches: beside a coupler's kernels the next half's early
  // resident blocks cost more than the launch gap they save (H100, session 10: the coupled step
  // +10 points of the fluid step without the SM partition, +1 with it).
  if (split) shape.programmatic = false;
  return shape;
}

void LbmCuda::set_launch_shape(unsigned threads, unsigned max_registers, unsigned planes) {
  const int q = params_.q();
  const bool fp16 = params_.precision == lbm::Precision::FP16;
  // Built for this model with or without the force field (the step refuses the other, should the
  // force field be used later and its kernels lack this budget).
  const bool built = budget_built(q, fp16, false, params_.collision, params_.les, max_registers) ||
                     budget_built(q, fp16, true, params_.collision, params_.les, max_registers);
  if (!built)
    throw Error("lbm_cuda: this build has no " + std::to_string(max_registers) +
                "-register step kernels for this model (default: " +
                std::to_string(default_launch_shape(q, fp16, false).max_registers) + ", with force " +
                std::to_string(default_launch_shape(q, fp16, true).max_registers) +
                "); -DRHEO_CUDA_REGISTER_SWEEP=ON builds 64/80/96/128 for D3Q19 BGK + Smagorinsky");
  if (planes > 64) throw Error("lbm_cuda: planes per thread " + std::to_string(planes) + " must be in [0, 64]");
  const unsigned max_threads = std::min(1024u, (65536u / max_registers) / 32u * 32u);
  if (threads < 32 || threads > max_threads || threads % 32 != 0)
    throw Error("lbm_cuda: block size " + std::to_string(threads) + " must be a multiple of 32 in [32, " +
                std::to_string(max_threads) + "] with the " + std::to_string(max_registers) + "-register kernels");
  shape_.block = threads;
  shape_.max_registers = max_registers;
  shape_.planes = planes;
  shape_set_ = true;
}

double LbmCuda::bytes_per_cell() const {
  const double storage = params_.precision == lbm::Precision::FP16 ? 2.0 : 4.0;
  double bytes = 2.0 * double(params_.q()) * storage;  // every population read once, written once
  if (force_used_) bytes += 12.0;
  if (fields_every_step_) bytes += 16.0;
  return bytes;
}

BenchInfo LbmCuda::bench_info() {
  BenchInfo info;
  info.bytes_per_cell = bytes_per_cell();
  const std::size_t population_bytes = f32_.bytes() + f16_.bytes();
  if (partitioned_) {  // its events in the green stream's context
    const gpu_partition::StreamContext scope(stream_);
    info.copy_gbps = measure_copy_gbps(stream_, population_bytes);
  } else {
    info.copy_gbps = measure_copy_gbps(stream_, population_bytes);
  }
  return info;
}

}  // namespace rheo::lbm_cuda
