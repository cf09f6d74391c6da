// NumPy .npz archives (a zip of .npy files, stored uncompressed): the checkpoint format of the
// agents and the weight export that Python reads with numpy.load, without Rheo.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace rheo::agents {

// One array: raw little-endian bytes of a C-ordered array of `dtype` ("<f4", "<f8", "<i8", "|u1").
struct NpyArray {
  std::string dtype;
  std::vector<std::int64_t> shape;
  std::vector<std::uint8_t> bytes;

  std::size_t element_size() const;
  std::size_t elements() const;

  static NpyArray from_floats(const std::vector<float>& v, std::vector<std::int64_t> shape);
  static NpyArray from_doubles(const std::vector<double>& v, std::vector<std::int64_t> shape);
  static NpyArray from_int64s(const std::vector<std::int64_t>& v, std::vector<std::int64_t> shape);
  static NpyArray from_string(const std::string& s);  // |u1 bytes

  std::vector<float> floats() const;  // requires <f4
  std::vector<double> doubles() const;  // requires <f8
  std::vector<std::int64_t> int64s() const;  // requires <i8
  std::string string() const;  // requires |u1
};

using NpzArchive = std::map<std::string, NpyArray>;  // name (without ".npy") -> array

// Writes `file` atomically: a temporary file beside it, flushed, then renamed over it.
void write_npz(const std::filesystem::path& file, const NpzArchive& arrays);

// Reads an archive written by write_npz (or numpy.savez: stored, not compressed).
// Throws rheo::Error naming the file on any format problem.
NpzArchive read_npz(const std::filesystem::path& file);

// The array `name` of `archive`, or rheo::Error naming `file` and the missing entry.
const NpyArray& require(const NpzArchive& archive, const std::string& name,
                        const std::filesystem::path& file);

}  // namespace rheo::agents

namespace rheo {
class Config;
}

namespace rheo::agents {

// A folder named by a scene key: as written when it exists (relative to the working directory),
// else relative to the scene file that set the key (as the runner resolves [run].checkpoint).
std::filesystem::path resolve_scene_path(const Config& config, const std::string& key, const std::string& value);

}  // namespace rheo::agents
