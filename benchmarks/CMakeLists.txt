# benchmarks: not run by ctest; each prints its figures (see README "Results").
