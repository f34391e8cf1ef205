// sweep.cpp — the jobs of a sweep file, run as `demark chain` processes, and their tables (sweep.hpp).
#include "sweep.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include <toml++/toml.h>

#include "chain.hpp"
#include "config.hpp"
#include "config_schema.hpp"
#include "errors.hpp"
#include "phases.hpp"
#include "preflight.hpp"
#include "run_scene.hpp"
#include "state_file.hpp"

namespace dem::protocols {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct Axis {
  std::string key;
  std::vector<std::string> values;  ///< TOML text
};

struct Job {
  std::string id, dir, text, hash;
  std::vector<std::string> values;  ///< one per axis, TOML text
};

struct Sweep {
  std::string path, directory;
  int processes = 0;
  std::vector<Axis> axes;
  std::vector<Job> jobs;
};

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Write atomically (tmp + rename); unchanged content is not rewritten (so file times stay, for Snakemake).
void write_text(const std::string& path, const std::string& text) {
  std::error_code ec;
  if (fs::is_regular_file(path, ec) && read_text(path) == text) return;
  {
    std::ofstream out(path + ".tmp", std::ios::binary);
    out << text;
    if (!out.flush()) throw FileError(error_message("cannot write '", shown_path(path), "'"));
  }
  fs::rename(path + ".tmp", path);
}

std::string unquoted(const std::string& v) {
  return v.size() >= 2 && v.front() == '"' && v.back() == '"' ? v.substr(1, v.size() - 2) : v;
}

std::string hex_hash(const std::string& text) {  // FNV-1a, 64 bits
  std::uint64_t h = 14695981039346656037ull;
  for (const unsigned char ch : text) h = (h ^ ch) * 1099511628211ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

void flatten_axes(const toml::table& t, const std::string& prefix, std::vector<Axis>& axes,
                  const std::string& path) {
  auto fail = [&](const std::string& key, const std::string& why) {
    throw ConfigError(error_message("sweep file '", shown_path(path), "': key 'sweep.axes.", key, "': ", why));
  };
  for (const auto& [k, node] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const toml::table* sub = node.as_table()) {
      flatten_axes(*sub, key, axes, path);
      continue;
    }
    const toml::array* a = node.as_array();
    if (!a || a->empty()) fail(key, "must be a non-empty list of values");
    if (!find_config_key(key)) fail(key, "is no config key (demark keys lists them)");
    Axis axis{key, {}};
    for (const toml::node& v : *a) {
      if (auto i = v.value_exact<std::int64_t>()) axis.values.push_back(std::to_string(*i));
      else if (v.is_floating_point()) axis.values.push_back(format_double(*v.value<double>()));
      else if (v.is_boolean()) axis.values.push_back(*v.value<bool>() ? "true" : "false");
      else if (v.is_string()) axis.values.push_back(toml_quote(v.as_string()->get()));
      else fail(key, "values must be numbers, booleans or strings");
    }
    axes.push_back(std::move(axis));
  }
}

/// A job's label: the last part of each axis key with its value, e.g. seed1_friction0.3.
std::string label_of(const std::vector<Axis>& axes, const std::vector<std::string>& values) {
  std::string label;
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const std::string& key = axes[a].key;
    std::string part = key.substr(key.rfind('.') + 1) + unquoted(values[a]);
    for (char& ch : part)
      if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '.' && ch != '-' && ch != '+' && ch != '_') ch = '_';
    label += (label.empty() ? "" : "_") + part;
  }
  return label.substr(0, 80);
}

Sweep read_sweep(const std::string& path) {
  const std::string shown = shown_path(path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw FileError(error_message("sweep file '", shown, "': no such file"));
  toml::table root;
  try {
    root = toml::parse(read_text(path), path);
  } catch (const toml::parse_error& e) {
    throw ConfigError(error_message("sweep file '", shown, "': ", e.description()));
  }
  auto fail = [&](const std::string& key, const std::string& why) {
    throw ConfigError(error_message("sweep file '", shown, "': key '", key, "': ", why));
  };
  Sweep s;
  s.path = fs::absolute(path).lexically_normal().string();
  const fs::path folder = fs::path(s.path).parent_path();
  const toml::table* t = root["sweep"].as_table();
  if (!t) fail("sweep", "a [sweep] table is required");
  for (const auto& [k, node] : *t)
    if (k != "directory" && k != "processes" && k != "axes")
      fail("sweep." + std::string(k.str()), "unknown (expected directory, processes, axes)");
  const auto dir = (*t)["directory"].value<std::string>();
  if (!dir || dir->empty()) fail("sweep.directory", "a non-empty string is required");
  s.directory = (folder / *dir).lexically_normal().string();
  if ((*t)["processes"]) {
    const auto p = (*t)["processes"].value_exact<std::int64_t>();
    if (!p || *p < 0 || *p > 1024) fail("sweep.processes", "must be an integer in [0, 1024]");
    s.processes = static_cast<int>(*p);
  }
  const toml::table* axes = (*t)["axes"].as_table();
  if (!axes || axes->empty()) fail("sweep.axes", "a table of at least one key = [values] is required");
  flatten_axes(*axes, "", s.axes, path);

  toml::table* chain = root["chain"].as_table();
  if (!chain) fail("chain", "a [chain] table is required");
  if ((*chain)["directory"]) fail("chain.directory", "set by the sweep (each job has its own directory)");
  chain->insert_or_assign("directory", ".");  // jobs run in their own directory
  if (auto in = (*chain)["input"].value<std::string>(); in && *in != "lattice" && fs::path(*in).is_relative())
    chain->insert_or_assign("input", (folder / *in).lexically_normal().string());
  toml::table chain_only;
  chain_only.insert("chain", *chain);
  std::ostringstream chain_text;
  chain_text << toml::toml_formatter(chain_only) << '\n';
  root.erase("sweep");
  root.erase("chain");
  std::ostringstream base;
  base << toml::toml_formatter(root) << '\n';

  std::vector<std::size_t> k(s.axes.size(), 0);  // the odometer over the axes, the last one fastest
  for (bool more = true; more;) {
    Job job;
    std::vector<std::string> overrides;
    for (std::size_t a = 0; a < s.axes.size(); ++a) {
      job.values.push_back(s.axes[a].values[k[a]]);
      overrides.push_back(s.axes[a].key + "=" + job.values.back());
    }
    const std::string text = apply_overrides(base.str(), overrides, shown);
    parse_config(text, shown);  // a bad value is named before anything runs
    job.text = text + "\n" + chain_text.str();
    job.hash = hex_hash(job.text);
    job.id = label_of(s.axes, job.values) + "-" + job.hash.substr(0, 8);
    job.dir = (fs::path(s.directory) / job.id).string();
    s.jobs.push_back(std::move(job));
    more = false;
    for (std::size_t a = s.axes.size(); a-- > 0;) {
      if (++k[a] < s.axes[a].values.size()) {
        more = true;
        break;
      }
      k[a] = 0;
    }
  }
  return s;
}

std::string chain_file(const Job& j) { return (fs::path(j.dir) / "chain.toml").string(); }
std::string in_job(const Job& j, const std::string& name) { return (fs::path(j.dir) / name).lexically_normal().string(); }

std::string csv_field(const std::string& v) {
  if (v.find_first_of(",\"\n") == std::string::npos) return v;
  std::string q = "\"";
  for (const char ch : v) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

std::string csv_line(const std::vector<std::string>& fields) {
  std::string line;
  for (std::size_t i = 0; i < fields.size(); ++i) line += (i ? "," : "") + csv_field(fields[i]);
  return line + "\n";
}

/// The job files (<job>/chain.toml) and <directory>/manifest.csv.
void write_jobs(const Sweep& s) {
  fs::create_directories(s.directory);
  std::vector<std::string> header = {"job"};
  for (const Axis& a : s.axes) header.push_back(a.key);
  header.insert(header.end(), {"directory", "hash"});
  std::string manifest = csv_line(header);
  for (const Job& j : s.jobs) {
    fs::create_directories(j.dir);
    std::string comment = "# a job of the sweep " + fs::path(s.path).filename().string() + ":";
    for (std::size_t a = 0; a < s.axes.size(); ++a) comment += " " + s.axes[a].key + " = " + j.values[a];
    write_text(chain_file(j), comment + "\n" + j.text);
    chain_outputs(chain_file(j));  // the chain's errors, named, before anything runs
    std::vector<std::string> row = {j.id};
    for (const std::string& v : j.values) row.push_back(unquoted(v));
    row.insert(row.end(), {j.dir, j.hash});
    manifest += csv_line(row);
  }
  write_text((fs::path(s.directory) / "manifest.csv").string(), manifest);
}

std::vector<ChainOutput> outputs_of(const Job& j) {
  std::error_code ec;
  if (!fs::is_regular_file(chain_file(j), ec)) return {};
  return chain_outputs(chain_file(j));
}

bool job_done(const Job& j) {
  const std::vector<ChainOutput> outs = outputs_of(j);
  if (outs.empty()) return false;
  for (const ChainOutput& o : outs)
    if (!phase_done(in_job(j, o.output), o.kind)) return false;
  return true;
}

std::string job_state(const Job& j) {
  if (job_done(j)) return "done";
  std::error_code ec;
  if (fs::exists(in_job(j, "running.pid"), ec)) {
    const long pid = std::strtol(read_text(in_job(j, "running.pid")).c_str(), nullptr, 10);
    if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) == 0) return "running";
  }
  if (fs::exists(in_job(j, "failed.txt"), ec)) return "failed";
  for (const ChainOutput& o : outputs_of(j))
    if (fs::exists(in_job(j, o.output), ec) || fs::exists(in_job(j, o.output + ".checkpoint.h5"), ec)) return "started";
  return "pending";
}

bool parse_number(const std::string& s, double* x) {
  if (s.empty()) return false;
  char* end = nullptr;
  *x = std::strtod(s.c_str(), &end);
  return *end == '\0';
}

/// Rows keyed by column, the columns in first-seen order.
struct Table {
  std::vector<std::string> columns;
  std::vector<std::map<std::string, std::string>> rows;
  void set(std::map<std::string, std::string>& row, const std::string& column, const std::string& value) {
    if (std::find(columns.begin(), columns.end(), column) == columns.end()) columns.push_back(column);
    row[column] = value;
  }
  std::string csv() const {
    std::string text = csv_line(columns);
    for (const auto& row : rows) {
      std::vector<std::string> fields;
      for (const std::string& c : columns) fields.push_back(row.count(c) ? row.at(c) : "");
      text += csv_line(fields);
    }
    return text;
  }
};

/// The tables as one HDF5 file, a group per table and a dataset per column: float64 where every value is a number
/// (NaN for none), else variable-length strings. Written as <path>.tmp and renamed.
void write_tables_h5(const std::string& path, const std::vector<std::pair<std::string, const Table*>>& tables) {
  const std::string tmp = path + ".tmp";
  H5E_auto2_t old_func = nullptr;
  void* old_data = nullptr;
  H5Eget_auto2(H5E_DEFAULT, &old_func, &old_data);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  bool ok = true;
  const hid_t file = H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ok = file >= 0;
  const hid_t strings = H5Tcopy(H5T_C_S1);
  H5Tset_size(strings, H5T_VARIABLE);
  H5Tset_cset(strings, H5T_CSET_UTF8);
  for (const auto& [name, table] : tables) {
    if (!ok) break;
    const hid_t group = H5Gcreate2(file, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ok = group >= 0;
    const hsize_t n = table->rows.size();
    const hid_t space = H5Screate_simple(1, &n, nullptr);
    for (const std::string& c : table->columns) {
      if (!ok) break;
      std::vector<double> x(n, std::nan(""));
      std::vector<std::string> text(n);
      bool numeric = true;
      for (std::size_t r = 0; r < n; ++r) {
        const auto it = table->rows[r].find(c);
        if (it == table->rows[r].end() || it->second.empty()) continue;
        text[r] = it->second;
        numeric = numeric && parse_number(it->second, &x[r]);
      }
      const bool as_numbers = numeric && c != "job";
      const hid_t set = H5Dcreate2(group, c.c_str(), as_numbers ? H5T_IEEE_F64LE : strings, space, H5P_DEFAULT,
                                   H5P_DEFAULT, H5P_DEFAULT);
      std::vector<const char*> ptrs;
      for (const std::string& t : text) ptrs.push_back(t.c_str());
      ok = set >= 0 && (n == 0 || H5Dwrite(set, as_numbers ? H5T_NATIVE_DOUBLE : strings, H5S_ALL, H5S_ALL,
                                           H5P_DEFAULT, as_numbers ? static_cast<const void*>(x.data())
                                                                   : static_cast<const void*>(ptrs.data())) >= 0);
      if (set >= 0) H5Dclose(set);
    }
    H5Sclose(space);
    if (group >= 0) H5Gclose(group);
  }
  H5Tclose(strings);
  if (file >= 0) ok = H5Fclose(file) >= 0 && ok;
  H5Eset_auto2(H5E_DEFAULT, old_func, old_data);
  std::error_code ec;
  if (!ok) {
    fs::remove(tmp, ec);
    throw FileError(error_message("cannot write '", shown_path(path), "'"));
  }
  fs::rename(tmp, path);
}

/// Record fields that are no measurement: the phase and its times, paths, the request key.
bool is_bookkeeping(const std::string& field) {
  return field == "phase" || field == "t_start" || field == "wall_s" || field == "reference" || field == "series" ||
         field == "integrator" || field == "request" || field.rfind("stats.", 0) == 0;
}

int aggregate(const Sweep& s, bool quiet) {
  Table table, wall;
  const std::size_t n_fixed = 2 + s.axes.size();  // job, the axes, state
  for (const Job& j : s.jobs) {
    std::map<std::string, std::string> row, wrow;
    table.set(row, "job", j.id);
    wall.set(wrow, "job", j.id);
    for (std::size_t a = 0; a < s.axes.size(); ++a) table.set(row, s.axes[a].key, unquoted(j.values[a]));
    const std::string state = job_state(j);
    table.set(row, "state", state);
    double total = 0.0;
    for (const ChainOutput& o : outputs_of(j)) {
      const std::string file = in_job(j, o.output);
      if (!phase_done(file, o.kind)) continue;
      StateFileMeta meta;
      read_state_file(file, &meta);
      const ProtocolRecord& rec = meta.protocol.back();
      for (const auto& [field, value] : rec)
        if (!is_bookkeeping(field)) table.set(row, o.name + "." + field, value);
      double u = 0.0, v = 0.0;
      if (o.kind == "flow" && parse_number(record_field(rec, "u_g_mean"), &u) &&
          parse_number(record_field(rec, "v_f0"), &v) && v != 0.0)
        table.set(row, o.name + ".u_g_mean_over_v_f0", record_number(u / v));
      double w = 0.0;
      if (parse_number(record_field(rec, "wall_s"), &w)) total += w;
      wall.set(wrow, o.name + ".wall_s", record_field(rec, "wall_s"));
    }
    wall.set(wrow, "total_wall_s", record_number(total));
    table.rows.push_back(row);
    wall.rows.push_back(wrow);
  }

  // the means over the seeds: groups of done jobs with equal values of the other axes; numeric columns only
  std::vector<std::string> numeric;
  for (std::size_t c = n_fixed; c < table.columns.size(); ++c) {
    bool all = true, any = false;
    for (const auto& row : table.rows) {
      const auto it = row.find(table.columns[c]);
      double x = 0.0;
      if (it == row.end() || it->second.empty()) continue;
      any = true;
      all = all && parse_number(it->second, &x);
    }
    if (all && any) numeric.push_back(table.columns[c]);
  }
  std::vector<std::size_t> group_axes;
  for (std::size_t a = 0; a < s.axes.size(); ++a)
    if (s.axes[a].key != "bed.seed") group_axes.push_back(a);
  std::vector<std::vector<std::string>> groups;
  std::vector<std::vector<std::size_t>> members;
  for (std::size_t r = 0; r < s.jobs.size(); ++r) {
    if (table.rows[r].at("state") != "done") continue;
    std::vector<std::string> key;
    for (const std::size_t a : group_axes) key.push_back(unquoted(s.jobs[r].values[a]));
    const auto it = std::find(groups.begin(), groups.end(), key);
    if (it == groups.end()) groups.push_back(key), members.push_back({r});
    else members[static_cast<std::size_t>(it - groups.begin())].push_back(r);
  }
  Table means;
  for (std::size_t g = 0; g < groups.size(); ++g) {
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < group_axes.size(); ++i) means.set(row, s.axes[group_axes[i]].key, groups[g][i]);
    means.set(row, "n_jobs", std::to_string(members[g].size()));
    for (const std::string& c : numeric) {
      std::vector<double> xs;
      for (const std::size_t r : members[g]) {
        double x = 0.0;
        const auto it = table.rows[r].find(c);
        if (it != table.rows[r].end() && parse_number(it->second, &x) && std::isfinite(x)) xs.push_back(x);
      }
      double mean = 0.0, sq = 0.0;
      for (const double x : xs) mean += x / static_cast<double>(xs.size());
      for (const double x : xs) sq += (x - mean) * (x - mean);
      const double n = static_cast<double>(xs.size());
      means.set(row, c + ".mean", xs.empty() ? "" : record_number(mean));
      means.set(row, c + ".sem", xs.size() < 2 ? "" : record_number(std::sqrt(sq / (n - 1) / n)));
    }
    means.rows.push_back(row);
  }
  fs::create_directories(s.directory);
  const fs::path d(s.directory);
  write_text((d / "table.csv").string(), table.csv());
  write_text((d / "wall.csv").string(), wall.csv());
  write_text((d / "means.csv").string(), means.csv());
  write_tables_h5((d / "tables.h5").string(), {{"table", &table}, {"means", &means}, {"wall", &wall}});
  if (!quiet)
    std::printf("sweep tables: %s (%zu jobs), %s, %s (%zu groups), %s\n", (d / "table.csv").c_str(), s.jobs.size(),
                (d / "wall.csv").c_str(), (d / "means.csv").c_str(), groups.size(), (d / "tables.h5").c_str());
  return 0;
}

volatile sig_atomic_t g_signal = 0;
extern "C" void on_signal(int sig) { g_signal = sig; }

/// Start `demark chain chain.toml` in the job's directory, its output appended to stdout.log and stderr.log.
pid_t spawn_job(const Job& j, const std::string& exe) {
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  if (::chdir(j.dir.c_str()) != 0) ::_exit(127);
  const int out = ::open("stdout.log", O_WRONLY | O_CREAT | O_APPEND, 0644);
  const int err = ::open("stderr.log", O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (out < 0 || err < 0 || ::dup2(out, 1) < 0 || ::dup2(err, 2) < 0) ::_exit(127);
  ::signal(SIGINT, SIG_DFL);
  ::signal(SIGTERM, SIG_DFL);
  ::execl(exe.c_str(), "demark", "chain", "chain.toml", static_cast<char*>(nullptr));
  ::_exit(127);
}

/// The last `n` lines of a file from byte `offset` on.
std::string tail(const std::string& path, std::uintmax_t offset, int n) {
  const std::string text = read_text(path);
  const std::string part = offset < text.size() ? text.substr(offset) : "";
  std::size_t start = part.size();
  while (start > 0 && part[start - 1] == '\n') --start;  // trailing newlines
  for (int k = 0; k < n && start > 0; ++k) {  // back over n newlines, or to the start
    const std::size_t nl = part.rfind('\n', start - 1);
    start = nl == std::string::npos ? 0 : nl;
  }
  return part.substr(start > 0 ? start + 1 : 0);
}

std::string last_line(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t.substr(t.rfind('\n') == std::string::npos ? 0 : t.rfind('\n') + 1);
}

std::string seconds_text(double s) {
  char buf[32];
  if (s < 120) std::snprintf(buf, sizeof buf, "%.0f s", s);
  else if (s < 7200) std::snprintf(buf, sizeof buf, "%.1f min", s / 60);
  else std::snprintf(buf, sizeof buf, "%.1f h", s / 3600);
  return buf;
}

}  // namespace

int run_sweep(const std::string& path, int processes, bool quiet) {
  const Sweep s = read_sweep(path);
  write_jobs(s);
  int p = processes > 0 ? processes : s.processes > 0 ? s.processes : static_cast<int>(std::thread::hardware_concurrency());
  p = std::max(1, p);
  std::vector<std::size_t> todo;
  std::size_t done = 0, failed = 0;
  for (std::size_t k = s.jobs.size(); k-- > 0;) {
    if (job_done(s.jobs[k])) ++done;
    else todo.push_back(k);  // reversed: taken from the back, so in order
  }
  std::fprintf(stderr, "demark sweep: %zu jobs (%zu done before), %zu to run, %d at a time; %s\n", s.jobs.size(), done,
               todo.size(), p, s.directory.c_str());
  const std::string exe = fs::read_symlink("/proc/self/exe").string();
  struct Running {
    std::size_t job;
    Clock::time_point start;
    std::uintmax_t err_offset;
  };
  std::map<pid_t, Running> running;
  struct sigaction sa {}, old_int {}, old_term {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, &old_int);
  ::sigaction(SIGTERM, &sa, &old_term);
  g_signal = 0;
  const Clock::time_point start = Clock::now();
  Clock::time_point last_progress = start;
  double job_seconds = 0.0;
  std::size_t finished = 0;  // jobs this run finished (done or failed), for the ETA
  auto progress = [&] {
    last_progress = Clock::now();
    if (quiet) return;
    const double elapsed = std::chrono::duration<double>(last_progress - start).count();
    std::string eta = "?";
    if (finished > 0)
      eta = seconds_text(job_seconds / static_cast<double>(finished) *
                         static_cast<double>(todo.size() + running.size()) / p);
    std::fprintf(stderr, "demark sweep: %zu/%zu done, %zu running, %zu failed, %zu pending; elapsed %s, ETA %s\n",
                 done, s.jobs.size(), running.size(), failed, todo.size(), seconds_text(elapsed).c_str(), eta.c_str());
  };
  bool stopping = false;
  while (!todo.empty() || !running.empty()) {
    if (g_signal && !stopping) {
      stopping = true;
      std::fprintf(stderr, "demark sweep: signal %d: stopping %zu running jobs (they checkpoint)\n",
                   static_cast<int>(g_signal), running.size());
      for (const auto& [pid, r] : running) ::kill(pid, SIGTERM);
      todo.clear();
    }
    bool changed = false;
    while (!stopping && !todo.empty() && static_cast<int>(running.size()) < p) {
      const Job& j = s.jobs[todo.back()];
      std::error_code ec;
      fs::remove(in_job(j, "failed.txt"), ec);
      const std::uintmax_t offset = fs::exists(in_job(j, "stderr.log"), ec) ? fs::file_size(in_job(j, "stderr.log"), ec) : 0;
      const pid_t pid = spawn_job(j, exe);
      if (pid < 0) throw FileError("cannot start a job process (fork failed)");
      write_text(in_job(j, "running.pid"), std::to_string(pid) + "\n");
      running[pid] = {todo.back(), Clock::now(), offset};
      todo.pop_back();
      changed = true;
    }
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, WNOHANG);
    if (pid > 0 && running.count(pid)) {
      const Running r = running[pid];
      running.erase(pid);
      const Job& j = s.jobs[r.job];
      std::error_code ec;
      fs::remove(in_job(j, "running.pid"), ec);
      const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      if (code == 0 && job_done(j)) {
        ++done;
      } else if (!(stopping && (code == 130 || code == 143))) {
        ++failed;
        const std::string t = tail(in_job(j, "stderr.log"), r.err_offset, 20);
        write_text(in_job(j, "failed.txt"), error_message("exit status ", code, "\n", t));
        std::fprintf(stderr, "demark sweep: job %s failed (exit status %d): %s (%s)\n", j.id.c_str(), code,
                     last_line(t).c_str(), in_job(j, "failed.txt").c_str());
      }
      job_seconds += std::chrono::duration<double>(Clock::now() - r.start).count();
      ++finished;
      changed = true;
    } else if (pid <= 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (changed || Clock::now() - last_progress > std::chrono::seconds(30)) progress();
  }
  ::sigaction(SIGINT, &old_int, nullptr);
  ::sigaction(SIGTERM, &old_term, nullptr);
  if (stopping) return 128 + static_cast<int>(g_signal);
  aggregate(s, quiet);
  std::fprintf(stderr, "demark sweep: %zu of %zu jobs done, %zu failed, wall %s\n", done, s.jobs.size(), failed,
               seconds_text(std::chrono::duration<double>(Clock::now() - start).count()).c_str());
  return failed > 0 ? 4 : 0;
}

int sweep_status(const std::string& path) {
  const Sweep s = read_sweep(path);
  std::size_t width = 3;
  for (const Job& j : s.jobs) width = std::max(width, j.id.size());
  std::map<std::string, int> count;
  std::printf("%-*s  %-8s", static_cast<int>(width), "job", "state");
  for (const Axis& a : s.axes) std::printf("  %s", a.key.c_str());
  std::printf("\n");
  for (const Job& j : s.jobs) {
    const std::string state = job_state(j);
    ++count[state];
    std::printf("%-*s  %-8s", static_cast<int>(width), j.id.c_str(), state.c_str());
    for (std::size_t a = 0; a < s.axes.size(); ++a)
      std::printf("  %*s", static_cast<int>(s.axes[a].key.size()), unquoted(j.values[a]).c_str());
    std::printf("\n");
    if (state == "failed") std::printf("    %s\n", last_line(read_text(in_job(j, "failed.txt"))).c_str());
  }
  std::printf("%zu jobs:", s.jobs.size());
  for (const auto& [state, n] : count) std::printf(" %d %s", n, state.c_str());
  std::printf("; %s\n", s.directory.c_str());
  return 0;
}

int aggregate_sweep(const std::string& path) { return aggregate(read_sweep(path), false); }

int write_snakemake(const std::string& path, const std::string& directory) {
  const Sweep s = read_sweep(path);
  write_jobs(s);
  const std::vector<ChainOutput> outs = chain_outputs(chain_file(s.jobs.front()));
  const std::string last = fs::path(outs.back().output).lexically_normal().string();
  auto sh = [](const std::string& p) {  // a shell word
    std::string q = "'";
    for (const char ch : p) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
    return q + "'";
  };
  auto py = [](const std::string& p) { return toml_quote(p); };  // a Python string literal
  const std::string exe = fs::read_symlink("/proc/self/exe").string();
  auto rule_shell = [](const std::string& cmd) {  // a Snakemake shell string: braces doubled, then a literal
    std::string escaped;
    for (const char ch : cmd) escaped += ch == '{' ? "{{" : ch == '}' ? "}}" : std::string(1, ch);
    return escaped;
  };
  const std::string job_cmd = rule_shell("cd " + sh(s.directory) + "/") + "{wildcards.job}" +
                              rule_shell(" && " + sh(exe) + " chain chain.toml >> stdout.log 2>> stderr.log");
  const std::string table_cmd = rule_shell(sh(exe) + " sweep " + sh(s.path) + " --aggregate");
  fs::create_directories(directory);
  std::ostringstream f;
  f << "# The sweep " << s.path << " as a Snakemake workflow, written by `demark sweep --snakemake`.\n"
    << "# Locally: snakemake -s Snakefile -j N.  On SLURM: snakemake -s Snakefile --slurm -j 100 \\\n"
    << "#   --default-resources runtime=720 (or --cluster \"sbatch -t 12:00:00 -c 1\" -j 100).\n"
    << "# Rerunning resumes: a job interrupted (a time limit, run.wall_limit) goes on from its checkpoint.\n"
    << "workdir: " << py(fs::absolute(directory).lexically_normal().string()) << "\n"
    << "ROOT = " << py(s.directory) << "\n"
    << "JOBS = [";
  for (std::size_t k = 0; k < s.jobs.size(); ++k) f << (k ? ", " : "") << py(s.jobs[k].id);
  f << "]\n"
    << "wildcard_constraints:\n    job=\"[^/]+\"\n\n"
    << "rule all:\n    input: ROOT + \"/table.csv\"\n\n"
    << "rule job:\n"
    << "    input: ROOT + \"/{job}/chain.toml\"\n"
    << "    output: ROOT + " << py("/{job}/" + last) << "\n"
    << "    log: ROOT + \"/{job}/stderr.log\"\n"
    << "    shell: " << py(job_cmd) << "\n\n"
    << "rule table:\n"
    << "    input: expand(ROOT + " << py("/{job}/" + last) << ", job=JOBS)\n"
    << "    output: ROOT + \"/table.csv\", ROOT + \"/wall.csv\", ROOT + \"/means.csv\", ROOT + \"/tables.h5\"\n"
    << "    shell: " << py(table_cmd) << "\n";
  write_text((fs::path(directory) / "Snakefile").string(), f.str());
  std::printf("snakemake workflow: %s (%zu jobs); run it with snakemake -s %s -j N\n",
              (fs::path(directory) / "Snakefile").c_str(), s.jobs.size(), (fs::path(directory) / "Snakefile").c_str());
  return 0;
}

}  // namespace dem::protocols
