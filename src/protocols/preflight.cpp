#include "preflight.hpp"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <utility>

#include "errors.hpp"
#include "run_scene.hpp"

namespace dem {

namespace {

namespace fs = std::filesystem;

// A step h is resolvable at time scale T if h >= kMinRelativeStep * T: t + h then differs from t by about
// 1e6 ulps, so steps neither round to nothing (the run spinning at t = 1e12) nor get distorted by rounding.
constexpr double kMinRelativeStep = 1e-10;
// More stopping tests than this is a run that crawls (check_interval = 1e-300).
constexpr double kMaxChecks = 1e10;
// Generous bytes per grain: the bed and its copies, ~6 neighbour slots with ζ, and the integrator's vectors
// (ARKODE keeps ~15 state-sized vectors and a sparse Jacobian). Only meant to refuse the absurd early.
constexpr double kBytesPerGrain = 8192;

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

[[noreturn]] void fail_output(const std::string& output, const std::string& why) {
  throw ConfigError(error_message("key 'run.output' = \"", shown_path(output), "\": ", why));
}

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
  return fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec);
}

std::string gigabytes(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g GB", bytes / 1e9);
  return buf;
}

}  // namespace

std::string shown_path(const std::string& path) {
  constexpr std::size_t kMax = 200;
  if (path.size() <= kMax) return path;
  return path.substr(0, kMax) + error_message("... (", path.size(), " characters)");
}

void check_memory(std::int64_t n_grains, const std::string& what) {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return;  // unknown: let the allocator decide
  const double need = static_cast<double>(n_grains) * kBytesPerGrain;
  const double have = static_cast<double>(pages) * static_cast<double>(page);
  if (need > have)
    throw ConfigError(error_message(what, ": ", n_grains, " grains need about ", gigabytes(need),
                                    " of memory, more than this machine's ", gigabytes(have)));
  // a job's cap (ulimit -v, a batch system's memory limit on the address space), less what is mapped already
  rlimit cap{};
  if (::getrlimit(RLIMIT_AS, &cap) != 0 || cap.rlim_cur == RLIM_INFINITY) return;
  long mapped_pages = 0;
  if (std::FILE* statm = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(statm, "%ld", &mapped_pages) != 1) mapped_pages = 0;
    std::fclose(statm);
  }
  const double left = static_cast<double>(cap.rlim_cur) - static_cast<double>(mapped_pages) * static_cast<double>(page);
  if (need > left)
    throw ConfigError(error_message(what, ": ", n_grains, " grains need about ", gigabytes(need),
                                    " of memory, more than the ", gigabytes(std::max(left, 0.0)),
                                    " left under this process's address-space limit (ulimit -v)"));
}

void check_lattice(const SceneConfig& config) {
  const BedSpec& b = config.bed;
  check_memory(b.n_grains, error_message("key 'bed.n_grains' = ", b.n_grains));
  if (b.sites_x <= 0) return;  // the default width
  const int dim = config.physics.dim;
  const double per_layer = dim == 2 ? double(b.sites_x) : double(b.sites_x) * double(b.sites_x);
  const double most = std::max(10.0 * b.n_grains, dim == 2 ? 200.0 : 169.0);
  if (per_layer > most)
    throw ConfigError(error_message("key 'bed.sites_x' = ", b.sites_x, ": ", per_layer, " lattice sites per layer ",
                                    "for ", b.n_grains, " grains (bed.n_grains); at most ", most,
                                    " (10 per grain): the box would be nearly empty"));
}

class OutputLock {
 public:
  OutputLock(std::string path, int fd) : path_(std::move(path)), fd_(fd) {}
  ~OutputLock() {
    ::unlink(path_.c_str());  // while still holding the flock: a waiting run then sees another inode and retries
    ::close(fd_);
  }
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

 private:
  std::string path_;
  int fd_;
};

namespace {

/// The other run's pid as its lock file says, or "unknown".
std::string lock_holder(int fd) {
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  std::string pid = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
  pid.erase(pid.find_last_not_of(" \n") + 1);
  return pid.empty() ? "unknown" : pid;
}

OutputClaim claim_output(const std::string& output) {
  static std::map<std::string, std::weak_ptr<OutputLock>> held;  // this process's claims, by lock path
  std::error_code ec;
  const std::string lock = fs::weakly_canonical(fs::path(output + ".lock"), ec).string();
  if (const OutputClaim claim = held[lock].lock()) return claim;
  for (int attempt = 0; attempt < 10; ++attempt) {
    const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) fail_output(output, error_message("cannot create the lock file '", shown_path(lock), "': ",
                                                  std::strerror(errno)));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      const std::string pid = lock_holder(fd);
      ::close(fd);
      if (err == EWOULDBLOCK)
        fail_output(output, error_message("another run (pid ", pid, ") is writing it (lock '",
                                          shown_path(output + ".lock"), "'); this one leaves it alone"));
      return nullptr;  // a file system without flock: run unlocked, as before locks existed
    }
    // the previous holder may have removed the file between our open and our flock: lock the file that is there
    struct stat have {}, there {};
    if (::fstat(fd, &have) != 0 || ::stat(lock.c_str(), &there) != 0 || have.st_ino != there.st_ino ||
        have.st_dev != there.st_dev) {
      ::close(fd);
      continue;
    }
    // a pid already in the file is a run killed without releasing it (SIGKILL): its flock went with it
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
      const int err = errno;
      ::close(fd);
      ::unlink(lock.c_str());
      fail_output(output, error_message("cannot write the lock file '", shown_path(lock), "': ", write_error_text(err)));
    }
    auto claim = std::make_shared<OutputLock>(lock, fd);
    held[lock] = claim;
    return claim;
  }
  fail_output(output, error_message("cannot lock '", shown_path(lock), "': it keeps being replaced"));
}

}  // namespace

OutputClaim check_output_path(const std::string& output, const std::vector<std::string>& inputs) {
  std::error_code ec;
  const fs::path out(output);
  if (output.back() == '/' || fs::is_directory(out, ec)) fail_output(output, "is a directory, not a file name");
  const fs::file_status status = fs::symlink_status(out, ec);
  if (fs::exists(status) && !fs::is_regular_file(status))
    fail_output(output, "exists and is not a regular file (it would be replaced)");
  for (const std::string& in : inputs)
    for (const std::string& written : {output, output + ".failed.h5"})
      if (!in.empty() && same_file(written, in))
        fail_output(output, error_message("'", shown_path(written), "' is the input '", shown_path(in),
                                          "'; writing it would replace the input"));

  // the directory: created now as the final write would create it, then a probe file made and removed
  const fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  if (!fs::exists(dir, ec)) {
    fs::create_directories(dir, ec);
    if (ec) fail_output(output, error_message("cannot create directory '", shown_path(dir.string()), "': ", ec.message()));
  }
  if (!fs::is_directory(dir, ec)) fail_output(output, error_message("'", shown_path(dir.string()), "' is not a directory"));
  // as long as the longest name written next to the output (<output>.checkpoint.prev.h5)
  const std::string probe = output + error_message(".probe", ::getpid() % 1000000, "-demark");
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
  if (fd < 0) fail_output(output, error_message("cannot create files there: ", std::strerror(errno)));
  ::close(fd);
  ::unlink(probe.c_str());
  return claim_output(output);
}

void check_free_space(const std::string& output, std::size_t file_bytes, int copies) {
  const fs::path dir = fs::path(output).parent_path().empty() ? fs::path(".") : fs::path(output).parent_path();
  struct statvfs v {};
  if (::statvfs(dir.c_str(), &v) != 0) return;  // unknown: the writes themselves are checked
  const double free_bytes = static_cast<double>(v.f_bavail) * static_cast<double>(v.f_frsize);
  const double need = 1.25 * static_cast<double>(copies) * static_cast<double>(file_bytes);
  if (need > free_bytes)
    fail_output(output, error_message("no space for the run's state files: about ", std::lround(need / 1e3),
                                      " kB needed (", copies, " files of ", std::lround(file_bytes / 1e3),
                                      " kB), ", std::lround(free_bytes / 1e3), " kB free on the device"));
}

void check_run_scales(const SceneConfig& config, double t0, const std::string& box_from, bool dt_derived,
                      const std::string& bed_origin) {
  const PhysicsParams& p = config.physics;
  const RunSettings& run = config.run;

  // minimum image (E19) for every box length, derived or explicit
  const double min_length = 2.0 * (p.grains.ratio(p.dim) + config.neighbor.skin);
  if (!(std::isfinite(p.box_length) && p.box_length > min_length))
    throw ConfigError(error_message(box_from, ": box length L = ", p.box_length,
                                    " must be finite and > 2*(sigma_l + neighbor.skin) = ", min_length,
                                    " for the minimum image"));

  if (!(run.t_end > t0))
    throw ConfigError(error_message("key 'run.t_end' = ", run.t_end, ": not after the time of the initial bed, t = ",
                                    t0, " (", bed_origin, "); there is nothing to run"));
  const double scale = std::max({std::abs(t0), std::abs(run.t_end), 1.0});
  const auto require_resolvable = [&](double h, const std::string& what) {
    if (!(h >= kMinRelativeStep * scale))
      throw ConfigError(error_message(what, ": a step of ", h, " cannot advance t at the run's time scale ", scale,
                                      " (needs >= ", kMinRelativeStep * scale, ")"));
  };
  require_resolvable(run.check_interval, error_message("key 'run.check_interval' = ", run.check_interval));
  if ((run.t_end - t0) / run.check_interval > kMaxChecks)
    throw ConfigError(error_message("key 'run.check_interval' = ", run.check_interval, ": ",
                                    (run.t_end - t0) / run.check_interval, " stopping tests to reach run.t_end = ",
                                    run.t_end, " (at most ", kMaxChecks, ")"));
  // the contact time sets every integrator's step (t_c/50 is Verlet's default)
  require_resolvable(default_time_step(p), error_message("key 'contact.stiffness' = ", p.contact.stiffness,
                                                         " (contact time t_c/50 = ", default_time_step(p), ")"));
  const IntegratorSettings& in = config.integrator;
  const bool verlet = is_verlet(in.method);
  if ((verlet || in.fixed_step) && !dt_derived) {
    const std::string key = error_message("key 'integrator.dt' = ", in.dt);
    require_resolvable(in.dt, key);
    // a step longer than run.check_interval is fine: checks never cut a step (§8.0), one step may pass several
  }
  if (in.method == IntegratorMethod::Mri)
    require_resolvable(in.slow_step, error_message("key 'integrator.slow_step' = ", in.slow_step));
}

std::string previous_checkpoint(const std::string& checkpoint) {
  const std::string stem = ends_with(checkpoint, ".h5") ? checkpoint.substr(0, checkpoint.size() - 3) : checkpoint;
  return stem + ".prev.h5";
}

Bed read_resume_state(const std::string& path, StateFileMeta* meta, std::string* used, bool warn) {
  *used = path;
  try {
    return read_state_file(path, meta);
  } catch (const FileError& e) {
    // a checkpoint killed or damaged: the one before it is kept for exactly this case
    const std::string prev = previous_checkpoint(path);
    std::error_code ec;
    if (!ends_with(path, ".checkpoint.h5") || !fs::is_regular_file(prev, ec)) throw;
    if (warn)
      std::fprintf(stderr, "demark: warning: %s; resuming from the previous checkpoint '%s'\n", e.what(),
                   shown_path(prev).c_str());
    *used = prev;
    return read_state_file(prev, meta);
  }
}

CheckedFile::CheckedFile(const std::string& path, bool append)
    : path_(path), fd_(::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC | (append ? O_APPEND : O_TRUNC), 0644)) {
  if (fd_ < 0) fail(errno);
  size_ = ::lseek(fd_, 0, SEEK_END);
}

CheckedFile::~CheckedFile() {
  if (fd_ >= 0) ::close(fd_);
}

void CheckedFile::print(const char* format, ...) {
  std::va_list args, again;
  va_start(args, format);
  va_copy(again, args);
  std::vector<char> buf(512);
  int n = std::vsnprintf(buf.data(), buf.size(), format, args);
  if (n >= static_cast<int>(buf.size())) {
    buf.resize(static_cast<std::size_t>(n) + 1);
    n = std::vsnprintf(buf.data(), buf.size(), format, again);
  }
  va_end(again);
  va_end(args);
  if (n < 0) throw std::logic_error("CheckedFile::print: bad format");
  for (int done = 0; done < n;) {
    const ssize_t w = ::write(fd_, buf.data() + done, static_cast<std::size_t>(n - done));
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int err = w < 0 ? errno : ENOSPC;
      if (::ftruncate(fd_, size_) != 0) {}  // the part of the row that fitted goes again (best effort)
      fail(err);
    }
    done += static_cast<int>(w);
  }
  size_ += n;
}

void CheckedFile::close() {
  const int fd = std::exchange(fd_, -1);
  if (fd >= 0 && ::close(fd) != 0) fail(errno);
}

void CheckedFile::fail(int err) {
  throw FileError(error_message("cannot write '", shown_path(path_), "': ", write_error_text(err)));
}

void remove_stale_tmp(const std::vector<std::string>& paths) {
  for (const std::string& p : paths) {
    std::error_code ec;
    const std::string tmp = p + ".tmp";
    if (fs::is_regular_file(fs::symlink_status(tmp, ec))) fs::remove(tmp, ec);
  }
}

}  // namespace dem
