// snapshot_file.cpp — the snapshot series of a run (snapshot_file.hpp).
#include "snapshot_file.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "state_file_hdf5.hpp"

namespace dem {

using namespace state_file_detail;
namespace fs = std::filesystem;

namespace {

constexpr const char* kSnapshotFormat = "demark-snapshots";

std::string snapshot_name(std::size_t k) {
  char name[32];
  std::snprintf(name, sizeof name, "%06zu", k);
  return name;
}

double read_scalar_double_attribute(const FileContext& ctx, hid_t loc, const char* name, const std::string& label) {
  const Handle a = own(ctx, H5Aopen(loc, name, H5P_DEFAULT), H5Aclose, "cannot open attribute '", name, "' on ", label);
  double v = 0.0;
  ctx.check(H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v), "cannot read attribute '", name, "' on ", label);
  return v;
}

bool has_link(hid_t loc, const std::string& name) { return H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0; }

/// Read a dataset of doubles or int64 of known total size into buffer (row-major).
void read_all(const FileContext& ctx, hid_t loc, const std::string& name, hid_t mem_type, void* buffer,
              hsize_t expected) {
  const Handle ds = own(ctx, H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose, "missing dataset ", name);
  const Handle space = own(ctx, H5Dget_space(ds.get()), H5Sclose, "cannot get the dataspace of ", name);
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0 || static_cast<hsize_t>(n) != expected)
    ctx.fail("dataset ", name, " holds ", n, " values, expected ", expected);
  if (expected > 0) ctx.check(H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer), "cannot read ", name);
}

}  // namespace

SnapshotFile::SnapshotFile(std::string path, const Bed& bed, double resume_time) : path_(std::move(path)) {
  const FileContext ctx(path_);
  const QuietHdf5Errors quiet;
  std::error_code ec;
  if (!std::isfinite(resume_time) || !fs::exists(path_, ec)) {
    create(bed);
    return;
  }
  // resuming: keep the snapshots up to the checkpoint's time, drop the later ones (the resumed run writes them again)
  const hid_t id = H5Fopen(path_.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (id < 0) {
    const std::string aside = path_ + ".damaged";
    fs::rename(path_, aside, ec);
    std::fprintf(stderr, "demark: warning: snapshot file '%s' cannot be opened (killed during a write?); moved to "
                         "'%s', a new one is started\n", path_.c_str(), aside.c_str());
    create(bed);
    return;
  }
  Handle file(id, H5Fclose);
  const Handle g = own(ctx, H5Gopen2(file.get(), "snapshots", H5P_DEFAULT), H5Gclose, "missing group /snapshots");
  std::size_t n = 0;
  while (has_link(g.get(), snapshot_name(n))) ++n;
  count_ = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const std::string name = snapshot_name(k);
    const Handle s = own(ctx, H5Gopen2(g.get(), name.c_str(), H5P_DEFAULT), H5Gclose, "cannot open ", name);
    if (read_scalar_double_attribute(ctx, s.get(), "t", name) > resume_time) break;
    count_ = k + 1;
  }
  for (std::size_t k = count_; k < n; ++k)
    ctx.check(H5Ldelete(g.get(), snapshot_name(k).c_str(), H5P_DEFAULT), "cannot remove snapshot ", snapshot_name(k));
  ctx.check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush");
  if (file.close() < 0) ctx.fail_hdf5("cannot close");
}

void SnapshotFile::create(const Bed& bed) {
  const FileContext ctx(path_);
  const Handle file = own(ctx, H5Fcreate(path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose,
                          "cannot create the snapshot file");
  write_string_attribute(ctx, file.get(), "/", "format", kSnapshotFormat);
  write_int_attribute(ctx, file.get(), "/", "format_version", 1);
  write_int_attribute(ctx, file.get(), "/", "dim", bed.dim);
  write_double_attribute(ctx, file.get(), "/", "n_grains", static_cast<double>(bed.n_grains()));
  const Handle g = create_group(ctx, file.get(), "grains", "/grains");
  const auto n = static_cast<hsize_t>(bed.n_grains());
  write_array(ctx, g.get(), "id", "/grains/id", {n}, H5T_STD_I64LE, H5T_NATIVE_INT64, bed.grain_id.data());
  write_array(ctx, g.get(), "species", "/grains/species", {n}, H5T_STD_I32LE, H5T_NATIVE_INT32, bed.species.data());
  write_array(ctx, g.get(), "fixed", "/grains/fixed", {n}, H5T_STD_U8LE, H5T_NATIVE_UINT8, bed.fixed.data());
  write_array(ctx, g.get(), "radius", "/grains/radius", {n}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.radius.data());
  if (!bed.surface.empty())
    write_array(ctx, g.get(), "surface", "/grains/surface", {n}, H5T_STD_U8LE, H5T_NATIVE_UINT8, bed.surface.data());
  create_group(ctx, file.get(), "snapshots", "/snapshots");
  count_ = 0;
}

void SnapshotFile::append(const Bed& bed, const Eigen::VectorXd& phi) {
  const FileContext ctx(path_);
  const QuietHdf5Errors quiet;
  Handle file = own(ctx, H5Fopen(path_.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose, "cannot open the snapshot file");
  const Handle g = own(ctx, H5Gopen2(file.get(), "snapshots", H5P_DEFAULT), H5Gclose, "missing group /snapshots");
  const std::string name = snapshot_name(count_), path = "/snapshots/" + name;
  const Handle s = create_group(ctx, g.get(), name.c_str(), path);
  write_double_attribute(ctx, s.get(), path, "t", bed.time);
  const auto n = static_cast<hsize_t>(bed.n_grains()), dim = static_cast<hsize_t>(bed.dim);
  write_array(ctx, s.get(), "x", path + "/x", {n, dim}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.x.data());
  write_array(ctx, s.get(), "v", path + "/v", {n, dim}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.v.data());
  write_array(ctx, s.get(), "w", path + "/w", {n, static_cast<hsize_t>(bed.spin_dim())}, H5T_IEEE_F64LE,
              H5T_NATIVE_DOUBLE, bed.w.data());
  write_array(ctx, s.get(), "phi", path + "/phi", {n}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, phi.data());
  ctx.check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush");
  if (file.close() < 0) ctx.fail_hdf5("cannot close");
  ++count_;
}

SnapshotSeries read_snapshots(const std::string& path) {
  const FileContext ctx(path);
  const QuietHdf5Errors quiet;
  const Handle file = own(ctx, H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "cannot be opened");
  const Handle dim_attr = own(ctx, H5Aopen(file.get(), "dim", H5P_DEFAULT), H5Aclose, "missing attribute 'dim'");
  int dim = 0;
  ctx.check(H5Aread(dim_attr.get(), H5T_NATIVE_INT, &dim), "cannot read attribute 'dim'");
  if (dim != 2 && dim != 3) ctx.fail("dim = ", dim);
  const auto n = static_cast<std::size_t>(read_scalar_double_attribute(ctx, file.get(), "n_grains", "/"));
  SnapshotSeries out;
  out.grain_id.resize(n);
  const Handle grains = own(ctx, H5Gopen2(file.get(), "grains", H5P_DEFAULT), H5Gclose, "missing group /grains");
  read_all(ctx, grains.get(), "id", H5T_NATIVE_INT64, out.grain_id.data(), n);
  const Handle g = own(ctx, H5Gopen2(file.get(), "snapshots", H5P_DEFAULT), H5Gclose, "missing group /snapshots");
  for (std::size_t k = 0; has_link(g.get(), snapshot_name(k)); ++k) {
    const std::string name = snapshot_name(k);
    const Handle s = own(ctx, H5Gopen2(g.get(), name.c_str(), H5P_DEFAULT), H5Gclose, "cannot open ", name);
    out.time.push_back(read_scalar_double_attribute(ctx, s.get(), "t", name));
    const auto cols = static_cast<Eigen::Index>(n);
    out.x.emplace_back(dim, cols), out.v.emplace_back(dim, cols), out.phi.emplace_back(cols);
    read_all(ctx, s.get(), "x", H5T_NATIVE_DOUBLE, out.x.back().data(), n * static_cast<std::size_t>(dim));
    read_all(ctx, s.get(), "v", H5T_NATIVE_DOUBLE, out.v.back().data(), n * static_cast<std::size_t>(dim));
    read_all(ctx, s.get(), "phi", H5T_NATIVE_DOUBLE, out.phi.back().data(), n);
  }
  return out;
}

}  // namespace dem
