// state_file.cpp — HDF5 state files: writer and validating reader for the layout in state_file.hpp.
//
// Conventions:
// - Eigen stores x, v, w and ζ column-major as dim × N, i.e. grain after grain. That memory is exactly an
//   N × dim row-major array, so the buffers go to HDF5 without copies and h5py shows one row per grain.
// - Doubles are stored as IEEE F64LE and integers as fixed-width little-endian types. On a little-endian
//   host the file and memory types coincide, HDF5 converts nothing and a round trip is bit for bit
//   (−0 and subnormals included).
// - Format 2 (written): every non-empty dataset except /config is chunked with a Fletcher32 checksum, so a
//   corrupted data byte fails the read. Format 1 (contiguous, no checksums) is still read.
// - Values are validated on write and on read by the config's rules (finite; radius, mass, inertia > 0;
//   species and fixed 0 or 1; ids >= 0; contact keys name existing grains); a message names the dataset
//   and index of the first bad value, so a damaged file never starts a run and a blow-up is never saved.
// - Strings are variable-length UTF-8 (h5py reads them as str). Such strings cannot hold NUL bytes, so the
//   writer rejects those instead of truncating them silently. The reader also accepts fixed-length strings.
// - Name order: /parameters and /integrator/stats hold an "order" attribute (names separated by '\n') that
//   the reader follows. The settings on /integrator keep their order through HDF5 attribute creation-order
//   tracking. The reserved names ("order" in those two groups, "name" on /integrator) are rejected on write.
// - Every hid_t is owned by a Handle, so error paths leak nothing. HDF5's automatic error printing is
//   switched off for the duration of a call (and restored afterwards), and each failure becomes a
//   FileError that names the path and adds HDF5's innermost error description.
// - Atomic write: validate everything, write <path>.tmp, flush, close, fsync, rename over <path>, fsync
//   the directory. On failure <path>.tmp is removed and <path> is not touched.
#include "state_file.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <new>
#include <optional>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "errors.hpp"

namespace dem {
namespace {

namespace fs = std::filesystem;

constexpr const char* kFormatName = "demark-state";
constexpr int kFormatVersion = 2;     // 2: datasets chunked with Fletcher32 checksums; 1 (contiguous) is still read
constexpr const char* kOrderAttribute = "order";     // in /parameters and /integrator/stats
constexpr const char* kIntegratorNameAttribute = "name";  // on /integrator

// ---- errors

herr_t keep_innermost_error(unsigned n, const H5E_error2_t* err, void* data) noexcept {
  if (n != 0 || err == nullptr || err->desc == nullptr) return 0;
  try {
    *static_cast<std::string*>(data) = err->desc;
  } catch (...) {
    return -1;
  }
  return 0;
}

/// Description of the innermost error on HDF5's default error stack, "" if there is none.
std::string hdf5_error_detail() {
  std::string detail;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, keep_innermost_error, &detail);
  return detail;
}

/// Names the file in every error message: "state file '<path>': <what>".
class FileContext {
 public:
  explicit FileContext(const std::string& path) : path_(path) {}

  template <typename... Args>
  [[noreturn]] void fail(const Args&... args) const {
    throw FileError(error_message("state file '", path_, "': ", args...));
  }
  /// As fail(), for a failed HDF5 call: appends HDF5's own explanation.
  template <typename... Args>
  [[noreturn]] void fail_hdf5(const Args&... args) const {
    const std::string detail = hdf5_error_detail();
    if (detail.empty()) fail(args...);
    fail(args..., " (HDF5: ", detail, ")");
  }
  /// Throws if an HDF5 call returned a negative status.
  template <typename... Args>
  void check(herr_t status, const Args&... args) const {
    if (status < 0) fail_hdf5(args...);
  }

 private:
  const std::string& path_;
};

/// Switches HDF5's automatic error printing off for its lifetime and restores the previous handler.
class QuietHdf5Errors {
 public:
  QuietHdf5Errors() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5Errors() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietHdf5Errors(const QuietHdf5Errors&) = delete;
  QuietHdf5Errors& operator=(const QuietHdf5Errors&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// ---- RAII for hid_t

/// Owns one HDF5 identifier and closes it with the matching H5?close. Non-copyable, movable.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);

  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, H5I_INVALID_HID)), closer_(other.closer_) {}
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      close();
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
      closer_ = other.closer_;
    }
    return *this;
  }
  ~Handle() { close(); }

  hid_t get() const { return id_; }
  /// Close now and return the status: H5Fclose is where buffered data reaches the file, so it is checked.
  herr_t close() {
    const herr_t status = id_ >= 0 ? closer_(id_) : 0;
    id_ = H5I_INVALID_HID;
    return status;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

template <typename... Args>
Handle own(const FileContext& ctx, hid_t id, Handle::Closer closer, const Args&... what) {
  if (id < 0) ctx.fail_hdf5(what...);
  return Handle(id, closer);
}

/// Releases memory HDF5 allocated for a variable-length string.
struct Hdf5Free {
  void operator()(char* p) const noexcept { H5free_memory(p); }
};

// ---- small helpers

std::string attribute_label(const std::string& loc_path, const std::string& name) {
  return "attribute '" + name + "' on " + loc_path;
}

std::string shape_string(const std::vector<hsize_t>& shape) {
  if (shape.empty()) return "scalar";
  std::string s;
  for (std::size_t k = 0; k < shape.size(); ++k) s += (k ? "x" : "") + std::to_string(shape[k]);
  return s;
}

std::string key_string(const PairKey& key) {
  return "(" + std::to_string(key.first) + ", " + std::to_string(key.second) + ")";
}

std::vector<std::string> split_lines(const std::string& s) {
  std::vector<std::string> out;
  if (s.empty()) return out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = s.find('\n', start);
    out.push_back(s.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) return out;
    start = end + 1;
  }
}

/// A name that occurs more than once, if any.
std::optional<std::string> first_duplicate(std::vector<std::string> names) {
  std::sort(names.begin(), names.end());
  const auto it = std::adjacent_find(names.begin(), names.end());
  if (it == names.end()) return std::nullopt;
  return *it;
}

// ---- consistency of a Bed (checked before writing and after reading)

std::string matrix_problem(const char* name, const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols,
                           const char* meaning) {
  // an empty matrix of any row count stands for "no columns" (a default-constructed MatrixXd is 0 × 0)
  if (cols == 0 && m.size() == 0) return {};
  if (m.rows() == rows && m.cols() == cols) return {};
  return error_message(name, " is ", m.rows(), "x", m.cols(), ", expected ", rows, "x", cols, " (", meaning, ")");
}

/// The first value outside the rules every bed obeys (the config's ranges), named by dataset and index, or "".
/// Shapes are checked before this runs.
std::string value_problem(const Bed& bed) {
  if (!std::isfinite(bed.time)) return error_message("time = ", bed.time, ": must be finite");
  const Eigen::Index n = bed.n_grains();
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (bed.grain_id[k] < 0) return error_message("/grains/id[", i, "] = ", bed.grain_id[k], ": must be >= 0");
    if (bed.species[k] != 0 && bed.species[k] != 1)
      return error_message("/grains/species[", i, "] = ", bed.species[k], ": must be 0 (small) or 1 (large)");
    if (bed.fixed[k] > 1) return error_message("/grains/fixed[", i, "] = ", int{bed.fixed[k]}, ": must be 0 or 1");
    for (const auto& [name, vec] : {std::pair<const char*, const Eigen::VectorXd*>{"radius", &bed.radius},
                                    {"mass", &bed.mass}, {"inertia", &bed.inertia}})
      if (!(std::isfinite((*vec)[i]) && (*vec)[i] > 0))
        return error_message("/grains/", name, "[", i, "] = ", (*vec)[i], ": must be finite and > 0");
  }
  for (const auto& [name, m] : {std::pair<const char*, const Eigen::MatrixXd*>{"/grains/x", &bed.x},
                                {"/grains/v", &bed.v}, {"/grains/w", &bed.w}, {"/contacts/xi", &bed.contacts.xi}})
    for (Eigen::Index j = 0; j < m->cols(); ++j)  // column j is row j of the dataset
      for (Eigen::Index a = 0; a < m->rows(); ++a)
        if (!std::isfinite((*m)(a, j))) return error_message(name, "[", j, ", ", a, "] = ", (*m)(a, j), ": must be finite");
  return {};
}

/// Why `bed` is not a consistent bed, or "" if it is.
std::string bed_problem(const Bed& bed) {
  if (bed.dim != 2 && bed.dim != 3) return error_message("dim = ", bed.dim, ", expected 2 or 3");
  const Eigen::Index n = bed.n_grains();
  const auto n_size = static_cast<std::size_t>(n);
  if (bed.grain_id.size() != n_size) return error_message("grain_id has ", bed.grain_id.size(), " entries, radius ", n);
  if (bed.species.size() != n_size) return error_message("species has ", bed.species.size(), " entries, radius ", n);
  if (bed.fixed.size() != n_size) return error_message("fixed has ", bed.fixed.size(), " entries, radius ", n);
  if (bed.mass.size() != n) return error_message("mass has ", bed.mass.size(), " entries, radius ", n);
  if (bed.inertia.size() != n) return error_message("inertia has ", bed.inertia.size(), " entries, radius ", n);
  for (const auto& problem : {matrix_problem("x", bed.x, bed.dim, n, "dim x n_grains"),
                              matrix_problem("v", bed.v, bed.dim, n, "dim x n_grains"),
                              matrix_problem("w", bed.w, bed.spin_dim(), n, "spin_dim x n_grains"),
                              matrix_problem("contacts.xi", bed.contacts.xi, bed.dim, bed.contacts.size(),
                                             "dim x n_contacts")})
    if (!problem.empty()) return problem;
  if (std::string problem = value_problem(bed); !problem.empty()) return problem;

  // grain ids are unique (contact keys refer to them)
  std::vector<std::int64_t> ids = bed.grain_id;
  std::sort(ids.begin(), ids.end());
  if (const auto it = std::adjacent_find(ids.begin(), ids.end()); it != ids.end())
    return error_message("grain id ", *it, " occurs more than once");

  // contact keys are canonical and strictly increasing in PairKey's operator< order
  const auto& keys = bed.contacts.keys;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    if (!keys[k].is_plate() && !(keys[k].first < keys[k].second))
      return error_message("contact key ", k, " ", key_string(keys[k]), " is not canonical (first < second)");
    if (k > 0 && !(keys[k - 1] < keys[k]))
      return error_message("contact keys are not strictly sorted: key ", k, " ", key_string(keys[k]),
                           " follows ", key_string(keys[k - 1]));
    // a key names grains of this bed (second = -1 is the plate)
    const auto known = [&](std::int64_t id) { return std::binary_search(ids.begin(), ids.end(), id); };
    if (!known(keys[k].first) || (!keys[k].is_plate() && !known(keys[k].second)))
      return error_message("/contacts key ", k, " ", key_string(keys[k]), " names a grain id not in /grains/id");
  }
  return {};
}

/// Why a name cannot be stored as an ordered attribute name, or "".
std::string name_problem(const std::string& what, const std::string& name, const char* reserved, bool ordered) {
  if (name.empty()) return what + " has an empty name";
  if (name.find('\0') != std::string::npos) return what + " name contains a NUL byte";
  if (ordered && name.find('\n') != std::string::npos) return what + " '" + name + "' contains a newline";
  if (name == reserved) return what + " is named '" + name + "', which is reserved";
  return {};
}

/// Why `meta` cannot be stored, or "" if it can.
std::string meta_problem(const StateFileMeta& meta) {
  const auto has_nul = [](const std::string& s) { return s.find('\0') != std::string::npos; };
  if (has_nul(meta.code_version)) return "code_version contains a NUL byte";
  if (has_nul(meta.config_text)) return "config_text contains a NUL byte";
  if (has_nul(meta.stats.integrator)) return "stats.integrator contains a NUL byte";

  std::vector<std::string> names;
  for (const auto& [name, value] : meta.parameters) {
    if (auto p = name_problem("parameter", name, kOrderAttribute, true); !p.empty()) return p;
    names.push_back(name);
  }
  for (const auto& [name, text] : meta.parameter_texts) {
    if (auto p = name_problem("parameter", name, kOrderAttribute, true); !p.empty()) return p;
    if (has_nul(text)) return "parameter '" + name + "' has a value containing a NUL byte";
    names.push_back(name);
  }
  if (const auto dup = first_duplicate(names)) return "parameter '" + *dup + "' occurs more than once";

  names.clear();
  for (const auto& [name, value] : meta.integrator_settings) {
    if (auto p = name_problem("integrator setting", name, kIntegratorNameAttribute, false); !p.empty()) return p;
    if (has_nul(value)) return "integrator setting '" + name + "' has a value containing a NUL byte";
    names.push_back(name);
  }
  if (const auto dup = first_duplicate(names)) return "integrator setting '" + *dup + "' occurs more than once";

  names.clear();
  for (const auto& [name, value] : meta.stats.counters) {
    if (auto p = name_problem("stats counter", name, kOrderAttribute, true); !p.empty()) return p;
    names.push_back(name);
  }
  if (const auto dup = first_duplicate(names)) return "stats counter '" + *dup + "' occurs more than once";
  return {};
}

// ---- writing

Handle utf8_string_type(const FileContext& ctx) {
  Handle type = own(ctx, H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy(H5T_C_S1) failed");
  ctx.check(H5Tset_size(type.get(), H5T_VARIABLE), "H5Tset_size(H5T_VARIABLE) failed");
  ctx.check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset(UTF8) failed");
  return type;
}

Handle scalar_space(const FileContext& ctx) {
  return own(ctx, H5Screate(H5S_SCALAR), H5Sclose, "H5Screate(H5S_SCALAR) failed");
}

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
  }

  {  // contacts: M from /contacts/first
    const Handle g = open_group(ctx, file, "contacts", "/contacts");
    const hsize_t m = dataset_length(ctx, g.get(), "first", "/contacts/first");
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
  }

  // shapes are right by now; this catches unsorted or non-canonical keys and repeated ids
  if (const std::string problem = bed_problem(bed); !problem.empty()) ctx.fail("inconsistent bed: ", problem);
  return bed;
}

}  // namespace

void write_state_file(const std::string& path, const Bed& bed, const StateFileMeta& meta) {
  const FileContext ctx(path);

  // validate everything before touching the file system
  if (const std::string problem = bed_problem(bed); !problem.empty())
    ctx.fail("cannot write an inconsistent bed: ", problem);
  if (const std::string problem = meta_problem(meta); !problem.empty()) ctx.fail("cannot write: ", problem);

  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) ctx.fail("cannot create directory '", parent.string(), "': ", ec.message());
  }

  const std::string tmp = path + ".tmp";
  const QuietHdf5Errors quiet;
  try {
    Handle file = own(ctx, H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose,
                      "cannot create '", tmp, "'");
    write_contents(ctx, file.get(), bed, meta);
    ctx.check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "cannot flush '", tmp, "'");
    if (file.close() < 0) ctx.fail_hdf5("cannot close '", tmp, "'");
    // data on disk before the rename makes it visible, so a crash leaves the old file or the new one
    if (!sync_path(tmp, false)) ctx.fail("cannot fsync '", tmp, "': ", std::strerror(errno));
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
