#include "skyreg/identify/hypothesis.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>

namespace skyreg::identify_internal {

StarField::StarField(const std::vector<ObservedStar>& observed,
                     const std::vector<ReferenceStar>& reference,
                     const NominalCamera& camera)
    : camera_(camera) {
  obs_order_.resize(observed.size());
  std::iota(obs_order_.begin(), obs_order_.end(), 0);
  std::stable_sort(obs_order_.begin(), obs_order_.end(), [&](int a, int b) {
    return observed[a].flux > observed[b].flux;
  });
  std::vector<PointIndex<2>::Point> pixels;
  for (int i : obs_order_) {
    obs_uv_.push_back(observed[i].uv_px);
    pixels.push_back({observed[i].uv_px.x(), observed[i].uv_px.y()});
  }
  obs_pixels_.Build(std::move(pixels));
  ref_order_.resize(reference.size());
  std::iota(ref_order_.begin(), ref_order_.end(), 0);
  std::stable_sort(ref_order_.begin(), ref_order_.end(), [&](int a, int b) {
    return reference[a].mag < reference[b].mag;
  });
  std::vector<PointIndex<2>::Point> plane;
  for (int i : ref_order_) {
    ref_uv_.push_back(reference[i].uv_px);
    const Eigen::Vector3d d = reference[i].dir_in_cam.normalized();
    ref_dir_.push_back(d);
    plane.push_back(ReferencePlane(d));
  }
  ref_plane_.Build(std::move(plane));
  image_diagonal_px_ = std::hypot(camera.width_px, camera.height_px);
}

PointIndex<2>::Point StarField::ReferencePlane(const Eigen::Vector3d& d) const {
  return {camera_.fx_px * d.x() / d.z() + camera_.cx_px,
          camera_.fy_px * d.y() / d.z() + camera_.cy_px};
}

Intrinsics ScaledCamera(const NominalCamera& nominal, int parity, double scale) {
  Intrinsics k;
  k.width = nominal.width_px;
  k.height = nominal.height_px;
  k.fx = parity * (scale * nominal.fx_px);
  k.fy = scale * nominal.fy_px;
  k.cx = nominal.cx_px;
  k.cy = nominal.cy_px;
  return k;
}

Alignment StarField::NominalAlignment() const {
  Alignment a;
  a.camera = ScaledCamera(camera_, 1, 1.0);
  return a;
}

Eigen::Vector3d StarField::ObservedDir(int rank, const Alignment& a) const {
  const Intrinsics& k = a.camera;
  if (k.HasDistortion()) return k.CamFromImg(obs_uv_[rank]);
  // The pinhole directly (no undistortion iteration); for ScaledCamera the same numbers as
  // ObservedDirInObsCam (a sign moved from the numerator to fx is exact).
  const Eigen::Vector2d& uv = obs_uv_[rank];
  return Eigen::Vector3d((uv.x() - k.cx) / k.fx, (uv.y() - k.cy) / k.fy, 1.0).normalized();
}

bool StarField::PredictInImage(int rank, const Alignment& a, Eigen::Vector2d* uv_px) const {
  const Eigen::Vector3d c = a.ref_cam_from_obs_cam.transpose() * ref_dir_[rank];
  if (c.z() <= 0) return false;
  const Intrinsics& k = a.camera;
  if (k.HasDistortion()) {
    *uv_px = k.ImgFromCam(c);
    return uv_px->allFinite();
  }
  *uv_px = Eigen::Vector2d(k.fx * c.x() / c.z() + k.cx, k.fy * c.y() / c.z() + k.cy);
  return true;
}

bool StarField::NearestReference(int rank,
                                 const Alignment& a,
                                 int* ref_rank,
                                 double* distance_px) const {
  const Eigen::Vector3d r = a.ref_cam_from_obs_cam * ObservedDir(rank, a);
  if (!(r.z() > 0)) return false;
  double d = 0;
  if (!ref_plane_.Nearest(ReferencePlane(r), ref_rank, &d)) return false;
  *distance_px = d * Scale(a);
  return true;
}

}  // namespace skyreg::identify_internal
