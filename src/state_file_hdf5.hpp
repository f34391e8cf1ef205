// state_file_hdf5.hpp — what the state-file writer (state_file_write.cpp) and reader (state_file_read.cpp)
// share: HDF5 handles and errors, names, and the consistency checks (state_file_check.cpp). Internal to src/.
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
#pragma once

#include <hdf5.h>

#include <algorithm>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "errors.hpp"
#include "state_file.hpp"

namespace dem::state_file_detail {

inline constexpr const char* kFormatName = "demark-state";
inline constexpr int kFormatVersion = 2;  // 2: datasets chunked with Fletcher32 checksums; 1 (contiguous) is still read
inline constexpr const char* kOrderAttribute = "order";          // in /parameters and /integrator/stats
inline constexpr const char* kIntegratorNameAttribute = "name";  // on /integrator

// ---- errors

inline herr_t keep_innermost_error(unsigned n, const H5E_error2_t* err, void* data) noexcept {
  if (n != 0 || err == nullptr || err->desc == nullptr) return 0;
  try {
    *static_cast<std::string*>(data) = err->desc;
  } catch (...) {
    return -1;
  }
  return 0;
}

/// Description of the innermost error on HDF5's default error stack, "" if there is none.
inline std::string hdf5_error_detail() {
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
inline Handle own(const FileContext& ctx, hid_t id, Handle::Closer closer, const Args&... what) {
  if (id < 0) ctx.fail_hdf5(what...);
  return Handle(id, closer);
}

/// Releases memory HDF5 allocated for a variable-length string.
struct Hdf5Free {
  void operator()(char* p) const noexcept { H5free_memory(p); }
};

// ---- small helpers

inline std::string attribute_label(const std::string& loc_path, const std::string& name) {
  return "attribute '" + name + "' on " + loc_path;
}

inline std::string shape_string(const std::vector<hsize_t>& shape) {
  if (shape.empty()) return "scalar";
  std::string s;
  for (std::size_t k = 0; k < shape.size(); ++k) s += (k ? "x" : "") + std::to_string(shape[k]);
  return s;
}

inline std::string key_string(const PairKey& key) {
  return "(" + std::to_string(key.first) + ", " + std::to_string(key.second) + ")";
}

inline std::vector<std::string> split_lines(const std::string& s) {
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
inline std::optional<std::string> first_duplicate(std::vector<std::string> names) {
  std::sort(names.begin(), names.end());
  const auto it = std::adjacent_find(names.begin(), names.end());
  if (it == names.end()) return std::nullopt;
  return *it;
}

inline Handle utf8_string_type(const FileContext& ctx) {
  Handle type = own(ctx, H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy(H5T_C_S1) failed");
  ctx.check(H5Tset_size(type.get(), H5T_VARIABLE), "H5Tset_size(H5T_VARIABLE) failed");
  ctx.check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset(UTF8) failed");
  return type;
}

inline Handle scalar_space(const FileContext& ctx) {
  return own(ctx, H5Screate(H5S_SCALAR), H5Sclose, "H5Screate(H5S_SCALAR) failed");
}


// ---- writing (state_file_write.cpp; also used by snapshot_file.cpp)

/// A group whose attributes remember their creation order.
Handle create_group(const FileContext& ctx, hid_t loc, const char* name, const std::string& path);
void write_string_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                            const std::string& value);
void write_double_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                            double value);
void write_int_attribute(const FileContext& ctx, hid_t loc, const std::string& loc_path, const std::string& name,
                         int value);
/// A chunked, checksummed dataset of the given shape (row-major); `data` holds product(shape) elements.
void write_array(const FileContext& ctx, hid_t group, const char* name, const std::string& path,
                 const std::vector<hsize_t>& shape, hid_t file_type, hid_t mem_type, const void* data);
/// fsync a file or directory; false (errno set) on failure.
bool sync_path(const std::string& path, bool directory);

/// Why `bed` cannot be stored (or was read inconsistent), or "" if it is consistent.
std::string bed_problem(const Bed& bed);
/// Why `meta` cannot be stored, or "" if it can.
std::string meta_problem(const StateFileMeta& meta);

}  // namespace dem::state_file_detail
