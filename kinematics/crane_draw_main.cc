// crane-draw: draws the crane model's side view and its grapple workspace as SVG, from the same
// forward kinematics the IK uses (docs/crane.svg is made by `make docs`).

#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>

#include "common/angles.h"
#include "common/install_paths.h"
#include "kinematics/crane_model.h"
#include "kinematics/forward_kinematics.h"

namespace {

using namespace cranepick::kinematics;  // NOLINT(google-build-using-namespace)

constexpr double kScale = 320.0;  // px per m
constexpr double kOriginX = 120.0;
constexpr double kOriginY = 640.0;

/// Slew-plane point (r, z) in m to SVG pixels.
struct Px {
  double x;
  double y;
};
Px ToPx(double r, double z) { return {kOriginX + kScale * r, kOriginY - kScale * z}; }

void Line(std::ostream& svg, Px a, Px b, const char* style) {
  svg << "<line x1='" << a.x << "' y1='" << a.y << "' x2='" << b.x << "' y2='" << b.y << "' style='"
      << style << "'/>\n";
}

void Text(std::ostream& svg, Px at, const std::string& text, int size = 13) {
  svg << "<text x='" << at.x << "' y='" << at.y << "' font-family='sans-serif' font-size='" << size
      << "'>" << text << "</text>\n";
}

std::string Fixed(double value, int digits = 2) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(digits);
  out << value;
  return out.str();
}

/// Slew-plane coordinates of a point of W at slew 0.
Px PlanePx(const Eigen::Vector3d& p_W) { return ToPx(p_W.x(), p_W.z()); }

void DrawCrane(std::ostream& svg, const CraneModel& model, const JointVector& q, const char* style,
               const char* cylinder) {
  const CraneGeometry& g = model.geometry;
  const Px base = ToPx(0.0, 0.0);
  const Px pivot = ToPx(g.boom_pivot_offset, g.column_height);
  const Px column_top = ToPx(0.0, g.column_height);
  const double boom = q[static_cast<int>(Joint::kBoom)];
  const double jib = boom + q[static_cast<int>(Joint::kJib)];
  const double r2 = g.boom_pivot_offset + g.boom_length * std::cos(boom);
  const double z2 = g.column_height + g.boom_length * std::sin(boom);
  const Px jib_pivot = ToPx(r2, z2);
  const Px jib_end = ToPx(r2 + g.jib_length * std::cos(jib), z2 + g.jib_length * std::sin(jib));
  const Eigen::Vector3d tip = BoomTipPose(model, q).translation();
  const Eigen::Vector3d centre = ComputeGrapplePose(model, q).p_WG;
  Line(svg, base, column_top, style);
  Line(svg, column_top, pivot, style);
  Line(svg, pivot, jib_pivot, style);
  Line(svg, jib_pivot, jib_end, style);
  Line(svg, jib_end, PlanePx(tip), "stroke:#777;stroke-width:4");
  Line(svg, PlanePx(tip), PlanePx(centre), "stroke:#444;stroke-width:2;stroke-dasharray:4,3");

  // Cylinders between their anchors, each anchor on a bracket from its link's axis.
  const auto anchor = [&svg](double r0, double z0, double angle, const Eigen::Vector2d& a) {
    const double c = std::cos(angle);
    const double s = std::sin(angle);
    const Px on_axis = ToPx(r0 + a.x() * c, z0 + a.x() * s);
    const Px at = ToPx(r0 + a.x() * c - a.y() * s, z0 + a.x() * s + a.y() * c);
    Line(svg, on_axis, at, "stroke:#555;stroke-width:2");
    return at;
  };
  Line(svg, anchor(g.boom_pivot_offset, g.column_height, 0.0, model.boom_cylinder.a_parent()),
       anchor(g.boom_pivot_offset, g.column_height, boom, model.boom_cylinder.b_child()), cylinder);
  Line(svg, anchor(r2, z2, boom, model.jib_cylinder.a_parent()),
       anchor(r2, z2, jib, model.jib_cylinder.b_child()), cylinder);

  // Grapple seen along its closing direction's normal: jaws at 2/3 of the maximum opening.
  JointVector side = q;
  side[static_cast<int>(Joint::kRotator)] = -q[static_cast<int>(Joint::kSlew)];
  const double opening = model.grapple.min_opening +
                         2.0 / 3.0 * (model.grapple.max_opening - model.grapple.min_opening);
  const JawTips tips = ComputeJawTips(model, side, opening);
  const Px c = PlanePx(centre);
  const double pivot_z = centre.z() + model.grapple.pivot_height;
  const double half = model.grapple.pivot_spacing / 2.0;
  Line(svg, ToPx(centre.x() - half, pivot_z), PlanePx(tips.p_W_second),
       "stroke:#2c3e50;stroke-width:3");
  Line(svg, ToPx(centre.x() + half, pivot_z), PlanePx(tips.p_W_first),
       "stroke:#2c3e50;stroke-width:3");
  svg << "<circle cx='" << c.x << "' cy='" << c.y << "' r='4' fill='#27ae60'/>\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Draw the crane model and its workspace as SVG."};
  std::string config = cranepick::DefaultConfig("crane.yaml");
  std::string out = "docs/crane.svg";
  app.add_option("--config", config, "crane model YAML")->check(CLI::ExistingFile);
  app.add_option("--out", out, "SVG file to write");
  CLI11_PARSE(app, argc, argv);
  try {
    const CraneModel model = LoadCraneModel(config);
    std::ostringstream svg;
    svg << "<svg xmlns='http://www.w3.org/2000/svg' width='900' height='720' "
           "viewBox='0 0 900 720'>\n<rect width='900' height='720' fill='white'/>\n";
    Text(svg, {20, 28},
         "cranepick crane model '" + model.name +
             "': side view in the slew plane (r, z), and the reach of G",
         16);
    Line(svg, ToPx(-0.3, 0.0), ToPx(2.3, 0.0), "stroke:#8d6e63;stroke-width:2");
    Line(svg, ToPx(-0.2, -0.1), ToPx(-0.2, 1.8), "stroke:#999;stroke-width:1");
    for (int i = 0; i <= 4; ++i) {
      const double r = 0.5 * i;
      Line(svg, ToPx(r, 0.0), ToPx(r, -0.02), "stroke:#555;stroke-width:1");
      Text(svg, {ToPx(r, 0.0).x - 8, kOriginY + 20}, Fixed(r, 1), 11);
    }
    for (int i = 0; i <= 3; ++i) {
      const double z = 0.5 * i;
      Line(svg, ToPx(-0.2, z), ToPx(-0.18, z), "stroke:#555;stroke-width:1");
      Text(svg, {ToPx(-0.2, z).x - 26, ToPx(-0.2, z).y + 4}, Fixed(z, 1), 11);
    }
    Text(svg, {ToPx(2.0, 0.0).x, kOriginY + 36}, "r (m)", 12);
    Text(svg, {ToPx(-0.2, 1.8).x - 10, ToPx(-0.2, 1.8).y - 6}, "z (m)", 12);

    // Workspace of G: the reachable (r, z) region, sampled over boom, jib and telescope.
    svg << "<g fill='#aed6f1'>\n";
    const JointLimits& boom = model.limit(Joint::kBoom);
    const JointLimits& jib = model.limit(Joint::kJib);
    const JointLimits& tel = model.limit(Joint::kTelescope);
    constexpr int kSteps = 36;
    for (int i = 0; i <= kSteps; ++i) {
      for (int j = 0; j <= kSteps; ++j) {
        for (int k = 0; k <= 4; ++k) {
          JointVector q = JointVector::Zero();
          q[1] = boom.min + (boom.max - boom.min) * i / kSteps;
          q[2] = jib.min + (jib.max - jib.min) * j / kSteps;
          q[3] = tel.min + (tel.max - tel.min) * k / 4.0;
          const Px p = PlanePx(ComputeGrapplePose(model, q).p_WG);
          svg << "<circle cx='" << p.x << "' cy='" << p.y << "' r='1.6'/>\n";
        }
      }
    }
    svg << "</g>\n";
    JointVector stretched = JointVector::Zero();
    stretched[1] = cranepick::Radians(10.0);
    stretched[2] = cranepick::Radians(-35.0);
    stretched[3] = tel.max * 0.5;
    JointVector folded = JointVector::Zero();
    folded[1] = cranepick::Radians(45.0);
    folded[2] = cranepick::Radians(-95.0);
    DrawCrane(svg, model, folded, "stroke:#c8c8c8;stroke-width:7;stroke-linecap:round",
              "stroke:#e6b0aa;stroke-width:5");
    DrawCrane(svg, model, stretched, "stroke:#f39c12;stroke-width:8;stroke-linecap:round",
              "stroke:#c0392b;stroke-width:5");

    const CraneGeometry& g = model.geometry;
    int line = 0;
    const auto legend = [&](const std::string& text) {
      Text(svg, {560, 60.0 + 18 * line++}, text);
    };
    legend("column height " + Fixed(g.column_height) + " m, pivot offset " +
           Fixed(g.boom_pivot_offset) + " m");
    legend("boom " + Fixed(g.boom_length) + " m, jib " + Fixed(g.jib_length) + " m + telescope " +
           Fixed(tel.max) + " m");
    legend("hang (tip to G) " + Fixed(g.hang_length) + " m");
    for (int i = 0; i < kNumJoints; ++i) {
      const JointLimits& l = model.limits[i];
      const bool prismatic = i == static_cast<int>(Joint::kTelescope);
      const double unit = prismatic ? 1.0 : cranepick::Degrees(1.0);
      legend(std::string(JointName(i)) + ": " + Fixed(l.min * unit, prismatic ? 2 : 0) + " to " +
             Fixed(l.max * unit, prismatic ? 2 : 0) + (prismatic ? " m" : " deg"));
    }
    legend("orange: boom 10, jib -35 deg, tel " + Fixed(tel.max * 0.5) + " m");
    legend("grey: boom 45, jib -95 deg (park pose)");
    legend("red: cylinders; blue: reach of G (floor ignored)");
    legend("green: grapple centre G");
    svg << "</svg>\n";
    std::ofstream file(out);
    file << svg.str();
    if (!file) {
      std::fprintf(stderr, "crane-draw: cannot write %s\n", out.c_str());
      return 1;
    }
    std::printf("crane-draw: wrote %s\n", out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crane-draw: %s\n", e.what());
    return 2;
  }
}
