// export.cpp — extended XYZ and legacy VTK from a state file (export.hpp).
#include "export.hpp"

#include <cstdio>
#include <filesystem>
#include <memory>

#include "config.hpp"
#include "config_schema.hpp"
#include "errors.hpp"
#include "measures.hpp"
#include "preflight.hpp"
#include "state_file.hpp"

namespace dem::protocols {
namespace {

namespace fs = std::filesystem;
using File = std::unique_ptr<std::FILE, int (*)(std::FILE*)>;

File open_for_writing(const std::string& path) {
  File f(std::fopen((path + ".tmp").c_str(), "w"), &std::fclose);
  if (!f) throw FileError(error_message("cannot write '", shown_path(path), "'"));
  return f;
}

void finish(File f, const std::string& path) {
  if (std::fflush(f.get()) != 0 || std::ferror(f.get())) throw FileError(error_message("cannot write '", shown_path(path), "'"));
  f.reset();
  fs::rename(path + ".tmp", path);
}

/// Column g of a position, velocity (dim × N) or spin (1 or 3 × N) matrix as three components: 2D vectors in the
/// x–y plane, a 2D spin about z.
Eigen::Vector3d vec3(const Eigen::MatrixXd& m, Eigen::Index g) {
  if (m.rows() == 3) return m.col(g);
  if (m.rows() == 2) return {m(0, g), m(1, g), 0.0};
  return {0.0, 0.0, m(0, g)};
}

}  // namespace

int export_state(const std::string& state, std::string xyz, std::string vtk) {
  StateFileMeta meta;
  const Bed bed = read_state_file(state, &meta);
  const std::string stem = fs::path(state).replace_extension().string();
  if (xyz.empty()) xyz = stem + ".xyz";
  if (vtk.empty()) vtk = stem + ".vtk";

  // the physics the bed ran with: its /config, with its dimension and size ratio from the file
  std::vector<std::string> fix = {"scene.dim=" + std::to_string(bed.dim)};
  double box = 0.0;
  for (const auto& [key, value] : meta.parameters) {
    if (key == "grains.size_ratio" && value > 0) fix.push_back("grains.size_ratio=" + format_double(value));
    if (key == "scene.box_length") box = value;
  }
  if (!(box > 0)) throw FileError(error_message("state file '", shown_path(state), "': no scene.box_length in /parameters"));
  const std::string text = meta.config_text.empty() ? default_config_text() : meta.config_text;
  PhysicsParams physics = parse_config(apply_overrides(text, fix, "/config"), "/config").physics;
  physics.box_length = box;
  const Eigen::VectorXd phi = packing_fractions(bed, physics);
  std::vector<std::uint8_t> surface = bed.surface;
  if (surface.empty()) {
    surface.assign(static_cast<std::size_t>(bed.n_grains()), 0);
    for (const Eigen::Index g : surface_grains(bed, box)) surface[static_cast<std::size_t>(g)] = 1;
  }
  const Eigen::Index n = bed.n_grains();
  const int up = bed.dim - 1;
  double top = 1.0;
  for (Eigen::Index g = 0; g < n; ++g) top = std::max(top, bed.x(up, g) + bed.radius[g] + 1.0);

  File f = open_for_writing(xyz);
  std::fprintf(f.get(), "%lld\n", static_cast<long long>(n));
  if (bed.dim == 2)
    std::fprintf(f.get(), "Lattice=\"%.17g 0 0 0 %.17g 0 0 0 1\" pbc=\"T F F\"", box, top);
  else
    std::fprintf(f.get(), "Lattice=\"%.17g 0 0 0 %.17g 0 0 0 %.17g\" pbc=\"T T F\"", box, box, top);
  std::fprintf(f.get(), " Properties=species:S:1:pos:R:3:id:I:1:species_id:I:1:radius:R:1:fixed:I:1:velo:R:3:"
                        "spin:R:3:surface:I:1:phi:R:1 Time=%.17g dim=%d\n", bed.time, bed.dim);
  for (Eigen::Index g = 0; g < n; ++g) {
    const auto k = static_cast<std::size_t>(g);
    const Eigen::Vector3d x = vec3(bed.x, g), v = vec3(bed.v, g), w = vec3(bed.w, g);
    std::fprintf(f.get(), "%s %.17g %.17g %.17g %lld %d %.17g %d %.17g %.17g %.17g %.17g %.17g %.17g %d %.17g\n",
                 bed.species[k] == 0 ? "H" : "He", x[0], x[1], x[2], static_cast<long long>(bed.grain_id[k]),
                 bed.species[k], bed.radius[g], bed.fixed[k], v[0], v[1], v[2], w[0], w[1], w[2], surface[k], phi[g]);
  }
  finish(std::move(f), xyz);

  File h = open_for_writing(vtk);
  std::fprintf(h.get(), "# vtk DataFile Version 3.0\ndemark state %s, t = %.17g, dim %d\nASCII\n"
                        "DATASET UNSTRUCTURED_GRID\nPOINTS %lld double\n",
               fs::path(state).filename().c_str(), bed.time, bed.dim, static_cast<long long>(n));
  for (Eigen::Index g = 0; g < n; ++g) {
    const Eigen::Vector3d x = vec3(bed.x, g);
    std::fprintf(h.get(), "%.17g %.17g %.17g\n", x[0], x[1], x[2]);
  }
  std::fprintf(h.get(), "CELLS %lld %lld\n", static_cast<long long>(n), static_cast<long long>(2 * n));
  for (Eigen::Index g = 0; g < n; ++g) std::fprintf(h.get(), "1 %lld\n", static_cast<long long>(g));
  std::fprintf(h.get(), "CELL_TYPES %lld\n", static_cast<long long>(n));
  for (Eigen::Index g = 0; g < n; ++g) std::fprintf(h.get(), "1\n");  // VTK_VERTEX
  std::fprintf(h.get(), "POINT_DATA %lld\n", static_cast<long long>(n));
  auto scalars = [&](const char* name, const char* type, auto value) {
    std::fprintf(h.get(), "SCALARS %s %s 1\nLOOKUP_TABLE default\n", name, type);
    for (Eigen::Index g = 0; g < n; ++g) value(g);
  };
  auto ints = [&](const char* name, auto get) {
    scalars(name, "int", [&](Eigen::Index g) { std::fprintf(h.get(), "%lld\n", static_cast<long long>(get(g))); });
  };
  auto doubles = [&](const char* name, auto get) {
    scalars(name, "double", [&](Eigen::Index g) { std::fprintf(h.get(), "%.17g\n", get(g)); });
  };
  auto vectors = [&](const char* name, const Eigen::MatrixXd& m) {
    std::fprintf(h.get(), "VECTORS %s double\n", name);
    for (Eigen::Index g = 0; g < n; ++g) {
      const Eigen::Vector3d u = vec3(m, g);
      std::fprintf(h.get(), "%.17g %.17g %.17g\n", u[0], u[1], u[2]);
    }
  };
  auto at = [](Eigen::Index g) { return static_cast<std::size_t>(g); };
  ints("id", [&](Eigen::Index g) { return bed.grain_id[at(g)]; });
  ints("species", [&](Eigen::Index g) { return bed.species[at(g)]; });
  doubles("radius", [&](Eigen::Index g) { return bed.radius[g]; });
  ints("fixed", [&](Eigen::Index g) { return bed.fixed[at(g)]; });
  vectors("velocity", bed.v);
  vectors("spin", bed.w);
  ints("surface", [&](Eigen::Index g) { return surface[at(g)]; });
  doubles("phi", [&](Eigen::Index g) { return phi[g]; });
  finish(std::move(h), vtk);
  std::printf("export: %lld grains, t = %.9g; %s, %s\n", static_cast<long long>(n), bed.time, xyz.c_str(), vtk.c_str());
  return 0;
}

}  // namespace dem::protocols
