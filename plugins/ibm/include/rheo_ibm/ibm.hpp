// The `ibm` coupler: immersed-boundary coupling of bodies' surface markers with a lattice-Boltzmann
// fluid (direct forcing with a discrete delta kernel, optional multi-direct-forcing iterations).
#pragma once

#include <rheo/config.hpp>
#include <rheo/context.hpp>
#include <rheo/coupler.hpp>
#include <rheo/params.hpp>
#include <rheo/registry.hpp>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace rheo::ibm {

enum class Kernel { Peskin4, Roma3, Hat2 };

// 1-D kernel weights phi(r) (lattice units). All satisfy sum phi = 1 and sum r phi = 0 on the
// lattice for every offset, so spreading preserves total force and moment.
double peskin4(double r);
double roma3(double r);
double hat2(double r);  // linear hat, support |r| < 1 (delta.hpp)
inline int kernel_support(Kernel k) { return k == Kernel::Peskin4 ? 4 : k == Kernel::Hat2 ? 2 : 3; }

Schema ibm_schema();
void register_ibm_plugins(Registry& r);

// Markers of all bodies in one structure of arrays, lattice units.
struct Markers {
  std::vector<double> X, Y, Z;      // position, lattice cells
  std::vector<double> U, V, W;      // body velocity at the marker, lattice units
  std::vector<double> dV;           // marker volume: area * thickness, lattice cells^3
  std::vector<double> us, vs, ws;   // predicted fluid velocity without the new force
  std::vector<double> S;            // sum of the kernel overlap with all markers (normalisation)
  std::vector<double> Fx, Fy, Fz;   // marker force density on the fluid, lattice units
  std::vector<std::int32_t> body, link;
  std::vector<double> tx, ty, tz;   // scratch
  void resize(std::size_t n);
  std::size_t size() const { return X.size(); }
};

class Ibm final : public Coupler {
 public:
  Ibm(const Config& config, const Context& context);
  ~Ibm() override;

  void attach(FluidSolver& fluid, std::span<Body* const> bodies) override;
  void reset(std::uint64_t seed) override;
  void exchange() override;
  std::map<std::string, double> diagnostics() const override {
    finish_device_step();
    return diagnostics_;
  }

  // Per-body, per-link wrenches handed out by the last exchange (tests).
  const std::vector<std::vector<Wrench>>& wrenches() const {
    finish_device_step();
    return wrenches_;
  }
  const Markers& markers() const { return m_; }
  double last_exchange_seconds() const { return seconds_; }
  // Device fluid: markers of bodies with a skinning rig (and implicit coupling) live on the GPU
  // (only link frames and per-link sums cross; ibm_cuda.cu). Off: the per-marker path (tests
  // compare the two).
  void set_device_markers(bool on) { device_markers_ = on; }
  bool device_markers_active() const { return device_rig_active_; }

 private:
  void gather_markers();
  void exchange_host();
  void exchange_device();
  bool exchange_device_rig();      // the markers-on-device path; false when the bodies do not allow it
  void exchange_device_markers();  // the per-marker device path
  void reduce_wrenches();
  std::vector<double> body_gains();
  void solve_implicit_bodies();
  void relax_free_bodies(FieldView& f);

  Kernel kernel_ = Kernel::Peskin4;
  int iterations_ = 1;
  bool normalize_ = true;
  double thickness_ = 1.0;
  double gain_ = 1.0;
  double relaxation_ = 0.5;
  enum class Coupling { Implicit, Explicit } coupling_ = Coupling::Implicit;
  std::vector<bool> implicit_;                  // per body: solved with the fluid (solve_coupled_step)
  std::vector<std::uint8_t> implicit_marker_;  // per marker: belongs to such a body
  std::vector<double> mu_, u_star_, u_end_;     // one body's solve, SI
  bool two_step_ = true;
  std::vector<double> prev_us_;                 // last step's predicted momentum per marker (two_step_prediction)
  int threads_ = 1;
  FluidSolver* fluid_ = nullptr;
  std::vector<Body*> bodies_;
  Markers m_;
  std::vector<float> scratch_;  // host: scalar grid for the overlap sums
  mutable std::vector<std::vector<Wrench>> wrenches_;  // mutable: the device path fills them on demand
  mutable std::map<std::string, double> diagnostics_;
  double seconds_ = 0;
  struct Device;
  Device* device_ = nullptr;  // CUDA buffers when the fluid lives on the device
  bool device_markers_ = true, device_rig_active_ = false;
  // Markers on the device: the step's slip and wrench reductions run when first asked for
  // (diagnostics(), wrenches()); implicit bodies do not use the wrenches, so a step nobody asks
  // about is never reduced and exchange() does not wait for it.
  mutable bool device_step_pending_ = false;
  void finish_device_step() const {
    if (device_step_pending_) finish_device_step_impl();
  }
  void finish_device_step_impl() const;
  // Device paths' two_step_prediction: 0 off, 1 first step (no previous prediction on the device:
  // prev_us_, cleared by attach() and reset(), marks it), 2 on.
  int two_step_mode(std::size_t n);
};

#ifndef RHEO_IBM_CUDA
inline void Ibm::finish_device_step_impl() const {}
#endif

// Host kernels on lattice fields (exposed for tests): interpolation of a vector field
// (component stride `stride`) at markers, and deterministic spreading of marker values into a
// field: markers are cut into slabs 4 cells wide along the axis where they spread most; slabs of
// one parity never touch the same cell, so they run in parallel with no atomics, each slab's
// markers added in index order, even slabs before odd ones: the same sums for any thread count.
struct GridShape {
  int nx, ny, nz;
};
void interpolate(Kernel k, const GridShape& g, const float* field, std::size_t stride, int components,
                 const double* X, const double* Y, const double* Z, std::size_t n, double* const* out, int threads = 0);
void spread(Kernel k, const GridShape& g, float* field, std::size_t stride, int components, const double* X,
            const double* Y, const double* Z, std::size_t n, const double* const* values, const double* weight,
            int threads = 0);

}  // namespace rheo::ibm
