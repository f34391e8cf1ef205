// test_state_file.cpp — HDF5 state files (src/state_file.hpp): bit-for-bit round trips in 2D and 3D, empty
// contact sets, atomic writes that leave the previous file untouched on failure, and FileError (naming the
// path) for missing, non-HDF5, incomplete, truncated and inconsistent files.
//
// Doubles are compared bit for bit (memcmp), which is stricter than ==: it also distinguishes −0 from +0 and
// compares NaN payloads, both of which the random beds contain.
#define BOOST_TEST_MODULE test_state_file
#include <boost/test/unit_test.hpp>

// the C API is used only to damage files the way a bug or another tool might
#if __has_include(<hdf5.h>)
#include <hdf5.h>
#else
#include <hdf5/serial/hdf5.h>
#endif

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <set>
#include <string>

#include "bed.hpp"
#include "errors.hpp"
#include "state_file.hpp"

namespace fs = std::filesystem;
using dem::Bed;
using dem::FileError;
using dem::PairKey;
using dem::StateFileMeta;

namespace {

/// A fresh directory under the system temp dir, removed with everything in it at scope exit.
class TempDir {
 public:
  TempDir() {
    static int counter = 0;
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("demark_test_state_file_" + std::to_string(::getpid()) + "_" +
                                         std::to_string(counter++) + "_" + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

double random_double(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  return u(rng);
}

/// A bed with n grains and about n_contacts canonical, sorted keys (grain pairs and plate keys).
Bed random_bed(int dim, int n, int n_contacts, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Bed bed;
  bed.dim = dim;
  bed.time = 1234.5 + random_double(rng) * 1e-9;

  // unique ids, not in order, some large
  std::set<std::int64_t> used;
  std::uniform_int_distribution<std::int64_t> id_dist(0, std::int64_t{1} << 50);
  while (static_cast<int>(used.size()) < n) used.insert(id_dist(rng));
  bed.grain_id.assign(used.begin(), used.end());
  std::shuffle(bed.grain_id.begin(), bed.grain_id.end(), rng);

  bed.species.resize(n);
  bed.fixed.resize(n);
  for (int i = 0; i < n; ++i) {
    bed.species[i] = static_cast<std::int32_t>(rng() % 2);
    bed.fixed[i] = static_cast<std::uint8_t>(rng() % 2);
  }
  const auto fill = [&](auto& m) {
    for (Eigen::Index k = 0; k < m.size(); ++k) m.data()[k] = random_double(rng);
  };
  bed.radius.resize(n);
  bed.mass.resize(n);
  bed.inertia.resize(n);
  bed.x.resize(dim, n);
  bed.v.resize(dim, n);
  bed.w.resize(bed.spin_dim(), n);
  fill(bed.radius);
  fill(bed.mass);
  fill(bed.inertia);
  // radius, mass and inertia must be > 0 (the reader validates values)
  for (auto* m : {&bed.radius, &bed.mass, &bed.inertia}) *m = m->cwiseAbs().array() + 1e-3;
  fill(bed.x);
  fill(bed.v);
  fill(bed.w);
  if (n >= 4) {  // values a lossy path would change
    bed.x(0, 0) = -0.0;
    bed.v(dim - 1, 1) = std::numeric_limits<double>::denorm_min();
    bed.w(0, 2) = std::numeric_limits<double>::max();  // inf and NaN are refused since format 2
    bed.w(0, 3) = -std::numeric_limits<double>::min();
    bed.mass(3) = std::nextafter(1.0, 2.0);
  }

  std::set<PairKey> keys;
  std::uniform_int_distribution<int> pick(0, std::max(n - 1, 0));
  for (int attempt = 0; n >= 2 && static_cast<int>(keys.size()) < n_contacts && attempt < 100 * n_contacts;
       ++attempt) {
    const int a = pick(rng), b = pick(rng);
    if (rng() % 4 == 0)
      keys.insert(dem::make_plate_key(bed.grain_id[a]));
    else if (a != b)
      keys.insert(dem::make_grain_pair_key(bed.grain_id[a], bed.grain_id[b]));
  }
  bed.contacts.keys.assign(keys.begin(), keys.end());
  bed.contacts.xi.resize(dim, bed.contacts.size());
  fill(bed.contacts.xi);
  return bed;
}

StateFileMeta random_meta(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  StateFileMeta meta;
  meta.code_version = "v0.1.0-42-gdeadbee-dirty";
  // multi-kB config with UTF-8 and quotes
  meta.config_text = "# scène: lit de grains — σ_s = 1\n[scene]\nname = \"bed \\\"A\\\"\"\n";
  for (int k = 0; k < 300; ++k) meta.config_text += "param_" + std::to_string(k) + " = " + std::to_string(rng()) + "\n";
  meta.plate_height = 17.25 + random_double(rng);
  meta.plate_velocity = -random_double(rng) * 1e-3;
  // deliberately not in alphabetical order
  meta.parameters = {{"scene.z_top", random_double(rng)},
                     {"contact.k_n", 2e5},
                     {"a.b.c", -0.0},
                     {"fluid.drag.c_d", random_double(rng)},
                     {"contact.e_n", 0.9}};
  meta.parameter_texts = {{"integrator.method", "\"verlet\""},
                          {"fluid.clamp_3d", "true"},
                          {"integrator.implicit_terms", "[\"kinematics\", \"gravity\"]"}};
  meta.integrator_settings = {{"method", "ARKODE_DORMAND_PRINCE_7_4_5"},
                              {"rtol", "1e-8"},
                              {"atol", "1e-12"},
                              {"max_step", "0.001"},
                              {"order", "5"}};
  meta.stats.integrator = "erk:ARKODE_DORMAND_PRINCE_7_4_5";
  meta.stats.set("steps", 12345);
  meta.stats.set("rhs_evals", 86415);
  meta.stats.set("attempts", 12400);
  meta.stats.set("error_test_fails", 55);
  meta.stats.set("wall_time_s", 3.14159);
  return meta;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

template <typename A, typename B>
bool same_matrix(const A& a, const B& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0);
}

void check_same_bed(const Bed& a, const Bed& b) {
  BOOST_TEST(a.dim == b.dim);
  BOOST_TEST(same_bits(a.time, b.time));
  BOOST_TEST(a.grain_id == b.grain_id);
  BOOST_TEST(a.species == b.species);
  BOOST_TEST(a.fixed == b.fixed);
  BOOST_TEST(same_matrix(a.radius, b.radius));
  BOOST_TEST(same_matrix(a.mass, b.mass));
  BOOST_TEST(same_matrix(a.inertia, b.inertia));
  BOOST_TEST(same_matrix(a.x, b.x));
  BOOST_TEST(same_matrix(a.v, b.v));
  BOOST_TEST(same_matrix(a.w, b.w));
  BOOST_TEST((a.contacts.keys == b.contacts.keys));
  BOOST_TEST(same_matrix(a.contacts.xi, b.contacts.xi));
}

template <typename Value>
bool same_entries(const std::vector<std::pair<std::string, Value>>& a,
                  const std::vector<std::pair<std::string, Value>>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (a[k].first != b[k].first) return false;
    if constexpr (std::is_same_v<Value, double>) {
      if (!same_bits(a[k].second, b[k].second)) return false;
    } else {
      if (a[k].second != b[k].second) return false;
    }
  }
  return true;
}

void check_same_meta(const StateFileMeta& a, const StateFileMeta& b) {
  BOOST_TEST(a.code_version == b.code_version);
  BOOST_TEST(a.config_text == b.config_text);
  BOOST_TEST(same_bits(a.plate_height, b.plate_height));
  BOOST_TEST(same_bits(a.plate_velocity, b.plate_velocity));
  BOOST_TEST(same_entries(a.parameters, b.parameters));
  BOOST_TEST(a.parameter_texts == b.parameter_texts);
  BOOST_TEST(same_entries(a.integrator_settings, b.integrator_settings));
  BOOST_TEST(a.stats.integrator == b.stats.integrator);
  BOOST_TEST(same_entries(a.stats.counters, b.stats.counters));
}

void check_round_trip(const std::string& path, const Bed& bed, const StateFileMeta& meta) {
  dem::write_state_file(path, bed, meta);
  BOOST_TEST(fs::is_regular_file(path));
  BOOST_TEST(!fs::exists(path + ".tmp"));
  StateFileMeta back;
  const Bed read = dem::read_state_file(path, &back);
  check_same_bed(bed, read);
  check_same_meta(meta, back);
}

std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// Predicate for BOOST_CHECK_EXCEPTION: a FileError whose message contains every fragment.
struct MessageHas {
  std::vector<std::string> fragments;
  bool operator()(const FileError& e) const {
    const std::string what = e.what();
    BOOST_TEST_MESSAGE("FileError: " << what);
    for (const auto& f : fragments)
      if (what.find(f) == std::string::npos) {
        BOOST_TEST_MESSAGE("missing fragment '" << f << "'");
        return false;
      }
    return true;
  }
};

/// No HDF5 file or object is left open, error paths included (the reader and writer own every hid_t).
void check_no_open_hdf5_objects() { BOOST_TEST(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) == 0); }

/// Modify an existing HDF5 file with the C API (test damage only).
template <typename Edit>
void edit_hdf5(const std::string& path, Edit edit) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  BOOST_REQUIRE(file >= 0);
  edit(file);
  BOOST_REQUIRE(H5Fclose(file) >= 0);
}

void replace_int64_dataset(hid_t file, const char* path, const std::vector<std::int64_t>& values) {
  BOOST_REQUIRE(H5Ldelete(file, path, H5P_DEFAULT) >= 0);
  const hsize_t dims[1] = {values.size()};
  const hid_t space = H5Screate_simple(1, dims, nullptr);
  const hid_t ds = H5Dcreate2(file, path, H5T_STD_I64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  BOOST_REQUIRE(ds >= 0);
  BOOST_REQUIRE(H5Dwrite(ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) >= 0);
  H5Dclose(ds);
  H5Sclose(space);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(state_file)

BOOST_AUTO_TEST_CASE(round_trip_2d_bit_for_bit) {
  const TempDir dir;
  const Bed bed = random_bed(2, 60, 90, 1);
  BOOST_REQUIRE(bed.contacts.size() > 0);
  check_round_trip(dir.file("bed2d.h5"), bed, random_meta(2));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(round_trip_3d_bit_for_bit) {
  const TempDir dir;
  const Bed bed = random_bed(3, 80, 150, 3);
  BOOST_REQUIRE(bed.contacts.size() > 0);
  BOOST_REQUIRE(std::any_of(bed.contacts.keys.begin(), bed.contacts.keys.end(),
                            [](const PairKey& k) { return k.is_plate(); }));
  check_round_trip(dir.file("nested/run/bed3d.h5"), bed, random_meta(4));  // parent dirs are created
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(round_trip_zero_contacts_and_empty_meta) {
  const TempDir dir;
  for (const int dim : {2, 3}) {
    const Bed bed = random_bed(dim, 20, 0, 5 + dim);
    BOOST_REQUIRE(bed.contacts.size() == 0);
    BOOST_TEST(bed.contacts.xi.rows() == dim);
    StateFileMeta empty;  // empty strings, no parameters, settings or counters
    check_round_trip(dir.file("nocontacts" + std::to_string(dim) + ".h5"), bed, empty);
  }
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(round_trip_empty_bed) {
  const TempDir dir;
  Bed bed = random_bed(3, 0, 0, 9);
  BOOST_REQUIRE(bed.n_grains() == 0);
  check_round_trip(dir.file("empty.h5"), bed, random_meta(10));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_without_meta_and_overwrite) {
  const TempDir dir;
  const std::string path = dir.file("state.h5");
  const Bed first = random_bed(2, 10, 10, 11);
  const Bed second = random_bed(3, 30, 40, 12);
  dem::write_state_file(path, first, random_meta(13));
  check_same_bed(first, dem::read_state_file(path));
  dem::write_state_file(path, second, random_meta(14));  // replaces the existing file
  check_same_bed(second, dem::read_state_file(path));
  BOOST_TEST(!fs::exists(path + ".tmp"));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(uncreatable_directory_throws_and_leaves_other_files) {
  const TempDir dir;
  const std::string good = dir.file("good.h5");
  dem::write_state_file(good, random_bed(2, 10, 5, 15), random_meta(16));
  const std::string good_bytes = file_bytes(good);

  const std::string blocker = dir.file("blocker");
  std::ofstream(blocker) << "a regular file where a directory should be\n";
  const std::string bad = dir.file("blocker/sub/state.h5");
  BOOST_CHECK_EXCEPTION(dem::write_state_file(bad, random_bed(2, 10, 5, 17), random_meta(18)), FileError,
                        (MessageHas{{bad, "cannot create directory"}}));
  BOOST_TEST(file_bytes(good) == good_bytes);
  BOOST_TEST(fs::is_regular_file(blocker));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(invalid_bed_leaves_previous_file) {
  const TempDir dir;
  const std::string path = dir.file("state.h5");
  const Bed good = random_bed(2, 12, 8, 19);
  const StateFileMeta meta = random_meta(20);
  dem::write_state_file(path, good, meta);
  const std::string before = file_bytes(path);

  Bed wrong_columns = good;
  wrong_columns.x.conservativeResize(3, Eigen::NoChange);  // 3 × N in a 2D bed
  BOOST_CHECK_EXCEPTION(dem::write_state_file(path, wrong_columns, meta), FileError, (MessageHas{{path, "x is 3x12"}}));

  Bed unsorted = good;
  std::reverse(unsorted.contacts.keys.begin(), unsorted.contacts.keys.end());
  BOOST_CHECK_EXCEPTION(dem::write_state_file(path, unsorted, meta), FileError, (MessageHas{{path, "sorted"}}));

  Bed short_ids = good;
  short_ids.grain_id.pop_back();
  BOOST_CHECK_THROW(dem::write_state_file(path, short_ids, meta), FileError);

  StateFileMeta reserved = meta;
  reserved.parameters.emplace_back("order", 1.0);
  BOOST_CHECK_EXCEPTION(dem::write_state_file(path, good, reserved), FileError, (MessageHas{{path, "reserved"}}));
  StateFileMeta twice = meta;  // a name both as a number and as a text
  twice.parameter_texts.emplace_back("contact.e_n", "0.9");
  BOOST_CHECK_EXCEPTION(dem::write_state_file(path, good, twice), FileError,
                        (MessageHas{{path, "parameter 'contact.e_n' occurs more than once"}}));

  StateFileMeta nul = meta;
  nul.config_text += std::string(1, '\0') + "tail";
  BOOST_CHECK_EXCEPTION(dem::write_state_file(path, good, nul), FileError, (MessageHas{{path, "NUL"}}));

  BOOST_TEST(file_bytes(path) == before);
  BOOST_TEST(!fs::exists(path + ".tmp"));
  StateFileMeta back;
  check_same_bed(good, dem::read_state_file(path, &back));
  check_same_meta(meta, back);
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(hdf5_failure_leaves_previous_file) {
  const TempDir dir;
  const std::string path = dir.file("state.h5");
  const Bed good = random_bed(3, 12, 8, 21);
  const StateFileMeta meta = random_meta(22);
  dem::write_state_file(path, good, meta);
  const std::string before = file_bytes(path);

  // H5Fcreate fails: the tmp name is taken by a directory, which must survive the cleanup
  fs::create_directory(path + ".tmp");
  BOOST_CHECK_EXCEPTION(dem::write_state_file(path, random_bed(3, 5, 2, 23), meta), FileError,
                        (MessageHas{{path, ".tmp"}}));
  BOOST_TEST(fs::is_directory(path + ".tmp"));
  fs::remove(path + ".tmp");
  BOOST_TEST(file_bytes(path) == before);
  check_same_bed(good, dem::read_state_file(path));

  // rename fails after a complete tmp file was written: the target is a non-empty directory
  const std::string target_dir = dir.file("target");
  fs::create_directories(target_dir + "/keep");
  BOOST_CHECK_EXCEPTION(dem::write_state_file(target_dir, good, meta), FileError, (MessageHas{{target_dir, "rename"}}));
  BOOST_TEST(!fs::exists(target_dir + ".tmp"));
  BOOST_TEST(fs::is_directory(target_dir + "/keep"));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_missing_file) {
  const TempDir dir;
  const std::string path = dir.file("does_not_exist.h5");
  BOOST_CHECK_EXCEPTION(dem::read_state_file(path), FileError, (MessageHas{{path, "no such file"}}));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_non_hdf5_file) {
  const TempDir dir;
  const std::string path = dir.file("garbage.h5");
  std::ofstream out(path);
  for (int k = 0; k < 200; ++k) out << "this is not an HDF5 file, line " << k << "\n";
  out.close();
  BOOST_CHECK_EXCEPTION(dem::read_state_file(path), FileError, (MessageHas{{path, "not an HDF5 file"}}));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_hdf5_but_not_demark) {
  const TempDir dir;
  const std::string path = dir.file("other.h5");
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  BOOST_REQUIRE(file >= 0);
  H5Fclose(file);
  BOOST_CHECK_EXCEPTION(dem::read_state_file(path), FileError, (MessageHas{{path, "not a demark state file"}}));

  const std::string versioned = dir.file("v3.h5");
  dem::write_state_file(versioned, random_bed(2, 4, 2, 24), random_meta(25));
  edit_hdf5(versioned, [](hid_t f) {
    const int three = 3;
    const hid_t attr = H5Aopen(f, "format_version", H5P_DEFAULT);
    BOOST_REQUIRE(attr >= 0);
    BOOST_REQUIRE(H5Awrite(attr, H5T_NATIVE_INT, &three) >= 0);
    H5Aclose(attr);
  });
  BOOST_CHECK_EXCEPTION(dem::read_state_file(versioned), FileError,
                        (MessageHas{{versioned, "not a demark state file", "format_version = 3"}}));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_missing_dataset) {
  const TempDir dir;
  const std::string path = dir.file("no_x.h5");
  dem::write_state_file(path, random_bed(2, 10, 5, 26), random_meta(27));
  edit_hdf5(path, [](hid_t f) { BOOST_REQUIRE(H5Ldelete(f, "/grains/x", H5P_DEFAULT) >= 0); });
  BOOST_CHECK_EXCEPTION(dem::read_state_file(path), FileError, (MessageHas{{path, "missing dataset /grains/x"}}));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_wrong_shape) {
  const TempDir dir;
  const std::string path = dir.file("x_3_columns.h5");
  dem::write_state_file(path, random_bed(2, 10, 5, 28), random_meta(29));
  edit_hdf5(path, [](hid_t f) {
    BOOST_REQUIRE(H5Ldelete(f, "/grains/x", H5P_DEFAULT) >= 0);
    const hsize_t dims[2] = {10, 3};
    const std::vector<double> zeros(30, 0.0);
    const hid_t space = H5Screate_simple(2, dims, nullptr);
    const hid_t ds = H5Dcreate2(f, "/grains/x", H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    BOOST_REQUIRE(ds >= 0);
    BOOST_REQUIRE(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros.data()) >= 0);
    H5Dclose(ds);
    H5Sclose(space);
  });
  BOOST_CHECK_EXCEPTION(dem::read_state_file(path), FileError,
                        (MessageHas{{path, "/grains/x has shape 10x3, expected 10x2"}}));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_inconsistent_contacts) {
  const TempDir dir;
  const Bed bed = random_bed(3, 20, 15, 30);
  std::vector<std::int64_t> first;
  for (const auto& key : bed.contacts.keys) first.push_back(key.first);

  // keys out of order
  const std::string unsorted = dir.file("unsorted.h5");
  dem::write_state_file(unsorted, bed, random_meta(31));
  edit_hdf5(unsorted, [&](hid_t f) {
    std::vector<std::int64_t> reversed(first.rbegin(), first.rend());
    std::vector<std::int64_t> second;
    for (auto it = bed.contacts.keys.rbegin(); it != bed.contacts.keys.rend(); ++it) second.push_back(it->second);
    replace_int64_dataset(f, "/contacts/first", reversed);
    replace_int64_dataset(f, "/contacts/second", second);
  });
  BOOST_CHECK_EXCEPTION(dem::read_state_file(unsorted), FileError, (MessageHas{{unsorted, "not strictly sorted"}}));

  // first and second of different lengths
  const std::string short_second = dir.file("short_second.h5");
  dem::write_state_file(short_second, bed, random_meta(32));
  edit_hdf5(short_second, [&](hid_t f) {
    replace_int64_dataset(f, "/contacts/second", std::vector<std::int64_t>(first.size() - 1, dem::kPlateId));
  });
  BOOST_CHECK_EXCEPTION(dem::read_state_file(short_second), FileError,
                        (MessageHas{{short_second, "/contacts/second"}}));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_CASE(read_truncated_file) {
  const TempDir dir;
  const std::string good = dir.file("good.h5");
  const std::string cut = dir.file("truncated.h5");
  dem::write_state_file(good, random_bed(3, 200, 300, 33), random_meta(34));
  const auto size = fs::file_size(good);
  fs::copy_file(good, cut);
  fs::resize_file(cut, size / 2);
  BOOST_CHECK_EXCEPTION(dem::read_state_file(cut), FileError, (MessageHas{{cut}}));
  // other cut points (inside the superblock, near the end) fail the same way, never with a crash
  for (const auto length : {std::uintmax_t{16}, size / 10, size * 9 / 10, size - 1}) {
    fs::copy_file(good, cut, fs::copy_options::overwrite_existing);
    fs::resize_file(cut, length);
    BOOST_CHECK_EXCEPTION(dem::read_state_file(cut), FileError, (MessageHas{{cut}}));
  }
  check_same_bed(dem::read_state_file(good), random_bed(3, 200, 300, 33));
  check_no_open_hdf5_objects();
}

BOOST_AUTO_TEST_SUITE_END()
