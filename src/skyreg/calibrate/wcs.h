// skyreg/calibrate/wcs.h: a FITS world coordinate system (TAN-SIP, or a zenithal projection
// with SIP for a fisheye) from a calibrated camera.
//
// What: the calibrated model (Intrinsics + cam_from_enu, with the full sky model of an
//   ObservedFrame) maps every pixel to a sky direction; FitTanSip approximates that map by a
//   FITS projection (Calabretta & Greisen 2002) plus SIP polynomials, the form astrometry.net
//   and ASTAP write, so any FITS reader (astropy.wcs, ds9, SAOImage, Siril, wcslib) can use it.
// Projection (WcsProjectionCode): the one the lens is without its distortion terms:
//   perspective TAN, equidistant ARC, equisolid ZEA, stereographic STG, orthographic SIN
//   (CTYPE1 = 'RA---ZEA-SIP' etc.; TAN cannot hold a field near or beyond 180 deg at all).
//   When that misses the tolerance at the highest SIP order, other projections are fitted and
//   the one that reproduces the model best is kept: ZEA and ARC for a perspective lens, and
//   for any lens ZPN (zenithal polynomial, PV2_1..PV2_11) fitted to the lens's radial map and
//   to the sky's (WcsSolution::pv2; not with reference_at_centre: ZPN is radial about CRVAL).
//   Every lens the first projection holds keeps it.
// Frames (CONVENTIONS.md): the WCS maps pixels to ASTROMETRIC ICRS at the observation epoch
//   (what ObservedFrame::ObservedToIcrs returns); differential aberration and refraction across
//   the field, and the lens distortion, are absorbed by the SIP terms.
// Pixels: skyreg's pixels are 0-based (first pixel centre (0, 0)); FITS's are 1-based. The
//   conversion happens only here: CRPIX = (cx + 1, cy + 1), and the SIP variables are
//   u = p1 - CRPIX1 = u0 - cx, v = p2 - CRPIX2 = v0 - cy.
// Usable frame: samples on a grid_u x grid_v grid over the whole image (pixel edges included);
//   a circular fisheye keeps the points inside its image circle and adds points on the circle;
//   FitTanSip drops rays below min_elevation_deg (the ground, and the last degrees where
//   refraction grows faster than a polynomial follows; the WCS there is an extrapolation).
// Fit: each sample is mapped pixel -> CamFromImg -> ENU (cam_from_enu^-1) -> az/el ->
//   ObservedToIcrs (calibrate/sky_direction.h, the mapping the maps and overlay use too); the
//   reference point is the principal point (CRPIX near the image centre)
//   whose ray is the boresight (CRVAL). The sky positions are projected to intermediate world
//   coordinates (x, y) with wcslib (wcss2p) in the chosen projection, and per SIP order
//   n = 1, 2, ..., max_sip_order a linear least squares fit of x, y as polynomials in (u, v)
//   with the terms 1 <= p + q <= n gives CD (the linear terms) and A, B = CD^-1 (the higher
//   terms). The smallest order whose largest residual over the grid AND over the grid's cell
//   midpoints (not fitted) is below max_residual_px is kept (order 1 = no SIP keywords). The
//   inverse polynomials AP, BP (terms 1 <= p + q <= m) are fitted the same way, m chosen
//   likewise up to max_inverse_order. Orders stop at 9: wcslib evaluates SIP as its TPD
//   polynomial, which goes to degree 9 (wcslib/dis.h); astropy's SIP has no limit. SIP
//   convention: Shupe et al. 2005, "The SIP Convention for Representing Distortion in FITS
//   Image Headers", ASP Conf. Ser. 347, 491. Where order 9 cannot follow the lens (measured
//   in docs/solve.md, "The WCS of a wide or fisheye camera") the best order is written with
//   meets_tolerance = false and the header says how far it is; no distortion lookup table
//   (Paper IV CPDIS 'LOOKUP') is written: wcslib refuses a header carrying one.
// Writing: the projection part (CTYPE, CRPIX, CRVAL, CDi_j, CUNIT, LONPOLE, LATPOLE, RADESYS,
//   DATE-OBS, MJD-OBS) is produced by wcslib's wcshdo from a wcsprm set up with wcsini/wcsset.
//   The SIP keywords (A_ORDER, A_p_q, B_..., AP_..., BP_...) and the "-SIP" CTYPE suffix are
//   written here as plain FITS cards: wcslib translates SIP keywords into its own distortion
//   records when READING a header (wcspih), but constructing the equivalent disprm by hand for
//   wcshdo to write back would be a detour through wcslib's internal TPD form for no gain; the
//   cards are the published SIP keywords and are checked by reading them back with astropy
//   and wcslib. COMMENT cards carry the fit's message: the largest and RMS residual against
//   the camera model over the fitted points and over the points not fitted.
// Failure: pixels whose ray cannot be computed are skipped; fewer than 20 samples, or a
//   singular fit, throw InputError. meets_tolerance = false (with message) when even the
//   highest order misses max_residual_px: the best order is still returned.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/calibrate/calibrate.h"
#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/plane_correction.h"
#include "skyreg/sky/observed.h"

namespace skyreg {

struct WcsFitOptions {
  int grid_u = 33;                 // sample columns over the image width (pixel edges included)
  int grid_v = 27;                 // sample rows over the image height
  double max_residual_px = 0.005;  // order is raised until the largest residual is below this
  // SIP orders: at most 9, the degree wcslib reads (it evaluates SIP as its TPD polynomial,
  // dis.h, degree <= 9); astropy's own SIP code has no limit, astrometry.net writes up to 9-10.
  int max_sip_order = 9;           // forward A, B
  int max_inverse_order = 9;       // inverse AP, BP
  // The reference pixel (CRPIX) at the image centre ((width + 1) / 2, (height + 1) / 2 in
  // FITS's 1-based pixels; astrometry.net's --crpix-center) instead of the principal point;
  // CRVAL is then the model's direction of that pixel.
  bool reference_at_centre = false;
  // FitTanSip (a horizontal solve): rays below this observed elevation are neither fitted nor
  // checked (the ground, and the last degrees where refraction grows faster than any
  // polynomial follows). FitTanSipIcrs has no horizon and uses every ray.
  double min_elevation_deg = 5;
  void Check() const;              // throws InputError naming the field
};

struct WcsSolution {
  int width = 0;      // NAXIS1 / IMAGEW
  int height = 0;     // NAXIS2 / IMAGEH
  double crpix1 = 0;  // FITS 1-based reference pixel (= principal point + 1, or the centre)
  double crpix2 = 0;
  double crval_ra_deg = 0;  // astrometric ICRS of the reference pixel (the boresight)
  double crval_dec_deg = 0;
  // The FITS projection (WcsProjectionCode: TAN for a perspective camera, ARC / ZEA / STG / SIN
  // for the fisheyes); CTYPE1 = "RA---" + projection (+ "-SIP").
  std::string projection = "TAN";
  // ZPN (zenithal polynomial) only: PV2_m, m = 0, 1, ..., the radius R = (180 / pi)
  // sum_m PV2_m zeta^m of the off-axis angle zeta (radians); empty for the other projections.
  std::vector<double> pv2;
  Eigen::Matrix2d cd_deg = Eigen::Matrix2d::Identity();  // CDi_j, degrees per pixel
  int sip_order = 0;      // A_ORDER = B_ORDER; 0 = plain TAN (no SIP)
  Eigen::MatrixXd sip_a;  // (sip_order + 1)^2, sip_a(p, q) = A_p_q (zero for p + q < 2)
  Eigen::MatrixXd sip_b;
  int sip_inverse_order = 0;  // AP_ORDER = BP_ORDER
  Eigen::MatrixXd sip_ap;     // sip_ap(p, q) = AP_p_q (zero for p + q = 0)
  Eigen::MatrixXd sip_bp;
  double mjd_obs = std::numeric_limits<double>::quiet_NaN();  // UTC
  std::string date_obs;  // "YYYY-MM-DDThh:mm:ss.sss" (UTC, FITS form without a zone)

  // Fit statistics, pixels (residuals mapped back through CD^-1).
  int n_samples = 0;
  double rms_residual_px = 0;          // forward fit, over the grid
  double max_residual_px = 0;          // forward fit, over the grid
  double check_max_residual_px = 0;    // forward, over the cell midpoints (not fitted)
  double check_rms_residual_px = 0;    // forward, over the cell midpoints (not fitted)
  double inverse_max_residual_px = 0;  // AP, BP over the grid and the midpoints
  bool meets_tolerance = false;
  std::string message;

  // The header keyrecords (80 characters each, no END): the wcslib TAN part, then SIP, then
  // IMAGEW, IMAGEH and COMMENT cards describing the fit.
  std::vector<std::string> HeaderCards() const;
};

// The FITS projection (Calabretta & Greisen 2002) that is the camera's projection without its
// distortion terms: perspective TAN, equidistant ARC, equisolid ZEA, stereographic STG,
// orthographic SIN (camera/intrinsics.h). With CD = 1 / f (radians to degrees) and CRPIX the
// principal point, that projection alone is the undistorted camera; SIP carries the rest.
std::string WcsProjectionCode(Projection projection);

// Fits the WCS of a calibrated camera (see the header comment); the name stays from when every
// WCS was TAN-SIP.
WcsSolution FitTanSip(const Intrinsics& intrinsics,
                      const Eigen::Quaterniond& cam_from_enu,
                      const ObservedFrame& frame,
                      const WcsFitOptions& options = {});

// The same for an attitude solved directly against astrometric ICRS (a sky-frame solve,
// predict/sky_frame.h): pixels map through the camera and cam_from_icrs straight to ICRS.
// `time`, when known, gives DATE-OBS / MJD-OBS; without it they are not written.
// `plane_correction` (identity: none) maps the camera's tangent plane of the sky model to the
// image's (camera/plane_correction.h), as a sky-frame solve fits it for the differential
// refraction and aberration it does not model.
WcsSolution FitTanSipIcrs(const Intrinsics& intrinsics,
                          const Eigen::Quaterniond& cam_from_icrs,
                          const std::optional<UtcTime>& time,
                          const WcsFitOptions& options = {},
                          const PlaneCorrection& plane_correction = {});

// The solution's own predicted pixel error (issue 11 section 5): how far, at 1 sigma, the
// calibrated model may put a sky direction from where it truly falls, at a given pixel.
// Propagation: the direction the model sees at uv is held fixed in the world; its projection
// through the model is differentiated (central differences, fixed small steps) with respect
// to every solved parameter of CalibrationResult::covariance (the camera-frame rotation vector
// q_true = exp(rot) * q, then the free intrinsics; a single focal length scales fy with fx as
// the calibration ties them), and the 2x2 pixel covariance is J C J^T. It covers what the
// stars determine within the chosen model; a model error (distortion terms the calibration
// did not solve, a sky-frame solve's plane correction, which is fitted apart and taken as
// exact) is not in it.
struct PixelSigma {
  std::string where;              // "centre", "top-left", "top-right", "bottom-left", "bottom-right"
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();  // the pixel (0-based)
  Eigen::Matrix2d covariance_px2 = Eigen::Matrix2d::Zero();  // of the model's position, px^2
  double sigma_u_px = 0;          // sqrt(covariance(0, 0))
  double sigma_v_px = 0;          // sqrt(covariance(1, 1))
  double sigma_px = 0;            // sqrt(trace): the RMS length of the 2-D error
};

// The image centre and the four corner pixel CENTRES ((0, 0), (width - 1, 0), ...), in that
// order, named as PixelSigma::where.
std::vector<std::pair<std::string, Eigen::Vector2d>> CentreAndCornerPixels(int width, int height);

// PixelSigma at each point for the calibration's final model (`calibration.intrinsics`,
// `calibration.cam_from_enu`). Empty when the calibration has no usable covariance
// (summary.covariance_ok false) or a point's ray cannot be computed.
std::vector<PixelSigma> PredictedPixelSigmas(
    const CalibrationResult& calibration,
    const std::vector<std::pair<std::string, Eigen::Vector2d>>& points);

// Writes a .wcs file as astrometry.net does: a FITS file whose primary HDU has no data
// (NAXIS = 0) and whose header carries the WCS. Overwrites `path`. Throws InputError with
// cfitsio's message when the file cannot be written.
void WriteWcsHeader(const std::string& path, const WcsSolution& wcs);

// Copies the FITS file src to dst with the WCS keywords put into the first image HDU (older
// WCS and SIP keywords there are removed first). src == dst edits the file in place. Throws
// InputError when src is not a FITS image or its NAXIS1/NAXIS2 differ from the WCS's size.
void AddWcsToFits(const std::string& src, const std::string& dst, const WcsSolution& wcs);

}  // namespace skyreg
