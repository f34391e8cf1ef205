// auto_method.cpp — the rules of integrator.method = "auto" (auto_method.hpp).
#include "auto_method.hpp"

namespace dem::protocols {

namespace {

// the hand-over of rules 2 and 3 (auto_method.hpp): IMEX for the quiet end of a run (benchmarks/RESULTS.md "Workflow phases"); until
// then quiet grains are frozen, at 1e-6 (rule 3) or 5e-7 (rule 2; benchmarks/RESULTS.md "Freezing quiet grains")
void hand_over_to_imex(IntegratorSettings& s) {
  s.freeze_speed = 1e-6;
  s.handover_method = HandoverMethod::Imex;
  s.handover_table = "ARK548L2SAb";
  s.handover_rtol = 1e-5;
  s.handover_speed = 1e-5;
  s.linear_solver = LinearSolver::KluReduced;
  s.lsetup_frequency = 20;
}

}  // namespace

std::string resolve_auto_method(SceneConfig& config) {
  IntegratorSettings& s = config.integrator;
  if (s.method != IntegratorMethod::Auto) return "";
  const PhysicsParams& p = config.physics;
  s.table_key = "integrator.method";  // (a table error names the key that chose it)
  s.handover_method = HandoverMethod::None;
  s.handover_table.clear(), s.handover_rtol = 0.0;
  s.freeze_speed = 0.0;
  s.stability_bound = false;
  if (p.plate.vibrate) {
    s.method = IntegratorMethod::Verlet;
    s.table.clear();
    return "the plate vibrates: verlet";
  }
  // in 3D nothing is quiet enough to freeze (and the quadratic drag has no closed-form flight), so every grain is
  // stepped, at steps held by the dashpots' real eigenvalues, where DEMARK_DAMPED_5_2_3 steps twice as far for four
  // evaluations (benchmarks/RESULTS.md "An ERK table for the bed's spectrum"; BS3 is faster in 2D)
  const bool three_d = p.dim == 3;
  s.table = three_d ? "DEMARK_DAMPED_5_2_3" : "ARKODE_BOGACKI_SHAMPINE_4_2_3";
  s.rtol = 1e-3;
  hand_over_to_imex(s);
  if (p.fluid.shields > 0 && p.fluid.viscosity > 0) {
    s.method = IntegratorMethod::Mri;
    // in 3D the slow part costs more (φ_i of 3D neighbourhoods) and the bed creeps at 1e-5: H = 40 took 2-8% less
    // time than 20 over 2e4 time units (80 took 7-15% less on 5e3 windows, 40 3-14%, but a grain rolling at 1e-3
    // would move 2/3 of the rebuild trigger 0.4·skin in one slow step of 80); in 2D 40 and 80 were slower
    // (benchmarks/RESULTS.md "The slow step in 3D")
    s.slow_step = three_d ? 40.0 : 20.0;
    s.slow_table.clear();
    // under flow at 1e-6 the surface can stop early against frozen grains, and the hand-over come before the bed
    // has relaxed: IMEX then pays for it (one of three seeds' P5 runs, 2.9x); 5e-7 is within 12% of each P5 and
    // P7 run's cheapest v_q on three seeds (benchmarks/RESULTS.md "Freezing quiet grains")
    s.freeze_speed = 5e-7;
    // in 3D the fast steps sit at the dashpots' stability limit, and without the bound one in five overshot it and
    // failed the error test; in 2D, where freezing changes the mobile grains at most rebuilds, it gained nothing
    // (benchmarks/RESULTS.md "The stability bound")
    s.stability_bound = three_d;
    return std::string(three_d
                           ? "the fluid flows 3D: mri (fast ERK DEMARK_DAMPED_5_2_3 rtol 1e-3 under the stability bound;"
                           : "the fluid flows: mri (fast ERK BS3 rtol 1e-3;") +
           (three_d ? " slow step 40;" : " slow step 20;") + " grains quiet at 5e-7 frozen) then imex at |v|max < 1e-5";
  }
  // a settle: its end state is one draw from the seeds' spread, and its steps are held by the contacts that open
  // and close, so rtol 1e-2 takes fewer of them than 1e-3 and still ends within that spread (benchmarks/RESULTS.md
  // "Workflow phases")
  s.method = IntegratorMethod::Erk;
  s.rtol = 1e-2;
  if (three_d) {
    s.freeze_speed = 0.0;  // (freezing only costs there: benchmarks/RESULTS.md "Workflow phases")
    return "the fluid is at rest, 3D: erk DEMARK_DAMPED_5_2_3 rtol 1e-2 then imex at |v|max < 1e-5";
  }
  return "the fluid is at rest: erk BS3 rtol 1e-2 (grains quiet at 1e-6 frozen) then imex at |v|max < 1e-5";
}

}  // namespace dem::protocols
