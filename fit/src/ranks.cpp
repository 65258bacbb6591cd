// Ranks (ranks.hpp): MPI point-to-all copies in a fixed order, or one process.
#include "aosat/fit/ranks.hpp"

#include <cstdint>
#include <cstdlib>
#include <exception>

#include "aosat/fit/fit.hpp"

#ifdef AOSAT_FIT_HAVE_MPI
#include <mpi.h>
#endif

namespace aosat::fit {

Ranks::Ranks(int* argc, char*** argv) {
#ifdef AOSAT_FIT_HAVE_MPI
  // Only under a launcher (mpirun, srun): a plain `aosat fit` stays one process without MPI's
  // singleton start-up (which Open MPI 4 makes by forking a daemon).
  const bool launched =
      std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMIX_RANK") || std::getenv("PMI_RANK");
  if (!launched) return;
  int already = 0;
  MPI_Initialized(&already);
  if (!already) {
    MPI_Init(argc, argv);
    initialised_here_ = true;
  }
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
#else
  (void)argc;
  (void)argv;
#endif
}

Ranks::~Ranks() {
#ifdef AOSAT_FIT_HAVE_MPI
  if (initialised_here_) MPI_Finalize();
#endif
}

bool Ranks::mpi_active() const {
#ifdef AOSAT_FIT_HAVE_MPI
  return initialised_here_ || size_ > 1;
#else
  return false;
#endif
}

bool Ranks::built_with_mpi() {
#ifdef AOSAT_FIT_HAVE_MPI
  return true;
#else
  return false;
#endif
}

std::vector<std::vector<double>> Ranks::share(
    int members, const std::function<std::vector<double>(int)>& compute) {
  std::vector<std::vector<double>> out(static_cast<std::size_t>(members));
  std::vector<std::string> errors(static_cast<std::size_t>(members));
  for (int m = rank_; m < members; m += size_) {
    try {
      out[std::size_t(m)] = compute(m);
    } catch (const std::exception& e) {
      errors[std::size_t(m)] = e.what();
    }
  }
  std::string failed;
#ifdef AOSAT_FIT_HAVE_MPI
  if (size_ > 1 && mpi_active()) {
    // member by member from its owner: a length (-1: it failed), then the values
    for (int m = 0; m < members; ++m) {
      const int owner = m % size_;
      std::int64_t n = std::int64_t(out[std::size_t(m)].size());
      if (owner == rank_ && !errors[std::size_t(m)].empty()) n = -1;
      MPI_Bcast(&n, 1, MPI_INT64_T, owner, MPI_COMM_WORLD);
      if (n < 0) {
        if (failed.empty())
          failed = "ensemble member " + std::to_string(m) + " failed on rank " +
                   std::to_string(owner) +
                   (errors[std::size_t(m)].empty() ? "" : ": " + errors[std::size_t(m)]);
        continue;
      }
      out[std::size_t(m)].resize(std::size_t(n));
      if (n > 0) MPI_Bcast(out[std::size_t(m)].data(), int(n), MPI_DOUBLE, owner, MPI_COMM_WORLD);
    }
  }
#endif
  for (int m = 0; m < members && failed.empty(); ++m)
    if (!errors[std::size_t(m)].empty())
      failed = "ensemble member " + std::to_string(m) + ": " + errors[std::size_t(m)];
  if (!failed.empty()) throw FitError(failed);
  return out;
}

void Ranks::broadcast(std::vector<double>& values) {
#ifdef AOSAT_FIT_HAVE_MPI
  if (size_ > 1 && mpi_active()) {
    std::int64_t n = std::int64_t(values.size());
    MPI_Bcast(&n, 1, MPI_INT64_T, 0, MPI_COMM_WORLD);
    values.resize(std::size_t(n));
    if (n > 0) MPI_Bcast(values.data(), int(n), MPI_DOUBLE, 0, MPI_COMM_WORLD);
  }
#else
  (void)values;
#endif
}

void Ranks::broadcast(std::string& text) {
#ifdef AOSAT_FIT_HAVE_MPI
  if (size_ > 1 && mpi_active()) {
    std::int64_t n = std::int64_t(text.size());
    MPI_Bcast(&n, 1, MPI_INT64_T, 0, MPI_COMM_WORLD);
    text.resize(std::size_t(n));
    if (n > 0) MPI_Bcast(text.data(), int(n), MPI_CHAR, 0, MPI_COMM_WORLD);
  }
#else
  (void)text;
#endif
}

}  // namespace aosat::fit
