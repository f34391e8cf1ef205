// test_faults.cpp — the faults a sweep of thousands of jobs meets, through the `demark` binary: a full disk (the
// output, a checkpoint, the history CSV), two runs on one output, runs stopped and resumed (bit for bit with Verlet,
// ARKODE within a bound, the hand-over time kept), a step that lands on a check time, a signal at start-up, keys out
// of range and mistyped, and state files whose declared sizes the file cannot hold.
#define BOOST_TEST_MODULE test_faults
#include <boost/test/unit_test.hpp>

#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>

#include <cmath>
#include <cstring>
#include <thread>

#include "cli_support.hpp"

using namespace robust;

namespace {

/// The tiny bed of tiny_run, moving (noise, flow: drag and damping at work), its checks every time unit.
std::string moving_run(const std::string& output, double t_end) {
  std::ostringstream os;
  os << tiny_run(output, t_end) << " --set run.check_interval=1 --set bed.velocity_noise=1e-2 --set fluid.shields=0.3";
  return os.str();
}

/// The bytes of a dataset as stored (its native type): equal bytes = bit for bit equal values.
std::vector<unsigned char> raw_dataset(const std::string& path, const std::string& name) {
  std::vector<unsigned char> bytes;
  edit_hdf5(path, [&](hid_t f) {
    const hid_t ds = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
    BOOST_REQUIRE(ds >= 0);
    const hid_t type = H5Dget_type(ds), native = H5Tget_native_type(type, H5T_DIR_DEFAULT), space = H5Dget_space(ds);
    bytes.resize(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)) * H5Tget_size(native));
    if (!bytes.empty()) BOOST_REQUIRE(H5Dread(ds, native, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()) >= 0);
    H5Sclose(space), H5Tclose(native), H5Tclose(type), H5Dclose(ds);
  });
  return bytes;
}

std::vector<double> doubles(const std::string& path, const std::string& name) {
  const std::vector<unsigned char> b = raw_dataset(path, name);
  std::vector<double> v(b.size() / sizeof(double));
  std::memcpy(v.data(), b.data(), v.size() * sizeof(double));
  return v;
}

const char* const kArrays[] = {"/grains/id", "/grains/species", "/grains/fixed", "/grains/radius", "/grains/mass",
                               "/grains/inertia", "/grains/x", "/grains/v", "/grains/w", "/contacts/first",
                               "/contacts/second", "/contacts/xi"};

/// A double attribute of a group (e.g. /integrator/stats handover_time); NaN if it is missing.
double group_attribute(const std::string& path, const char* group, const char* name) {
  double value = std::nan("");
  edit_hdf5(path, [&](hid_t f) {
    const hid_t g = H5Gopen2(f, group, H5P_DEFAULT);
    BOOST_REQUIRE(g >= 0);
    if (H5Aexists(g, name) > 0) {
      const hid_t a = H5Aopen(g, name, H5P_DEFAULT);
      H5Aread(a, H5T_NATIVE_DOUBLE, &value);
      H5Aclose(a);
    }
    H5Gclose(g);
  });
  return value;
}

/// Run `args` with run.wall_limit = 1e-9 s (a stop with a checkpoint at every first check) and resume it with the
/// same command until it finishes; returns how many runs it took.
int run_in_pieces(const std::string& args, const std::string& output) {
  const std::string stop = args + " --set run.wall_limit=1e-9";
  Result r = demark(stop);
  int runs = 1;
  while (r.status == 3 && runs < 100) {
    r = demark(stop + " --resume '" + output + ".checkpoint.h5'");
    ++runs;
  }
  BOOST_REQUIRE(r.status == 0);
  return runs;
}

}  // namespace

// ---- resume exactness

BOOST_AUTO_TEST_CASE(verlet_resumes_bit_for_bit) {
  TempDir dir;
  const std::string whole = dir.file("whole.h5"), pieces = dir.file("pieces.h5");
  // the uninterrupted run rebuilds its neighbour list at every step, the pieces whenever needed and at every
  // resume: equal trajectories also show the rebuild-timing invariance the resume relies on
  BOOST_REQUIRE(demark(moving_run(whole, 30) + " --set neighbor.rebuild_every=1").status == 0);
  BOOST_TEST(group_attribute(whole, "/integrator/stats", "rebuilds") > 100);
  const int runs = run_in_pieces(moving_run(pieces, 30), pieces);
  BOOST_TEST(runs >= 20);  // stopped and resumed at (nearly) every check
  for (const char* name : kArrays)
    BOOST_TEST((raw_dataset(whole, name) == raw_dataset(pieces, name)), name << " differs after " << runs << " runs");
}

BOOST_AUTO_TEST_CASE(verlet_resumes_bit_for_bit_after_sigterm) {
  TempDir dir;
  const std::string whole = dir.file("whole.h5"), pieces = dir.file("pieces.h5");
  const std::string args = moving_run(whole, 400);
  BOOST_REQUIRE(demark(args).status == 0);
  const std::string piece_args = moving_run(pieces, 400);
  const Result stopped = demark(piece_args, "timeout -s TERM 0.15 ");
  if (stopped.status == 0) return;  // a machine fast enough to finish first: nothing to resume (asserted above)
  BOOST_TEST(stopped.status == 143);
  BOOST_REQUIRE(demark(piece_args + " --resume '" + pieces + ".checkpoint.h5'").status == 0);
  for (const char* name : kArrays) BOOST_TEST((raw_dataset(whole, name) == raw_dataset(pieces, name)), name);
}

/// The largest |a − b| over the positions and velocities of two state files of the same bed.
double max_difference(const std::string& a, const std::string& b) {
  double d = 0;
  for (const char* name : {"/grains/x", "/grains/v", "/grains/w"}) {
    const std::vector<double> u = doubles(a, name), v = doubles(b, name);
    BOOST_REQUIRE(u.size() == v.size());
    for (std::size_t k = 0; k < u.size(); ++k) d = std::max(d, std::abs(u[k] - v[k]));
  }
  return d;
}

BOOST_AUTO_TEST_CASE(arkode_resumes_with_its_step_size) {
  // ARKODE's controller history and FSAL stage are not in the checkpoint: a resumed run differs at the level of
  // its tolerances, not more; the checkpoint carries the next step size
  for (const char* method : {"imex", "erk"}) {
    TempDir dir;
    const std::string whole = dir.file("whole.h5"), pieces = dir.file("pieces.h5");
    const std::string set = std::string(" --set integrator.method=") + method;
    BOOST_REQUIRE(demark(moving_run(whole, 10) + set).status == 0);
    const std::string args = moving_run(pieces, 10) + set + " --set run.wall_limit=1e-9";
    BOOST_REQUIRE(demark(args).status == 3);
    const double h_next = group_attribute(pieces + ".checkpoint.h5", "/integrator/resume", "arkode.h_next");
    BOOST_TEST((h_next > 0 && h_next < 1), method << ": h_next = " << h_next);
    run_in_pieces(args, pieces);
    const double d = max_difference(whole, pieces);
    BOOST_TEST_MESSAGE(method << ": resumed at every check, max |x, v, w difference| = " << d);
    BOOST_TEST(d < 5e-5, method << ": " << d);
  }
}


BOOST_AUTO_TEST_CASE(handover_time_survives_resumes) {
  // Verlet hands over to IMEX once |v|max < 0.1 has held for 3 time units (from t ≈ 1.02 to 4.04): a run stopped
  // and resumed at every check must keep how long the hold has lasted, and hand over at the same step
  TempDir dir;
  const std::string whole = dir.file("whole.h5"), pieces = dir.file("pieces.h5");
  auto args = [](const std::string& out) {
    return tiny_run(out, 12) + " --set run.check_interval=1 --set bed.velocity_noise=1e-2 --set "
                               "integrator.handover_method=imex --set integrator.handover_speed=0.1 --set "
                               "integrator.handover_hold=3";
  };
  BOOST_REQUIRE(demark(args(whole)).status == 0);
  const double t_whole = group_attribute(whole, "/integrator/stats", "handover_time");
  BOOST_TEST((t_whole > 4 && t_whole < 5), "handover_time = " << t_whole);
  BOOST_TEST(run_in_pieces(args(pieces), pieces) >= 10);
  const double t_pieces = group_attribute(pieces, "/integrator/stats", "handover_time");
  BOOST_TEST(t_pieces == t_whole);
}
