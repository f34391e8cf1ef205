// phases.hpp — the paper's workflow (MODEL.md §8, P1–P10) as phases: each reads a state file and writes one,
// so phases chain, and appends a record of what it did to the bed's /protocol history.
//
//   vibrate     P1  plate z0 sin(ω_b (t − t0)) for the first (2k+1)π/ω_b ≥ T_b, ν = 0; largest overlap logged
//   settle      P2  ν = 0.1, fluid at rest, until S(tol) or protocol.rest_cap
//   fix-base    P3  grains touching the plate become fixed (v = ω = 0), ζ with mobile neighbours kept
//   surface     P4  the probe E32; the surface set is stored in the state (/grains/surface)
//   theta-c     P5  Θ_c over the grid protocol.theta_min…max (step, refinement), one flow run per Θ
//   condition   P6  Θ_p = protocol.theta_ratio · Θ_c for T_d (α = 0), then rest with the flow off, surface again
//   flow        P7  Θ = protocol.theta_ratio · Θ_c in direction fluid.flow_angle_deg for T_w: u_g(t), f_e(t),
//                   ⟨u_g⟩ (E35), ⟨u_g⟩* against protocol.reference
//   fgc         P8, §9, P9  per surface grain and direction: F_gc⁰, F_gc, Θ_gc; M(Θ), M_c, the fit E39, ΔM_c^±
//   compaction  P10 Δ⟨φ⟩ (E40) against protocol.reference
//
// Every duration counts from the phase's start state, whatever its time. A phase's config is, in this order:
// the config file given (or the input bed's own /config, or the default scene for the lattice), then the keys
// the protocol fixes for the phase (docs/workflow.md lists them), then the --set overrides. A phase whose
// output's checkpoint exists resumes from it.
#pragma once

#include <string>
#include <vector>

namespace dem::protocols {

struct PhaseRequest {
  std::string kind;                    ///< one of phase_kinds()
  std::string input;                   ///< state file, or "lattice" (the P0 lattice; vibrate and settle only)
  std::string output;                  ///< the phase's state file
  std::string config_text;             ///< base config; "" = the input's /config (the default scene for the lattice)
  std::string config_origin = "<input bed's /config>";
  std::vector<std::string> overrides;  ///< "key=value" (--set), applied last
  bool quiet = false;
};

const std::vector<std::string>& phase_kinds();

/// Run one phase. Returns the exit status (dem::ExitStatus, or 128 + signal); throws ConfigError / FileError on
/// bad input (unknown kind, a key the phase sets, an input without what the phase needs).
int run_phase(const PhaseRequest& request);

/// Whether `path` is a finished output of a phase of this kind (its last /protocol record says so).
bool phase_done(const std::string& path, const std::string& kind);

/// The identity of a request (kind, input, config text, overrides) as hex text: every phase records it in its
/// /protocol record ("request"), so a rerun can tell a finished output of the same request from one made with
/// other settings.
std::string request_key(const PhaseRequest& request);
/// The same of any text (the sub-runs of P5 and P6 key their resolved config).
std::string text_key(const std::string& text);

enum class PhaseOutput { Missing, Done, Other };
/// Missing (absent, damaged or unfinished), Done (finished by a phase of this kind with this request key), or
/// Other (finished by this kind with another key: made with other settings).
PhaseOutput phase_output(const std::string& path, const std::string& kind, const std::string& key);

}  // namespace dem::protocols
