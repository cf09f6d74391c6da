#include "rheo_agents/npz.hpp"

#include <rheo/errors.hpp>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
using namespace rheo::agents;

namespace {
fs::path temp_dir(const std::string& name) {
  auto d = fs::temp_directory_path() / ("rheo_agents_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST(Npz, RoundTripKeepsEveryByteShapeAndType) {
  const auto dir = temp_dir("npz");
  NpzArchive a;
  a["f"] = NpyArray::from_floats({1.5f, -2.25f, 3e-8f, 4.f, 5.f, 6.f}, {2, 3});
  a["d"] = NpyArray::from_doubles({3.141592653589793}, {1});
  a["i"] = NpyArray::from_int64s({-1, 0, 1ll << 40, 7}, {4});
  a["s"] = NpyArray::from_string("mt19937 state 123 456");
  a["empty"] = NpyArray::from_floats({}, {0, 3});
  write_npz(dir / "a.npz", a);
  EXPECT_FALSE(fs::exists(dir / ("a.npz.tmp-" + std::to_string(::getpid()))));  // renamed into place
  const auto b = read_npz(dir / "a.npz");
  ASSERT_EQ(b.size(), a.size());
  for (const auto& [name, arr] : a) {
    const auto& got = b.at(name);
    EXPECT_EQ(got.dtype, arr.dtype) << name;
    EXPECT_EQ(got.shape, arr.shape) << name;
    EXPECT_EQ(got.bytes, arr.bytes) << name;
  }
  EXPECT_EQ(b.at("s").string(), "mt19937 state 123 456");
  fs::remove_all(dir);
}

TEST(Npz, IsAZipThatPythonReadsWithoutRheo) {
  // numpy is not a build dependency; the standard library's zipfile plus the documented .npy v1.0
  // header is what numpy.load itself parses.
  if (std::system("python3 -c 'import zipfile' > /dev/null 2>&1") != 0) GTEST_SKIP() << "python3 not available";
  const auto dir = temp_dir("npz_py");
  write_npz(dir / "w.npz", {{"layer.0.weight", NpyArray::from_floats({1, 2, 3, 4, 5, 6}, {2, 3})}});
  const std::string script = R"PY(
import zipfile, struct, ast, sys, array
z = zipfile.ZipFile(sys.argv[1])
assert z.testzip() is None, 'CRC'
raw = z.read('layer.0.weight.npy')
assert raw[:6] == b'\x93NUMPY'
n = struct.unpack('<H', raw[8:10])[0]
assert (10 + n) % 64 == 0, 'alignment'
h = ast.literal_eval(raw[10:10 + n].decode('latin1'))
assert h['descr'] == '<f4' and h['shape'] == (2, 3) and not h['fortran_order'], h
v = array.array('f', raw[10 + n:])
assert list(v) == [1, 2, 3, 4, 5, 6], list(v)
)PY";
  std::ofstream(dir / "check.py") << script;
  EXPECT_EQ(std::system(("python3 " + (dir / "check.py").string() + " " + (dir / "w.npz").string()).c_str()), 0);
  fs::remove_all(dir);
}

TEST(Npz, CorruptOrMissingFilesAreClearErrors) {
  const auto dir = temp_dir("npz_bad");
  try {
    read_npz(dir / "missing.npz");
    FAIL();
  } catch (const rheo::Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.npz"), std::string::npos) << e.what();
  }
  write_npz(dir / "a.npz", {{"x", NpyArray::from_floats({1, 2, 3, 4}, {4})}});
  {
    std::fstream f(dir / "a.npz", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-30 - 22 - 46 - 5, std::ios::end);  // inside the array data, before the directories
    f.put('\x7f');
  }
  try {
    read_npz(dir / "a.npz");
    FAIL() << "a flipped data byte must fail the CRC";
  } catch (const rheo::Error& e) {
    EXPECT_NE(std::string(e.what()).find("CRC"), std::string::npos) << e.what();
  }
  std::ofstream(dir / "text.npz") << "not a zip";
  EXPECT_THROW(read_npz(dir / "text.npz"), rheo::Error);
  const NpzArchive empty;
  EXPECT_THROW(require(empty, "actor.0.weight", dir / "x.npz"), rheo::Error);
  fs::remove_all(dir);
}
