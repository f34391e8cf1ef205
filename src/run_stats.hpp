// run_stats.hpp — named integrator counters (steps, RHS evaluations, …) in insertion order, printed at the
// end of a run and stored in the state file. Every integrator reports in this one format.
#pragma once

#include <cstdio>
#include <string>
#include <utility>
#include <vector>

namespace dem {

struct RunStats {
  std::string integrator;   ///< e.g. "verlet", "erk:ARKODE_DORMAND_PRINCE_7_4_5"
  std::vector<std::pair<std::string, double>> counters;

  void set(const std::string& name, double value) {
    for (auto& c : counters)
      if (c.first == name) { c.second = value; return; }
    counters.emplace_back(name, value);
  }
  void add(const std::string& name, double value) { set(name, get(name) + value); }
  bool has(const std::string& name) const {
    for (const auto& c : counters)
      if (c.first == name) return true;
    return false;
  }
  double get(const std::string& name) const {
    for (const auto& c : counters)
      if (c.first == name) return c.second;
    return 0.0;
  }
  std::string format() const {
    std::string s = "integrator " + integrator + "\n";
    char buf[128];
    for (const auto& c : counters) {
      std::snprintf(buf, sizeof buf, "  %-28s %.6g\n", c.first.c_str(), c.second);
      s += buf;
    }
    return s;
  }
};

}  // namespace dem
