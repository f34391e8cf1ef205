// state_file_check.cpp — consistency of a Bed and of the metadata, checked before writing and after reading.
#include <cmath>
#include <string>

#include "state_file_hdf5.hpp"

namespace dem::state_file_detail {
namespace {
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
}  // namespace

std::string bed_problem(const Bed& bed) {
  if (bed.dim != 2 && bed.dim != 3) return error_message("dim = ", bed.dim, ", expected 2 or 3");
  const Eigen::Index n = bed.n_grains();
  const auto n_size = static_cast<std::size_t>(n);
  if (bed.grain_id.size() != n_size) return error_message("grain_id has ", bed.grain_id.size(), " entries, radius ", n);
  if (bed.species.size() != n_size) return error_message("species has ", bed.species.size(), " entries, radius ", n);
  if (bed.fixed.size() != n_size) return error_message("fixed has ", bed.fixed.size(), " entries, radius ", n);
  if (bed.mass.size() != n) return error_message("mass has ", bed.mass.size(), " entries, radius ", n);
  if (bed.inertia.size() != n) return error_message("inertia has ", bed.inertia.size(), " entries, radius ", n);
  if (!bed.surface.empty() && bed.surface.size() != n_size)
    return error_message("surface has ", bed.surface.size(), " entries, radius ", n);
  for (const std::uint8_t s : bed.surface)
    if (s > 1) return error_message("surface flag ", int(s), ", expected 0 or 1");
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
namespace {
std::string name_problem(const std::string& what, const std::string& name, const char* reserved, bool ordered) {
  if (name.empty()) return what + " has an empty name";
  if (name.find('\0') != std::string::npos) return what + " name contains a NUL byte";
  if (ordered && name.find('\n') != std::string::npos) return what + " '" + name + "' contains a newline";
  if (name == reserved) return what + " is named '" + name + "', which is reserved";
  return {};
}

}  // namespace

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

  for (const ProtocolRecord& record : meta.protocol) {
    names.clear();
    for (const auto& [name, value] : record) {
      if (auto p = name_problem("protocol field", name, kOrderAttribute, true); !p.empty()) return p;
      if (has_nul(value)) return "protocol field '" + name + "' has a value containing a NUL byte";
      names.push_back(name);
    }
    if (const auto dup = first_duplicate(names)) return "protocol field '" + *dup + "' occurs more than once";
  }

  names.clear();
  for (const auto& [name, value] : meta.stats.counters) {
    if (auto p = name_problem("stats counter", name, kOrderAttribute, true); !p.empty()) return p;
    names.push_back(name);
  }
  if (const auto dup = first_duplicate(names)) return "stats counter '" + *dup + "' occurs more than once";
  return {};
}

}  // namespace dem::state_file_detail
