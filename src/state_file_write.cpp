// state_file_write.cpp — the state-file writer: validate, write <path>.tmp, fsync, rename (layout in
// state_file.hpp, conventions in state_file_hdf5.hpp).
#include "state_file.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <new>
#include <stdexcept>
#include <system_error>

#include "state_file_hdf5.hpp"

namespace dem {
namespace state_file_detail {  // the writing helpers are shared with snapshot_file.cpp (state_file_hdf5.hpp)

namespace fs = std::filesystem;

// ---- writing

/// A group whose attributes remember their creation order.
Handle create_group(const FileContext& ctx, hid_t loc, const char* name, const std::string& path) {
  Handle gcpl = own(ctx, H5Pcreate(H5P_GROUP_CREATE), H5Pclose, "H5Pcreate(H5P_GROUP_CREATE) failed");
  ctx.check(H5Pset_attr_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
            "H5Pset_attr_creation_order failed");
  return own(ctx, H5Gcreate2(loc, name, H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose, "cannot create group ",
             path);
}

void write_string_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                            const std::string& value) {
  const Handle type = utf8_string_type(ctx);
  const Handle space = scalar_space(ctx);
  const std::string label = attribute_label(loc_path, name);
  const Handle attr = own(ctx, H5Acreate2(loc, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
                          H5Aclose, "cannot create ", label);
  const char* data = value.c_str();
  ctx.check(H5Awrite(attr.get(), type.get(), &data), "cannot write ", label);
}

void write_numeric_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                             hid_t file_type, hid_t mem_type, const void* value) {
  const Handle space = scalar_space(ctx);
  const std::string label = attribute_label(loc_path, name);
  const Handle attr = own(ctx, H5Acreate2(loc, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                          H5Aclose, "cannot create ", label);
  ctx.check(H5Awrite(attr.get(), mem_type, value), "cannot write ", label);
}

void write_double_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                            double value) {
  write_numeric_attribute(ctx, loc, loc_path, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value);
}

void write_int_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                         int value) {
  write_numeric_attribute(ctx, loc, loc_path, name, H5T_STD_I32LE, H5T_NATIVE_INT, &value);
}

/// Names joined by '\n', the format of the "order" attributes.
template <typename Value>
std::string order_string(const std::vector<std::pair<std::string, Value>>& entries) {
  std::string s;
  for (std::size_t k = 0; k < entries.size(); ++k) s += (k ? "\n" : "") + entries[k].first;
  return s;
}

void write_string_dataset(const FileContext& ctx, hid_t loc, const char* name, const std::string& path,
                          const std::string& value) {
  const Handle type = utf8_string_type(ctx);
  const Handle space = scalar_space(ctx);
  const Handle ds = own(ctx, H5Dcreate2(loc, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                        H5Dclose, "cannot create dataset ", path);
  const char* data = value.c_str();
  ctx.check(H5Dwrite(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, &data), "cannot write ", path);
}

/// A dataset of the given shape (row-major); `data` holds product(shape) elements of `mem_type`.
void write_array(const FileContext& ctx, hid_t group, const char* name, const std::string& path,
                 const std::vector<hsize_t>& shape, hid_t file_type, hid_t mem_type, const void* data) {
  const Handle space = own(ctx, H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr), H5Sclose,
                           "cannot create the dataspace of ", path);
  hsize_t n = 1;
  for (const hsize_t d : shape) n *= d;
  // format 2: chunked with a Fletcher32 checksum per chunk, so a flipped byte fails the read instead of
  // entering a run. Chunks of up to 2^16 rows; an empty dataset cannot be chunked (and holds no data).
  const Handle dcpl = own(ctx, H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "H5Pcreate(H5P_DATASET_CREATE) failed");
  if (n > 0) {
    std::vector<hsize_t> chunk = shape;
    chunk[0] = std::min<hsize_t>(chunk[0], hsize_t{1} << 16);
    ctx.check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk failed for ", path);
    ctx.check(H5Pset_fletcher32(dcpl.get()), "H5Pset_fletcher32 failed for ", path);
  }
  const Handle ds = own(ctx, H5Dcreate2(group, name, file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                        H5Dclose, "cannot create dataset ", path);
  // HDF5 refuses a null buffer even for zero elements; an empty Eigen object has data() == nullptr
  if (n > 0) ctx.check(H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "cannot write ", path);
}

void write_contents(const FileContext& ctx, hid_t file, const Bed& bed, const StateFileMeta& meta) {
  // root attributes
  write_string_attribute(ctx, file, "/", "format", kFormatName);
  write_int_attribute(ctx, file, "/", "format_version", kFormatVersion);
  write_string_attribute(ctx, file, "/", "code_version", meta.code_version);
  write_int_attribute(ctx, file, "/", "dim", bed.dim);
  write_double_attribute(ctx, file, "/", "time", bed.time);
  write_double_attribute(ctx, file, "/", "plate_height", meta.plate_height);
  write_double_attribute(ctx, file, "/", "plate_velocity", meta.plate_velocity);

  write_string_dataset(ctx, file, "config", "/config", meta.config_text);

  {  // parameters: numbers as doubles, the rest as TOML text; order kept by "order" (numbers first)
    const Handle g = create_group(ctx, file, "parameters", "/parameters");
    for (const auto& [name, value] : meta.parameters) write_double_attribute(ctx, g.get(), "/parameters", name, value);
    for (const auto& [name, text] : meta.parameter_texts) write_string_attribute(ctx, g.get(), "/parameters", name, text);
    std::string order = order_string(meta.parameters);
    const std::string texts = order_string(meta.parameter_texts);
    if (!texts.empty()) order += (order.empty() ? "" : "\n") + texts;
    write_string_attribute(ctx, g.get(), "/parameters", kOrderAttribute, order);
  }

  {  // grains: one row per grain
    const Handle g = create_group(ctx, file, "grains", "/grains");
    const auto n = static_cast<hsize_t>(bed.n_grains());
    const auto dim = static_cast<hsize_t>(bed.dim);
    const auto spin_dim = static_cast<hsize_t>(bed.spin_dim());
    write_array(ctx, g.get(), "id", "/grains/id", {n}, H5T_STD_I64LE, H5T_NATIVE_INT64, bed.grain_id.data());
    write_array(ctx, g.get(), "species", "/grains/species", {n}, H5T_STD_I32LE, H5T_NATIVE_INT32, bed.species.data());
    write_array(ctx, g.get(), "fixed", "/grains/fixed", {n}, H5T_STD_U8LE, H5T_NATIVE_UINT8, bed.fixed.data());
    write_array(ctx, g.get(), "radius", "/grains/radius", {n}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.radius.data());
    write_array(ctx, g.get(), "mass", "/grains/mass", {n}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.mass.data());
    write_array(ctx, g.get(), "inertia", "/grains/inertia", {n}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                bed.inertia.data());
    write_array(ctx, g.get(), "x", "/grains/x", {n, dim}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.x.data());
    write_array(ctx, g.get(), "v", "/grains/v", {n, dim}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.v.data());
    write_array(ctx, g.get(), "w", "/grains/w", {n, spin_dim}, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, bed.w.data());
    if (!bed.surface.empty())
      write_array(ctx, g.get(), "surface", "/grains/surface", {n}, H5T_STD_U8LE, H5T_NATIVE_UINT8,
                  bed.surface.data());
  }

  if (!meta.protocol.empty()) {  // the bed's history: one group per phase, fields in order
    const Handle g = create_group(ctx, file, "protocol", "/protocol");
    for (std::size_t k = 0; k < meta.protocol.size(); ++k) {
      char name[32];
      std::snprintf(name, sizeof name, "%03zu", k);
      const std::string path = std::string("/protocol/") + name;
      const Handle r = create_group(ctx, g.get(), name, path);
      for (const auto& [field, value] : meta.protocol[k]) write_string_attribute(ctx, r.get(), path, field, value);
      write_string_attribute(ctx, r.get(), path, kOrderAttribute, order_string(meta.protocol[k]));
    }
  }

  {  // contact history: keys split into two columns, ζ one row per key
    const Handle g = create_group(ctx, file, "contacts", "/contacts");
    std::vector<std::int64_t> first, second;
    first.reserve(bed.contacts.keys.size());
    second.reserve(bed.contacts.keys.size());
    for (const auto& key : bed.contacts.keys) {
      first.push_back(key.first);
      second.push_back(key.second);
    }
    const auto m = static_cast<hsize_t>(bed.contacts.size());
    write_array(ctx, g.get(), "first", "/contacts/first", {m}, H5T_STD_I64LE, H5T_NATIVE_INT64, first.data());
    write_array(ctx, g.get(), "second", "/contacts/second", {m}, H5T_STD_I64LE, H5T_NATIVE_INT64, second.data());
    write_array(ctx, g.get(), "xi", "/contacts/xi", {m, static_cast<hsize_t>(bed.dim)}, H5T_IEEE_F64LE,
                H5T_NATIVE_DOUBLE, bed.contacts.xi.data());
  }

  {  // integrator: name, then settings in creation order; stats in a subgroup, order kept by "order"
    const Handle g = create_group(ctx, file, "integrator", "/integrator");
    write_string_attribute(ctx, g.get(), "/integrator", kIntegratorNameAttribute, meta.stats.integrator);
    for (const auto& [name, value] : meta.integrator_settings)
      write_string_attribute(ctx, g.get(), "/integrator", name, value);
    const Handle s = create_group(ctx, g.get(), "stats", "/integrator/stats");
    for (const auto& [name, value] : meta.stats.counters)
      write_double_attribute(ctx, s.get(), "/integrator/stats", name, value);
    write_string_attribute(ctx, s.get(), "/integrator/stats", kOrderAttribute, order_string(meta.stats.counters));
    if (!meta.resume.empty()) {
      const Handle r = create_group(ctx, g.get(), "resume", "/integrator/resume");
      for (const auto& [name, value] : meta.resume.numbers)
        write_double_attribute(ctx, r.get(), "/integrator/resume", name, value);
      write_string_attribute(ctx, r.get(), "/integrator/resume", kOrderAttribute, order_string(meta.resume.numbers));
      write_array(ctx, r.get(), "data", "/integrator/resume/data", {meta.resume.data.size()}, H5T_IEEE_F64LE,
                  H5T_NATIVE_DOUBLE, meta.resume.data.data());
    }
  }
}

/// fsync a file or directory; false (errno set) on failure.
bool sync_path(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) return false;
  const bool ok = ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  errno = saved;
  return ok;
}

/// The whole file as bytes: written by HDF5's core driver into memory only (no backing store).
std::vector<char> file_image(const FileContext& ctx, const Bed& bed, const StateFileMeta& meta) {
  if (const std::string problem = bed_problem(bed); !problem.empty())
    ctx.fail("cannot write an inconsistent bed: ", problem);
  if (const std::string problem = meta_problem(meta); !problem.empty()) ctx.fail("cannot write: ", problem);
  const QuietHdf5Errors quiet;
  const Handle fapl = own(ctx, H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "H5Pcreate(H5P_FILE_ACCESS) failed");
  ctx.check(H5Pset_fapl_core(fapl.get(), std::size_t{1} << 20, 0), "H5Pset_fapl_core failed");
  Handle file = own(ctx, H5Fcreate("in-memory", H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose,
                    "cannot create the file in memory");
  write_contents(ctx, file.get(), bed, meta);
  ctx.check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush the file in memory");
  const ssize_t size = H5Fget_file_image(file.get(), nullptr, 0);
  if (size < 0) ctx.fail_hdf5("cannot get the file image");
  std::vector<char> image(static_cast<std::size_t>(size));
  if (H5Fget_file_image(file.get(), image.data(), image.size()) != size) ctx.fail_hdf5("cannot get the file image");
  if (file.close() < 0) ctx.fail_hdf5("cannot close the file in memory");
  return image;
}

/// `bytes` to a new file `tmp`, every call checked, data on disk (fsync) before returning.
void write_bytes(const FileContext& ctx, const std::string& tmp, const std::vector<char>& bytes) {
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) ctx.fail("cannot create '", tmp, "': ", write_error_text(errno));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      ::close(fd);
      ctx.fail("cannot write '", tmp, "' (", bytes.size(), " bytes): ", write_error_text(err));
    }
    done += static_cast<std::size_t>(n);
  }
  // data on disk before the rename makes it visible, so a crash leaves the old file or the new one
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    ctx.fail("cannot fsync '", tmp, "': ", write_error_text(err));
  }
  if (::close(fd) != 0) ctx.fail("cannot close '", tmp, "': ", write_error_text(errno));
}

}  // namespace state_file_detail

using namespace state_file_detail;
namespace fs = std::filesystem;

std::size_t state_file_bytes(const Bed& bed, const StateFileMeta& meta) {
  const std::string path = "<size estimate>";
  return file_image(FileContext(path), bed, meta).size();
}

void write_state_file(const std::string& path, const Bed& bed, const StateFileMeta& meta) {
  const FileContext ctx(path);
  // everything is validated and built before the file system is touched
  const std::vector<char> image = file_image(ctx, bed, meta);

  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) ctx.fail("cannot create directory '", parent.string(), "': ", ec.message());
  }

  const std::string tmp = path + ".tmp";
  try {
    write_bytes(ctx, tmp, image);
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
      ctx.fail("cannot rename '", tmp, "' to '", path, "': ", std::strerror(errno));
  } catch (...) {
    // never remove something that is not our tmp file (e.g. a directory of that name)
    std::error_code ec;
    if (fs::is_regular_file(fs::symlink_status(tmp, ec))) fs::remove(tmp, ec);
    throw;
  }
  // persist the rename itself; best effort, the new file is complete either way
  sync_path(parent.empty() ? std::string(".") : parent.string(), true);
}

}  // namespace dem
