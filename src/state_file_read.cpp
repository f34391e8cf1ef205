// state_file_read.cpp — the validating state-file reader (layout in state_file.hpp, conventions in
// state_file_hdf5.hpp): formats 1 and 2, every value checked, messages name the dataset and index.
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
namespace {

using namespace state_file_detail;
namespace fs = std::filesystem;

// ---- reading

herr_t collect_attribute_name(hid_t, const char* name, const H5A_info_t*, void* data) noexcept {
  try {
    static_cast<std::vector<std::string>*>(data)->emplace_back(name);
  } catch (...) {
    return -1;
  }
  return 0;
}

/// Attribute names of `loc`, in creation order if the file tracks it, else in name order.
std::vector<std::string> attribute_names(const FileContext& ctx, hid_t loc, const std::string& loc_path) {
  std::vector<std::string> names;
  hsize_t idx = 0;
  if (H5Aiterate2(loc, H5_INDEX_CRT_ORDER, H5_ITER_INC, &idx, collect_attribute_name, &names) >= 0) return names;
  names.clear();
  idx = 0;
  ctx.check(H5Aiterate2(loc, H5_INDEX_NAME, H5_ITER_INC, &idx, collect_attribute_name, &names),
            "cannot list the attributes of ", loc_path);
  return names;
}

void require_link(const FileContext& ctx, hid_t loc, const char* name, const std::string& path, const char* kind) {
  const htri_t exists = H5Lexists(loc, name, H5P_DEFAULT);
  if (exists < 0) ctx.fail_hdf5("cannot look up ", path);
  if (exists == 0) ctx.fail("missing ", kind, " ", path);
}

bool has_link(const FileContext& ctx, hid_t loc, const char* name, const std::string& path) {
  const htri_t exists = H5Lexists(loc, name, H5P_DEFAULT);
  if (exists < 0) ctx.fail_hdf5("cannot look up ", path);
  return exists > 0;
}

Handle open_group(const FileContext& ctx, hid_t loc, const char* name, const std::string& path) {
  require_link(ctx, loc, name, path, "group");
  return own(ctx, H5Gopen2(loc, name, H5P_DEFAULT), H5Gclose, path, " is not a group");
}

Handle open_dataset(const FileContext& ctx, hid_t loc, const char* name, const std::string& path) {
  require_link(ctx, loc, name, path, "dataset");
  return own(ctx, H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose, path, " is not a dataset");
}

Handle open_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name) {
  const std::string label = attribute_label(loc_path, name);
  const htri_t exists = H5Aexists(loc, name.c_str());
  if (exists < 0) ctx.fail_hdf5("cannot look up ", label);
  if (exists == 0) ctx.fail("missing ", label);
  return own(ctx, H5Aopen(loc, name.c_str(), H5P_DEFAULT), H5Aclose, "cannot open ", label);
}

/// Shape of a dataspace: {} for scalar, the dims for simple; a null dataspace is reported as unreadable.
std::vector<hsize_t> space_shape(const FileContext& ctx, hid_t space, const std::string& label) {
  const H5S_class_t cls = H5Sget_simple_extent_type(space);
  if (cls == H5S_SCALAR) return {};
  if (cls != H5S_SIMPLE) ctx.fail(label, " has a null or unknown dataspace");
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) ctx.fail_hdf5("cannot get the rank of ", label);
  std::vector<hsize_t> shape(static_cast<std::size_t>(rank));
  if (H5Sget_simple_extent_dims(space, shape.data(), nullptr) < 0) ctx.fail_hdf5("cannot get the shape of ", label);
  return shape;
}

/// A string stored in a scalar attribute or dataset, variable or fixed length.
std::string read_string(const FileContext& ctx, hid_t obj, bool is_attribute, const std::string& label) {
  const Handle file_type = own(ctx, is_attribute ? H5Aget_type(obj) : H5Dget_type(obj), H5Tclose,
                               "cannot get the type of ", label);
  if (H5Tget_class(file_type.get()) != H5T_STRING) ctx.fail(label, " is not a string");
  {
    const Handle space = own(ctx, is_attribute ? H5Aget_space(obj) : H5Dget_space(obj), H5Sclose,
                             "cannot get the dataspace of ", label);
    if (H5Sget_simple_extent_npoints(space.get()) != 1) ctx.fail(label, " is not a single string");
  }
  const auto read = [&](hid_t mem_type, void* buf) {
    const herr_t status = is_attribute ? H5Aread(obj, mem_type, buf)
                                       : H5Dread(obj, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
    ctx.check(status, "cannot read ", label);
  };

  const Handle mem_type = own(ctx, H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy(H5T_C_S1) failed");
  ctx.check(H5Tset_cset(mem_type.get(), H5Tget_cset(file_type.get())), "H5Tset_cset failed");
  const htri_t is_variable = H5Tis_variable_str(file_type.get());
  if (is_variable < 0) ctx.fail_hdf5("cannot inspect the string type of ", label);
  if (is_variable) {
    ctx.check(H5Tset_size(mem_type.get(), H5T_VARIABLE), "H5Tset_size(H5T_VARIABLE) failed");
    char* raw = nullptr;
    read(mem_type.get(), &raw);
    const std::unique_ptr<char, Hdf5Free> owned(raw);
    return raw ? std::string(raw) : std::string();
  }
  const std::size_t size = H5Tget_size(file_type.get());
  if (size == 0) ctx.fail_hdf5("cannot get the string size of ", label);
  const H5T_str_t pad = H5Tget_strpad(file_type.get());
  ctx.check(H5Tset_size(mem_type.get(), size), "H5Tset_size failed");
  ctx.check(H5Tset_strpad(mem_type.get(), pad), "H5Tset_strpad failed");
  std::string buf(size, '\0');
  read(mem_type.get(), buf.data());
  if (pad == H5T_STR_SPACEPAD) {
    buf.erase(buf.find_last_not_of(' ') + 1);
  } else if (const std::size_t nul = buf.find('\0'); nul != std::string::npos) {
    buf.erase(nul);
  }
  return buf;
}

std::string read_string_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path,
                                  const std::string& name) {
  const Handle attr = open_attribute(ctx, loc, loc_path, name);
  return read_string(ctx, attr.get(), true, attribute_label(loc_path, name));
}

/// A scalar numeric attribute read as `mem_type`; integer_only rejects floating-point storage.
void read_numeric_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                            bool integer_only, hid_t mem_type, void* value) {
  const std::string label = attribute_label(loc_path, name);
  const Handle attr = open_attribute(ctx, loc, loc_path, name);
  {
    const Handle type = own(ctx, H5Aget_type(attr.get()), H5Tclose, "cannot get the type of ", label);
    const H5T_class_t cls = H5Tget_class(type.get());
    if (cls != H5T_INTEGER && (integer_only || cls != H5T_FLOAT))
      ctx.fail(label, integer_only ? " is not an integer" : " is not a number");
    const Handle space = own(ctx, H5Aget_space(attr.get()), H5Sclose, "cannot get the dataspace of ", label);
    if (H5Sget_simple_extent_npoints(space.get()) != 1) ctx.fail(label, " is not a single value");
  }
  ctx.check(H5Aread(attr.get(), mem_type, value), "cannot read ", label);
}

double read_double_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name) {
  double value = 0.0;
  read_numeric_attribute(ctx, loc, loc_path, name, false, H5T_NATIVE_DOUBLE, &value);
  return value;
}

long long read_int_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name) {
  long long value = 0;
  read_numeric_attribute(ctx, loc, loc_path, name, true, H5T_NATIVE_LLONG, &value);
  return value;
}

/// Shape of dataset loc/name (its path is `path`).
std::vector<hsize_t> dataset_shape(const FileContext& ctx, hid_t loc, const char* name, const std::string& path) {
  const Handle ds = open_dataset(ctx, loc, name, path);
  const Handle space = own(ctx, H5Dget_space(ds.get()), H5Sclose, "cannot get the dataspace of ", path);
  return space_shape(ctx, space.get(), path);
}

/// Length of the one-dimensional dataset loc/name.
hsize_t dataset_length(const FileContext& ctx, hid_t loc, const char* name, const std::string& path) {
  const std::vector<hsize_t> shape = dataset_shape(ctx, loc, name, path);
  if (shape.size() != 1) ctx.fail(path, " has shape ", shape_string(shape), ", expected one dimension");
  return shape[0];
}

/// Read dataset loc/name of exactly `expected` shape and storage class `cls` into `out` as `mem_type`.
void read_array(const FileContext& ctx, hid_t loc, const char* name, const std::string& path,
                const std::vector<hsize_t>& expected, H5T_class_t cls, hid_t mem_type, void* out) {
  const Handle ds = open_dataset(ctx, loc, name, path);
  {
    const Handle space = own(ctx, H5Dget_space(ds.get()), H5Sclose, "cannot get the dataspace of ", path);
    const std::vector<hsize_t> shape = space_shape(ctx, space.get(), path);
    if (shape != expected)
      ctx.fail(path, " has shape ", shape_string(shape), ", expected ", shape_string(expected));
    const Handle type = own(ctx, H5Dget_type(ds.get()), H5Tclose, "cannot get the type of ", path);
    if (H5Tget_class(type.get()) != cls)
      ctx.fail(path, " has the wrong element type, expected ", cls == H5T_FLOAT ? "floating point" : "integer");
  }
  hsize_t n = 1;
  for (const hsize_t d : expected) n *= d;
  if (n > 0) ctx.check(H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out), "cannot read ", path);
}

/// A dataset's declared shape must be `expected` and its data must be in the file before anything is allocated
/// for it: a damaged or crafted file can declare 2^33 rows with nothing stored (chunks never written read as
/// fill values), and reading it would allocate 64 GB first. Uncompressed data needs its full size in the file;
/// compressed data (files written by other tools) at most 1024 times its stored size.
void check_declared(const FileContext& ctx, hid_t loc, const char* name, const std::string& path,
                    const std::vector<hsize_t>& expected, std::size_t element_bytes) {
  const Handle ds = open_dataset(ctx, loc, name, path);
  const Handle space = own(ctx, H5Dget_space(ds.get()), H5Sclose, "cannot get the dataspace of ", path);
  const std::vector<hsize_t> shape = space_shape(ctx, space.get(), path);
  if (shape != expected) ctx.fail(path, " has shape ", shape_string(shape), ", expected ", shape_string(expected));
  double declared = static_cast<double>(element_bytes);
  for (const hsize_t d : shape) declared *= static_cast<double>(d);
  if (declared == 0) return;
  const Handle dcpl = own(ctx, H5Dget_create_plist(ds.get()), H5Pclose, "cannot get the properties of ", path);
  bool compressed = false;
  const int n_filters = H5Pget_nfilters(dcpl.get());
  for (int k = 0; k < n_filters; ++k) {
    unsigned flags = 0;
    std::size_t n_values = 0;
    const H5Z_filter_t f = H5Pget_filter2(dcpl.get(), static_cast<unsigned>(k), &flags, &n_values, nullptr, 0,
                                          nullptr, nullptr);
    compressed = compressed || (f != H5Z_FILTER_FLETCHER32 && f >= 0);
  }
  const auto stored = static_cast<double>(H5Dget_storage_size(ds.get()));
  if (compressed ? declared > 1024 * stored : declared > stored)
    ctx.fail(path, " declares shape ", shape_string(shape), " (", declared, " bytes) but the file holds ", stored,
             " bytes of it (truncated or damaged file)");
}

/// Whether attribute loc/name holds a string (else it must be a number).
bool is_string_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name) {
  const Handle attr = open_attribute(ctx, loc, loc_path, name);
  const Handle type = own(ctx, H5Aget_type(attr.get()), H5Tclose, "cannot get the type of ",
                          attribute_label(loc_path, name));
  return H5Tget_class(type.get()) == H5T_STRING;
}

/// The attributes of a group, in the order its "order" attribute lists them: numbers into `numbers`,
/// strings into `texts` (nullptr: every attribute must be a number).
void read_ordered_attributes(const FileContext& ctx, hid_t group, const std::string& path,
                             std::vector<std::pair<std::string, double>>* numbers,
                             std::vector<std::pair<std::string, std::string>>* texts) {
  const std::vector<std::string> order = split_lines(read_string_attribute(ctx, group, path, kOrderAttribute));
  if (const auto dup = first_duplicate(order))
    ctx.fail(attribute_label(path, kOrderAttribute), " lists '", *dup, "' twice");
  for (const auto& name : attribute_names(ctx, group, path))
    if (name != kOrderAttribute && std::find(order.begin(), order.end(), name) == order.end())
      ctx.fail(attribute_label(path, name), " is not listed in its 'order' attribute");
  numbers->clear();
  if (texts) texts->clear();
  for (const auto& name : order) {
    if (texts && is_string_attribute(ctx, group, path, name))
      texts->emplace_back(name, read_string_attribute(ctx, group, path, name));
    else
      numbers->emplace_back(name, read_double_attribute(ctx, group, path, name));
  }
}

Bed read_contents(const FileContext& ctx, hid_t file, StateFileMeta& meta) {
  Bed bed;

  // identity first: anything else is "not a demark state file"
  const htri_t has_format = H5Aexists(file, "format");
  if (has_format < 0) ctx.fail_hdf5("cannot look up attribute 'format' on /");
  if (has_format == 0) ctx.fail("not a demark state file (no attribute 'format' on /)");
  if (const std::string format = read_string_attribute(ctx, file, "/", "format"); format != kFormatName)
    ctx.fail("not a demark state file (format = '", format, "', expected '", kFormatName, "')");
  if (const long long version = read_int_attribute(ctx, file, "/", "format_version");
      version != 1 && version != kFormatVersion)
    ctx.fail("not a demark state file of a supported version (format_version = ", version, ", expected 1 or ",
             kFormatVersion, ")");

  // root attributes
  const long long dim = read_int_attribute(ctx, file, "/", "dim");
  if (dim != 2 && dim != 3) ctx.fail(attribute_label("/", "dim"), " = ", dim, ", expected 2 or 3");
  bed.dim = static_cast<int>(dim);
  bed.time = read_double_attribute(ctx, file, "/", "time");
  meta.code_version = read_string_attribute(ctx, file, "/", "code_version");
  meta.plate_height = read_double_attribute(ctx, file, "/", "plate_height");
  meta.plate_velocity = read_double_attribute(ctx, file, "/", "plate_velocity");
  if (!std::isfinite(meta.plate_height) || !std::isfinite(meta.plate_velocity))
    ctx.fail("attribute 'plate_height' or 'plate_velocity' on / is not finite");

  {  // config text
    const Handle ds = open_dataset(ctx, file, "config", "/config");
    meta.config_text = read_string(ctx, ds.get(), false, "/config");
  }

  {  // parameters
    const Handle g = open_group(ctx, file, "parameters", "/parameters");
    read_ordered_attributes(ctx, g.get(), "/parameters", &meta.parameters, &meta.parameter_texts);
  }

  {  // grains: N from /grains/id, every other array must agree
    const Handle g = open_group(ctx, file, "grains", "/grains");
    const hsize_t n = dataset_length(ctx, g.get(), "id", "/grains/id");
    const auto n_index = static_cast<Eigen::Index>(n);
    const auto dim_h = static_cast<hsize_t>(bed.dim);
    const auto spin_h = static_cast<hsize_t>(bed.spin_dim());
    // every array's declared shape and stored size before any of them is allocated
    for (const char* name : {"id", "species", "fixed", "radius", "mass", "inertia", "x", "v", "w", "surface"}) {
      const bool vector = name[0] == 'x' || name[0] == 'v' || name[0] == 'w';
      const std::string path = std::string("/grains/") + name;
      if (std::string(name) == "surface" && !has_link(ctx, g.get(), name, path)) continue;
      const std::vector<hsize_t> shape = vector ? std::vector<hsize_t>{n, name[0] == 'w' ? spin_h : dim_h}
                                                : std::vector<hsize_t>{n};
      const std::size_t bytes = std::string(name) == "fixed" || std::string(name) == "surface" ? 1
                                : std::string(name) == "species"                               ? 4
                                                                                               : 8;
      check_declared(ctx, g.get(), name, path, shape, bytes);
    }
    bed.grain_id.resize(n);
    bed.species.resize(n);
    bed.fixed.resize(n);
    bed.radius.resize(n_index);
    bed.mass.resize(n_index);
    bed.inertia.resize(n_index);
    bed.x.resize(bed.dim, n_index);
    bed.v.resize(bed.dim, n_index);
    bed.w.resize(bed.spin_dim(), n_index);
    read_array(ctx, g.get(), "id", "/grains/id", {n}, H5T_INTEGER, H5T_NATIVE_INT64, bed.grain_id.data());
    read_array(ctx, g.get(), "species", "/grains/species", {n}, H5T_INTEGER, H5T_NATIVE_INT32, bed.species.data());
    read_array(ctx, g.get(), "fixed", "/grains/fixed", {n}, H5T_INTEGER, H5T_NATIVE_UINT8, bed.fixed.data());
    read_array(ctx, g.get(), "radius", "/grains/radius", {n}, H5T_FLOAT, H5T_NATIVE_DOUBLE, bed.radius.data());
    read_array(ctx, g.get(), "mass", "/grains/mass", {n}, H5T_FLOAT, H5T_NATIVE_DOUBLE, bed.mass.data());
    read_array(ctx, g.get(), "inertia", "/grains/inertia", {n}, H5T_FLOAT, H5T_NATIVE_DOUBLE, bed.inertia.data());
    read_array(ctx, g.get(), "x", "/grains/x", {n, dim_h}, H5T_FLOAT, H5T_NATIVE_DOUBLE, bed.x.data());
    read_array(ctx, g.get(), "v", "/grains/v", {n, dim_h}, H5T_FLOAT, H5T_NATIVE_DOUBLE, bed.v.data());
    read_array(ctx, g.get(), "w", "/grains/w", {n, spin_h}, H5T_FLOAT, H5T_NATIVE_DOUBLE, bed.w.data());
    bed.surface.clear();
    if (has_link(ctx, g.get(), "surface", "/grains/surface")) {
      bed.surface.resize(n);
      read_array(ctx, g.get(), "surface", "/grains/surface", {n}, H5T_INTEGER, H5T_NATIVE_UINT8, bed.surface.data());
    }
  }

  meta.protocol.clear();
  if (has_link(ctx, file, "protocol", "/protocol")) {  // the bed's history, groups 000, 001, … in order
    const Handle g = open_group(ctx, file, "protocol", "/protocol");
    for (std::size_t k = 0;; ++k) {
      char name[32];
      std::snprintf(name, sizeof name, "%03zu", k);
      if (!has_link(ctx, g.get(), name, "/protocol/" + std::string(name))) break;
      const std::string path = std::string("/protocol/") + name;
      const Handle r = open_group(ctx, g.get(), name, path);
      std::vector<std::pair<std::string, double>> numbers;
      ProtocolRecord record;
      read_ordered_attributes(ctx, r.get(), path, &numbers, &record);
      if (!numbers.empty()) ctx.fail(attribute_label(path, numbers.front().first), " is not a string");
      meta.protocol.push_back(std::move(record));
    }
  }

  {  // contacts: M from /contacts/first
    const Handle g = open_group(ctx, file, "contacts", "/contacts");
    const hsize_t m = dataset_length(ctx, g.get(), "first", "/contacts/first");
    check_declared(ctx, g.get(), "first", "/contacts/first", {m}, 8);
    check_declared(ctx, g.get(), "second", "/contacts/second", {m}, 8);
    check_declared(ctx, g.get(), "xi", "/contacts/xi", {m, static_cast<hsize_t>(bed.dim)}, 8);
    std::vector<std::int64_t> first(m), second(m);
    bed.contacts.xi.resize(bed.dim, static_cast<Eigen::Index>(m));
    read_array(ctx, g.get(), "first", "/contacts/first", {m}, H5T_INTEGER, H5T_NATIVE_INT64, first.data());
    read_array(ctx, g.get(), "second", "/contacts/second", {m}, H5T_INTEGER, H5T_NATIVE_INT64, second.data());
    read_array(ctx, g.get(), "xi", "/contacts/xi", {m, static_cast<hsize_t>(bed.dim)}, H5T_FLOAT, H5T_NATIVE_DOUBLE,
               bed.contacts.xi.data());
    bed.contacts.keys.resize(m);
    for (std::size_t k = 0; k < m; ++k) bed.contacts.keys[k] = PairKey{first[k], second[k]};
  }

  {  // integrator name and settings (creation order), stats (order attribute)
    const Handle g = open_group(ctx, file, "integrator", "/integrator");
    meta.stats.integrator = read_string_attribute(ctx, g.get(), "/integrator", kIntegratorNameAttribute);
    meta.integrator_settings.clear();
    for (const auto& name : attribute_names(ctx, g.get(), "/integrator"))
      if (name != kIntegratorNameAttribute)
        meta.integrator_settings.emplace_back(name, read_string_attribute(ctx, g.get(), "/integrator", name));
    const Handle s = open_group(ctx, g.get(), "stats", "/integrator/stats");
    read_ordered_attributes(ctx, s.get(), "/integrator/stats", &meta.stats.counters, nullptr);
    meta.resume = {};
    if (has_link(ctx, g.get(), "resume", "/integrator/resume")) {  // checkpoints only
      const Handle r = open_group(ctx, g.get(), "resume", "/integrator/resume");
      read_ordered_attributes(ctx, r.get(), "/integrator/resume", &meta.resume.numbers, nullptr);
      const hsize_t k = dataset_length(ctx, r.get(), "data", "/integrator/resume/data");
      check_declared(ctx, r.get(), "data", "/integrator/resume/data", {k}, 8);
      meta.resume.data.resize(k);
      read_array(ctx, r.get(), "data", "/integrator/resume/data", {k}, H5T_FLOAT, H5T_NATIVE_DOUBLE,
                 meta.resume.data.data());
    }
  }

  // shapes are right by now; this catches unsorted or non-canonical keys and repeated ids
  if (const std::string problem = bed_problem(bed); !problem.empty()) ctx.fail("inconsistent bed: ", problem);
  return bed;
}

}  // namespace

Bed read_state_file(const std::string& path, StateFileMeta* meta) {
  const FileContext ctx(path);
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) ctx.fail("no such file");
  if (fs::is_directory(status)) ctx.fail("is a directory, not a file");

  const QuietHdf5Errors quiet;
#if H5_VERSION_GE(1, 12, 0)
  const htri_t is_hdf5 = H5Fis_accessible(path.c_str(), H5P_DEFAULT);
#else
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
#endif
  if (is_hdf5 == 0) ctx.fail("not an HDF5 file");
  if (is_hdf5 < 0) ctx.fail_hdf5("cannot be opened as an HDF5 file");

  try {
    const Handle file = own(ctx, H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose,
                            "cannot be opened as an HDF5 file (truncated or corrupt?)");
    StateFileMeta local;
    Bed bed = read_contents(ctx, file.get(), local);
    if (meta) *meta = std::move(local);
    return bed;
  } catch (const std::bad_alloc&) {
    ctx.fail("dataset sizes are too large to allocate (corrupt file?)");
  } catch (const std::length_error&) {
    ctx.fail("dataset sizes are too large to allocate (corrupt file?)");
  }
}

}  // namespace dem
