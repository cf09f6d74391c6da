// lbm_cuda: the lattice-Boltzmann fluid on a CUDA GPU. Same schema, parameters and lattice math
// as lbm_cpu (rheo_lbm_common, rheo_lbm/lattice.hpp); populations stored once (AA pattern, see
// aa_step.hpp), fields in device memory, one fused kernel per step.
#pragma once

#include "device_buffer.hpp"
#include "kernels.hpp"

#include <rheo/config.hpp>
#include <rheo/context.hpp>
#include <rheo/fluid.hpp>
#include <rheo_lbm/params.hpp>

#include <cuda_fp16.h>
#include <cuda_runtime.h>

#include <cstdint>
#include <string>

namespace rheo::lbm_cuda {

class LbmCuda final : public FluidSolver {
 public:
  // Throws ConfigError (at the [fluid] section) when no usable GPU is present, suggesting
  // plugin = "lbm_cpu", and for every setting rheo_lbm_common refuses.
  LbmCuda(const Config& config, const Context& context);
  ~LbmCuda() override;

  const Grid& grid() const override { return grid_; }
  void set_flow(const Flow& flow) override;
  Flow flow() const override { return flow_; }
  void reset(std::uint64_t seed) override;
  void step() override;
  // Split step (with the force field in use): the cells outside `box` now, step() the rest.
  bool step_outside(const CellBox& box) override;
  std::int64_t steps_done() const override { return steps_; }
  FieldView velocity() override;
  FieldView density() override;
  FieldView force() override;
  void clear_force() override;
  void check_health() override;
  std::string summary() const override;
  void write_fields(const std::filesystem::path& file) override;
  bool set_equilibrium(const float* density, const float* velocity) override;
  void synchronize() override;
  void* stream() override { return stream_; }
  BenchInfo bench_info() override;

  const lbm::LbmParams& params() const { return params_; }
  // Threads per block of the step kernel (a multiple of 32) and its register budget (one of
  // kernels.hpp's kSweepRegisters that this build has, block * budget <= 65536); for tuning. Until
  // it is called the step uses default_launch_shape() of the lattice, storage and force use.
  // planes: planes per thread of the ZColumns mapping (0: chosen per launch, column_planes_for()).
  void set_launch_shape(unsigned threads, unsigned max_registers, unsigned planes = 0);
  LaunchShape launch_shape() const;
  // Thread mapping of the step kernel (aa_step.hpp StepMapping; the same cells and results either
  // way); default default_step_mapping() of the lattice, storage and force use, the other one
  // only in a RHEO_CUDA_REGISTER_SWEEP build (BGK + Smagorinsky).
  void set_step_mapping(StepMapping mapping);
  StepMapping step_mapping() const;
  // Bytes one step moves per cell with the current settings (populations, force, fields).
  double bytes_per_cell() const;

 private:
  template <class S>
  StepArgs<S> args(S* f) const;
  void ensure_fields();
  LaunchShape split_shape(bool split) const;  // launch_shape(), for a half of a split step if `split`
  void upload_inflow();

  lbm::LbmParams params_;
  Grid grid_;
  Flow flow_{};
  lbm::BoxBoundary box_{};
  lbm::CollisionParams collision_{};
  float inlet_[27] = {};
  float inflow_[3] = {0, 0, 0};
  Logger* log_ = nullptr;
  std::string device_name_;

  cudaStream_t stream_ = nullptr;
  bool partitioned_ = false;  // stream_ is a green context's (RHEO_GPU_PARTITION_SCOPE=all)
  // RHEO_GPU_PARTITION (scope "outside", the default): step_outside() runs on this green stream
  // of the fluid's SMs, ordered after and before stream_ by the two events; all else on stream_.
  cudaStream_t outside_stream_ = nullptr;
  cudaEvent_t outside_begin_ = nullptr, outside_end_ = nullptr;
  bool outside_partition_tried_ = false;  // step_outside() asked for the partition once
  bool programmatic_ = true;  // step kernels by programmatic dependent launch (RHEO_CUDA_PDL=0: plain launches)
  DeviceBuffer<float> f32_;     // populations, FP32 storage
  DeviceBuffer<__half> f16_;    // populations, FP16 storage
  DeviceBuffer<float> force_;   // 3 * cells
  DeviceBuffer<float> density_;   // cells
  DeviceBuffer<float> velocity_;  // 3 * cells
  DeviceBuffer<float> edge_fields_;  // 4 * edge_fields_count(): the x-face cells' state (aa_step.hpp)
  DeviceBuffer<unsigned long long> health_;
  LaunchShape shape_{};
  bool shape_set_ = false;
  StepMapping mapping_ = StepMapping::WarpVote;
  bool mapping_set_ = false;  // set_step_mapping() was called: mapping_ instead of the default  // set_launch_shape() was called: shape_ instead of the default

  std::int64_t steps_ = 0;
  bool outside_done_ = false;  // step_outside() ran the coming step's cells outside region_
  StepRegion region_{};
  bool force_used_ = false;         // force() was handed out: steps read the force field from then on
  bool fields_every_step_ = false;  // a consumer asked for velocity()/density(): steps write all fields
  bool fields_current_ = false;     // the density/velocity buffers hold the current state
  bool edge_fields_written_ = false;  // the last step wrote the x-face cells' state to edge_fields_
};

}  // namespace rheo::lbm_cuda
