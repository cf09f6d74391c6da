#include <rheo_lbm/vti.hpp>

#include <rheo/errors.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

namespace rheo::lbm {

const VtiArray* VtiImage::find(const std::string& name) const {
  for (const auto& a : arrays)
    if (a.name == name) return &a;
  return nullptr;
}

void write_vti(const std::filesystem::path& file, const VtiImage& im) {
  const std::size_t points = std::size_t(im.n[0]) * std::size_t(im.n[1]) * std::size_t(im.n[2]);
  std::ostringstream head;
  head.precision(17);
  head << "<?xml version=\"1.0\"?>\n"
       << "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
       << "  <ImageData WholeExtent=\"0 " << im.n[0] - 1 << " 0 " << im.n[1] - 1 << " 0 " << im.n[2] - 1
       << "\" Origin=\"" << im.origin[0] << " " << im.origin[1] << " " << im.origin[2] << "\" Spacing=\""
       << im.spacing[0] << " " << im.spacing[1] << " " << im.spacing[2] << "\">\n"
       << "    <Piece Extent=\"0 " << im.n[0] - 1 << " 0 " << im.n[1] - 1 << " 0 " << im.n[2] - 1 << "\">\n"
       << "      <PointData>\n";
  std::uint64_t offset = 0;
  for (const auto& a : im.arrays) {
    if (a.data.size() != points * std::size_t(a.components))
      throw Error("write_vti: array '" + a.name + "' has " + std::to_string(a.data.size()) +
                  " values, expected " + std::to_string(points * std::size_t(a.components)));
    head << "        <DataArray type=\"Float32\" Name=\"" << a.name << "\" NumberOfComponents=\""
         << a.components << "\" format=\"appended\" offset=\"" << offset << "\"/>\n";
    offset += sizeof(std::uint64_t) + a.data.size() * sizeof(float);
  }
  head << "      </PointData>\n    </Piece>\n  </ImageData>\n  <AppendedData encoding=\"raw\">\n   _";

  std::filesystem::path tmp = file;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("write_vti: cannot open " + tmp.string() + " for writing");
    const std::string h = head.str();
    out.write(h.data(), std::streamsize(h.size()));
    for (const auto& a : im.arrays) {
      const std::uint64_t bytes = a.data.size() * sizeof(float);
      out.write(reinterpret_cast<const char*>(&bytes), sizeof bytes);
      out.write(reinterpret_cast<const char*>(a.data.data()), std::streamsize(bytes));
    }
    out << "\n  </AppendedData>\n</VTKFile>\n";
    if (!out) throw Error("write_vti: write to " + tmp.string() + " failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw Error("write_vti: cannot rename " + tmp.string() + " to " + file.string() + ": " + ec.message());
}

namespace {

std::string attribute(const std::string& tag, const std::string& name) {
  const std::string key = " " + name + "=\"";
  const auto p = tag.find(key);
  if (p == std::string::npos) return {};
  const auto start = p + key.size();
  return tag.substr(start, tag.find('"', start) - start);
}

}  // namespace

VtiImage read_vti(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("read_vti: cannot open " + file.string());
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto marker = all.find("<AppendedData encoding=\"raw\">");
  if (marker == std::string::npos) throw Error("read_vti: " + file.string() + " has no raw appended data");
  const auto data_start = all.find('_', marker) + 1;
  const std::string header = all.substr(0, marker);

  VtiImage im;
  const auto image_tag_pos = header.find("<ImageData");
  const std::string image_tag = header.substr(image_tag_pos, header.find('>', image_tag_pos) - image_tag_pos);
  {
    std::istringstream e(attribute(image_tag, "WholeExtent"));
    int lo, hi;
    for (int a = 0; a < 3; ++a) {
      e >> lo >> hi;
      im.n[a] = hi - lo + 1;
    }
    std::istringstream o(attribute(image_tag, "Origin")), s(attribute(image_tag, "Spacing"));
    for (int a = 0; a < 3; ++a) o >> im.origin[a];
    for (int a = 0; a < 3; ++a) s >> im.spacing[a];
  }
  std::size_t pos = 0;
  while ((pos = header.find("<DataArray", pos)) != std::string::npos) {
    const std::string tag = header.substr(pos, header.find('>', pos) - pos);
    pos += tag.size();
    VtiArray a;
    a.name = attribute(tag, "Name");
    a.components = std::stoi(attribute(tag, "NumberOfComponents"));
    const std::size_t off = std::stoull(attribute(tag, "offset"));
    std::uint64_t bytes = 0;
    if (data_start + off + sizeof bytes > all.size()) throw Error("read_vti: truncated " + file.string());
    std::memcpy(&bytes, all.data() + data_start + off, sizeof bytes);
    if (data_start + off + sizeof bytes + bytes > all.size()) throw Error("read_vti: truncated " + file.string());
    a.data.resize(bytes / sizeof(float));
    std::memcpy(a.data.data(), all.data() + data_start + off + sizeof bytes, bytes);
    im.arrays.push_back(std::move(a));
  }
  return im;
}

VtiImage fluid_image(const Grid& g, const float* velocity, const float* density) {
  VtiImage im;
  im.n[0] = g.nx;
  im.n[1] = g.ny;
  im.n[2] = g.nz;
  for (int a = 0; a < 3; ++a) {
    im.origin[a] = g.origin[a];
    im.spacing[a] = g.dx;
  }
  const std::size_t n = g.cells();
  const double vs = g.velocity_scale();
  VtiArray vel{"velocity", 3, std::vector<float>(3 * n)};
  VtiArray rho{"density", 1, std::vector<float>(n)};
  VtiArray vort{"vorticity_magnitude", 1, std::vector<float>(n)};
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) vel.data[3 * i + c] = float(velocity[c * n + i] * vs);
    rho.data[i] = float(double(density[i]) * g.density);
  }
  // Vorticity: central differences inside, one-sided on the faces. Lattice gradients per cell
  // become 1/s after dividing by dt (u_phys = u_lat dx/dt, gradient per dx).
  const int nn[3] = {g.nx, g.ny, g.nz};
  auto grad = [&](int comp, int axis, int x, int y, int z) -> double {
    int p[3] = {x, y, z}, m[3] = {x, y, z};
    if (nn[axis] < 2) return 0.0;
    double h = 2.0;
    if (p[axis] + 1 < nn[axis]) ++p[axis]; else h = 1.0;
    if (m[axis] - 1 >= 0) --m[axis]; else h = 1.0;
    const float* u = velocity + std::size_t(comp) * n;
    return (double(u[g.index(p[0], p[1], p[2])]) - double(u[g.index(m[0], m[1], m[2])])) / h;
  };
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        const double wx = grad(2, 1, x, y, z) - grad(1, 2, x, y, z);
        const double wy = grad(0, 2, x, y, z) - grad(2, 0, x, y, z);
        const double wz = grad(1, 0, x, y, z) - grad(0, 1, x, y, z);
        vort.data[g.index(x, y, z)] = float(std::sqrt(wx * wx + wy * wy + wz * wz) / g.dt);
      }
  im.arrays.push_back(std::move(vel));
  im.arrays.push_back(std::move(rho));
  im.arrays.push_back(std::move(vort));
  return im;
}

}  // namespace rheo::lbm
