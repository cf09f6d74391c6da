#include "rheo_agents/npz.hpp"

#include <rheo/config.hpp>
#include <rheo/errors.hpp>

#include <zlib.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <unistd.h>

namespace rheo::agents {

namespace {

std::size_t dtype_size(const std::string& d) {
  if (d == "<f4") return 4;
  if (d == "<f8" || d == "<i8") return 8;
  if (d == "|u1") return 1;
  throw Error("npz: unsupported dtype '" + d + "' (supported: <f4, <f8, <i8, |u1)");
}

template <class T>
NpyArray make(const std::string& dtype, const std::vector<T>& v, std::vector<std::int64_t> shape) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  if (a.elements() != v.size())
    throw Error("npz: array of " + std::to_string(v.size()) + " elements does not match its shape");
  a.bytes.resize(v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(a.bytes.data(), v.data(), a.bytes.size());
  return a;
}

template <class T>
std::vector<T> take(const NpyArray& a, const char* dtype) {
  if (a.dtype != dtype) throw Error("npz: expected dtype " + std::string(dtype) + ", found " + a.dtype);
  std::vector<T> v(a.bytes.size() / sizeof(T));
  if (!v.empty()) std::memcpy(v.data(), a.bytes.data(), v.size() * sizeof(T));
  return v;
}

// The .npy v1.0 header: magic, version, header length, a Python dict literal padded with spaces
// so that the data starts on a 64-byte boundary.
std::string npy_header(const NpyArray& a) {
  std::ostringstream dict;
  dict << "{'descr': '" << a.dtype << "', 'fortran_order': False, 'shape': (";
  for (std::size_t i = 0; i < a.shape.size(); ++i) {
    dict << a.shape[i];
    if (a.shape.size() == 1) dict << ",";  // a Python 1-tuple
    else if (i + 1 < a.shape.size()) dict << ", ";
  }
  dict << "), }";
  std::string d = dict.str();
  const std::size_t prefix = 10;  // magic (6) + version (2) + length (2)
  std::size_t total = prefix + d.size() + 1;
  const std::size_t padded = (total + 63) / 64 * 64;
  d.append(padded - total, ' ');
  d.push_back('\n');
  std::string h("\x93NUMPY\x01\x00", 8);
  const auto len = static_cast<std::uint16_t>(d.size());
  h.push_back(static_cast<char>(len & 0xff));
  h.push_back(static_cast<char>(len >> 8));
  return h + d;
}

void put16(std::string& s, std::uint32_t v) {
  s.push_back(static_cast<char>(v & 0xff));
  s.push_back(static_cast<char>((v >> 8) & 0xff));
}
void put32(std::string& s, std::uint32_t v) {
  put16(s, v & 0xffff);
  put16(s, v >> 16);
}
std::uint32_t get16(const std::uint8_t* p) { return std::uint32_t(p[0]) | (std::uint32_t(p[1]) << 8); }
std::uint32_t get32(const std::uint8_t* p) { return get16(p) | (get16(p + 2) << 16); }

std::uint32_t crc_of(std::uint32_t crc, const void* data, std::size_t n) {
  const auto* p = static_cast<const Bytef*>(data);
  while (n > 0) {
    const auto chunk = static_cast<uInt>(std::min<std::size_t>(n, 1u << 30));
    crc = static_cast<std::uint32_t>(crc32(crc, p, chunk));
    p += chunk;
    n -= chunk;
  }
  return crc;
}

// Parses "{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }".
void parse_dict(const std::string& d, NpyArray& a, const std::string& where) {
  auto value_after = [&](const std::string& key) {
    const auto k = d.find("'" + key + "'");
    if (k == std::string::npos) throw Error(where + ": npy header lacks '" + key + "'");
    const auto colon = d.find(':', k);
    return colon + 1;
  };
  std::size_t p = d.find('\'', value_after("descr"));
  const std::size_t q = d.find('\'', p + 1);
  a.dtype = d.substr(p + 1, q - p - 1);
  if (a.dtype == "<u1") a.dtype = "|u1";
  dtype_size(a.dtype);
  p = value_after("fortran_order");
  if (d.compare(d.find_first_not_of(' ', p), 5, "False") != 0)
    throw Error(where + ": Fortran-ordered arrays are not supported");
  p = d.find('(', value_after("shape"));
  const std::size_t e = d.find(')', p);
  if (p == std::string::npos || e == std::string::npos) throw Error(where + ": bad npy shape");
  std::string dims = d.substr(p + 1, e - p - 1);
  std::istringstream in(dims);
  std::string tok;
  a.shape.clear();
  while (std::getline(in, tok, ',')) {
    if (tok.find_first_not_of(' ') == std::string::npos) continue;
    a.shape.push_back(std::stoll(tok));
  }
}

}  // namespace

std::size_t NpyArray::element_size() const { return dtype_size(dtype); }
std::size_t NpyArray::elements() const {
  std::size_t n = 1;
  for (auto s : shape) n *= static_cast<std::size_t>(s);
  return n;
}

NpyArray NpyArray::from_floats(const std::vector<float>& v, std::vector<std::int64_t> s) { return make("<f4", v, std::move(s)); }
NpyArray NpyArray::from_doubles(const std::vector<double>& v, std::vector<std::int64_t> s) { return make("<f8", v, std::move(s)); }
NpyArray NpyArray::from_int64s(const std::vector<std::int64_t>& v, std::vector<std::int64_t> s) { return make("<i8", v, std::move(s)); }
NpyArray NpyArray::from_string(const std::string& str) {
  std::vector<std::uint8_t> b(str.begin(), str.end());
  return make("|u1", b, {static_cast<std::int64_t>(b.size())});
}
std::vector<float> NpyArray::floats() const { return take<float>(*this, "<f4"); }
std::vector<double> NpyArray::doubles() const { return take<double>(*this, "<f8"); }
std::vector<std::int64_t> NpyArray::int64s() const { return take<std::int64_t>(*this, "<i8"); }
std::string NpyArray::string() const {
  auto b = take<std::uint8_t>(*this, "|u1");
  return std::string(b.begin(), b.end());
}

void write_npz(const std::filesystem::path& file, const NpzArchive& arrays) {
  const std::filesystem::path tmp = file.string() + ".tmp-" + std::to_string(::getpid());
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) throw Error("cannot write " + tmp.string());
  std::string central;
  std::uint64_t offset = 0;
  const std::uint64_t limit = std::numeric_limits<std::uint32_t>::max();
  for (const auto& [name, a] : arrays) {
    if (a.elements() * a.element_size() != a.bytes.size())
      throw Error("npz: array '" + name + "' has " + std::to_string(a.bytes.size()) + " bytes, its shape says otherwise");
    const std::string header = npy_header(a);
    const std::string entry = name + ".npy";
    const std::uint64_t size = header.size() + a.bytes.size();
    if (size >= limit || offset >= limit)
      throw Error("npz: " + file.string() + " would exceed 4 GiB (zip64 is not supported)");
    std::uint32_t crc = crc_of(0, header.data(), header.size());
    crc = crc_of(crc, a.bytes.data(), a.bytes.size());
    std::string local;
    put32(local, 0x04034b50);  // local file header
    put16(local, 20);          // version needed
    put16(local, 0);           // flags
    put16(local, 0);           // method: stored
    put16(local, 0);           // time
    put16(local, 0x21);        // date (1980-01-01)
    put32(local, crc);
    put32(local, static_cast<std::uint32_t>(size));
    put32(local, static_cast<std::uint32_t>(size));
    put16(local, static_cast<std::uint32_t>(entry.size()));
    put16(local, 0);
    local += entry;
    out.write(local.data(), static_cast<std::streamsize>(local.size()));
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    out.write(reinterpret_cast<const char*>(a.bytes.data()), static_cast<std::streamsize>(a.bytes.size()));

    put32(central, 0x02014b50);  // central directory header
    put16(central, 20);
    put16(central, 20);
    put16(central, 0);
    put16(central, 0);
    put16(central, 0);
    put16(central, 0x21);
    put32(central, crc);
    put32(central, static_cast<std::uint32_t>(size));
    put32(central, static_cast<std::uint32_t>(size));
    put16(central, static_cast<std::uint32_t>(entry.size()));
    put16(central, 0);  // extra
    put16(central, 0);  // comment
    put16(central, 0);  // disk
    put16(central, 0);  // internal attributes
    put32(central, 0);  // external attributes
    put32(central, static_cast<std::uint32_t>(offset));
    central += entry;
    offset += local.size() + size;
  }
  if (offset + central.size() >= limit || arrays.size() > 0xffff)
    throw Error("npz: " + file.string() + " would exceed the zip limits (zip64 is not supported)");
  std::string end;
  put32(end, 0x06054b50);
  put16(end, 0);
  put16(end, 0);
  put16(end, static_cast<std::uint32_t>(arrays.size()));
  put16(end, static_cast<std::uint32_t>(arrays.size()));
  put32(end, static_cast<std::uint32_t>(central.size()));
  put32(end, static_cast<std::uint32_t>(offset));
  put16(end, 0);
  out.write(central.data(), static_cast<std::streamsize>(central.size()));
  out.write(end.data(), static_cast<std::streamsize>(end.size()));
  out.flush();
  if (!out) throw Error("failed writing " + tmp.string());
  out.close();
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw Error("cannot rename " + tmp.string() + " to " + file.string() + ": " + ec.message());
}

NpzArchive read_npz(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("cannot read " + file.string() + " (missing or not readable)");
  std::vector<std::uint8_t> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string where = file.string();
  NpzArchive arrays;
  std::size_t p = 0;
  while (p + 4 <= data.size() && get32(&data[p]) == 0x04034b50) {
    if (p + 30 > data.size()) throw Error(where + ": truncated zip header");
    const std::uint8_t* h = &data[p];
    const std::uint32_t flags = get16(h + 6), method = get16(h + 8), crc = get32(h + 14);
    const std::uint32_t csize = get32(h + 18), usize = get32(h + 22);
    const std::uint32_t name_len = get16(h + 26), extra_len = get16(h + 28);
    if (method != 0)
      throw Error(where + ": compressed npz entries are not supported (use numpy.savez, not savez_compressed)");
    if ((flags & 0x8) != 0 || csize != usize) throw Error(where + ": unsupported zip entry layout");
    const std::size_t start = p + 30 + name_len + extra_len;
    if (start + csize > data.size()) throw Error(where + ": truncated zip entry");
    std::string name(reinterpret_cast<const char*>(h + 30), name_len);
    if (crc_of(0, &data[start], csize) != crc) throw Error(where + ": CRC mismatch in entry " + name);
    if (name.size() < 4 || name.substr(name.size() - 4) != ".npy") throw Error(where + ": entry " + name + " is not .npy");
    name.resize(name.size() - 4);
    const std::uint8_t* e = &data[start];
    if (csize < 10 || std::memcmp(e, "\x93NUMPY", 6) != 0) throw Error(where + ": entry " + name + " is not a .npy array");
    std::size_t header_len, header_start;
    if (e[6] == 1) { header_len = get16(e + 8); header_start = 10; }
    else { header_len = get32(e + 8); header_start = 12; }
    if (header_start + header_len > csize) throw Error(where + ": bad npy header in " + name);
    NpyArray a;
    parse_dict(std::string(reinterpret_cast<const char*>(e + header_start), header_len), a, where + ":" + name);
    const std::size_t nbytes = a.elements() * a.element_size();
    if (header_start + header_len + nbytes != csize) throw Error(where + ": entry " + name + " has the wrong size for its shape");
    a.bytes.assign(e + header_start + header_len, e + csize);
    arrays.emplace(std::move(name), std::move(a));
    p = start + csize;
  }
  if (arrays.empty() && !(p + 4 <= data.size() && get32(&data[p]) == 0x06054b50))
    throw Error(where + ": not an npz archive");
  return arrays;
}

const NpyArray& require(const NpzArchive& archive, const std::string& name, const std::filesystem::path& file) {
  auto it = archive.find(name);
  if (it == archive.end()) throw Error(file.string() + ": missing array '" + name + "' (not a checkpoint of this agent, or written by another version)");
  return it->second;
}

std::filesystem::path resolve_scene_path(const Config& config, const std::string& key, const std::string& value) {
  std::filesystem::path p = value;
  if (p.empty() || p.is_absolute() || std::filesystem::exists(p) || !config.has(key)) return p;
  const std::string& scene = config.entry(key).where.file;
  if (scene.empty()) return p;
  const auto beside = std::filesystem::path(scene).parent_path() / p;
  return std::filesystem::exists(beside) ? beside : p;
}

}  // namespace rheo::agents
