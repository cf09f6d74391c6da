// VTK XML ImageData (.vti) with raw binary appended data, written and read back. Shared by the
// fluid backends (rheo_lbm_common); the reader exists so tests can check written values.
#pragma once

#include <rheo/fluid.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace rheo::lbm {

struct VtiArray {
  std::string name;
  int components = 1;
  std::vector<float> data;  // interleaved: data[components * point + component]
};

struct VtiImage {
  int n[3] = {0, 0, 0};          // points per axis
  double origin[3] = {0, 0, 0};  // position of point (0, 0, 0)
  double spacing[3] = {0, 0, 0};
  std::vector<VtiArray> arrays;  // point data
  const VtiArray* find(const std::string& name) const;
};

// Writes `image` to `file` (temp file, then rename). Throws rheo::Error on I/O failure.
void write_vti(const std::filesystem::path& file, const VtiImage& image);
// Reads a file written by write_vti (raw appended, UInt64 block headers, Float32 arrays).
VtiImage read_vti(const std::filesystem::path& file);

// The fluid's fields for output: velocity (m/s), density (kg/m^3), vorticity magnitude (1/s),
// one point per cell centre. `velocity` is lattice-unit SoA (component stride grid.cells()),
// `density` lattice density (1 = grid.density). Both backends call this with host arrays.
VtiImage fluid_image(const Grid& grid, const float* velocity, const float* density);

}  // namespace rheo::lbm
