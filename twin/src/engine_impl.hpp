// Private state of the DEM engine (engine.hpp). Hot data as arrays per quantity, indexed by grain
// or by pair; no pointers into it cross the module line.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <iterator>
#include <limits>
#include <vector>

#include "aosat/twin/engine.hpp"
#include "kick.hpp"
#include "pair_batch.hpp"

namespace aosat::twin {

using Vec3 = Eigen::Vector3d;

// Pair constants of one material pair, precomputed once (mixing and restitution inversion).
struct PairRuntime {
  PairParameters p;
  double damp_n = 0;  // c_n = damp_n sqrt(k_n m_red) (linear law)
  double damp_t = 0;  // c_t = damp_t sqrt(k_t m_red)
  double k_t = 0;     // tangential stiffness, N/m
  double k_ref = 0;   // linear-equivalent k_n for the rolling / twisting springs
  double damp_ref = 0;
  // The same with the stiffness's square root folded in, so a contact takes one square root
  // (of m_red) for all its dashpots: c_n = c_n_per_sqrt_m sqrt(m_red), likewise c_t, c_ref.
  double c_n_per_sqrt_m = 0, c_t_per_sqrt_m = 0, c_ref_per_sqrt_m = 0;
  // Mindlin tangential dashpot factor: hertz_tangential_damping_ratio * hertz_alpha
  double mindlin_alpha_t = 0;
  bool cohesive = false;
};

// Contact history and force of one grain-wall contact. wall < 0: free slot.
struct WallSlot {
  std::int32_t wall = -1;  // plane index, or planes.size() for the plate
  Vec3 s = Vec3::Zero();
  Vec3 theta_r = Vec3::Zero();
  double theta_t = 0.0;
  Vec3 force_B = Vec3::Zero();   // on the grain
  Vec3 torque_B = Vec3::Zero();  // on the grain, this force pass only (not saved)
  Vec3 point_B = Vec3::Zero();   // contact point on the wall
  double overlap_m = 0.0;
};
constexpr int kWallSlots = 4;  // a corner (3 planes) plus the plate
// Planes whose reach is kept per near grain as a bit (wall_planes); a scene with more planes
// tests all of them for every near grain (kAllPlanes: every bit of the mask).
constexpr std::size_t kMaskedPlanes = 7;
constexpr unsigned kAllPlanes = 0xFEu;
// One grain-wall contact's share of the wall outputs (reduce_wall_outputs).
struct WallContactOut {
  std::int32_t wall;   // plane index, or planes.size() for the plate
  std::int32_t taxel;  // the taxel under the contact point, -1: none
  Vec3 on_wall_B;      // force on the wall
};
// Below this many grains (or pairs) a loop runs on one thread: the fork/join of a parallel region
// costs more than the work. Results do not depend on it (fixed-order accumulation).
constexpr std::int64_t kParallelMin = 2048;
// Cost of integrating one grain, in units of one candidate pair's distance check (block_begin).
constexpr std::uint64_t kBlockGrainWeight = 2;
// Thread tid's block [first, second) of n grains out of nt: split's when it was made for nt
// threads and n grains, else an even split (a parallel region may run before the splits exist).
inline std::pair<std::size_t, std::size_t> thread_block(const std::vector<std::size_t>& split,
                                                        std::size_t n, int tid, int nt) {
  const std::size_t t = std::size_t(tid);
  if (split.size() == std::size_t(nt) + 1 && split.back() == n) return {split[t], split[t + 1]};
  return {n * t / std::size_t(nt), n * (t + 1) / std::size_t(nt)};
}

// The j side of one touching pair (i, j), kept until the grains' own sums are done.
struct PairSideJ {
  // Constructors instead of an aggregate: value-initialising resize() zeroed every new entry
  // (a memset per batch, 7 % of the instructions on the jammed bed) before it was overwritten.
  PairSideJ() {}  // NOLINT: leaves the members uninitialised on purpose
  PairSideJ(std::uint32_t i_in, std::uint32_t j_in, const Vec3& force_in, const Vec3& torque_in)
      : j(j_in), i(i_in), force(force_in), torque(torque_in) {}
  std::uint32_t j;
  // The pair's first grain: not needed by the force sums, kept in what was padding (the entry
  // stays 56 bytes) so that Engine::contacts can list the pairs after a step at no cost to it.
  std::uint32_t i;
  Vec3 force;   // on j
  Vec3 torque;  // on j
};
static_assert(sizeof(PairSideJ) == 56, "PairSideJ: i must fill the padding, not grow the entry");

// Resizes v to m, reserving a quarter more whenever it must grow: the per-build buffers (pair
// list, wall slots) grow by a few entries at a time while a bed settles, and each doubling had
// copied and page-faulted megabytes in a serial section (7 ms per wall-slot growth on the peer's
// bed20k scene, four of them in the first 1,000 steps).
template <class Vector>
void resize_with_headroom(Vector& v, std::size_t m) {
  if (m > v.capacity()) v.reserve(m + m / 4);
  v.resize(m);
}

// Half Verlet list (i < j) in CSR form with the contact history per pair.
struct PairList {
  std::vector<std::uint32_t> start;  // size n + 1
  std::vector<std::uint32_t> i;      // the first grain of pair k (start inverted): flat pair loops
  std::vector<std::uint32_t> j;
  std::vector<Vec3> s, theta_r;
  std::vector<double> theta_t;
  std::vector<std::uint8_t> touching;  // 1 while the pair overlaps (history is live)
  std::size_t size() const { return j.size(); }
  // m pairs whose every entry the caller writes: only growth is initialised (the neighbour
  // build fills the entries in parallel).
  void resize_for_overwrite(std::size_t m) {
    resize_with_headroom(i, m);
    resize_with_headroom(j, m);
    resize_with_headroom(s, m);
    resize_with_headroom(theta_r, m);
    resize_with_headroom(theta_t, m);
    resize_with_headroom(touching, m);
  }
  void resize_pairs(std::size_t m) {
    i.resize(m);
    j.resize(m);
    s.assign(m, Vec3::Zero());
    theta_r.assign(m, Vec3::Zero());
    theta_t.assign(m, 0.0);
    touching.assign(m, 0);
  }
};

// A per-thread progress flag on its own cache line (compute_forces).
struct alignas(64) ThreadFlag {
  std::atomic<std::uint64_t> epoch{0};
};

// What the kick of one step needs, computed once (Engine::Impl::kick_step): kick.hpp's constants.
using KickStep = detail::KickConstants;

// The walls' state this step (Engine::Impl::wall_step_begin).
struct WallStep {
  double max_u = 0.0, max_wall_speed = 0.0;
  bool plate_on = false;
  Vec3 plate_centre = Vec3::Zero(), plate_velocity = Vec3::Zero();
};

// A grain that moves or may move: integrated now (active) or at rest until woken (sleeping).
// Walls, the plate and the jets act on both; frozen and removed grains are left out.
inline bool dynamic_state(GrainState s) {
  return s == GrainState::active || s == GrainState::sleeping;
}

// What the sleep test of one force pass needs (Engine::Impl::sleep_range): the field's terms at
// the pass's time and the squared thresholds.
struct SleepStep {
  Vec3 om = Vec3::Zero(), omd = Vec3::Zero(), g = Vec3::Zero();
  double v2 = 0, a2 = 0, wake_a2 = 0, field2 = 0;  // squared: SleepDef's thresholds
  std::uint32_t steps = 1;
};

// Adds the wall-clock time of its scope to a phase counter (EngineStats).
class PhaseTimer {
 public:
  explicit PhaseTimer(double& total_s) : total_s_(total_s), t0_(std::chrono::steady_clock::now()) {}
  ~PhaseTimer() {
    total_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }
  PhaseTimer(const PhaseTimer&) = delete;
  PhaseTimer& operator=(const PhaseTimer&) = delete;

 private:
  double& total_s_;
  std::chrono::steady_clock::time_point t0_;
};

struct Engine::Impl {
  EngineDef def;
  std::size_t n_materials = 0;
  std::vector<PairRuntime> pairs;  // n_materials^2

  // Grains.
  std::vector<Vec3> x, v, w, f, tau;
  // Velocities predicted at the force time t_{n+1}: v_{n+1/2} + (v_{n+1/2} - v_n), second-order
  // accurate, used by the velocity-dependent contact terms (dashpots, springs' increments) so
  // that the damping is not evaluated half a step late (first-order error in e_n otherwise).
  std::vector<Vec3> vp, wp;
  std::vector<double> r, m, inv_m, inv_i;
  std::vector<MaterialId> mat;
  std::vector<GrainState> state;
  // Grains the last force pass integrated (the awake ones when sleeping is on): whether a loop
  // over grains is worth a parallel region (kParallelMin).
  std::size_t work_grains = 0;
  std::vector<Vec3> x_ref;                     // positions at the last neighbour build
  std::vector<double> lightest_m, lightest_r;  // lightest grain per material (time step)
  // Grain-wall contact history, kept only for grains near a wall: wall_near lists them (in
  // increasing index, so wall sums keep grain order), wall_block[i] is grain i's block of
  // kWallSlots slots in wall_slots (-1: none). Rebuilt with the neighbour list
  // (build_wall_candidates): a grain farther than its radius + skin + the largest vibrator
  // amplitude from every plane cannot touch one before the next rebuild, the same argument as
  // the Verlet skin. Every grain when the plate is on (it moves).
  std::vector<std::int32_t> wall_block;
  std::vector<std::uint32_t> wall_near;
  std::vector<WallSlot> wall_slots;
  std::vector<WallSlot> wall_slots_old;      // build_wall_candidates scratch
  std::vector<std::uint8_t> wall_near_flag;  // build_wall_candidates scratch
  // Per wall_near entry: bit p set if plane p (p < kMaskedPlanes) was within reach at the rebuild.
  std::vector<std::uint8_t> wall_planes;
  // Per wall_near entry: the slots in contact this step (bits), which are also the slots that
  // hold a wall (slots[q].wall >= 0) between passes; build_wall_candidates sets it from the slots.
  std::vector<std::uint8_t> wall_used;
  // Per thread, this step: the wall_near entries in contact (wall_range), and what each contact
  // adds to the wall outputs (wall_add), in grain order, for the serial reduction.
  std::vector<std::vector<std::uint32_t>> wall_hits;
  std::vector<std::vector<WallContactOut>> wall_out;
  // |vp| per grain (m/s; 0 unless active), kept with vp: bounds the half-step reach of a pair,
  // 0.5 dt |vp_i - vp_j| <= 0.5 dt (|vp_i| + |vp_j|), so far candidates are rejected without a
  // square root.
  std::vector<double> vp_speed;

  // Neighbour list and per-pair outputs of the force pass.
  PairList list;
  PairList list_spare;  // the list before last: its buffers are reused by the next build
  // Per thread, this step (pair_phase1): j sides whose grain j is in the thread's own block, and
  // those that go to a later block (few: blocks are compact regions of spatially sorted grains).
  std::vector<std::vector<PairSideJ>> pair_side_j, pair_cross_j;
  // Per thread: the force pass (compute_forces) whose pair part it has finished, so that the
  // later threads may read its pair_cross_j. One cache line each.
  std::vector<ThreadFlag> pairs_done;
  std::vector<ThreadFlag> walls_summed;  // thread t has added its wall contacts (this epoch)
  std::uint64_t force_epoch = 0;         // force passes so far
  // The threads' blocks of grains, nt + 1 boundaries: every pass of a step (walls, pairs, kick,
  // and the neighbour and wall-candidate builds) gives thread t the grains [split_grains[t],
  // split_grains[t + 1]). No result depends on them (every sum has a fixed order), so they
  // follow the threads' measured times (rebalance_split), starting from block_begin's cost model.
  std::vector<std::size_t> split_grains;
  std::vector<double> thread_busy_s;          // per thread, the last force pass less its waiting
  std::vector<detail::PairBatch> pair_batch;  // per thread scratch (pair_phase1)
  // Per thread scratch of wall_range: the wall contacts found, evaluated a batch at a time; lane
  // c's results go back to slot[c]. pair_index[c] is the entry of `pairs` whose constants lane c
  // holds, -1 none (refilled only when another pair comes, so a scene with one grain and one
  // wall material fills them once).
  struct WallBatch {
    detail::PairBatch b;
    WallSlot* slot[detail::kPairBatch] = {};
    std::int64_t pair_index[detail::kPairBatch];
    int n = 0;
    WallBatch() { std::fill(std::begin(pair_index), std::end(pair_index), -1); }
  };
  std::vector<WallBatch> wall_batch;
  std::vector<std::vector<std::uint32_t>> thread_pairs;       // neighbour build scratch, per thread
  std::vector<std::vector<std::uint32_t>> thread_cell_count;  // per thread: entries per cell
  std::vector<std::uint32_t> cell_start, cell_grains;         // neighbour build scratch
  // Neighbour build scratch: where each grain went in each of its cells (grain i's entries from
  // grain_slot_start[i] + the block's offset, in the cells' loop order).
  std::vector<std::uint32_t> grain_slot_start, grain_slots;
  std::vector<std::array<std::int32_t, 6>> cell_range;  // per grain: first and last cell
  std::vector<double> vib_u, vib_ud;                    // vibrator state this step
  bool list_valid = false;
  double skin_m = 0.0;
  std::uint64_t rebuilds = 0;
  double phase_s[4] = {0, 0, 0, 0};  // kick/drift, pairs, walls, neighbour (EngineStats)

  // Sleeping grains (EngineDef::sleep; empty when it is off). A pair of two grains at rest
  // (sleeping or frozen) is dormant: pair_phase1 neither evaluates nor changes it, so its share
  // of each grain's force is constant, kept per grain in still_f / still_tau (added when the pair
  // becomes dormant, taken off when it becomes live again: update_dormant) and used by the wake
  // test and on waking.
  std::vector<Vec3> still_f, still_tau;
  std::vector<std::uint32_t> sleep_timer;  // consecutive passes below the thresholds
  std::vector<Vec3> sleep_field;           // the field at the grain when it fell asleep
  // Set during a pass when a contact of a sleeping grain begins or ends (pair_phase1, pair_flush,
  // wall_range; from any thread, hence atomic_ref stores); read and cleared by sleep_range.
  std::vector<std::uint8_t> wake_request;
  void request_wake(std::uint32_t i, std::uint32_t j);
  std::uint32_t sleep_steps = 1;  // SleepDef::after_s in steps (fix_time_step)
  double sleep_speed = 0.0;       // SleepDef::speed_m_s, or its default (fix_time_step)
  void fix_sleep_thresholds();    // sleep_steps and sleep_speed, once dt and t_c are
  // Per thread, this pass: the grains of its block that fell asleep or woke (grain order).
  std::vector<std::vector<std::uint32_t>> sleep_changed;
  std::vector<std::uint8_t> changed_flag;  // update_dormant scratch
  // The pairs (k) in which grain g is the second grain j: rev_k[rev_start[g] .. rev_start[g+1]),
  // built with the list when sleeping is on (update_dormant visits a grain's pairs).
  std::vector<std::uint32_t> rev_start, rev_k;
  std::size_t active_count = 0;  // grains in state active (integrated each step)
  std::uint64_t integrated = 0, sleep_events = 0, wake_events = 0;

  // Scheduled grains, sorted by time (stable).
  std::vector<std::pair<double, GrainDef>> scheduled;

  // Time.
  double t = 0.0;
  double dt = 0.0;
  bool dt_fixed = false;
  double t_c = 0.0;
  std::uint64_t steps = 0;
  bool forces_valid = false;
  int threads = 0;

  // Wall outputs.
  std::vector<Vec3> plane_force;
  Vec3 plate_force = Vec3::Zero();
  std::vector<TaxelForce> taxel_force;
  std::vector<std::vector<int>> taxels_of_plane;
  std::vector<std::vector<int>> vibrators_of_plane;
  std::size_t wall_contacts = 0;
  std::size_t touching_count = 0;
  // Threads whose pair_side_j / pair_cross_j lists hold the last force pass (0: no pass since
  // the engine was made or restored); Engine::contacts reads those lists (contacts.cpp).
  int contact_threads = 0;

  // Sleeping grains (sleep.cpp).
  bool sleep_on() const { return def.sleep.enabled; }
  SleepStep sleep_step() const;
  // Sleep test of grains [i0, i1) after their forces are complete, before their kick: grains
  // fall asleep or wake (state, velocities, still_f added to f on waking); changed lists them.
  void sleep_range(const SleepStep& ss, std::size_t i0, std::size_t i1,
                   std::vector<std::uint32_t>& changed);
  // After the pass: still_f / still_tau of the grains whose pairs became dormant or live.
  void update_dormant(int threads_used);
  // Force and torques of pair k of the list evaluated at rest (zero relative velocity, the
  // pair's history left as it is); false if it does not overlap.
  bool resting_pair_force(std::size_t k, Vec3& f_i, Vec3& tau_i, Vec3& tau_j) const;
  // A plane that never moves and never opens (no vibrator on it, open_at_s infinite): a grain at
  // rest against it feels a constant force, so a sleeping grain's contact with it is dormant.
  bool plane_static(std::int32_t wall) const {
    return wall >= 0 && std::size_t(wall) < def.planes.size() &&
           vibrators_of_plane[std::size_t(wall)].empty() &&
           !(def.planes[std::size_t(wall)].open_at_s < std::numeric_limits<double>::infinity());
  }
  // A slot of sleeping grain g that wall_range holds rather than evaluates (plane_static, in
  // contact).
  bool wall_slot_dormant(const WallSlot& sl) const {
    return plane_static(sl.wall) && sl.overlap_m > 0.0;
  }
  // Sets the force and torque of sleeping grain g's dormant wall slots to the law at rest (zero
  // velocity, history copied, not changed): what wall_range then holds while g sleeps. Called
  // when g falls asleep and after a restore (the torques are not saved): the same inputs give the
  // same bits, so a restored run holds what the continuous one holds.
  void rest_wall_slots(std::uint32_t g);
  void build_reverse_pairs();
  void count_active();

  // Helpers (engine.cpp, neighbour_list.cpp, walls.cpp).
  void build_pair_table();
  void fix_time_step();
  double pair_contact_time(MaterialId a, double m_a, double r_a, MaterialId b, double m_b,
                           double r_b, bool wall) const;
  const PairRuntime& pair(MaterialId a, MaterialId b) const { return pairs[a * n_materials + b]; }
  GrainIndex push_grain(const GrainDef& g);
  // Throws DefError if a grain (m, r, material) would need a time step below the fixed one.
  void check_grain_time_step(double m_kg, double r_m, MaterialId material) const;
  void apply_active_region();

  void build_neighbour_list(const std::vector<Vec3>& positions, const PairList* history);
  void build_wall_candidates(const std::vector<Vec3>& positions);
  WallSlot* slots_of(std::size_t i) {
    return wall_block[i] < 0 ? nullptr : &wall_slots[std::size_t(wall_block[i]) * kWallSlots];
  }
  const WallSlot* slots_of(std::size_t i) const {
    return wall_block[i] < 0 ? nullptr : &wall_slots[std::size_t(wall_block[i]) * kWallSlots];
  }
  void update_vp_speed();  // after vp was set from v
  // First grain of thread t's block out of nt: contiguous blocks of about equal cost (grains
  // plus their candidate pairs), the starting split_grains (prepare_splits). Depends only on the
  // list, never on which thread asks.
  std::size_t block_begin(int t, int nt) const;
  bool needs_rebuild() const;
  // Forces now, then (kick_after) the half kicks; returns whether a grain left half the skin.
  bool compute_forces(const KickStep* kick_after);
  // The pairs of thread tid's block [g0, g1) (pair_forces.cpp has the summation order).
  std::size_t pair_phase1(int tid, std::size_t g0, std::size_t g1);
  // kSleep: dormant pairs (both grains at rest) are skipped and keep their history.
  template <bool kSleep>
  std::size_t pair_phase1_impl(int tid, std::size_t g0, std::size_t g1);
  void prepare_pair_batches(std::size_t count);  // per-thread scratch, constants filled
  // The contact laws switched on (def.contact), for a grain-grain or a grain-wall batch.
  detail::PairBatchFlags batch_flags(bool wall) const;
  struct SideLists {
    std::vector<PairSideJ>&own, &later;
    std::size_t g1;
  };
  template <bool kSleep>
  std::size_t pair_flush(detail::PairBatch& b, int nc, SideLists& sides);
  void pair_add_own(int tid);
  void pair_add_earlier(int tid, std::size_t g0, std::size_t g1);
  static void wait_for(const ThreadFlag& flag, std::uint64_t epoch);
  void prepare_splits(int nt);
  static void rebalance_split(std::vector<std::size_t>& split, const std::vector<double>& t_s);
  WallStep wall_step_begin();
  std::size_t wall_near_begin(std::size_t grain) const;  // first wall_near entry >= grain
  std::size_t wall_range(const WallStep& ws, std::size_t kk0, std::size_t kk1,
                         std::vector<std::uint32_t>& hits, WallBatch& batch);
  void wall_flush(WallBatch& batch);
  // The slots' forces into f and tau, and their shares of the wall outputs into out.
  void wall_add(const std::vector<std::uint32_t>& hits, std::vector<WallContactOut>& out);
  void jet_range(std::size_t i0, std::size_t i1);
  void reduce_wall_outputs(int tid);
  KickStep kick_step(double h, bool close, bool open) const;
  void kick_range(const KickStep& k, std::size_t i0, std::size_t i1, int& moved);
  std::uint64_t def_fingerprint() const;
  // Calls visit(i, j, wall, overlap_m, normal_B, force_on_i_B) for every overlapping contact of
  // the last force pass (contacts.cpp; Engine::contacts has the conventions).
  template <class Visit>
  void visit_contacts(Visit&& visit) const;
  bool kick(double h, bool close, bool open);

  // Walls: plate centre and velocity at time t.
  Vec3 plate_centre(double time) const;
  Vec3 plate_velocity(double time) const;
  double plate_extension(double time) const;
  // Vibrator displacement / velocity along its wall normal at time t.
  void vibrator_state(const VibratorDef& vib, double time, double& u_m, double& u_dot_m_s) const;
};

namespace detail {
// Lane `lane` of a batch gets the constants of pair pr (cohesion: the scene's switch).
void set_pair_lane(PairBatch& b, int lane, const PairRuntime& pr, bool cohesion);
}  // namespace detail

}  // namespace aosat::twin
