#include "eval/testing/test_util.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <system_error>

#include "skyreg/util/error.h"

namespace skyreg::testing {

bool HaveDefaultCatalog() { return std::filesystem::exists(DefaultCatalogPath()); }

const Catalog& DefaultCatalog() {
  static const Catalog catalog = LoadDefaultCatalog();
  return catalog;
}

std::string DefaultCatalogAbsentMessage() {
  return "default catalogue " + DefaultCatalogPath().string() +
         " absent (Debian package kstars-data)";
}

TempDir::TempDir(std::string_view tag) {
  static std::atomic<int> counter{0};
  const std::filesystem::path base = std::filesystem::temp_directory_path();
  for (;;) {
    path_ = base / ("skyreg-" + std::string(tag) + "-" + std::to_string(::getpid()) + "-" +
                    std::to_string(counter++));
    // create_directory is false when it exists (a stale one of a recycled pid): try the next.
    if (std::filesystem::create_directory(path_)) break;
  }
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

double RotationAngleRad(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  // |cos(theta / 2)| = |<a, b>| for unit quaternions (q and -q are the same rotation); the
  // atan2 form keeps precision near 0 and pi, where acos of the dot product loses it.
  const Eigen::Quaterniond qa = a.normalized(), qb = b.normalized();
  const double dot = std::abs(qa.coeffs().dot(qb.coeffs()));
  const Eigen::Quaterniond d = qa.conjugate() * qb;
  return 2.0 * std::atan2(d.vec().norm(), dot);
}

double RotationAngleRad(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  SKYREG_REQUIRE(std::abs(a.determinant() - 1) < 1e-6 && std::abs(b.determinant() - 1) < 1e-6,
                 "RotationAngleRad: both matrices must be rotations (det +1)");
  return RotationAngleRad(Eigen::Quaterniond(a), Eigen::Quaterniond(b));
}

}  // namespace skyreg::testing
