// test_faults.cpp — the faults a sweep of thousands of jobs meets, through the `demark` binary: a full disk (the
// output, a checkpoint, the history CSV), two runs on one output, runs stopped and resumed (bit for bit with Verlet,
// ARKODE within a bound, the hand-over time kept), a step that lands on a check time, a signal at start-up, keys out
// of range and mistyped, and state files whose declared sizes the file cannot hold.
#define BOOST_TEST_MODULE test_faults
#include <boost/test/unit_test.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/mount.h>
#include <sys/resource.h>

#include <cmath>
#include <csignal>
#include <cstring>
#include <thread>

#include "cli_support.hpp"
#include "errors.hpp"
#include "preflight.hpp"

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

/// The time of a state file, as `demark inspect` prints it.
double inspected_time_of(const std::string& file) {
  const Result r = demark("inspect '" + file + "'");
  BOOST_REQUIRE(r.status == 0);
  const std::size_t at = r.out.find("\ntime");
  BOOST_REQUIRE(at != std::string::npos);
  return std::stod(r.out.substr(at + 5));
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

namespace {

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

}  // namespace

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
  // long enough for grains to change neighbour cells many times: with the list rebuilt at every step in the
  // uninterrupted run, this also checks the rebuild-timing invariance of φ (E22) and the fluid forcing
  BOOST_REQUIRE(demark(moving_run(whole, 4000) + " --set neighbor.rebuild_every=1").status == 0);
  const std::string piece_args = moving_run(pieces, 4000);
  const Result stopped = demark(piece_args, "timeout --preserve-status -s TERM 0.2 ");
  BOOST_REQUIRE(stopped.status == 143);  // (the whole run takes ~1.6 s in Release)
  BOOST_REQUIRE(demark(piece_args + " --resume '" + pieces + ".checkpoint.h5'").status == 0);
  for (const char* name : kArrays) BOOST_TEST((raw_dataset(whole, name) == raw_dataset(pieces, name)), name);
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

// ---- a full disk

namespace {

/// A small tmpfs mounted on a fresh directory, unmounted at scope exit (needs CAP_SYS_ADMIN: root in a container
/// that allows mounts).
class Tmpfs {
 public:
  explicit Tmpfs(const std::string& size) {
    mounted_ = ::mount("tmpfs", dir_.path().c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
  }
  ~Tmpfs() {
    if (mounted_) ::umount2(dir_.path().c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }
  std::string file(const std::string& name) const { return dir_.file(name); }
  const fs::path& path() const { return dir_.path(); }

 private:
  TempDir dir_;
  bool mounted_ = false;
};

boost::test_tools::assertion_result can_mount(boost::unit_test::test_unit_id) {
  boost::test_tools::assertion_result r(Tmpfs("64k").mounted());
  r.message() << "mounting a tmpfs is not permitted here (needs root with CAP_SYS_ADMIN); the file-size-limit "
                 "cases cover the same writes";
  return r;
}

/// Shell text that runs the binary with a file-size limit of `kb` kB (SIGXFSZ ignored: the write fails, EFBIG).
std::string file_size_limit(int kb) { return "trap '' XFSZ; ulimit -f " + std::to_string(2 * kb) + "; "; }

/// Fill the device of `dir` until a write fails (the file `fill` in it).
void fill_device(const Tmpfs& dir) {
  std::ofstream out(dir.file("fill"), std::ios::binary);
  const std::string block(4096, 'x');
  while (out.write(block.data(), static_cast<std::streamsize>(block.size())) && out.flush()) {
  }
}

}  // namespace

BOOST_AUTO_TEST_CASE(full_device_is_refused_before_the_run, *boost::unit_test::precondition(can_mount)) {
  // the default scene on a 200 kB tmpfs that holds a good output: refused at once, output intact, no crash
  Tmpfs full("200k");
  TempDir src;
  BOOST_REQUIRE(demark("run --quiet --set run.t_end=50 " + output_to(src.file("good.h5"))).status == 0);
  fs::copy_file(src.file("good.h5"), full.file("out.h5"));
  const Snapshot before = snapshot(full.path());
  const Result r = demark("run --quiet --set run.t_end=50 " + output_to(full.file("out.h5")));
  expect_error(r, 1, {full.file("out.h5"), "no space", "run.output"}, "full tmpfs");
  expect_unchanged(before, full.path(), "full tmpfs");
}

BOOST_AUTO_TEST_CASE(output_that_does_not_fit) {
  // the free-space check passes (the device has room) but the file-size limit stops the final write: exit 1,
  // one line naming the file, no crash in HDF5's exit handler, no leftover .tmp
  TempDir dir;
  const std::string out = dir.file("out.h5");
  const Result r = demark(tiny_run(out, 20), file_size_limit(20));
  expect_error(r, 1, {out, "no space"}, "output over the file-size limit");
  BOOST_TEST(!fs::exists(out));
  BOOST_TEST(!fs::exists(out + ".tmp"));
}

BOOST_AUTO_TEST_CASE(failure_state_that_does_not_fit) {
  // a failed integration (v = 1e307, no drag: x overflows) whose .failed.h5 does not fit: exit 2, a line that
  // names the failure file and says "no space"
  TempDir dir;
  const std::string bed = dir.file("bed.h5"), out = dir.file("out.h5");
  BOOST_REQUIRE(demark(tiny_run(bed, 10)).status == 0);
  set_element<double>(bed, "/grains/v", H5T_NATIVE_DOUBLE, 1, 1e307);
  const Result r = demark("run --quiet --set fluid.viscosity=0 --set run.t_end=300 --set bed.sites_x=10 "
                          "--set 'bed.source=\"" + bed + "\"' " + output_to(out),
                          file_size_limit(20));
  BOOST_TEST(r.status == 2, r.err);
  BOOST_TEST(r.err.find("integration failed") != std::string::npos, r.err);
  BOOST_TEST(r.err.find("no failure state saved: state file '" + out + ".failed.h5'") != std::string::npos, r.err);
  BOOST_TEST(r.err.find("no space") != std::string::npos, r.err);
  BOOST_TEST(!fs::exists(out + ".failed.h5"));
}

BOOST_AUTO_TEST_CASE(full_device_at_a_checkpoint, *boost::unit_test::precondition(can_mount)) {
  // the device fills up while the run writes checkpoints: the run ends with exit 1 at the checkpoint that does
  // not fit, naming it, and the last good checkpoint resumes once there is room again
  Tmpfs dev("1m");
  const std::string out = dev.file("out.h5"), checkpoint = out + ".checkpoint.h5";
  const std::string args = tiny_run(out, 1e5) + " --set run.checkpoint_interval=0.01";
  Result r;
  std::thread run([&] { r = demark(args); });
  for (int k = 0; k < 2000 && !fs::exists(checkpoint); ++k) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  BOOST_TEST(fs::exists(checkpoint));
  fill_device(dev);
  run.join();
  expect_error(r, 1, {checkpoint, "no space", "the last good checkpoint is " + checkpoint}, "checkpoint on a full disk");
  fs::remove(dev.file("fill"));
  BOOST_TEST(demark(tiny_run(out, 1e5) + " --set run.t_end=" + std::to_string(inspected_time_of(checkpoint) + 5) +
                    " --resume '" + checkpoint + "'").status == 0);
}

// ---- history rows

BOOST_AUTO_TEST_CASE(history_rows_that_do_not_fit) {
  // run.history_interval = 1 with every check written: the CSV grows past the file-size limit. The run ends with
  // one line naming the CSV, a checkpoint at that check, and a CSV of whole rows that a resume appends to
  TempDir dir;
  const std::string out = dir.file("out.h5"), csv = out + ".history.csv";
  const std::string args = tiny_run(out, 2000) + " --set run.history_interval=1 --set run.check_interval=1";
  const Result r = demark(args, file_size_limit(100));
  expect_error(r, 1, {csv, "no space", "the last good checkpoint is " + out + ".checkpoint.h5"}, "history CSV");
  const std::string text = read_text(csv);
  BOOST_TEST(text.size() > 50000u);
  BOOST_TEST((text.size() <= 102400u && text.back() == '\n'));
  BOOST_REQUIRE(demark(args + " --resume '" + out + ".checkpoint.h5'").status == 0);
  std::istringstream rows(read_text(csv));
  std::size_t n = 0;
  for (std::string row; std::getline(rows, row); ++n) BOOST_TEST(std::count(row.begin(), row.end(), ',') == 14);
  BOOST_TEST(n >= 2000u);  // the header and a row at every check (the one that did not fit written again)
}

// ---- a step that lands on a check time

BOOST_AUTO_TEST_CASE(steps_that_land_on_check_times) {
  // a bed at t = 1002.168339 (as a P1 state) with steps that divide run.check_interval = 10: the step at
  // t0 + 30 lands on the check time, where (t − t0)/10 rounds to 2.999…, which used to stop the run ("does
  // not advance t = 1032.168339")
  TempDir dir;
  const std::string bed = dir.file("bed.h5");
  BOOST_REQUIRE(demark(tiny_run(bed, 10)).status == 0);
  set_double_attribute(bed, "time", 1002.168339);
  for (const char* dt : {"0.1", "0.2", "0.05", "0.25", "0.5", "0.025", "0.125"}) {
    const std::string out = dir.file(std::string("out_") + dt + ".h5");
    const Result r = demark("run --quiet --set 'bed.source=\"" + bed + "\"' --set integrator.dt=" + dt +
                            " --set run.check_interval=10 --set run.t_end=1302.168339 " + output_to(out));
    BOOST_TEST(r.status == 0, "dt = " << dt << ": " << r.err);
    BOOST_TEST(r.err.empty(), "dt = " << dt << ": " << r.err);
  }
}

// ---- a signal at start-up

BOOST_AUTO_TEST_CASE(signal_before_the_handlers) {
  // SIGTERM pending when the binary starts (blocked and raised before exec): the handler installed first in main
  // takes it, and the run stops at its first check with a checkpoint (it used to run to the end, or die unsaved)
  TempDir dir;
  const std::string out = dir.file("out.h5"), err = dir.file("err.txt");
  const pid_t pid = ::fork();
  BOOST_REQUIRE(pid >= 0);
  if (pid == 0) {
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigprocmask(SIG_BLOCK, &set, nullptr);
    ::raise(SIGTERM);  // pending across exec
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 2);
    const std::string output = "run.output=\"" + out + "\"";
    ::execl(DEM_BINARY, DEM_BINARY, "run", "--quiet", "--set", "bed.n_grains=40", "--set", "bed.sites_x=10", "--set",
            "run.t_end=1000", "--set", output.c_str(), "--set", "integrator.method=verlet", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  int raw = 0;
  BOOST_REQUIRE(::waitpid(pid, &raw, 0) == pid);
  BOOST_TEST(WIFEXITED(raw));
  BOOST_TEST(WEXITSTATUS(raw) == 143, read_text(err));
  BOOST_TEST(read_text(err).find("signal 15 at t = 10.0") != std::string::npos, read_text(err));
  BOOST_TEST(fs::exists(out + ".checkpoint.h5"));
  BOOST_TEST(!fs::exists(out));
}

// ---- declared sizes

namespace {

/// Replace dataset `name` of a state file by a chunked one of `rows` rows (× `cols` if > 0) with nothing stored.
void declare_rows(const std::string& path, const char* name, hsize_t rows, hsize_t cols) {
  edit_hdf5(path, [&](hid_t f) {
    BOOST_REQUIRE(H5Ldelete(f, name, H5P_DEFAULT) >= 0);
    const hsize_t dims[2] = {rows, cols}, chunk[2] = {1024, cols};
    const int rank = cols > 0 ? 2 : 1;
    const hid_t space = H5Screate_simple(rank, dims, nullptr), dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, rank, chunk);
    const hid_t ds = H5Dcreate2(f, name, H5T_STD_I64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    BOOST_REQUIRE(ds >= 0);
    H5Dclose(ds), H5Pclose(dcpl), H5Sclose(space);
  });
}

}  // namespace

BOOST_AUTO_TEST_CASE(declared_sizes_checked_before_allocation) {
  TempDir dir;
  const std::string good = dir.file("good.h5");
  BOOST_REQUIRE(demark(tiny_run(good, 10)).status == 0);
  struct Case {
    const char* dataset;
    hsize_t rows;
  };
  for (const Case c : {Case{"/grains/id", hsize_t{1} << 33}, Case{"/contacts/first", hsize_t{1} << 34}}) {
    const std::string bad = dir.file(std::string("bad") + (c.rows == (hsize_t{1} << 33) ? "33" : "34") + ".h5");
    fs::copy_file(good, bad);
    declare_rows(bad, c.dataset, c.rows, 0);
    const std::string out = dir.file("out.h5");
    const std::vector<std::string> names = {bad, c.dataset, "declares shape " + std::to_string(c.rows)};
    expect_error(demark("inspect '" + bad + "'"), 1, names, std::string(c.dataset) + " (inspect)");
    expect_error(demark("run --quiet --set run.t_end=200 --set 'bed.source=\"" + bad + "\"' " + output_to(out)), 1,
                 names, std::string(c.dataset) + " (bed.source)");
    expect_error(demark("run --quiet --set run.t_end=200 --resume '" + bad + "' " + output_to(out)), 1, names,
                 std::string(c.dataset) + " (--resume)");
  }
}

// ---- two runs on one output

namespace {

/// The pid in a lock file once it holds one (waits up to 10 s), or "".
std::string wait_for_lock(const std::string& lock) {
  for (int k = 0; k < 2000; ++k) {
    const std::string pid = read_text(lock);
    if (!pid.empty() && pid.back() == '\n') return pid.substr(0, pid.size() - 1);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return "";
}

}  // namespace

BOOST_AUTO_TEST_CASE(second_run_on_one_output_refuses) {
  TempDir dir;
  const std::string out = dir.file("out.h5"), lock = out + ".lock", args = tiny_run(out, 1e7);
  Result first;
  std::thread run([&] { first = demark(args); });
  const std::string pid = wait_for_lock(lock);
  BOOST_REQUIRE(!pid.empty());
  const Result second = demark(args);
  expect_error(second, 1, {out, "another run (pid " + pid + ")", lock}, "second run");
  ::kill(std::stoi(pid), SIGTERM);  // the first run (started here) stops with its checkpoint, undisturbed
  run.join();
  BOOST_TEST(first.status == 143, first.err);
  BOOST_TEST(!fs::exists(lock));  // released at exit
  BOOST_TEST(demark(tiny_run(out, inspected_time_of(out + ".checkpoint.h5") + 10) + " --resume '" + out +
                    ".checkpoint.h5'").status == 0);
}

BOOST_AUTO_TEST_CASE(stale_lock_after_sigkill_is_taken_over) {
  TempDir dir;
  const std::string out = dir.file("out.h5"), lock = out + ".lock";
  Result killed;
  std::thread run([&] { killed = demark(tiny_run(out, 1e7)); });
  const std::string pid = wait_for_lock(lock);
  BOOST_REQUIRE(!pid.empty());
  ::kill(std::stoi(pid), SIGKILL);
  run.join();
  BOOST_TEST(killed.status != 0);
  BOOST_TEST(fs::exists(lock));  // left behind, but no process holds its flock any more
  const Result r = demark(tiny_run(out, 20));
  BOOST_TEST(r.status == 0, r.err);
  BOOST_TEST(fs::exists(out));
  BOOST_TEST(!fs::exists(lock));
}

BOOST_AUTO_TEST_CASE(phases_lock_their_outputs) {
  // a phase that writes without integrating (fix-base), and a run, on an output another process holds
  TempDir dir;
  const std::string in = dir.file("in.h5"), out = dir.file("out.h5"), lock = out + ".lock";
  BOOST_REQUIRE(demark(tiny_run(in, 10)).status == 0);
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT, 0644);
  BOOST_REQUIRE(fd >= 0);
  BOOST_REQUIRE(::flock(fd, LOCK_EX | LOCK_NB) == 0);
  const std::string pid = std::to_string(::getpid());
  BOOST_REQUIRE(::write(fd, (pid + "\n").data(), pid.size() + 1) == static_cast<ssize_t>(pid.size() + 1));
  const std::vector<std::string> names = {out, "another run (pid " + pid + ")"};
  expect_error(demark("phase fix-base '" + in + "' '" + out + "' --quiet"), 1, names, "phase fix-base");
  expect_error(demark("phase settle '" + in + "' '" + out + "' --quiet --set protocol.rest_cap=20"), 1, names, "phase settle");
  BOOST_TEST(!fs::exists(out));
  ::close(fd);  // released: the phase now runs
  BOOST_TEST(demark("phase fix-base '" + in + "' '" + out + "' --quiet").status == 0);
  BOOST_TEST(fs::exists(out));
}

// ---- bounds and messages

namespace {

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;  // its shadow memory cannot start under ulimit -v
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif
#else
constexpr bool kAddressSanitizer = false;
#endif

boost::test_tools::assertion_result without_asan(boost::unit_test::test_unit_id) {
  boost::test_tools::assertion_result r(!kAddressSanitizer);
  r.message() << "under AddressSanitizer the binary cannot start with ulimit -v";
  return r;
}

}  // namespace

BOOST_AUTO_TEST_CASE(keys_out_of_range_and_mistyped) {
  TempDir dir;
  const std::string out = dir.file("out.h5");
  write_text(out, "pre-existing output\n");
  const Snapshot before = snapshot(dir.path());
  const std::string run = "run --quiet --set run.t_end=20 --set integrator.method=verlet " + output_to(out) + " ";
  expect_error(demark(run + "--set integrator.lsetup_frequency=2147483648"), 1,
               {"'integrator.lsetup_frequency' = 2147483648", "2147483647"}, "lsetup_frequency past int");
  expect_error(demark(run + "--set bed.sites_x=1000000000"), 1, {"'bed.sites_x' = 1000000000", "nearly empty"},
               "sites_x = 1e9");
  expect_error(demark(run + "--set scene.dim=3 --set bed.sites_x=100000"), 1, {"'bed.sites_x' = 100000"},
               "3D sites_x = 1e5");
  expect_error(demark(run + "--set integrator.handover_method=imex --set integrator.handover_table=NO_SUCH"), 1,
               {"key 'integrator.handover_table' = \"NO_SUCH\""}, "handover_table");
  expect_error(demark(run + "--set fluid.shield=0.3"), 1,
               {"config error in '--set fluid.shield=0.3'", "unknown key 'fluid.shield'",
                "did you mean 'fluid.shields'?"},
               "mistyped --set key");
  write_text(dir.file("c.toml"), "[contact]\nfriktion = 0.3\n");
  expect_error(demark("run '" + dir.file("c.toml") + "' " + output_to(out)), 1,
               {"c.toml", "unknown key 'contact.friktion'", "did you mean 'contact.friction'?"}, "mistyped file key");
  fs::remove(dir.file("c.toml"));
  expect_unchanged(before, dir.path(), "refused keys");
  // the lattice's own widths are still accepted: one full row of the 40 grains
  BOOST_TEST(demark(tiny_run(dir.file("row.h5"), 5) + " --set bed.sites_x=40").status == 0);
}

BOOST_AUTO_TEST_CASE(bed_over_an_address_space_cap, *boost::unit_test::precondition(without_asan)) {
  TempDir dir;
  const Result r = demark("run --quiet --set bed.n_grains=100000 --set run.t_end=20 " + output_to(dir.file("o.h5")),
                          "ulimit -v 400000; ");
  expect_error(r, 1, {"'bed.n_grains' = 100000", "ulimit -v"}, "ulimit -v");
}

// ---- the CSV writer of every phase (.series.csv, .theta_c.csv, .fgc.csv) and of the history

BOOST_AUTO_TEST_CASE(csv_writer_reports_the_row_that_does_not_fit) {
  TempDir dir;
  const std::string path = dir.file("table.csv");
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit old_limit{};
  BOOST_REQUIRE(::getrlimit(RLIMIT_FSIZE, &old_limit) == 0);
  rlimit limit = old_limit;
  limit.rlim_cur = 4000;  // bytes: rows of 35, the 115th does not fit
  BOOST_REQUIRE(::setrlimit(RLIMIT_FSIZE, &limit) == 0);
  std::string message;
  int rows = 0;
  try {
    dem::CheckedFile f(path, false);
    for (; rows < 1000; ++rows) f.print("%09d,%.12e,%5s\n", rows, 1.0 / (rows + 1), "row");
    f.close();
  } catch (const dem::FileError& e) {
    message = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  std::signal(SIGXFSZ, old_handler);
  BOOST_TEST(rows == 114);
  BOOST_TEST(message.find(path) != std::string::npos, message);
  BOOST_TEST(message.find("no space") != std::string::npos, message);
  BOOST_TEST(fs::file_size(path) == 114u * 35u);  // whole rows only: the part of the last that fitted is cut off
  // appending continues after the last whole row
  dem::CheckedFile again(path, true);
  again.print("%09d,%.12e,%5s\n", 114, 1.0, "row");
  again.close();
  BOOST_TEST(fs::file_size(path) == 115u * 35u);
}
