// cli_support.hpp — running `demark` as a child process (DEM_BINARY) for tests/app and the robustness corpus, and a
// snapshot of a directory (content hash and mtime of every file) to prove that a refused run changed nothing.
#pragma once

#include <boost/test/unit_test.hpp>

#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace robust {

namespace fs = std::filesystem;

/// A fresh directory under the system temp dir, removed with everything in it at scope exit.
class TempDir {
 public:
  TempDir() {
    static int counter = 0;
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("demark_robust_" + std::to_string(::getpid()) + "_" +
                                         std::to_string(counter++) + "_" + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, ec);
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

inline std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

struct Result {
  int status = -1;  ///< exit status (−1 if killed by a signal)
  std::string out, err;
};

/// Run `demark ARGS` (shell text) with stdout and stderr captured outside `dir` (so dir stays unchanged);
/// `prefix` is shell text put before the binary (e.g. "timeout -s TERM 1 ").
inline Result demark(const std::string& args, const std::string& prefix = "") {
  static int counter = 0;
  const fs::path base = fs::temp_directory_path() / ("demark_robust_io_" + std::to_string(::getpid()) + "_" +
                                                     std::to_string(counter++));
  const std::string out = base.string() + ".out", err = base.string() + ".err";
  const std::string cmd = prefix + "'" + DEM_BINARY + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int raw = std::system(cmd.c_str());
  Result r;
  r.status = (raw != -1 && WIFEXITED(raw)) ? WEXITSTATUS(raw) : -1;
  r.out = read_text(out);
  r.err = read_text(err);
  fs::remove(out), fs::remove(err);
  BOOST_TEST_MESSAGE("demark " << args.substr(0, 300) << "\n  -> status " << r.status << ", stderr: " << r.err);
  return r;
}

inline std::size_t count_lines(const std::string& s) {
  return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n'));
}

/// Exit status `status`, and stderr is exactly one line containing every piece of `names`.
inline void expect_error(const Result& r, int status, const std::vector<std::string>& names,
                         const std::string& what) {
  BOOST_TEST(r.status == status, what << ": status " << r.status << ", stderr: " << r.err);
  BOOST_TEST(count_lines(r.err) == 1u, what << ": stderr has " << count_lines(r.err) << " lines: " << r.err.substr(0, 2000));
  for (const std::string& n : names)
    BOOST_TEST(r.err.find(n) != std::string::npos, what << ": '" << n << "' in: " << r.err.substr(0, 2000));
}

/// Every file under a directory with its content hash and modification time.
using Snapshot = std::map<std::string, std::pair<std::size_t, fs::file_time_type>>;
inline Snapshot snapshot(const fs::path& dir) {
  Snapshot s;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file())
      s[e.path().string()] = {std::hash<std::string>{}(read_text(e.path().string())), fs::last_write_time(e.path())};
  return s;
}
inline void expect_unchanged(const Snapshot& before, const fs::path& dir, const std::string& what) {
  const Snapshot after = snapshot(dir);
  BOOST_TEST(after.size() == before.size(), what << ": " << before.size() << " files before, " << after.size() << " after");
  for (const auto& [path, id] : before) {
    const auto it = after.find(path);
    BOOST_TEST((it != after.end() && it->second == id), what << ": " << path << " changed or vanished");
  }
}

/// `--set run.output="<path>"` as shell text.
inline std::string output_to(const std::string& path) { return "--set 'run.output=\"" + path + "\"'"; }

/// The tiny good run: 40 grains, 10 sites per row, to t = t_end, with Verlet (the tests of the run machinery count
/// its fixed steps and compare resumed runs bit for bit; the default method, auto, would choose ERK).
inline std::string tiny_run(const std::string& output, double t_end = 50) {
  std::ostringstream os;
  os << "run --set bed.n_grains=40 --set bed.sites_x=10 --set run.t_end=" << t_end << " " << output_to(output)
     << " --quiet --set integrator.method=verlet";
  return os.str();
}

/// Open an HDF5 file read-write, apply `edit`, close (the library recomputes the checksums of what it writes).
inline void edit_hdf5(const std::string& path, const std::function<void(hid_t)>& edit) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  BOOST_REQUIRE(f >= 0);
  edit(f);
  BOOST_REQUIRE(H5Fclose(f) >= 0);
}

/// Set element `index` (row-major) of dataset `name` to `value`, read and written as `mem_type` (T).
template <typename T>
void set_element(const std::string& path, const char* name, hid_t mem_type, std::size_t index, T value) {
  edit_hdf5(path, [&](hid_t f) {
    const hid_t ds = H5Dopen2(f, name, H5P_DEFAULT);
    BOOST_REQUIRE(ds >= 0);
    const hid_t space = H5Dget_space(ds);
    std::vector<T> data(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)));
    BOOST_REQUIRE(index < data.size());
    BOOST_REQUIRE(H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) >= 0);
    data[index] = value;
    BOOST_REQUIRE(H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) >= 0);
    H5Sclose(space);
    H5Dclose(ds);
  });
}

inline void set_double_attribute(const std::string& path, const char* name, double value) {
  edit_hdf5(path, [&](hid_t f) {
    const hid_t a = H5Aopen(f, name, H5P_DEFAULT);
    BOOST_REQUIRE(a >= 0);
    BOOST_REQUIRE(H5Awrite(a, H5T_NATIVE_DOUBLE, &value) >= 0);
    H5Aclose(a);
  });
}

/// A numeric config key recorded in a state file's /parameters (what a resumed run's physics is checked against).
inline void set_recorded_parameter(const std::string& path, const char* key, double value) {
  edit_hdf5(path, [&](hid_t f) {
    // (through the group: writing through an H5Aopen_by_name handle failed with HDF5 1.10.8, "can't locate open
    // attribute")
    const hid_t g = H5Gopen2(f, "/parameters", H5P_DEFAULT);
    BOOST_REQUIRE(g >= 0);
    const hid_t a = H5Aopen(g, key, H5P_DEFAULT);
    BOOST_REQUIRE(a >= 0);
    BOOST_REQUIRE(H5Awrite(a, H5T_NATIVE_DOUBLE, &value) >= 0);
    H5Aclose(a);
    H5Gclose(g);
  });
}

}  // namespace robust
