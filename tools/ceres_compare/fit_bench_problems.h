// tools/ceres_compare/fit_bench_problems.h — the stage 2 fitting problems for the comparison
// (filled in once the fitting code exists; until then none).
#pragma once
#include <string>
#include <vector>

#include "fit/lm.h"

using CompareFn = struct Row (*)(const std::string&, mtc::fit::LmProblem&,
                                 const std::vector<double>&, const mtc::fit::LmOptions&, int);
template <class C, class P>
int run_fit_bench(int /*trials*/, int /*reps*/, C /*compare*/, P /*print*/) { return 0; }
