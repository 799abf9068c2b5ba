// fit/nist_problems.h — NIST StRD nonlinear regression reference problems, for the solver's
// tests (tests/test_fit.cpp) and the Ceres comparison (tools/ceres_compare/).
//
// Source: NIST Statistical Reference Datasets, Nonlinear Regression,
// https://www.itl.nist.gov/div898/strd/nls/nls_main.shtml (data files .../nls/data/LINKS/DATA/
// <Name>.dat). The data, both starting points and the certified parameter values and residual
// sums of squares below are NIST's (public domain), typed in; residual r_i = f(x_i; b) - y_i,
// certified RSS = sum r_i^2 (our cost F = RSS / 2). Jacobians are analytic.
#pragma once
#include <cmath>

#include "fit/lm.h"

namespace mtc {
namespace fit {
namespace nist {

struct Problem {
  const char* name;
  const char* difficulty;  // NIST's level: lower / average / higher
  int n_obs, n_params;
  const double* x;
  const double* y;
  double start1[8], start2[8];
  double certified[8];
  double certified_rss;
  // f(x; b) and df/db (n_params values).
  double (*f)(double x, const double* b, double* dfdb);
};

// A Problem as the solver's residual functor: r_i = f(x_i; b) - y_i, J row-major n_obs x n_params.
struct LmAdapter : LmProblem {
  const Problem& p;
  explicit LmAdapter(const Problem& q) : p(q) {}
  int num_residuals() const override { return p.n_obs; }
  int num_parameters() const override { return p.n_params; }
  bool evaluate(const double* b, double* r, double* J) override {
    double d[8];
    for (int i = 0; i < p.n_obs; ++i) {
      r[i] = p.f(p.x[i], b, J ? d : nullptr) - p.y[i];
      if (J)
        for (int j = 0; j < p.n_params; ++j) J[i * p.n_params + j] = d[j];
    }
    return true;
  }
};

// --- Misra1a (lower): y = b1 (1 - exp(-b2 x))
inline double misra1a_f(double x, const double* b, double* d) {
  const double e = std::exp(-b[1] * x);
  if (d) { d[0] = 1 - e; d[1] = b[0] * x * e; }
  return b[0] * (1 - e);
}
constexpr double kMisra1aX[14] = {77.6, 114.9, 141.1, 190.8, 239.9, 289.0, 332.8,
                                  378.4, 434.8, 477.3, 536.8, 593.1, 689.1, 760.0};
constexpr double kMisra1aY[14] = {10.07, 14.73, 17.94, 23.93, 29.61, 35.18, 40.02,
                                  44.82, 50.76, 55.05, 61.01, 66.40, 75.47, 81.78};

// --- BoxBOD (higher): y = b1 (1 - exp(-b2 x))
constexpr double kBoxBodX[6] = {1, 2, 3, 5, 7, 10};
constexpr double kBoxBodY[6] = {109, 149, 149, 191, 213, 224};

// --- MGH09 (higher, Kowalik & Osborne): y = b1 (x^2 + x b2) / (x^2 + x b3 + b4)
inline double mgh09_f(double x, const double* b, double* d) {
  const double num = x * x + x * b[1], den = x * x + x * b[2] + b[3];
  if (d) {
    d[0] = num / den;
    d[1] = b[0] * x / den;
    d[2] = -b[0] * num * x / (den * den);
    d[3] = -b[0] * num / (den * den);
  }
  return b[0] * num / den;
}
constexpr double kMgh09X[11] = {4.0, 2.0, 1.0, 0.5, 0.25, 0.167, 0.125, 0.1, 0.0833, 0.0714, 0.0625};
constexpr double kMgh09Y[11] = {0.1957, 0.1947, 0.1735, 0.16, 0.0844, 0.0627,
                                0.0456, 0.0342, 0.0323, 0.0235, 0.0246};

// --- Thurber (higher): y = (b1 + b2 x + b3 x^2 + b4 x^3) / (1 + b5 x + b6 x^2 + b7 x^3)
inline double thurber_f(double x, const double* b, double* d) {
  const double x2 = x * x, x3 = x2 * x;
  const double num = b[0] + b[1] * x + b[2] * x2 + b[3] * x3;
  const double den = 1 + b[4] * x + b[5] * x2 + b[6] * x3;
  if (d) {
    d[0] = 1 / den; d[1] = x / den; d[2] = x2 / den; d[3] = x3 / den;
    const double q = -num / (den * den);
    d[4] = q * x; d[5] = q * x2; d[6] = q * x3;
  }
  return num / den;
}
constexpr double kThurberX[37] = {
    -3.067, -2.981, -2.921, -2.912, -2.840, -2.797, -2.702, -2.699, -2.633, -2.481,
    -2.363, -2.322, -1.501, -1.460, -1.274, -1.212, -1.100, -1.046, -0.915, -0.714,
    -0.566, -0.545, -0.400, -0.309, -0.109, -0.103, 0.010,  0.119,  0.377,  0.790,
    0.963,  1.006,  1.115,  1.572,  1.841,  2.047,  2.200};
constexpr double kThurberY[37] = {
    80.574,   84.248,   87.264,   87.195,   89.076,   89.608,   89.868,   90.101,
    92.405,   95.854,   100.696,  101.060,  401.672,  390.724,  567.534,  635.316,
    733.054,  759.087,  894.206,  990.785,  1090.109, 1080.914, 1122.643, 1178.351,
    1260.531, 1273.514, 1288.339, 1327.543, 1353.863, 1414.509, 1425.208, 1421.384,
    1442.962, 1464.350, 1468.705, 1447.894, 1457.628};

// --- Eckerle4 (higher): y = (b1 / b2) exp(-1/2 ((x - b3) / b2)^2)
inline double eckerle4_f(double x, const double* b, double* d) {
  const double u = (x - b[2]) / b[1], e = std::exp(-0.5 * u * u), v = b[0] / b[1] * e;
  if (d) {
    d[0] = e / b[1];
    d[1] = v * (u * u - 1) / b[1];
    d[2] = v * u / b[1];
  }
  return v;
}
constexpr double kEckerle4X[35] = {400.0, 405.0, 410.0, 415.0, 420.0, 425.0, 430.0, 435.0, 436.5,
                                   438.0, 439.5, 441.0, 442.5, 444.0, 445.5, 447.0, 448.5, 450.0,
                                   451.5, 453.0, 454.5, 456.0, 457.5, 459.0, 460.5, 462.0, 463.5,
                                   465.0, 470.0, 475.0, 480.0, 485.0, 490.0, 495.0, 500.0};
constexpr double kEckerle4Y[35] = {
    0.0001575, 0.0001699, 0.0002350, 0.0003102, 0.0004917, 0.0008710, 0.0017418,
    0.0046400, 0.0065895, 0.0097302, 0.0149002, 0.0237310, 0.0401683, 0.0712559,
    0.1264458, 0.2073413, 0.2902366, 0.3445623, 0.3698049, 0.3668534, 0.3106727,
    0.2078154, 0.1164354, 0.0616764, 0.0337200, 0.0194023, 0.0117831, 0.0074357,
    0.0022732, 0.0008800, 0.0004579, 0.0002345, 0.0001586, 0.0001143, 0.0000710};

// --- Rat43 (higher): y = b1 / (1 + exp(b2 - b3 x))^(1/b4)
inline double rat43_f(double x, const double* b, double* d) {
  const double e = std::exp(b[1] - b[2] * x), p = std::pow(1 + e, -1.0 / b[3]);
  if (d) {
    const double q = -b[0] * p / (b[3] * (1 + e));  // d/d(b2 - b3 x) of b1 (1+e)^(-1/b4)
    d[0] = p;
    d[1] = q * e;
    d[2] = -q * e * x;
    d[3] = b[0] * p * std::log(1 + e) / (b[3] * b[3]);
  }
  return b[0] * p;
}
constexpr double kRat43X[15] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
constexpr double kRat43Y[15] = {16.08,  33.83,  65.80,  97.20,  191.55, 326.20, 386.87, 520.53,
                                590.03, 651.92, 724.93, 699.56, 689.96, 637.56, 717.41};

// --- MGH10 (higher, Meyer): y = b1 exp(b2 / (x + b3))
inline double mgh10_f(double x, const double* b, double* d) {
  const double q = 1 / (x + b[2]), e = std::exp(b[1] * q);
  if (d) { d[0] = e; d[1] = b[0] * q * e; d[2] = -b[0] * b[1] * q * q * e; }
  return b[0] * e;
}
constexpr double kMgh10X[16] = {50, 55, 60, 65, 70, 75, 80, 85, 90, 95, 100, 105, 110, 115, 120, 125};
constexpr double kMgh10Y[16] = {34780, 28610, 23650, 19630, 16370, 13720, 11540, 9744,
                                8261,  7030,  6005,  5147,  4427,  3820,  3307,  2872};

inline const Problem* problems(int* count) {
  static const Problem kAll[] = {
      {"Misra1a", "lower", 14, 2, kMisra1aX, kMisra1aY, {500, 1e-4}, {250, 5e-4},
       {2.3894212918E+02, 5.5015643181E-04}, 1.2455138894E-01, misra1a_f},
      {"BoxBOD", "higher", 6, 2, kBoxBodX, kBoxBodY, {1, 1}, {100, 0.75},
       {2.1380940889E+02, 5.4723748542E-01}, 1.1680088766E+03, misra1a_f},
      {"MGH09", "higher", 11, 4, kMgh09X, kMgh09Y, {25, 39, 41.5, 39}, {0.25, 0.39, 0.415, 0.39},
       {1.9280693458E-01, 1.9128232873E-01, 1.2305650693E-01, 1.3606233068E-01},
       3.0750560385E-04, mgh09_f},
      {"Thurber", "higher", 37, 7, kThurberX, kThurberY, {1000, 1000, 400, 40, 0.7, 0.3, 0.0},
       {1300, 1500, 500, 75, 1, 0.4, 0.05},
       {1.2881396800E+03, 1.4910792535E+03, 5.8323836877E+02, 7.5416644291E+01,
        9.6629502864E-01, 3.9797285797E-01, 4.9727297349E-02},
       5.6427082397E+03, thurber_f},
      {"Eckerle4", "higher", 35, 3, kEckerle4X, kEckerle4Y, {1, 10, 500}, {1.5, 5, 450},
       {1.5543827178E+00, 4.0888321754E+00, 4.5154121844E+02}, 1.4635887487E-03, eckerle4_f},
      {"Rat43", "higher", 15, 4, kRat43X, kRat43Y, {100, 10, 1, 1}, {700, 5, 0.75, 1.3},
       {6.9964151270E+02, 5.2771253025E+00, 7.5962938329E-01, 1.2792483859E+00},
       8.7864049080E+03, rat43_f},
      {"MGH10", "higher", 16, 3, kMgh10X, kMgh10Y, {2, 400000, 25000}, {0.02, 4000, 250},
       {5.6096364710E-03, 6.1813463463E+03, 3.4522363462E+02}, 8.7945855171E+01, mgh10_f},
  };
  *count = int(sizeof kAll / sizeof kAll[0]);
  return kAll;
}

}  // namespace nist
}  // namespace fit
}  // namespace mtc
