// skyreg/identify/wahba.h: the rotation that best maps one set of directions onto another.
// (internal header of identify, shared with blind/ as a leaf algorithm)
//
// Wahba's problem: find the rotation R minimising sum_i w_i |b_i - R a_i|^2. Solution by SVD
// (Markley 1988, J. Astronaut. Sci. 36, 245): B = sum_i w_i b_i a_i^T = U S V^T,
// R = U diag(1, 1, det(U) det(V)) V^T. The determinant fix makes R a proper rotation
// (det +1) even when the data are noisy, nearly planar or mirrored (PAPER.md "Eq. 23 and 24":
// the paper's eq. 18-21 are the same orthogonal Procrustes solution without that fix).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace skyreg::identify_internal {

// R with b_i ~= R a_i. Needs at least two non-parallel pairs (else R is not unique and the
// result is one of the solutions). `weights` empty = all 1; else one per pair, >= 0.
Eigen::Matrix3d SolveWahba(const std::vector<Eigen::Vector3d>& a,
                           const std::vector<Eigen::Vector3d>& b,
                           const std::vector<double>& weights = {});

}  // namespace skyreg::identify_internal
