// skyreg/predict/predicted_map.h: the predicted ("simulated") star map of one camera.
//
// Paper step 1 (PAPER.md): where every catalogue star should fall on a camera at a given
// attitude. Identification calls it with the NOMINAL intrinsics and the mount's REPORTED
// pointing; the renderer calls it with the TRUE intrinsics and attitude, so the same code makes
// the prediction and the ground truth.
//
// Method (horizontal world; an ICRS world, sky_frame.h, skips the ERFA steps and uses the
// catalogue places carried to the epoch): the boresight (+z of the camera) is taken from ENU to an astrometric ICRS direction
// through the sky model (ObservedFrame::ObservedToIcrs, refraction removed when on); the
// catalogue's cone search around it (radius: the half-diagonal field of the intrinsics,
// distortion included, plus margin_deg plus cone_slack_deg) gives the candidates; each goes
// through the full sky model (ObservedFrame::IcrsToObserved: space motion, aberration,
// deflection, precession-nutation, Earth rotation, refraction), to the camera frame
// (star_dir_in_cam = cam_from_enu * star_dir_in_enu) and to pixels by Intrinsics::ImgFromCam
// (Brown-Conrady distortion included). A star is kept when it is in front of the camera, in
// the valid region of the distortion, and inside the image widened by margin_deg on every
// side (the margin is converted to pixels at the principal point's scale, |fx| px per rad).
//
// Frames and units: docs/conventions.md. Pixels 0-based, centre of the first pixel at (0, 0).
// Output order: by catalogue magnitude, brightest first (the cone search's order).
// Failure: bad options throw InputError; a field with no star is an empty map, not an error.
// Speed: ~1 us per candidate star (sky model per star); < 2 ms for a 5-degree field of the
// default catalogue (predicted_map_benchmark.cc).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/catalog/star.h"
#include "skyreg/predict/sky_frame.h"
#include "skyreg/sky/observed.h"

namespace skyreg {

struct PredictedMapOptions {
  // The field is widened by this angle on every side (the paper uses 3 arcmin).
  double margin_deg = 0.05;
  // Faintest catalogue magnitude kept (infinity = the whole catalogue).
  double mag_max = std::numeric_limits<double>::infinity();
  // Extra cone-search radius covering what separates catalogue places (catalogue epoch) from
  // observed ones across the field: proper motion, differential aberration and refraction.
  double cone_slack_deg = 0.2;
  // Keep at most this many stars, the brightest (0 = no limit).
  size_t max_stars = 0;

  // Throws InputError naming the field when a value is out of range.
  void Check() const;
};

// One catalogue star on the camera.
struct PredictedStar {
  uint32_t catalog_index = 0;  // index into the Catalog (operator[]) or into the span given
  std::string id;              // catalogue identifier (Star::id)
  std::string name;            // proper or Bayer/Flamsteed name, may be empty
  double mag = 0;              // catalogue magnitude
  double az_rad = 0;           // observed azimuth (refraction included when on); 0 in ICRS
  double el_rad = 0;           // observed elevation; 0 in an ICRS world
  Eigen::Vector3d dir_in_world = Eigen::Vector3d::Zero();  // unit direction in the world frame
  Eigen::Vector3d dir_in_cam = Eigen::Vector3d::Zero();  // unit direction in the camera frame
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();       // exact pixel position
  bool in_image = false;       // inside the image proper (not only inside the margin)
};

struct PredictedMapSummary {
  double boresight_ra_rad = 0;   // astrometric ICRS direction of the boresight
  double boresight_dec_rad = 0;
  double cone_radius_rad = 0;    // radius of the catalogue search
  double margin_px = 0;          // margin_deg in pixels (at the principal point)
  size_t candidates = 0;         // stars returned by the cone search
  size_t kept = 0;               // stars in the widened field
  size_t in_image = 0;           // of which inside the image proper
};

struct PredictedMap {
  std::vector<PredictedStar> stars;
  PredictedMapSummary summary;
};

// The map in either world (sky_frame.h): cam_from_world rotates world directions into the
// camera frame (cam_from_enu for a horizontal world, cam_from_icrs for an ICRS one).
PredictedMap PredictStarMap(const Catalog& catalog,
                            const SkyFrame& world,
                            const Intrinsics& intrinsics,
                            const Eigen::Quaterniond& cam_from_world,
                            const PredictedMapOptions& options = {});

// The camera's attitude in the horizontal frame: cam_from_enu rotates ENU directions into the
// camera frame. Build it from a mount pointing with CamFromEnuFromMount (camera/pointing.h) and
// a mounting offset as CamFromMount(offset) * CamFromEnuFromMount(pointing).
PredictedMap PredictStarMap(const Catalog& catalog,
                            const ObservedFrame& frame,
                            const Intrinsics& intrinsics,
                            const Eigen::Quaterniond& cam_from_enu,
                            const PredictedMapOptions& options = {});

// The same for an explicit list of stars (no cone search: every star is tried). Used for
// injected companions and for tests. catalog_index is the index in `stars`.
PredictedMap PredictStars(std::span<const Star> stars,
                          const ObservedFrame& frame,
                          const Intrinsics& intrinsics,
                          const Eigen::Quaterniond& cam_from_enu,
                          const PredictedMapOptions& options = {});

}  // namespace skyreg
