// Limits a scene's softening and speeding-up must respect, checked before a run (issue 16).
// Overlap: a soft-sphere model is only as good as its overlaps are small against the grain: at
// more than a few per cent of the radius the contact area, the packing and the force chains
// change (Schwartz et al. 2012 sec. 2.2 size k_n for ~1 % at the largest expected speed; Cundall
// and Strack 1979 assume small overlaps throughout). stiffness_scale < 1 grows the overlap as
// k^-1/2 at impact and k^-1 under static load, so a scale is refused when the estimate of the
// largest overlap exceeds the stated fraction. Inertial number: I = gamma_dot d / sqrt(P / rho)
// (GDR MiDi 2004, da Cruz et al. 2005): below ~1e-3 a sheared bed is quasi-static (its stresses
// do not depend on the rate), so a quasi-static push may be run faster as long as I stays there;
// above 0.1 the flow is collisional and a time-scaled run no longer maps back to flight time.
// Physics: docs/twin_physics.md "Stability limits".
#pragma once

#include <string>

#include "aosat/twin/engine.hpp"

namespace aosat::twin {

// Default largest overlap, as a fraction of the grain radius, that set-up accepts.
constexpr double kOverlapFractionMax = 0.05;
// Collisional flow beyond this inertial number (GDR MiDi 2004): a bound no time scaling may pass.
constexpr double kInertialNumberCollisional = 0.1;

// The loads a scene puts on its contacts.
struct ContactLoads {
  double impact_speed_m_s = 0.0;  // the largest relative speed at which grains meet a surface
  double field_m_s2 = 0.0;        // the largest body acceleration (spin, uniform field)
  double bed_height_m = 0.0;      // the depth of grains above the deepest one (lithostatic load)
};

struct OverlapEstimate {
  double fraction = 0.0;  // largest overlap / radius
  double radius_m = 0.0;  // of the grain that has it
  std::string material;
  std::string cause;  // "impact at 1 m/s" or "lithostatic load of 0.1 m at 0.01 m/s^2"
  double limit = kOverlapFractionMax;
  bool exceeded() const { return fraction > limit; }
  std::string message() const;  // names the figure, the grain, the cause and the limit
};

// Elastic estimate (damping only lowers it) for the largest grain of each material present,
// against each surface it can meet (its own material, the planes' and the plate's), taken as a
// wall (m* = m, R* = r: the larger overlap of the two): impact, linear d = v sqrt(m / k), Hertz
// d = (5 m v^2 / 4 K)^(2/5) (Johnson 1985 sec. 11.4); lithostatic, the column's pressure
// rho a h on the grain's cross-section, d = F / k or (F / K)^(2/3). The largest of all.
OverlapEstimate estimate_largest_overlap(const Engine& engine, const ContactLoads& loads,
                                         double limit = kOverlapFractionMax);
// The loads a scene's definition implies: impact speed the fastest of the beads, the plate and a
// free fall across the grains' extent under the largest field; field the spin's centrifugal
// acceleration at the grain farthest from the axis plus the uniform field; height the grains'
// extent along that field.
ContactLoads scene_contact_loads(const Engine& engine);
// Throws DefError with OverlapEstimate::message() if the estimate exceeds the limit.
void require_overlap_within(const Engine& engine, const ContactLoads& loads,
                            double limit = kOverlapFractionMax);

// I = gamma_dot d / sqrt(P / rho).
double inertial_number(double shear_rate_1_s, double diameter_m, double pressure_pa,
                       double density_kg_m3);

}  // namespace aosat::twin
