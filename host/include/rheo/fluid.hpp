// Role interface: a fluid solver (lbm_cpu, lbm_cuda).
//
// Units. Scenes speak SI; fields are exposed in lattice units (length dx, time dt, density
// rho_phys), so a coupler can work on the lattice directly. Conversions are in Grid.
// Layout. Structure of arrays: component c of cell (x, y, z) is
//   data[c * component_stride + grid.index(x, y, z)],  index = x + nx * (y + ny * z).
// Cell (x, y, z) has its centre at origin + dx * (x, y, z).
#pragma once

#include <rheo/plugin_base.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace rheo {

enum class MemorySpace { Host, Device };

struct Grid {
  int nx = 0, ny = 0, nz = 0;
  double dx = 0;        // m
  double dt = 0;        // s
  double density = 0;   // kg/m^3 (lattice density 1 corresponds to this)
  double origin[3] = {0, 0, 0};  // m, centre of cell (0, 0, 0)

  std::size_t cells() const { return std::size_t(nx) * std::size_t(ny) * std::size_t(nz); }
  std::size_t index(int x, int y, int z) const {
    return std::size_t(x) + std::size_t(nx) * (std::size_t(y) + std::size_t(ny) * std::size_t(z));
  }
  double velocity_scale() const { return dx / dt; }                          // m/s per lattice velocity
  double force_density_scale() const { return density * dx / (dt * dt); }  // N/m^3 per lattice force density
};

// A view of one field. `data` lives in `space`: on the Device it is a CUDA device pointer.
struct FieldView {
  float* data = nullptr;
  MemorySpace space = MemorySpace::Host;
  int components = 0;               // 1 (scalar) or 3 (vector)
  std::size_t component_stride = 0; // elements between components
};

// The uniform background flow: it moves toward `direction` (rad, in the x-y plane, 0 = +x)
// at `speed` (m/s). This is the paper's mu = [theta_flow, v_flow].
struct Flow {
  double direction = 0;
  double speed = 0;
};

// A box of cells: x in [lo[0], hi[0]), y in [lo[1], hi[1]), z in [lo[2], hi[2]) (empty when any
// hi <= lo).
struct CellBox {
  int lo[3] = {0, 0, 0};
  int hi[3] = {0, 0, 0};
  bool empty() const { return hi[0] <= lo[0] || hi[1] <= lo[1] || hi[2] <= lo[2]; }
};

// Numbers a benchmark needs to put throughput against the hardware.
struct BenchInfo {
  double bytes_per_cell = 0;  // bytes moved per cell and step by one step() (read + write)
  double copy_gbps = 0;       // copy bandwidth (read + write) measured where the fields live
};

class RHEO_EXPORT FluidSolver : public Plugin {
 public:
  static constexpr Kind kind = Kind::Fluid;

  virtual const Grid& grid() const = 0;

  // Change the background flow. Takes effect at once on the inlet faces; the interior is
  // re-initialised to it at the next reset(). Never reallocates.
  virtual void set_flow(const Flow& flow) = 0;
  virtual Flow flow() const = 0;

  // Back to t = 0: the whole domain at equilibrium with the current flow, force field zero.
  virtual void reset(std::uint64_t seed) = 0;

  // One time step (collide, stream, boundaries) with the current force field.
  // The force field is kept: the coupler decides when to clear it.
  virtual void step() = 0;

  virtual std::int64_t steps_done() const = 0;  // since reset
  double time() const { return double(steps_done()) * grid().dt; }

  // Fields of the current state, lattice units. velocity() is the force-corrected velocity;
  // a backend may compute it on demand, so take the view once per step and keep it.
  virtual FieldView velocity() = 0;
  virtual FieldView density() = 0;
  // Writable force density (lattice units), applied by step(); the coupler spreads into it.
  virtual FieldView force() = 0;
  virtual void clear_force() = 0;

  // Throws DivergenceError (with step, cell and value) if the state is non-finite or a speed
  // exceeds the solver's stable limit. Cheap enough to call once per control step.
  virtual void check_health() = 0;

  // One line for the log: tau, lattice inflow velocity, Mach, Reynolds number, LES model.
  virtual std::string summary() const = 0;

  // VTK XML ImageData (.vti, binary appended): velocity (m/s), density (kg/m^3), vorticity magnitude (1/s).
  virtual void write_fields(const std::filesystem::path& file) = 0;

  // Optional (validation cases, custom initial states): put every cell at equilibrium with the
  // given fields, host arrays in the layout of velocity() / density(), lattice units; `density`
  // may be null (rho = 1). Like reset(), steps_done() restarts at 0 and the force field is kept
  // cleared. Returns false when the backend does not support it (the default).
  virtual bool set_equilibrium(const float* density, const float* velocity) {
    (void)density;
    (void)velocity;
    return false;
  }

  // Optional (device backends; a coupler that overlaps its work with the fluid step): enqueue now,
  // on stream(), the coming step's update of every cell OUTSIDE `box`; the next step() then
  // updates only the cells inside it and completes the step (steps_done() advances there, once).
  // The result is bitwise that of a plain step() (each cell's update reads and writes only
  // locations no other cell's update of the same step touches), provided that nothing the cells
  // outside the box read changes in between: the caller keeps the force field outside the box as
  // it is, and no reset(), set_flow(), set_equilibrium() or clear_force() comes before that step()
  // (fields read in between hold the coming step's values outside the box). Returns false when the
  // backend does not support it (the default): nothing was done, the next step() updates every cell.
  virtual bool step_outside(const CellBox& box) {
    (void)box;
    return false;
  }

  // Device backends: wait for queued work; the CUDA stream the coupler should enqueue on.
  virtual void synchronize() {}
  virtual void* stream() { return nullptr; }

  virtual BenchInfo bench_info() = 0;
};

}  // namespace rheo
