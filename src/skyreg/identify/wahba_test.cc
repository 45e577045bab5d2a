#include "skyreg/identify/wahba.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <random>

namespace skyreg::identify_internal {
namespace {

TEST(SolveWahba, RecoversAKnownRotation) {
  const Eigen::Matrix3d truth =
      Eigen::AngleAxisd(1.234, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 1);
  std::vector<Eigen::Vector3d> a, b;
  for (int i = 0; i < 6; ++i) {
    a.push_back(Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized());
    b.push_back(truth * a.back());
  }
  const Eigen::Matrix3d r = SolveWahba(a, b);
  EXPECT_LT((r - truth).norm(), 1e-12);  // exact data: rounding only
}

// Four nearly coplanar directions around +z (a narrow field) and a mirrored target set: the
// unconstrained Procrustes solution would be a reflection; the result must be a rotation.
TEST(SolveWahba, AlwaysProperRotation) {
  std::vector<Eigen::Vector3d> a = {Eigen::Vector3d(0.01, 0.0, 1).normalized(),
                                    Eigen::Vector3d(-0.01, 0.004, 1).normalized(),
                                    Eigen::Vector3d(0.003, 0.02, 1).normalized(),
                                    Eigen::Vector3d(0.0, -0.015, 1).normalized()};
  std::vector<Eigen::Vector3d> b;
  for (const auto& v : a) b.emplace_back(-v.x(), v.y(), v.z());  // mirror x
  const Eigen::Matrix3d r = SolveWahba(a, b);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_LT((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
}

// Two exact pairs determine the rotation; weights must not change an exact solution.
TEST(SolveWahba, TwoPairsAndWeights) {
  const Eigen::Matrix3d truth = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()).toRotationMatrix();
  std::vector<Eigen::Vector3d> a = {Eigen::Vector3d::UnitX(), Eigen::Vector3d(0, 0.6, 0.8)};
  std::vector<Eigen::Vector3d> b = {truth * a[0], truth * a[1]};
  EXPECT_LT((SolveWahba(a, b, {1.0, 5.0}) - truth).norm(), 1e-12);
}

}  // namespace
}  // namespace skyreg::identify_internal
