// skyreg/camera/pointing.h: camera attitude, and mount / equatorial pointing angles.
//
// Attitude is a unit quaternion named target_from_source: cam_from_enu maps a direction in the
// horizontal frame to the camera frame (star_dir_in_cam = cam_from_enu * star_dir_in_enu);
// cam_from_icrs likewise from ICRS. Frames (docs/conventions.md):
//  - ENU: east, north, up, right-handed. Azimuth A from north through east, elevation h;
//    direction (sin A cos h, cos A cos h, sin h).
//  - ICRS: x toward (ra 0, dec 0), z toward the north pole; direction
//    (cos dec cos ra, cos dec sin ra, sin dec).
//  - Camera: +z the boresight, +x toward increasing u, +y toward increasing v (image-down).
//
// Mount pointing (az A, el h, roll t). At roll 0 the camera axes in ENU are
//   x0 = (cos A, -sin A, 0)                 toward increasing azimuth (right, seen from ground)
//   z0 = (sin A cos h, cos A cos h, sin h)  the boresight
//   y0 = z0 x x0 = (sin A sin h, cos A sin h, -cos h)  toward decreasing elevation (image-down)
// and with roll t:  x = cos t x0 + sin t y0,  y = -sin t x0 + cos t y0,  z = z0.
// The rows of cam_from_enu are x, y, z. Check: a star right of centre at roll 0 is ABOVE centre
// (smaller v) at roll +90 deg.
//
// Equatorial pointing (ra a, dec d, roll t): the same construction on the ICRS sphere, with
// image-up (-y) toward increasing dec and +x toward DECREASING ra at roll 0 (north up, east left):
//   x0 = (sin a, -cos a, 0)                        toward decreasing ra (west)
//   z0 = (cos d cos a, cos d sin a, sin d)         the boresight
//   y0 = z0 x x0 = (sin d cos a, sin d sin a, -cos d)  toward decreasing dec (south)
// and the same roll formula. This is the mount construction with A = 90 deg - ra, h = dec and
// the ICRS axes (X, Y, Z) in the roles of (E, N, U): increasing azimuth is decreasing ra.
//
// Singularity: at the zenith / nadir (mount) and at the poles (equatorial) only az - roll
// (zenith), az + roll (nadir), ra + roll (north pole), ra - roll (south pole) are defined. When
// the boresight is within kPoleTolerance of the pole, the inverse conversions return roll = 0
// and put the whole rotation about the boresight into az / ra, so the result still reproduces
// the attitude exactly.
//
// Mounting offsets: a camera on the mount is turned from the mount's own frame (the camera
// frame of the mount pointing) by a small gimbal of the same kind as the mount:
//   mount_from_cam = Ry(pan) * Rx(tilt) * Rz(roll)
// with Rx, Ry, Rz right-handed rotations about the mount frame's x (image-right), y
// (image-down) and z (boresight) axes. pan > 0 turns the boresight toward +x (toward increasing
// azimuth), tilt > 0 toward -y (image-up: toward the zenith side), roll is an extra roll in the
// mount roll's sense. For a mount at elevation 0 and roll 0 the offset camera points exactly at
// (az + pan, tilt, roll). Then cam_from_enu = cam_from_mount * mount_from_enu (and likewise
// cam_from_icrs = cam_from_mount * mount_from_icrs for an equatorial mount).
//
// Angles returned: az, ra in [0, 2 pi); el, dec in [-pi/2, pi/2]; roll in [-pi, pi).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace skyreg {

// Within this angle (radians) of a pole, az / ra is taken as undefined (see above).
inline constexpr double kPoleTolerance = 1e-12;

struct MountPointing {
  double az_rad = 0;    // azimuth, from north through east
  double el_rad = 0;    // elevation above the horizon
  double roll_rad = 0;  // roll about the boresight (see the header comment for the sense)
};

struct EquatorialPointing {
  double ra_rad = 0;    // ICRS right ascension of the boresight
  double dec_rad = 0;   // ICRS declination of the boresight
  double roll_rad = 0;  // roll about the boresight, same sense as the mount roll
};

struct MountOffset {
  double pan_rad = 0;   // right-handed about the mount frame's +y: boresight toward +x
  double tilt_rad = 0;  // right-handed about the mount frame's +x: boresight toward -y (up)
  double roll_rad = 0;  // right-handed about the boresight, as the mount roll
};

// Unit directions from (az, el) and (ra, dec) are in sky/observed.h (EnuFromAzEl,
// IcrsFromRaDec); this module does not depend on sky.

// Mount pointing <-> cam_from_enu.
Eigen::Quaterniond CamFromEnuFromMount(const MountPointing& pointing);
MountPointing MountFromCamFromEnu(const Eigen::Quaterniond& cam_from_enu);

// Equatorial pointing <-> cam_from_icrs.
Eigen::Quaterniond CamFromIcrsFromEquatorial(const EquatorialPointing& pointing);
EquatorialPointing EquatorialFromCamFromIcrs(const Eigen::Quaterniond& cam_from_icrs);

// Mounting offset <-> cam_from_mount. The inverse is exact for |tilt| < 90 deg.
Eigen::Quaterniond CamFromMount(const MountOffset& offset);
MountOffset MountOffsetFromCamFromMount(const Eigen::Quaterniond& cam_from_mount);

// Angle of the rotation taking a to b, radians (0 for the same attitude).
double RotationAngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

}  // namespace skyreg
