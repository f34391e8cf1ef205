// test_bad_inputs.cpp — issue 9's corpus of bad configs, damaged state files and forced failures, run
// through the `demark` binary. Each case asserts the exit status (1 bad input, 2 integrator failure), the
// one-line message and the key or file (and dataset) it names, and that no pre-existing file changed
// (content hash and mtime of every file of the case's directory, input and output included).
#define BOOST_TEST_MODULE test_bad_inputs
#include <boost/test/unit_test.hpp>

#include <cmath>
#include <limits>

#include "cli_support.hpp"

using namespace robust;

namespace {

/// A good 2D state file of 40 grains at t = 100 with 4 stored plate contact histories, made once.
const std::string& good_state() {
  static TempDir dir;
  static const std::string path = [] {
    const std::string p = dir.file("good.h5");
    BOOST_REQUIRE(demark(tiny_run(p, 100) + " --set bed.velocity_noise=1e-3").status == 0);
    return p;
  }();
  return path;
}

/// `inspect`, `bed.source` and `--resume` of `bad` all refuse it with exit 1, naming the file and `names`;
/// nothing in its directory (which holds a pre-existing output) changes.
void expect_refused_everywhere(const TempDir& dir, const std::string& bad, const std::vector<std::string>& names,
                               const std::string& what) {
  const std::string out = dir.file("out.h5");
  write_text(out, "pre-existing output\n");
  const Snapshot before = snapshot(dir.path());
  std::vector<std::string> expected = names;
  expected.push_back(bad);
  expect_error(demark("inspect '" + bad + "'"), 1, expected, what + " (inspect)");
  expect_error(demark("run --quiet --set run.t_end=200 --set 'bed.source=\"" + bad + "\"' " + output_to(out)), 1,
               expected, what + " (bed.source)");
  expect_error(demark("run --quiet --set run.t_end=200 --resume '" + bad + "' " + output_to(out)), 1, expected,
               what + " (--resume)");
  expect_unchanged(before, dir.path(), what);
}

/// A copy of the good state in `dir` under `name`.
std::string copy_good(const TempDir& dir, const std::string& name) {
  const std::string p = dir.file(name);
  fs::copy_file(good_state(), p);
  return p;
}

double inspected_time(const std::string& file) {
  const Result r = demark("inspect '" + file + "'");
  BOOST_REQUIRE(r.status == 0);
  const std::size_t at = r.out.find("\ntime");
  BOOST_REQUIRE(at != std::string::npos);
  return std::stod(r.out.substr(at + 5));
}

/// Every value of a double dataset is finite.
bool all_finite(const std::string& file, const char* dataset) {
  bool ok = true;
  edit_hdf5(file, [&](hid_t f) {
    const hid_t ds = H5Dopen2(f, dataset, H5P_DEFAULT);
    BOOST_REQUIRE(ds >= 0);
    const hid_t space = H5Dget_space(ds);
    std::vector<double> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)));
    BOOST_REQUIRE(H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0);
    for (double x : v) ok = ok && std::isfinite(x);
    H5Sclose(space);
    H5Dclose(ds);
  });
  return ok;
}

/// A bed one of whose grains moves up at 1e307: without drag (fluid.viscosity = 0) x overflows after about
/// 400 Verlet steps (t ≈ 118).
std::string exploding_bed(const TempDir& dir) {
  const std::string p = copy_good(dir, "exploding.h5");
  set_element<double>(p, "/grains/v", H5T_NATIVE_DOUBLE, 1, 1e307);  // grain 0, v_z
  set_recorded_parameter(p, "fluid.viscosity", 0.0);  // resumed with ν = 0 (no drag to tame the overflow)
  return p;
}

}  // namespace

// defect 1: the output path is checked before the run (a long horizon would time the test out otherwise)
BOOST_AUTO_TEST_CASE(output_path_checked_before_the_run) {
  TempDir dir;
  write_text(dir.file("regular"), "a regular file\n");
  fs::create_directories(dir.file("subdir"));
  const std::string long_run = "run --quiet --set bed.n_grains=40 --set bed.sites_x=10 --set run.t_end=1e6 "
                               "--set run.stop_at_rest=false ";
  const Snapshot before = snapshot(dir.path());
  for (const std::string& bad : {std::string("/proc/x.h5"), std::string("/sys/x.h5"), dir.file("subdir"),
                                 std::string("."), dir.file("subdir") + "/", dir.file("regular") + "/x.h5"}) {
    expect_error(demark(long_run + output_to(bad)), 1, {"'run.output'", bad}, bad);
  }
  // a read-only directory (root writes anyway: then /sys above stands for it)
  if (::geteuid() != 0) {
    fs::create_directories(dir.file("ro"));
    fs::permissions(dir.file("ro"), fs::perms::owner_read | fs::perms::owner_exec);
    expect_error(demark(long_run + output_to(dir.file("ro/x.h5"))), 1, {"'run.output'", "Permission denied"}, "ro");
    fs::permissions(dir.file("ro"), fs::perms::owner_all);
    fs::remove(dir.file("ro"));
  }
  expect_unchanged(before, dir.path(), "output paths");
  // a 1 MB name: refused with a short message, not megabytes of stderr
  const std::string config = dir.file("long_name.toml");
  write_text(config, "[run]\noutput = \"" + std::string(1000000, 'a') + "\"\n");
  const Snapshot with_config = snapshot(dir.path());
  const Result r = demark("run '" + config + "' --quiet");
  expect_error(r, 1, {"'run.output'", "1000000 characters"}, "1 MB name");
  BOOST_TEST(r.err.size() < 400u);
  expect_unchanged(with_config, dir.path(), "1 MB name");
}

// defects 2, 4, 6: a blow-up ends with status 2, no output, and the last finite state in <output>.failed.h5
// (the bed rebuilds its neighbour list every step, the branch that used to copy unchecked states; the rebuild
// sees coordinates up to 1e308, which must stay defined behaviour under UBSan)
BOOST_AUTO_TEST_CASE(blow_up_saves_last_finite_state) {
  TempDir dir;
  const std::string bed = exploding_bed(dir), out = dir.file("out.h5");
  const Result r = demark("run --quiet --set run.t_end=200 --set run.check_interval=1 "
                          "--set run.checkpoint_interval=1e-9 --set fluid.viscosity=0 --set integrator.method=verlet --resume '" + bed +
                          "' " + output_to(out));
  BOOST_TEST(r.status == 2, r.err);
  BOOST_TEST(r.err.find("non-finite") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(out));
  const std::string failed = out + ".failed.h5";
  BOOST_REQUIRE(fs::exists(failed));
  for (const char* ds : {"/grains/x", "/grains/v", "/grains/w", "/contacts/xi"})
    BOOST_TEST(all_finite(failed, ds), ds);
  const double t_failed = inspected_time(failed);  // inspect accepts it
  BOOST_TEST(t_failed > 110.0);  // the step just before the overflow (t0 = 100, ~400 steps of 0.044)
  BOOST_TEST(t_failed < 120.0);
  // checkpoints: the last two are kept, the newer at a later time
  const std::string ckpt = out + ".checkpoint.h5", prev = out + ".checkpoint.prev.h5";
  BOOST_REQUIRE(fs::exists(ckpt));
  BOOST_REQUIRE(fs::exists(prev));
  BOOST_TEST(inspected_time(prev) < inspected_time(ckpt));
  BOOST_TEST(inspected_time(ckpt) <= t_failed);

  // ARKODE: a non-finite rhs or state is a failure too, and nothing non-finite is written
  const std::string out_erk = dir.file("erk.h5");
  const Result e = demark("run --quiet --set integrator.method=erk --set fluid.viscosity=0 --set run.t_end=200 --resume '" + bed + "' " +
                          output_to(out_erk));
  BOOST_TEST(e.status == 2, e.err);
  BOOST_TEST(!fs::exists(out_erk));
  if (fs::exists(out_erk + ".failed.h5")) BOOST_TEST(all_finite(out_erk + ".failed.h5", "/grains/x"));
}

// defect 2 (config side): absurd magnitudes are refused with the key named
BOOST_AUTO_TEST_CASE(absurd_magnitudes_refused) {
  TempDir dir;
  const std::string out = dir.file("out.h5");
  write_text(out, "pre-existing\n");
  const Snapshot before = snapshot(dir.path());
  for (const std::string key : {"grains.gravity=1e300", "bed.lattice_factor=1e308", "grains.size_ratio=1e300",
                                "contact.stiffness=1e300", "integrator.dt=1e300"}) {
    const std::string name = key.substr(0, key.find('='));
    expect_error(demark("run --quiet --set run.t_end=20 --set " + key + " " + output_to(out)), 1,
                 {"'" + name + "'", "1e15"}, key);
  }
  expect_unchanged(before, dir.path(), "magnitudes");
}

// defect 3: every value of a state file is validated, the message names file, dataset and index
BOOST_AUTO_TEST_CASE(state_file_values_validated) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  struct Case {
    const char* name;
    std::function<void(const std::string&)> edit;
    std::vector<std::string> names;
  };
  const std::vector<Case> cases = {
      {"x_nan", [&](auto& p) { set_element<double>(p, "/grains/x", H5T_NATIVE_DOUBLE, 7, nan); }, {"/grains/x[3, 1]", "finite"}},
      {"v_inf", [&](auto& p) { set_element<double>(p, "/grains/v", H5T_NATIVE_DOUBLE, 0, inf); }, {"/grains/v[0, 0]", "finite"}},
      {"w_nan", [&](auto& p) { set_element<double>(p, "/grains/w", H5T_NATIVE_DOUBLE, 5, nan); }, {"/grains/w[5, 0]"}},
      {"xi_inf", [&](auto& p) { set_element<double>(p, "/contacts/xi", H5T_NATIVE_DOUBLE, 0, -inf); }, {"/contacts/xi[0, 0]"}},
      {"time_nan", [&](auto& p) { set_double_attribute(p, "time", nan); }, {"time = nan"}},
      {"radius_zero", [&](auto& p) { set_element<double>(p, "/grains/radius", H5T_NATIVE_DOUBLE, 2, 0.0); }, {"/grains/radius[2]", "> 0"}},
      {"radius_nan", [&](auto& p) { set_element<double>(p, "/grains/radius", H5T_NATIVE_DOUBLE, 2, nan); }, {"/grains/radius[2]"}},
      {"mass_negative", [&](auto& p) { set_element<double>(p, "/grains/mass", H5T_NATIVE_DOUBLE, 4, -1.0); }, {"/grains/mass[4]"}},
      {"inertia_zero", [&](auto& p) { set_element<double>(p, "/grains/inertia", H5T_NATIVE_DOUBLE, 9, 0.0); }, {"/grains/inertia[9]"}},
      {"species_7", [&](auto& p) { set_element<std::int32_t>(p, "/grains/species", H5T_NATIVE_INT32, 1, 7); }, {"/grains/species[1] = 7"}},
      {"fixed_7", [&](auto& p) { set_element<std::uint8_t>(p, "/grains/fixed", H5T_NATIVE_UINT8, 3, 7); }, {"/grains/fixed[3] = 7"}},
      {"id_minus_1", [&](auto& p) { set_element<std::int64_t>(p, "/grains/id", H5T_NATIVE_INT64, 6, -1); }, {"/grains/id[6] = -1"}},
      {"contact_unknown_id",
       [&](auto& p) { set_element<std::int64_t>(p, "/contacts/first", H5T_NATIVE_INT64, 3, 999); },  // the last key
       {"/contacts key 3", "not in /grains/id"}},
  };
  for (const Case& c : cases) {
    TempDir dir;
    const std::string bad = copy_good(dir, std::string(c.name) + ".h5");
    c.edit(bad);
    expect_refused_everywhere(dir, bad, c.names, c.name);
  }
}

// defect 5: no run whose steps cannot advance t
BOOST_AUTO_TEST_CASE(runs_that_cannot_advance_refused) {
  TempDir dir;
  const std::string late = copy_good(dir, "late.h5"), out = dir.file("out.h5");
  set_double_attribute(late, "time", 1e12);
  write_text(out, "pre-existing\n");
  const Snapshot before = snapshot(dir.path());
  expect_error(demark("run --quiet --resume '" + late + "' --set run.t_end=2e12 --set run.check_interval=1e-5 " +
                      output_to(out)),
               1, {"'run.check_interval'", "cannot advance t"}, "t = 1e12");
  expect_error(demark("run --quiet --set run.t_end=20 --set run.check_interval=1e-300 " + output_to(out)), 1,
               {"'run.check_interval'"}, "check_interval 1e-300");
  expect_error(demark("run --quiet --set run.t_end=20000 --set contact.stiffness=1e14 " + output_to(out)), 1,
               {"'contact.stiffness'", "t_c/50"}, "derived dt");
  // (a Verlet dt above run.check_interval is allowed since checks no longer cut steps: test_check_interval)
  expect_error(demark("run --quiet --set run.t_end=20 --set integrator.method=verlet --set integrator.dt=1e-12 " +
                      output_to(out)), 1,
               {"'integrator.dt'", "cannot advance t"}, "dt 1e-12");
  expect_unchanged(before, dir.path(), "time scales");
}

// defect 7: the output never replaces the input; a horizon behind the bed is an error
BOOST_AUTO_TEST_CASE(output_never_replaces_input) {
  TempDir dir;
  const std::string in = copy_good(dir, "in.h5"), failed_in = copy_good(dir, "z.h5.failed.h5");
  const Snapshot before = snapshot(dir.path());
  const std::string sub = dir.path().filename().string();
  for (const std::string& args :
       {"--set 'bed.source=\"" + in + "\"' " + output_to(in), "--resume '" + in + "' " + output_to(in),
        "--resume '" + in + "' " + output_to(dir.file("../" + sub + "/in.h5")),
        "--resume '" + failed_in + "' " + output_to(dir.file("z.h5"))}) {  // z.h5.failed.h5 would replace it
    expect_error(demark("run --quiet --set run.t_end=200 " + args), 1, {"'run.output'", "replace the input"}, args);
  }
  expect_error(demark("run --quiet --set run.t_end=50 --resume '" + in + "' " + output_to(dir.file("o.h5"))), 1,
               {"'run.t_end'", "t = 100", in}, "t_end behind the bed");
  expect_unchanged(before, dir.path(), "input");
}

// defects 8, 9: messages name the key, file or word at fault
BOOST_AUTO_TEST_CASE(messages_name_the_culprit) {
  TempDir dir;
  const std::string out = dir.file("out.h5"), garbage = dir.file("garbage.toml");
  write_text(out, "pre-existing\n");
  write_text(garbage, "this is = = not toml\n");
  const std::string in = copy_good(dir, "in2d.h5");
  const Snapshot before = snapshot(dir.path());
  expect_error(demark("run --quiet --set bed.n_grains=1000000000 " + output_to(out)), 1, {"'bed.n_grains'", "memory"},
               "n_grains 1e9");
  expect_error(demark("run '" + garbage + "' --quiet --set run.t_end=5 " + output_to(out)), 1, {garbage, "TOML"},
               "garbage + --set");
  expect_error(demark("frobnicate"), 1, {"'frobnicate'"}, "unknown command");
  expect_error(demark("run --quiet --set scene.dim=3 --set run.t_end=200 --resume '" + in + "' " + output_to(out)), 1,
               {"'scene.dim'", in}, "dim mismatch");
  expect_unchanged(before, dir.path(), "messages");
  // a file whose /config says 3D while its data are 2D: inspect names the file
  const std::string mixed = copy_good(dir, "mixed.h5");
  edit_hdf5(mixed, [](hid_t f) {
    BOOST_REQUIRE(H5Ldelete(f, "/config", H5P_DEFAULT) >= 0);
    const hid_t type = H5Tcopy(H5T_C_S1), space = H5Screate(H5S_SCALAR);
    H5Tset_size(type, H5T_VARIABLE);
    const hid_t ds = H5Dcreate2(f, "/config", type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    const char* text = "[scene]\ndim = 3\n";
    BOOST_REQUIRE(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, &text) >= 0);
    H5Dclose(ds), H5Sclose(space), H5Tclose(type);
  });
  const Snapshot with_mixed = snapshot(dir.path());
  expect_error(demark("inspect '" + mixed + "'"), 1, {mixed, "scene.dim = 3"}, "inspect: /config dim differs");
  expect_error(demark("run --quiet --set bed.sites_x=1 --set run.t_end=20 " + output_to(out)), 1,
               {"'bed.sites_x'", "minimum image"}, "sites_x = 1");
  expect_error(demark("run /dev/zero --quiet " + output_to(out)), 1, {"/dev/zero", "not a regular file"}, "/dev/zero");
  expect_unchanged(with_mixed, dir.path(), "messages after inspect");
}

// defect 10: checksums catch a flipped data byte; format 1 files are still read
BOOST_AUTO_TEST_CASE(checksums_and_old_format) {
  TempDir dir;
  const std::string bad = copy_good(dir, "flipped.h5");
  haddr_t address = HADDR_UNDEF;
  edit_hdf5(bad, [&](hid_t f) {  // where the (one) chunk of /grains/x lies in the file
    const hid_t ds = H5Dopen2(f, "/grains/x", H5P_DEFAULT);
    const hid_t space = H5Dget_space(ds);
    hsize_t offset[2];
    unsigned mask = 0;
    hsize_t size = 0;
    BOOST_REQUIRE(H5Dget_chunk_info(ds, space, 0, offset, &mask, &address, &size) >= 0);
    H5Sclose(space);
    H5Dclose(ds);
  });
  BOOST_REQUIRE(address != HADDR_UNDEF);
  std::string bytes = read_text(bad);
  bytes[address + 13] ^= 0x10;  // a mantissa bit of grain 0 or 1: still a finite, plausible value
  write_text(bad, bytes);
  expect_refused_everywhere(dir, bad, {"/grains/x"}, "flipped byte");

  const std::string v1 = std::string(DEM_TEST_DATA_DIR) + "/state_v1_2d.h5";
  BOOST_TEST(inspected_time(v1) == 50.0);
  const std::string out = dir.file("from_v1.h5");
  BOOST_TEST(demark("run --quiet --set run.t_end=60 --resume '" + v1 + "' " + output_to(out)).status == 0);
  BOOST_TEST(inspected_time(out) == 60.0);
}

// defect 10: a damaged newest checkpoint falls back to the previous one; .tmp leftovers are removed at start
BOOST_AUTO_TEST_CASE(checkpoint_fallback_and_tmp_leftovers) {
  TempDir dir;
  const std::string out = dir.file("out.h5"), ckpt = out + ".checkpoint.h5", prev = out + ".checkpoint.prev.h5";
  fs::copy_file(good_state(), prev);
  const std::string bytes = read_text(good_state());
  write_text(ckpt, bytes.substr(0, bytes.size() / 2));  // killed midway
  write_text(out + ".tmp", "truncated leftover");
  write_text(ckpt + ".tmp", "truncated leftover");
  const Result r = demark("run --quiet --set run.t_end=110 --set integrator.method=verlet --resume '" + ckpt + "' " +
                          output_to(out));
  BOOST_TEST(r.status == 0, r.err);
  BOOST_TEST(r.err.find("warning") != std::string::npos, r.err);
  BOOST_TEST(r.err.find(prev) != std::string::npos, r.err);
  BOOST_TEST(inspected_time(out) == 110.0);
  BOOST_TEST(!fs::exists(out + ".tmp"));
  BOOST_TEST(!fs::exists(ckpt + ".tmp"));
  // after a fallback the damaged newest checkpoint is replaced, not rotated over the good previous one: the
  // exploding bed as the previous checkpoint, one new checkpoint just after t = 110, failure before t = 120
  {
    TempDir d2;
    const std::string o = d2.file("o.h5"), c = o + ".checkpoint.h5", p = o + ".checkpoint.prev.h5";
    fs::copy_file(exploding_bed(d2), p);
    write_text(c, bytes.substr(0, bytes.size() / 3));
    const Result f = demark("run --quiet --set run.t_end=200 --set run.check_interval=10 --set fluid.viscosity=0 "
                            "--set integrator.method=verlet "
                            "--set run.checkpoint_interval=1e-9 --resume '" + c + "' " + output_to(o));
    BOOST_TEST(f.status == 2, f.err);
    BOOST_TEST(inspected_time(p) == 100.0);  // still the good previous one
    // checkpoints are taken at the end of the first step at or after a check time (checks never end a step,
    // MODEL.md §8.0): within one Verlet step (t_c/50 ≈ 0.0444) after t = 110
    BOOST_TEST(inspected_time(c) >= 110.0);
    BOOST_TEST(inspected_time(c) < 110.0 + 0.0445);
  }
  // without a previous checkpoint a damaged one is an error naming it
  fs::remove(prev);
  write_text(ckpt, bytes.substr(0, bytes.size() / 2));
  expect_error(demark("run --quiet --set run.t_end=120 --resume '" + ckpt + "' " + output_to(dir.file("o2.h5"))), 1,
               {ckpt}, "damaged checkpoint alone");
}
