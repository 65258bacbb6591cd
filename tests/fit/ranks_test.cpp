// The ranks layer (ranks.hpp) as `mpirun -n K` runs it (tests/fit/CMakeLists.txt registers 1, 2
// and 4 ranks): every rank gets every member's values bit for bit, in member order, and a fit
// whose chi2 is computed from shared members is the fit of one process, bit for bit. Run
// without a launcher it is one rank.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "aosat/fit/fit.hpp"
#include "aosat/fit/ranks.hpp"

using namespace aosat;

namespace {

// A member's "replay": values that depend on the member and on x in a way with rounding
// (sums of transcendental terms), so that any change of order or of operands shows in the bits.
std::vector<double> member_values(int m, double x) {
  std::vector<double> v(200);
  for (std::size_t i = 0; i < v.size(); ++i)
    v[i] =
        std::sin(0.37 * double(i) + 1.3 * m) * x * x + std::exp(-0.01 * double(i) * x) + 1e-3 * m;
  return v;
}

fit::Evaluation chi2_of(const std::vector<std::vector<double>>& members) {
  fit::SeriesEnsemble s;
  s.experiment = "synthetic";
  s.name = "pen_force";
  // observed: the members' mean at mu_s = 0.61 (the fit's answer)
  std::vector<double> truth(200, 0.0);
  for (int m = 0; m < 6; ++m) {
    const auto v = member_values(m, 0.61);
    for (std::size_t i = 0; i < truth.size(); ++i) truth[i] += v[i] / 6.0;
  }
  s.observed = truth;
  s.observed_sigma.assign(truth.size(), 1e-3);
  s.members = members;
  const auto r = fit::residuals({s}, {});
  return {{}, r.chi2, r.points, ""};
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

}  // namespace

TEST_CASE("ranks: shared members and the fit over them equal one process bit for bit",
          "[fit][mpi]") {
  int argc = 0;
  char** argv = nullptr;
  fit::Ranks ranks(&argc, &argv);
  constexpr int kMembers = 6;
  INFO("rank " << ranks.rank() << " of " << ranks.size());
  const auto shared = ranks.share(kMembers, [](int m) { return member_values(m, 0.5); });
  REQUIRE(shared.size() == std::size_t(kMembers));
  for (int m = 0; m < kMembers; ++m) {
    const auto local = member_values(m, 0.5);
    REQUIRE(shared[std::size_t(m)].size() == local.size());
    for (std::size_t i = 0; i < local.size(); ++i)
      REQUIRE(same_bits(shared[std::size_t(m)][i], local[i]));
  }
  const std::vector<fit::Parameter> ps = {{"mu_s", 0.2, 1.2}};
  fit::FitOptions o;
  o.max_evaluations = 15;
  const auto via_ranks = fit::fit(
      ps,
      [&](const std::vector<double>& x, const std::string&) {
        return chi2_of(ranks.share(kMembers, [&](int m) { return member_values(m, x[0]); }));
      },
      o);
  const auto one_process = fit::fit(
      ps,
      [&](const std::vector<double>& x, const std::string&) {
        std::vector<std::vector<double>> members;
        for (int m = 0; m < kMembers; ++m) members.push_back(member_values(m, x[0]));
        return chi2_of(members);
      },
      o);
  REQUIRE(via_ranks.evaluations.size() == one_process.evaluations.size());
  for (std::size_t i = 0; i < via_ranks.evaluations.size(); ++i)
    CHECK(same_bits(via_ranks.evaluations[i].chi2, one_process.evaluations[i].chi2));
  CHECK(same_bits(via_ranks.best[0], one_process.best[0]));
  CHECK(std::abs(via_ranks.best[0] - 0.61) < 0.02);
  // a member that fails on its rank fails every rank, naming it
  CHECK_THROWS_WITH(ranks.share(kMembers,
                                [](int m) -> std::vector<double> {
                                  if (m == 3) throw fit::FitError("no bed for seed 4");
                                  return {1.0};
                                }),
                    Catch::Contains("ensemble member 3"));
}
