# auto's choices (src/protocols/auto_method.cpp) written out as fixed settings, for the benchmarks that compare
# methods against them; sourced by flow_performance.sh, stability_bound.sh, slow_step.sh, phase_methods.sh and
# freeze_sweep.sh. They are fixed choices to compare with, so they do not follow auto when its rules change.
# the hand-over of rules 2-4: IMEX ARK548L2SAb at rtol 1e-5 once |v|max < 1e-5, KLU on the reduced system with a
# matrix setup every 20 steps
imex_handover=(--set 'integrator.handover_method="imex"' --set integrator.handover_speed=1e-5
               --set 'integrator.handover_table="ARK548L2SAb"' --set integrator.handover_rtol=1e-5
               --set 'integrator.linear_solver="klu_reduced"' --set integrator.lsetup_frequency=20)
# rule 2 (the fluid flows) without its fast table and slow step: MRI, fast rtol 1e-3, grains quiet at 5e-7 frozen
rule2=(--set 'integrator.method="mri"' --set integrator.rtol=1e-3 --set integrator.freeze_speed=5e-7
       "${imex_handover[@]}")
# rule 4 (3D, fluid at rest): ERK DEMARK_DAMPED_5_2_3 at rtol 1e-2, no freezing
rule4=(--set 'integrator.method="erk"' --set 'integrator.table="DEMARK_DAMPED_5_2_3"' --set integrator.rtol=1e-2
       "${imex_handover[@]}")
