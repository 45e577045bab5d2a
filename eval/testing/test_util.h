// eval/testing/test_util.h: helpers the tests and benchmarks of every module share (the
// skyreg_testing library: linked by tests and benchmarks only, never by production code; after
// Ceres' test_util and COLMAP's util/testing.h).
//
//   the default catalogue   HaveDefaultCatalog, DefaultCatalog, SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG
//   temporary directories   TempDir (unique per object, removed with its contents)
//   rotations               RotationAngleRad, written here from the definition so that a test
//                           does not measure a rotation with the code it tests
// GoogleTest matchers built on these are in matchers.h; synthetic ground truth per module in
// the *_synthetic.h headers and synthetic_field.h beside this one.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <string>
#include <string_view>

#include "skyreg/catalog/catalog.h"

namespace skyreg::testing {

// True when the default catalogue (catalog.h DefaultCatalogPath(), Debian kstars-data) exists.
bool HaveDefaultCatalog();

// The default catalogue, loaded once per process. Throws InputError (LoadDefaultCatalog) when
// it is absent: check HaveDefaultCatalog() or skip first.
const Catalog& DefaultCatalog();

// "default catalogue /usr/share/kstars/stars.dat absent (Debian package kstars-data)".
std::string DefaultCatalogAbsentMessage();

// A fresh directory under the system temporary directory, named skyreg-<tag>-<pid>-<n>, so that
// tests running in parallel (ctest -j) never share one; removed with its contents by the
// destructor (errors ignored: a test must not fail on clean-up).
class TempDir {
 public:
  explicit TempDir(std::string_view tag);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  // path() / name.
  std::filesystem::path operator/(const std::filesystem::path& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// Angle of the rotation between a and b (of a^-1 b), radians, in [0, pi]; inputs need not be
// normalised (quaternions) but must be rotations.
double RotationAngleRad(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);
double RotationAngleRad(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

}  // namespace skyreg::testing

// In a TEST body (GoogleTest included): skip, with the reason, when the default catalogue is
// absent.
#define SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG()    \
  if (!::skyreg::testing::HaveDefaultCatalog()) \
  GTEST_SKIP() << ::skyreg::testing::DefaultCatalogAbsentMessage()
