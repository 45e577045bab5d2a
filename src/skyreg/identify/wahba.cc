#include "skyreg/identify/wahba.h"

#include <Eigen/LU>
#include <Eigen/SVD>

#include "skyreg/util/error.h"

namespace skyreg::identify_internal {

Eigen::Matrix3d SolveWahba(const std::vector<Eigen::Vector3d>& a,
                           const std::vector<Eigen::Vector3d>& b,
                           const std::vector<double>& weights) {
  SKYREG_CHECK(a.size() == b.size() && (weights.empty() || weights.size() == a.size()),
               "SolveWahba: " << a.size() << " vs " << b.size() << " vectors, " << weights.size()
                              << " weights");
  Eigen::Matrix3d attitude_profile = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < a.size(); ++i) {
    attitude_profile += (weights.empty() ? 1.0 : weights[i]) * b[i] * a[i].transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(attitude_profile,
                                        Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& u = svd.matrixU();
  const Eigen::Matrix3d& v = svd.matrixV();
  Eigen::Vector3d d(1, 1, u.determinant() * v.determinant() < 0 ? -1 : 1);
  return u * d.asDiagonal() * v.transpose();
}

}  // namespace skyreg::identify_internal
