// The replay's fidelity presets (services/replay/src/presets.cpp): what each switches on, the
// [fidelity] keys they add to a replay scene (read back by the twin's scene parser), the time
// scale of a quasi-static push under the inertial-number bound, and the refusals.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/replay/replay.hpp"
#include "aosat/twin/scene_config.hpp"

using namespace aosat::replay;

TEST_CASE("presets: preview and standard sleep, science is the unreduced reference",
          "[replay][presets]") {
  const Preset preview = preset_named("preview"), standard = preset_named("standard"),
               science = preset_named("science");
  CHECK(preview.sleep);
  CHECK(standard.sleep);
  CHECK_FALSE(science.sleep);
  CHECK(science.region_half_width_m == 0.0);
  CHECK(science.keep_diameter_min_m == 0.0);
  CHECK(science.stiffness_scale == 1.0);
  CHECK(science.time_scale_max == 1.0);
  CHECK(preview.wake_field_multiple == 2.0);
  CHECK_THAT(preview.describe(),
             Catch::Contains("sleeping grains: on") && Catch::Contains("woken above 2x"));
  CHECK_THAT(science.describe(), Catch::Contains("sleeping grains: off"));
  CHECK_THROWS_WITH(preset_named("fast"), Catch::Contains("preview, standard, science"));
}

TEST_CASE("presets: the sleep keys land in the scene's [fidelity] table at 2 g-equivalent",
          "[replay][presets]") {
  const double g_floor = 0.0158;  // 3 RPM at the chamber floor (0.16 m from the axis)
  const std::string keys = preset_fidelity_keys(preset_named("preview"), g_floor);
  const std::string text =
      "[scene]\nname = \"t\"\nduration_s = 1\n[[material]]\nname = "
      "\"regolith\"\n[fidelity]\nstiffness_scale = 1\n" +
      keys +
      "[grains]\nsource = \"gas\"\nphysical_count = 10\nregion_min_m = [0, 0, -0.15]\nregion_max_m "
      "= "
      "[0.05, 0.05, -0.1]\n";
  const aosat::twin::Scene sc = aosat::twin::parse_scene(text, "preset keys");
  const aosat::twin::SleepDef& sl = sc.engine.sleep;
  CHECK(sl.enabled);
  CHECK(sl.wake_acceleration_m_s2 == Approx(2.0 * g_floor).epsilon(1e-15));
  CHECK(sl.acceleration_m_s2 == Approx(0.02 * g_floor).epsilon(1e-15));
  CHECK(sl.field_change_m_s2 == Approx(0.02 * g_floor).epsilon(1e-15));
  CHECK(preset_fidelity_keys(preset_named("science"), g_floor).empty());
  CHECK(preset_fidelity_keys(preset_named("preview"), 0.0).empty());  // no field: nothing rests
}

TEST_CASE("presets: a push is sped up only while the inertial number stays under the bound",
          "[replay][presets]") {
  const Preset preview = preset_named("preview");  // I <= 0.1, at most 10x
  const double v_i = 0.04;                         // sqrt(P / rho), m/s
  // Slow push: I = 1e-4 at flight speed; 10x is the cap (I = 1e-3).
  TimeScale t = choose_time_scale(preview, 4e-6, v_i);
  CHECK(t.scale == 10.0);
  CHECK(t.inertial_number == Approx(1e-3));
  CHECK(t.warning.empty());
  // Faster push: I = 0.025 at flight; the bound 0.1 allows 4x.
  t = choose_time_scale(preview, 1e-3, v_i);
  CHECK(t.scale == Approx(4.0));
  CHECK(t.inertial_number == Approx(0.1));
  // Past the bound at flight speed: 1x, warned with the figure and the bound.
  t = choose_time_scale(preview, 8e-3, v_i);
  CHECK(t.scale == 1.0);
  CHECK(t.inertial_number == Approx(0.2));
  CHECK_THAT(t.warning, Catch::Contains("inertial number 0.2") && Catch::Contains("bound 0.1"));
  // A preset whose bound lies in the collisional regime is refused.
  Preset wild = preview;
  wild.inertial_number_max = 0.5;
  CHECK_THROWS_WITH(choose_time_scale(wild, 1e-3, v_i),
                    Catch::Contains("bound 0.5") && Catch::Contains("above 0.1"));
  // No push: nothing to scale.
  CHECK(choose_time_scale(preview, 0.0, v_i).scale == 1.0);
}

TEST_CASE("presets: a recipe per experiment kind", "[replay][presets]") {
  CHECK(preset_for("preview", "penetrometer").time_scale_max == 10.0);
  const Preset bead = preset_for("preview", "bead_impact");
  CHECK(bead.time_scale_max == 1.0);  // inertial, never sped up
  CHECK(bead.region_half_width_m >= 0.05);
  CHECK(preset_for("science", "bead_impact").region_half_width_m == 0.0);
  CHECK_THROWS_WITH(preset_for("preview", "coupon"), Catch::Contains("no scene recipe"));
}
