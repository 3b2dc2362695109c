// bench_pinocchio.cpp -- per-call timing of Pinocchio's C++ ABA and RNEA.
//
//   bench_pinocchio NAME STATES TARGET_MS REPEATS
//
// The robot NAME is built by build_model() from "pin_models.hpp", which
// benchmarks/bench_dynamics.py generates from the Python Pinocchio model of
// tests/references/pinocchio_reference.py (joint placements, joint types, inertias, armature and
// gravity, printed with %.17g).  STATES is the same file bench_c reads: K
// records of [q qd qdd tau] (float64, nv values each).
//
// Timed, cycling over the K states:
//   aba      pinocchio::aba(model, data, q, v, tau) with Eigen::VectorXd
//            arguments (the template is instantiated in this file, -O3)
//   aba_ref  the same call with Eigen::Ref<const Eigen::VectorXd> arguments,
//            which resolves to the instantiation compiled into
//            libpinocchio_default (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION)
//   rnea     pinocchio::rnea(model, data, q, v, a) (always goes through
//            Eigen::Ref to the library's instantiation)
// Every output is summed into a volatile variable, printed at the end.
//
// Output lines (parsed by bench_dynamics.py):
//   check <function> <state> <v_1> ... <v_nv>    states 0..3, %.17g
//   time <function> <iterations> <ns/call of repeat 1> ... <ns/call of repeat R>
//   sum <sum of all outputs>
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "pin_models.hpp"  // bool build_model(const std::string &name, pinocchio::Model &model)

namespace {

volatile double sink = 0.0;
constexpr int kCheckStates = 4;

double now_ns()
{
  using clock = std::chrono::steady_clock;
  return std::chrono::duration<double, std::nano>(clock::now().time_since_epoch()).count();
}

// ns per call of `iters` calls of body(k), k cycling over 0..K-1.
template<typename Body>
double run(Body && body, long K, long iters)
{
  double acc = 0.0;
  long k = 0;
  const double t0 = now_ns();
  for (long i = 0; i < iters; ++i)
  {
    acc += body(k);
    if (++k == K)
      k = 0;
  }
  const double t1 = now_ns();
  sink = sink + acc;
  return (t1 - t0) / double(iters);
}

template<typename Body>
long calibrate(Body && body, long K, double target_ms)
{
  long iters = 256;
  for (;;)
  {
    const double ns = run(body, K, iters);
    if (ns * double(iters) >= 20e6 || iters >= (1L << 34))
    {
      const long want = long(target_ms * 1e6 / (ns > 0.01 ? ns : 0.01));
      return want < 1000 ? 1000 : want;
    }
    iters *= 4;
  }
}

} // namespace

int main(int argc, char ** argv)
{
  if (argc != 5)
  {
    std::fprintf(stderr, "usage: %s NAME STATES TARGET_MS REPEATS\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  if (!build_model(argv[1], model))
  {
    std::fprintf(stderr, "bench_pinocchio: unknown robot %s\n", argv[1]);
    return 2;
  }
  pinocchio::Data data(model);
  const int n = int(model.nv);
  const double target_ms = std::atof(argv[3]);
  const int repeats = std::atoi(argv[4]);

  std::ifstream in(argv[2], std::ios::binary | std::ios::ate);
  if (!in)
  {
    std::fprintf(stderr, "bench_pinocchio: cannot open %s\n", argv[2]);
    return 2;
  }
  const long bytes = long(in.tellg());
  in.seekg(0);
  std::vector<double> raw(size_t(bytes / 8));
  in.read(reinterpret_cast<char *>(raw.data()), bytes);
  const long K = long(raw.size()) / (4L * n);
  if (K < 1 || long(raw.size()) != K * 4L * n)
  {
    std::fprintf(stderr, "bench_pinocchio: %s does not hold whole records of 4*%d doubles\n", argv[2], n);
    return 2;
  }
  std::vector<Eigen::VectorXd> Q, V, A, T;
  for (long k = 0; k < K; ++k)
  {
    const double * s = raw.data() + k * 4L * n;
    Q.emplace_back(Eigen::Map<const Eigen::VectorXd>(s, n));
    V.emplace_back(Eigen::Map<const Eigen::VectorXd>(s + n, n));
    A.emplace_back(Eigen::Map<const Eigen::VectorXd>(s + 2 * n, n));
    T.emplace_back(Eigen::Map<const Eigen::VectorXd>(s + 3 * n, n));
  }
  typedef Eigen::Ref<const Eigen::VectorXd> CRef;
  std::vector<CRef> RQ, RV, RT;
  for (long k = 0; k < K; ++k)
  {
    RQ.emplace_back(Q[size_t(k)]);
    RV.emplace_back(V[size_t(k)]);
    RT.emplace_back(T[size_t(k)]);
  }

  auto aba = [&](long k) { return pinocchio::aba(model, data, Q[size_t(k)], V[size_t(k)], T[size_t(k)]).sum(); };
  auto aba_ref = [&](long k) {
    return pinocchio::aba(model, data, RQ[size_t(k)], RV[size_t(k)], RT[size_t(k)]).sum();
  };
  auto rnea = [&](long k) { return pinocchio::rnea(model, data, Q[size_t(k)], V[size_t(k)], A[size_t(k)]).sum(); };

  for (long k = 0; k < kCheckStates && k < K; ++k)
  {
    const Eigen::VectorXd tau = pinocchio::rnea(model, data, Q[size_t(k)], V[size_t(k)], A[size_t(k)]);
    std::printf("check rnea %ld", k);
    for (int j = 0; j < n; ++j)
      std::printf(" %.17g", tau[j]);
    std::printf("\n");
    const Eigen::VectorXd qdd = pinocchio::aba(model, data, Q[size_t(k)], V[size_t(k)], T[size_t(k)]);
    std::printf("check aba %ld", k);
    for (int j = 0; j < n; ++j)
      std::printf(" %.17g", qdd[j]);
    std::printf("\n");
    const Eigen::VectorXd qdd_ref = pinocchio::aba(model, data, RQ[size_t(k)], RV[size_t(k)], RT[size_t(k)]);
    std::printf("check aba_ref %ld", k);
    for (int j = 0; j < n; ++j)
      std::printf(" %.17g", qdd_ref[j]);
    std::printf("\n");
  }

  const long it_aba = calibrate(aba, K, target_ms);
  const long it_aba_ref = calibrate(aba_ref, K, target_ms);
  const long it_rnea = calibrate(rnea, K, target_ms);
  std::vector<double> t_aba, t_aba_ref, t_rnea;
  for (int r = 0; r < repeats; ++r)
  {
    t_aba.push_back(run(aba, K, it_aba));
    t_aba_ref.push_back(run(aba_ref, K, it_aba_ref));
    t_rnea.push_back(run(rnea, K, it_rnea));
  }
  auto print = [&](const char * name, long iters, const std::vector<double> & ns) {
    std::printf("time %s %ld", name, iters);
    for (double x : ns)
      std::printf(" %.6g", x);
    std::printf("\n");
  };
  print("aba", it_aba, t_aba);
  print("aba_ref", it_aba_ref, t_aba_ref);
  print("rnea", it_rnea, t_rnea);
  std::printf("sum %.17g\n", double(sink));
  return 0;
}
