#include "skyreg/register/pixel_map.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Eigen::Vector2d NaN2() { return Eigen::Vector2d(kNaN, kNaN); }

bool Finite(const Eigen::Vector2d& uv) { return std::isfinite(uv.x()) && std::isfinite(uv.y()); }

// Unit rays in ENU through points along the image edge (pixel edges), n per side.
std::vector<Eigen::Vector3d> EdgeRaysInEnu(const CameraModel& camera, int n) {
  const Intrinsics& k = camera.intrinsics;
  const double u0 = -0.5, u1 = k.width - 0.5, v0 = -0.5, v1 = k.height - 0.5;
  std::vector<Eigen::Vector3d> rays;
  rays.reserve(4 * n);
  const Eigen::Quaterniond enu_from_cam = camera.cam_from_enu.conjugate();
  auto add = [&](double u, double v) {
    const Eigen::Vector3d ray = k.CamFromImg(Eigen::Vector2d(u, v));
    if (ray.allFinite()) rays.push_back(enu_from_cam * ray);
  };
  for (int s = 0; s < n; ++s) {
    const double t = static_cast<double>(s) / n;
    add(u0 + t * (u1 - u0), v0);
    add(u1, v0 + t * (v1 - v0));
    add(u1 - t * (u1 - u0), v1);
    add(u0, v1 - t * (v1 - v0));
  }
  return rays;
}

// Share of camera `from`'s image (grid of n x n cell centres) that maps inside `to`.
double FractionInside(const CameraModel& to, const CameraModel& from, int n) {
  const Intrinsics& k = from.intrinsics;
  int inside = 0, total = 0;
  for (int b = 0; b < n; ++b) {
    for (int a = 0; a < n; ++a) {
      const Eigen::Vector2d uv((a + 0.5) / n * k.width - 0.5, (b + 0.5) / n * k.height - 0.5);
      const Eigen::Vector2d mapped = MapPixel(to, from, uv);
      ++total;
      if (Finite(mapped) && to.intrinsics.IsInImage(mapped)) ++inside;
    }
  }
  return total == 0 ? 0.0 : static_cast<double>(inside) / total;
}

}  // namespace

Eigen::Matrix3d PinholeMatrix(const Intrinsics& intrinsics) {
  Eigen::Matrix3d k;
  k << intrinsics.fx, 0, intrinsics.cx, 0, intrinsics.fy, intrinsics.cy, 0, 0, 1;
  return k;
}

Eigen::Matrix3d InfiniteHomography(const CameraModel& to_i, const CameraModel& from_j) {
  const Eigen::Matrix3d r_i = to_i.cam_from_enu.toRotationMatrix();
  const Eigen::Matrix3d r_j = from_j.cam_from_enu.toRotationMatrix();
  Eigen::Matrix3d h = PinholeMatrix(to_i.intrinsics) * r_i * r_j.transpose() *
                      PinholeMatrix(from_j.intrinsics).inverse();
  if (h(2, 2) != 0) h /= h(2, 2);
  return h;
}

Eigen::Quaterniond ImageFrameFromEnu(const CameraModel& camera) {
  const Intrinsics& k = camera.intrinsics;
  const Eigen::Vector2d centre((k.width - 1) / 2.0, (k.height - 1) / 2.0);
  const Eigen::Quaterniond enu_from_cam = camera.cam_from_enu.conjugate();
  const Eigen::Vector3d z = (enu_from_cam * k.CamFromImg(centre)).normalized();
  // Central difference over +-1 px: the ray's direction of motion along u.
  const Eigen::Vector3d plus = enu_from_cam * k.CamFromImg(centre + Eigen::Vector2d(1, 0));
  const Eigen::Vector3d minus = enu_from_cam * k.CamFromImg(centre - Eigen::Vector2d(1, 0));
  Eigen::Vector3d x = plus.normalized() - minus.normalized();
  x = (x - x.dot(z) * z).normalized();
  Eigen::Matrix3d image_from_enu;
  image_from_enu.row(0) = x.transpose();
  image_from_enu.row(1) = z.cross(x).transpose();
  image_from_enu.row(2) = z.transpose();
  return Eigen::Quaterniond(image_from_enu).normalized();
}

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& uv) {
  const Eigen::Vector3d x = h * uv.homogeneous();
  if (x.z() == 0) return NaN2();
  return x.hnormalized();
}

Eigen::Vector2d MapPixel(const CameraModel& to_i,
                         const CameraModel& from_j,
                         const Eigen::Vector2d& uv_j) {
  const Eigen::Vector3d ray_in_j = from_j.intrinsics.CamFromImg(uv_j);
  if (!ray_in_j.allFinite()) return NaN2();
  const Eigen::Vector3d ray_in_i = to_i.cam_from_enu * (from_j.cam_from_enu.conjugate() * ray_in_j);
  return to_i.intrinsics.ImgFromCam(ray_in_i);  // NaN behind camera i / outside validity
}

double SampledPixelMap::SampleU(int a, int width) const {
  return std::min(static_cast<double>(a) * step_px, static_cast<double>(width - 1));
}
double SampledPixelMap::SampleV(int b, int height) const {
  return std::min(static_cast<double>(b) * step_px, static_cast<double>(height - 1));
}

namespace {

// The cell of a sampled map holding coordinate x along one axis (samples every `step` px, the
// last cell `last_cell` long, ending at the clamped last sample) and x's fraction across it.
struct CellPosition {
  int index;
  double t;
};
CellPosition CellAlong(double x, int step, int samples, double last_cell) {
  int index = static_cast<int>(x / step);
  index -= x < static_cast<double>(index) * step;  // floor, without a libm call
  index = std::clamp(index, 0, samples - 2);
  const double cell = index == samples - 2 ? last_cell : step;
  return {index, (x - index * static_cast<double>(step)) / cell};
}

}  // namespace

Eigen::Vector2d SampledPixelMap::Interpolate(double u_j, double v_j) const {
  if (columns < 2 || rows < 2) return NaN2();
  const CellPosition cu = CellAlong(u_j, step_px, columns, last_cell_u);
  const CellPosition cv = CellAlong(v_j, step_px, rows, last_cell_v);
  const size_t top = static_cast<size_t>(cv.index) * columns + cu.index;
  const size_t bottom = top + columns;
  return (1 - cv.t) * ((1 - cu.t) * uv_i[top] + cu.t * uv_i[top + 1]) +
         cv.t * ((1 - cu.t) * uv_i[bottom] + cu.t * uv_i[bottom + 1]);
}

void SampledPixelMap::InterpolateRow(double v_j, int width, Eigen::Vector2d* out) const {
  if (columns < 2 || rows < 2) {
    std::fill(out, out + width, NaN2());
    return;
  }
  // The v interpolation once per sample column, then along the row.
  const CellPosition cv = CellAlong(v_j, step_px, rows, last_cell_v);
  std::vector<Eigen::Vector2d> column(columns);
  for (int a = 0; a < columns; ++a) {
    column[a] = (1 - cv.t) * uv_i[static_cast<size_t>(cv.index) * columns + a] +
                cv.t * uv_i[static_cast<size_t>(cv.index + 1) * columns + a];
  }
  for (int u = 0; u < width; ++u) {
    const CellPosition cu = CellAlong(u, step_px, columns, last_cell_u);
    out[u] = (1 - cu.t) * column[cu.index] + cu.t * column[cu.index + 1];
  }
}

SampledPixelMap SamplePixelMap(const CameraModel& to_i, const CameraModel& from_j, int step_px) {
  SampledPixelMap map;
  map.step_px = std::max(1, step_px);
  const int w = from_j.intrinsics.width, h = from_j.intrinsics.height;
  map.columns = (w - 1 + map.step_px - 1) / map.step_px + 1;
  map.rows = (h - 1 + map.step_px - 1) / map.step_px + 1;
  if (map.columns >= 2 && map.rows >= 2) {
    map.last_cell_u = map.SampleU(map.columns - 1, w) - map.SampleU(map.columns - 2, w);
    map.last_cell_v = map.SampleV(map.rows - 1, h) - map.SampleV(map.rows - 2, h);
  }
  map.uv_i.resize(static_cast<size_t>(map.columns) * map.rows);
  for (int b = 0; b < map.rows; ++b) {
    for (int a = 0; a < map.columns; ++a) {
      map.uv_i[static_cast<size_t>(b) * map.columns + a] =
          MapPixel(to_i, from_j, Eigen::Vector2d(map.SampleU(a, w), map.SampleV(b, h)));
    }
  }
  return map;
}

FieldOverlap ComputeFieldOverlap(const CameraModel& i, const CameraModel& j, int grid_n) {
  FieldOverlap overlap;
  const Eigen::Vector3d axis_i = i.cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d axis_j = j.cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ();
  overlap.boresight_separation_deg =
      std::atan2(axis_i.cross(axis_j).norm(), axis_i.dot(axis_j)) * kRadToDeg;
  overlap.fraction_j_in_i = FractionInside(i, j, grid_n);
  overlap.fraction_i_in_j = FractionInside(j, i, grid_n);
  if (overlap.fraction_j_in_i > 0 || overlap.fraction_i_in_j > 0) return overlap;
  const std::vector<Eigen::Vector3d> edge_i = EdgeRaysInEnu(i, grid_n * 2);
  const std::vector<Eigen::Vector3d> edge_j = EdgeRaysInEnu(j, grid_n * 2);
  double best = kPi;
  for (const Eigen::Vector3d& a : edge_i) {
    const Eigen::Vector3d ua = a.normalized();
    for (const Eigen::Vector3d& b : edge_j) {
      const Eigen::Vector3d ub = b.normalized();
      best = std::min(best, std::atan2(ua.cross(ub).norm(), ua.dot(ub)));
    }
  }
  overlap.gap_deg = best * kRadToDeg;
  return overlap;
}

}  // namespace skyreg
