// The shared test helpers against their definitions.
#include "eval/testing/test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <fstream>

#include "eval/testing/matchers.h"

namespace skyreg::testing {
namespace {

using ::testing::Not;

TEST(TempDir, IsFreshUniqueAndRemovedWithItsContents) {
  std::filesystem::path kept;
  {
    TempDir a("test-util"), b("test-util");
    EXPECT_NE(a.path(), b.path());
    EXPECT_TRUE(std::filesystem::is_directory(a.path()));
    EXPECT_TRUE(std::filesystem::is_empty(a.path()));
    std::filesystem::create_directory(a / "sub");
    std::ofstream(a / "sub" / "file.txt") << "x";
    kept = a.path();
  }
  EXPECT_FALSE(std::filesystem::exists(kept));
}

TEST(RotationAngleRad, AngleOfAKnownRotation) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
  const Eigen::Quaterniond a(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  for (double angle : {0.0, 1e-9, 0.25, 3.0, 3.14159}) {
    const Eigen::Quaterniond b = a * Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis));
    // 1e-12 rad: double rounding of a few quaternion products.
    EXPECT_NEAR(RotationAngleRad(a, b), angle, 1e-12) << angle;
    EXPECT_NEAR(RotationAngleRad(a.toRotationMatrix(), b.toRotationMatrix()), angle, 1e-12);
    // q and -q are the same rotation.
    EXPECT_NEAR(RotationAngleRad(a, Eigen::Quaterniond(-b.coeffs())), angle, 1e-12);
  }
}

TEST(RotationAngleRad, RefusesANonRotation) {
  EXPECT_ANY_THROW(RotationAngleRad(Eigen::Matrix3d::Identity(), -Eigen::Matrix3d::Identity()));
}

TEST(Matchers, RotationVectorAndIntrinsics) {
  const Eigen::Quaterniond a = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond b(Eigen::AngleAxisd(1e-5, Eigen::Vector3d::UnitX()));
  EXPECT_THAT(b, RotationNear(a, 2e-5));
  EXPECT_THAT(b, Not(RotationNear(a, 0.5e-5)));
  EXPECT_THAT(Eigen::Vector2d(1.0, 2.0), VectorNear(Eigen::Vector2d(1.0, 2.1), 0.11));
  EXPECT_THAT(Eigen::Vector2d(1.0, 2.0), Not(VectorNear(Eigen::Vector2d(1.0, 2.1), 0.09)));
  Intrinsics k, l;
  k.width = l.width = 100;
  k.height = l.height = 80;
  k.fx = k.fy = 500;
  l.fx = l.fy = 500.2;
  k.cx = l.cx = 49.5;
  k.cy = 39.5;
  l.cy = 40.5;
  EXPECT_THAT(l, IntrinsicsNear(k, 0.25, 1.01));
  EXPECT_THAT(l, Not(IntrinsicsNear(k, 0.1, 1.01)));
  EXPECT_THAT(l, Not(IntrinsicsNear(k, 0.25, 0.9)));
}

TEST(DefaultCatalog, SkipsWhenAbsentElseLoadsOnce) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Catalog& first = DefaultCatalog();
  EXPECT_EQ(&first, &DefaultCatalog());
  // KStars stars.dat holds ~126k stars (kstars-data 3.x); far more than 1000 in any version.
  EXPECT_GT(first.size(), 1000u);
}

}  // namespace
}  // namespace skyreg::testing
