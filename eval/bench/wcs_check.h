// skyreg/bench/wcs_check.h: truth grids and WCS files read back by astropy.
//
// The benchmarks never judge a WCS with skyreg's own WCS code: every .wcs file (skyreg's and the
// peer's) is read by astropy.wcs in /usr/bin/python3 (all_pix2world / all_world2pix, SIP
// included) and compared with an independent truth: the simulator's true camera (a grid of
// pixels through the TRUE intrinsics and attitude to astrometric ICRS) or, for real images, a
// reference WCS (tools/real_images_blind.py's grid comparison, imported, not rewritten).
// Each call writes its JSON input, the script and its output into `dir` and runs one Python
// process; a failing script throws InputError naming the command.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/sky/observed.h"

namespace skyreg::bench {

// A grid of pixels (0-based) and the astrometric ICRS direction the TRUE camera sees there.
struct TruthGrid {
  std::vector<Eigen::Vector2d> uv;
  std::vector<double> ra_deg, dec_deg;
};

// Which pixels a truth grid holds.
struct TruthGridOptions {
  int nu = 17, nv = 13;  // points across and down
  // false: corner to corner (pixel centres 0 and width-1); true: the centres of nu x nv equal
  // cells, so no point sits on the frame's edge (a fisheye's corners see nothing).
  bool cell_centres = false;
  // When set, only pixels inside the usable image (Intrinsics::IsInImage) whose TRUE ray has an
  // observed elevation of at least this are kept (a wide lens sees the ground and the horizon's
  // refraction).
  std::optional<double> min_elevation_deg;
};

// Pixels of a grid, row-major from the top, through the true intrinsics and cam_from_enu to
// az/el and ICRS in `frame`.
TruthGrid TruthGridOf(const Intrinsics& true_intrinsics, const Eigen::Quaterniond& true_cam_from_enu,
                      const ObservedFrame& frame, const TruthGridOptions& options = {});

// The astrometric RA/Dec of the pointing a simulated mount reported (the truth's
// "pointing_reported" az/el through `frame`): the --ra/--dec hint a peer's user gives.
RaDec ReportedRaDecOf(const nlohmann::json& truth, const ObservedFrame& frame);

// The ICRS direction the true camera sees at one pixel (0-based).
RaDec TruthSkyAt(const Intrinsics& true_intrinsics, const Eigen::Quaterniond& true_cam_from_enu,
                 const ObservedFrame& frame, const Eigen::Vector2d& uv);

// Sky positions through each named WCS file to pixels (0-based), by astropy all_world2pix
// (quiet: where its inverse iteration diverges, its last iterate); NaN where the WCS gives no
// pixel for a direction.
std::map<std::string, std::vector<Eigen::Vector2d>> WorldToPixels(
    const std::string& python, const std::filesystem::path& dir,
    const std::map<std::string, std::filesystem::path>& wcs, const std::vector<double>& ra_deg,
    const std::vector<double>& dec_deg);

// One pixel -> sky task: pixels (0-based) through one WCS file.
struct PixelTask {
  std::filesystem::path wcs;
  std::vector<Eigen::Vector2d> uv;
};
// Each task's pixels to ICRS (astropy all_pix2world), in one Python process.
std::vector<std::vector<RaDec>> PixelsToWorld(const std::string& python,
                                              const std::filesystem::path& dir,
                                              const std::vector<PixelTask>& tasks);

// Camera pairs through their WCS files: pixels of j -> sky (WCS j) -> pixels of i (WCS i).
struct PairTask {
  std::filesystem::path wcs_i, wcs_j;
  std::vector<Eigen::Vector2d> uv_j;
};
std::vector<std::vector<Eigen::Vector2d>> MapThroughPairs(const std::string& python,
                                                          const std::filesystem::path& dir,
                                                          const std::string& tag,
                                                          const std::vector<PairTask>& tasks);

// A WCS against a reference WCS over the whole image, by tools/real_images_blind.py's
// compare(): pixels -> sky through the reference, sky -> pixels through ours, RMS and max of the
// pixel difference over a 24 x 18 grid, and the RMS over the central half.
struct ReferenceTask {
  std::filesystem::path reference, ours;
  int width = 0, height = 0;
};
struct ReferenceComparison {
  double rms_px = 0, max_px = 0, centre_rms_px = 0;
};
std::vector<ReferenceComparison> CompareWithReference(const std::string& python,
                                                      const std::filesystem::path& dir,
                                                      const std::filesystem::path& tools_dir,
                                                      const std::vector<ReferenceTask>& tasks);

// The project's tools/ directory (where real_images_blind.py lives), from the source tree this
// library was built from.
std::filesystem::path DefaultToolsDir();

// RMS and largest distance between mapped pixels and the expected ones (same length).
struct GridError {
  double rms_px = 0, max_px = 0;
};
GridError GridErrorOf(const std::vector<Eigen::Vector2d>& mapped,
                      const std::vector<Eigen::Vector2d>& expected);

}  // namespace skyreg::bench
