// eval/testing/blind_synthetic.h: synthetic catalogues and star lists for the blind tests,
// written independently of the code under test (its own pinhole + k1 projection).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "skyreg/catalog/catalog.h"

namespace skyreg::blind_test {

// n stars uniform on the sphere, magnitudes with the sky's N(<m) ~ 10^(0.5 m) slope up to 9.
inline Catalog RandomSkyCatalog(int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<Star> stars(n);
  for (Star& s : stars) {
    s.source = "test";
    s.ra_rad = uni(rng) * 2 * M_PI;
    s.dec_rad = std::asin(2 * uni(rng) - 1);
    s.mag = 9.0 + 2.0 * std::log10(std::max(1e-9, uni(rng)));
  }
  CatalogInfo info;
  info.path = "random-sky";
  info.source = "test";
  return Catalog(std::move(stars), info);
}

struct TrueField {
  std::vector<Eigen::Vector2d> uv;  // brightest first
  std::vector<int> catalog_index;   // -1 for spurious points
  Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::Identity();
  double focal_px = 0;
  int parity = 1;
  double k1 = 0;
};

struct FieldSpec {
  int width = 1600, height = 1200;
  double fov_deg = 20;  // longer side
  double k1 = 0;
  int parity = 1;
  int stars = 40;            // brightest catalogue stars kept (before dropping)
  double drop_fraction = 0;  // of those, dropped at random
  int spurious = 0;          // uniform random points inserted at random ranks
  double mag_scatter = 0.3;  // mag noise on the brightness order (colour, vignetting)
  double centroid_sigma_px = 0.3;
};

// A random attitude (uniform on SO(3)) and the star list its camera sees:
// u = cx + parity f xn (1 + k1 r2), v = cy + f yn (1 + k1 r2), c = ((w-1)/2, (h-1)/2).
inline TrueField MakeTrueField(const Catalog& catalog, const FieldSpec& spec, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Eigen::Quaterniond q(gauss(rng), gauss(rng), gauss(rng), gauss(rng));
  q.normalize();
  TrueField field;
  field.cam_from_icrs = q;
  field.parity = spec.parity;
  field.k1 = spec.k1;
  field.focal_px = 0.5 * std::max(spec.width, spec.height) / std::tan(0.5 * spec.fov_deg * M_PI / 180);
  const Eigen::Matrix3d rot = q.toRotationMatrix();
  const double cx = 0.5 * (spec.width - 1), cy = 0.5 * (spec.height - 1);
  struct Item { double mag; Eigen::Vector2d uv; int index; };
  std::vector<Item> items;
  for (uint32_t j = 0; j < catalog.size(); ++j) {
    const double ra = catalog.ra_rad(j), dec = catalog.dec_rad(j);
    const Eigen::Vector3d d(std::cos(dec) * std::cos(ra), std::cos(dec) * std::sin(ra), std::sin(dec));
    const Eigen::Vector3d p = rot * d;
    if (p.z() <= 0.1) continue;
    const double xn = p.x() / p.z(), yn = p.y() / p.z(), r2 = xn * xn + yn * yn;
    const double u = cx + spec.parity * field.focal_px * xn * (1 + spec.k1 * r2);
    const double v = cy + field.focal_px * yn * (1 + spec.k1 * r2);
    if (u < 0 || v < 0 || u > spec.width - 1 || v > spec.height - 1) continue;
    items.push_back({catalog.mag(j) + spec.mag_scatter * gauss(rng),
                     {u + spec.centroid_sigma_px * gauss(rng), v + spec.centroid_sigma_px * gauss(rng)},
                     static_cast<int>(j)});
  }
  std::sort(items.begin(), items.end(), [](const Item& a, const Item& b) { return a.mag < b.mag; });
  if (static_cast<int>(items.size()) > spec.stars) items.resize(spec.stars);
  std::vector<Item> kept;
  for (const Item& it : items)
    if (uni(rng) >= spec.drop_fraction) kept.push_back(it);
  for (int k = 0; k < spec.spurious; ++k) {
    const Item junk{0, {uni(rng) * (spec.width - 1), uni(rng) * (spec.height - 1)}, -1};
    kept.insert(kept.begin() + static_cast<long>(uni(rng) * (kept.size() + 1)), junk);
  }
  for (const Item& it : kept) {
    field.uv.push_back(it.uv);
    field.catalog_index.push_back(it.index);
  }
  return field;
}

}  // namespace skyreg::blind_test
