// The ranks of a fit: with MPI (Open MPI, `mpirun -n K aosat fit ...`) the ensemble members of
// each evaluation are shared out over K processes; without MPI (or one rank) one process runs
// them all. Every rank ends with every member's values, copied from the member's owner in member
// order, so every rank computes the same objective bit for bit and the optimiser on each rank
// takes the same steps (docs/fit.md "MPI"). Plain vectors of doubles in and out.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace aosat::fit {

class Ranks {
 public:
  // MPI_Init when built with MPI and started by a launcher (mpirun, srun: OMPI_COMM_WORLD_SIZE,
  // PMIX_RANK or PMI_RANK set); otherwise one rank without MPI. MPI_Finalize in the
  // destructor. One per process.
  Ranks(int* argc, char*** argv);
  ~Ranks();
  Ranks(const Ranks&) = delete;
  Ranks& operator=(const Ranks&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }
  static bool built_with_mpi();
  bool mpi_active() const;  // started under mpirun/srun and MPI initialised

  // Member m is computed by rank m % size(); the result is every member's values on every
  // rank. A member that throws on its rank makes every rank throw FitError naming the member
  // (the owner's message on the owner).
  std::vector<std::vector<double>> share(int members,
                                         const std::function<std::vector<double>(int)>& compute);
  // Rank 0's values on every rank (a recorded answer served to all).
  void broadcast(std::vector<double>& values);
  // Rank 0's decision to every rank (e.g. "stop: bad input"): a string.
  void broadcast(std::string& text);

 private:
  int rank_ = 0, size_ = 1;
  bool initialised_here_ = false;
};

}  // namespace aosat::fit
