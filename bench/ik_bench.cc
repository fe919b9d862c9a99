// ik-bench: cranepick's NLopt IK against KDL's ChainIkSolverPos_NR_JL on the same chain, the
// same targets and the same seeds. Prints figures; never passes or fails on time.
//
// The KDL chain is the crane's: slew (z), boom and jib (about −y), telescope (x), then the
// grapple's free hanging hinge (about −y) that keeps it plumb, then the rotator (z). cranepick's
// model treats the hinge as passive (the grapple hangs plumb); KDL has no passive joints, so the
// hinge is a joint there and the target frame asks for a plumb grapple at the target yaw. Both
// solvers thus face one redundant degree of freedom in the boom plane.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_nr_jl.hpp>
#include <kdl/chainiksolvervel_pinv.hpp>

#include "common/angles.h"
#include "kinematics/crane_model.h"
#include "kinematics/forward_kinematics.h"
#include "kinematics/ik_solver.h"

namespace {

using namespace cranepick::kinematics;  // NOLINT(google-build-using-namespace)
using Clock = std::chrono::steady_clock;

constexpr double kAcceptPosition = 1e-3;                // m, what this bench counts as solved
constexpr double kAcceptYaw = cranepick::Radians(0.1);  // rad
constexpr int kKdlJoints = 6;  // slew, boom, jib, telescope, hinge, rotator

KDL::Chain MakeKdlChain(const CraneModel& model) {
  const CraneGeometry& g = model.geometry;
  const KDL::Vector minus_y(0.0, -1.0, 0.0);
  KDL::Chain chain;
  chain.addSegment(
      KDL::Segment("column", KDL::Joint("slew", KDL::Joint::RotZ),
                   KDL::Frame(KDL::Vector(g.boom_pivot_offset, 0.0, g.column_height))));
  chain.addSegment(
      KDL::Segment("boom", KDL::Joint("boom", KDL::Vector::Zero(), minus_y, KDL::Joint::RotAxis),
                   KDL::Frame(KDL::Vector(g.boom_length, 0.0, 0.0))));
  chain.addSegment(
      KDL::Segment("jib", KDL::Joint("jib", KDL::Vector::Zero(), minus_y, KDL::Joint::RotAxis),
                   KDL::Frame(KDL::Vector(g.jib_length, 0.0, 0.0))));
  chain.addSegment(KDL::Segment("telescope", KDL::Joint("telescope", KDL::Joint::TransX)));
  chain.addSegment(
      KDL::Segment("link", KDL::Joint("hinge", KDL::Vector::Zero(), minus_y, KDL::Joint::RotAxis),
                   KDL::Frame(KDL::Vector(0.0, 0.0, -g.hang_length))));
  chain.addSegment(KDL::Segment("grapple", KDL::Joint("rotator", KDL::Joint::RotZ)));
  return chain;
}

/// The hinge angle that hangs the grapple plumb.
double PlumbHinge(const JointVector& q) { return -(q[1] + q[2]); }

KDL::JntArray ToKdl(const JointVector& q) {
  KDL::JntArray kdl(kKdlJoints);
  kdl(0) = q[0];
  kdl(1) = q[1];
  kdl(2) = q[2];
  kdl(3) = q[3];
  kdl(4) = PlumbHinge(q);
  kdl(5) = q[4];
  return kdl;
}

JointVector FromKdl(const KDL::JntArray& kdl) {
  JointVector q;
  q << kdl(0), kdl(1), kdl(2), kdl(3), kdl(5);
  return q;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const auto index =
      static_cast<std::size_t>(std::lround(p * static_cast<double>(values.size() - 1)));
  return values[index];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark cranepick's NLopt IK against KDL on random reachable targets."};
  std::string config = "deploy/config/crane.yaml";
  int targets = 10000;
  std::uint64_t seed = 1;
  double kdl_eps = 1e-5;
  int kdl_max_iterations = 100;
  double min_seed_distance = 0.5;
  app.add_option("--config", config, "crane model YAML")->check(CLI::ExistingFile);
  app.add_option("--targets", targets, "number of random targets")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "random seed");
  app.add_option("--kdl-eps", kdl_eps, "KDL convergence: each twist component below this");
  app.add_option("--kdl-max-iterations", kdl_max_iterations, "KDL Newton iterations");
  app.add_option("--min-seed-distance", min_seed_distance,
                 "seed at least this range-normalised distance from the target configuration");
  CLI11_PARSE(app, argc, argv);

  try {
    const CraneModel model = LoadCraneModel(config);
    const IkSolver solver(model);

    const KDL::Chain chain = MakeKdlChain(model);
    KDL::JntArray q_min(kKdlJoints);
    KDL::JntArray q_max(kKdlJoints);
    for (int i = 0; i < 4; ++i) {
      q_min(i) = model.limits[i].min;
      q_max(i) = model.limits[i].max;
    }
    // The hinge swings freely over whatever boom + jib needs; the rotator as configured.
    q_min(4) = -(model.limits[1].max + model.limits[2].max);
    q_max(4) = -(model.limits[1].min + model.limits[2].min);
    q_min(5) = model.limits[4].min;
    q_max(5) = model.limits[4].max;
    KDL::ChainFkSolverPos_recursive fk(chain);
    KDL::ChainIkSolverVel_pinv ik_velocity(chain);
    KDL::ChainIkSolverPos_NR_JL kdl(chain, q_min, q_max, fk, ik_velocity,
                                    static_cast<unsigned>(kdl_max_iterations), kdl_eps);

    std::mt19937_64 rng(seed);
    std::vector<double> nlopt_us;
    std::vector<double> kdl_us;
    std::vector<double> kdl_solved_us;
    nlopt_us.reserve(targets);
    kdl_us.reserve(targets);
    int nlopt_solved = 0;
    int kdl_solved = 0;
    int limit_violations = 0;
    double max_position_error = 0.0;
    double max_yaw_error = 0.0;
    for (int n = 0; n < targets; ++n) {
      const JointVector q_true = model.RandomConfiguration(rng);
      JointVector q_seed = model.RandomConfiguration(rng);
      while (model.NormalisedDistance(q_true, q_seed) < min_seed_distance) {
        q_seed = model.RandomConfiguration(rng);
      }
      const GrapplePose pose = ComputeGrapplePose(model, q_true);
      const IkTarget target{pose.p_WG, pose.yaw};
      // Both solvers must see the same crane: the KDL chain's FK has to agree with cranepick's.
      KDL::Frame kdl_frame;
      fk.JntToCart(ToKdl(q_true), kdl_frame);
      const Eigen::Vector3d p_kdl(kdl_frame.p.x(), kdl_frame.p.y(), kdl_frame.p.z());
      double roll = 0.0;
      double pitch = 0.0;
      double yaw = 0.0;
      kdl_frame.M.GetRPY(roll, pitch, yaw);
      if ((p_kdl - pose.p_WG).norm() > 1e-9 || std::abs(roll) > 1e-9 || std::abs(pitch) > 1e-9 ||
          std::abs(WrapAngle(yaw - pose.yaw)) > 1e-9) {
        std::fprintf(stderr, "ik-bench: the KDL chain disagrees with cranepick's FK at target %d\n",
                     n);
        return 3;
      }

      const Clock::time_point t0 = Clock::now();
      const IkResult result = solver.Solve(target, q_seed);
      const Clock::time_point t1 = Clock::now();
      nlopt_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      if (!model.WithinLimits(result.q, 1e-9)) ++limit_violations;
      if (result.status == IkStatus::kSolved && result.position_error < kAcceptPosition &&
          result.yaw_error < kAcceptYaw) {
        ++nlopt_solved;
        max_position_error = std::max(max_position_error, result.position_error);
        max_yaw_error = std::max(max_yaw_error, result.yaw_error);
      }

      const KDL::Frame goal(KDL::Rotation::RotZ(pose.yaw),
                            KDL::Vector(pose.p_WG.x(), pose.p_WG.y(), pose.p_WG.z()));
      const KDL::JntArray kdl_seed = ToKdl(q_seed);
      KDL::JntArray kdl_out(kKdlJoints);
      const Clock::time_point t2 = Clock::now();
      const int code = kdl.CartToJnt(kdl_seed, goal, kdl_out);
      const Clock::time_point t3 = Clock::now();
      kdl_us.push_back(std::chrono::duration<double, std::micro>(t3 - t2).count());
      const JointVector q_kdl = FromKdl(kdl_out);
      const GrapplePose kdl_pose = ComputeGrapplePose(model, q_kdl);
      if (code >= 0 && model.WithinLimits(q_kdl, 1e-9) &&
          (kdl_pose.p_WG - pose.p_WG).norm() < kAcceptPosition &&
          std::abs(GraspYawDifference(kdl_pose.yaw, pose.yaw)) < kAcceptYaw) {
        ++kdl_solved;
        kdl_solved_us.push_back(kdl_us.back());
      }
    }
    std::printf("ik-bench: kdl median over its solved targets only: %.1f us (%zu targets)\n",
                Percentile(kdl_solved_us, 0.5), kdl_solved_us.size());
    std::printf(
        "ik-bench: targets=%d nlopt_rate=%.4f nlopt_median_us=%.1f nlopt_p99_us=%.1f "
        "kdl_rate=%.4f kdl_median_us=%.1f max_pos_err_mm=%.6f max_yaw_err_deg=%.6f "
        "limit_violations=%d\n",
        targets, static_cast<double>(nlopt_solved) / targets, Percentile(nlopt_us, 0.5),
        Percentile(nlopt_us, 0.99), static_cast<double>(kdl_solved) / targets,
        Percentile(kdl_us, 0.5), max_position_error * 1e3, cranepick::Degrees(max_yaw_error),
        limit_violations);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ik-bench: %s\n", e.what());
    return 2;
  }
}
