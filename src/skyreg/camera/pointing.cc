#include "skyreg/camera/pointing.h"

#include <cmath>

#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// cam_from_frame whose rows are the rolled axes x, y and the boresight z0 (pointing.h).
Eigen::Quaterniond CamFromBasis(const Eigen::Vector3d& x0,
                                const Eigen::Vector3d& y0,
                                const Eigen::Vector3d& z0,
                                double roll_rad) {
  const double c = std::cos(roll_rad);
  const double s = std::sin(roll_rad);
  Eigen::Matrix3d cam_from_frame;
  cam_from_frame.row(0) = (c * x0 + s * y0).transpose();
  cam_from_frame.row(1) = (-s * x0 + c * y0).transpose();
  cam_from_frame.row(2) = z0.transpose();
  return Eigen::Quaterniond(cam_from_frame).normalized();
}

// Roll of camera axis x against the roll-0 axes x0, y0: x = cos t x0 + sin t y0.
double RollFromAxes(const Eigen::Vector3d& x,
                    const Eigen::Vector3d& x0,
                    const Eigen::Vector3d& y0) {
  return WrapPi(std::atan2(x.dot(y0), x.dot(x0)));
}

// Mount basis at roll 0 (CONVENTIONS.md, "Horizontal frame and mount pointing").
void MountBasis(
    double az_rad, double el_rad, Eigen::Vector3d* x0, Eigen::Vector3d* y0, Eigen::Vector3d* z0) {
  const double sa = std::sin(az_rad), ca = std::cos(az_rad);
  const double sh = std::sin(el_rad), ch = std::cos(el_rad);
  *x0 = Eigen::Vector3d(ca, -sa, 0.0);
  *z0 = Eigen::Vector3d(sa * ch, ca * ch, sh);
  *y0 = Eigen::Vector3d(sa * sh, ca * sh, -ch);
}

// Equatorial basis at roll 0: +x toward decreasing ra, -y toward increasing dec (pointing.h).
void EquatorialBasis(
    double ra_rad, double dec_rad, Eigen::Vector3d* x0, Eigen::Vector3d* y0, Eigen::Vector3d* z0) {
  const double sa = std::sin(ra_rad), ca = std::cos(ra_rad);
  const double sd = std::sin(dec_rad), cd = std::cos(dec_rad);
  *x0 = Eigen::Vector3d(sa, -ca, 0.0);
  *z0 = Eigen::Vector3d(cd * ca, cd * sa, sd);
  *y0 = Eigen::Vector3d(sd * ca, sd * sa, -cd);
}

// Rotation about the x / y / z axis by angle_rad (right-handed).
Eigen::Matrix3d Rx(double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d Ry(double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d Rz(double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// Azimuth / elevation of an ENU direction (sky/observed.h has the public version).
void AzElOfEnu(const Eigen::Vector3d& dir_in_enu, double* az_rad, double* el_rad) {
  const double horizontal = std::hypot(dir_in_enu.x(), dir_in_enu.y());
  *az_rad = WrapTwoPi(std::atan2(dir_in_enu.x(), dir_in_enu.y()));
  *el_rad = std::atan2(dir_in_enu.z(), horizontal);
}

// Right ascension / declination of an ICRS direction.
void RaDecOfIcrs(const Eigen::Vector3d& dir_in_icrs, double* ra_rad, double* dec_rad) {
  const double equatorial = std::hypot(dir_in_icrs.x(), dir_in_icrs.y());
  *ra_rad = WrapTwoPi(std::atan2(dir_in_icrs.y(), dir_in_icrs.x()));
  *dec_rad = std::atan2(dir_in_icrs.z(), equatorial);
}

}  // namespace

Eigen::Quaterniond CamFromEnuFromMount(const MountPointing& pointing) {
  Eigen::Vector3d x0, y0, z0;
  MountBasis(pointing.az_rad, pointing.el_rad, &x0, &y0, &z0);
  return CamFromBasis(x0, y0, z0, pointing.roll_rad);
}

MountPointing MountFromCamFromEnu(const Eigen::Quaterniond& cam_from_enu) {
  const Eigen::Matrix3d rotation = cam_from_enu.normalized().toRotationMatrix();
  const Eigen::Vector3d x = rotation.row(0).transpose();
  const Eigen::Vector3d z = rotation.row(2).transpose();
  MountPointing pointing;
  AzElOfEnu(z, &pointing.az_rad, &pointing.el_rad);
  if (std::hypot(z.x(), z.y()) < kPoleTolerance) {
    // Zenith or nadir: roll 0, and the azimuth whose x0 = (cos A, -sin A, 0) is the camera x.
    pointing.az_rad = WrapTwoPi(std::atan2(-x.y(), x.x()));
    pointing.roll_rad = 0.0;
    return pointing;
  }
  Eigen::Vector3d x0, y0, z0;
  MountBasis(pointing.az_rad, pointing.el_rad, &x0, &y0, &z0);
  pointing.roll_rad = RollFromAxes(x, x0, y0);
  return pointing;
}

Eigen::Quaterniond CamFromIcrsFromEquatorial(const EquatorialPointing& pointing) {
  Eigen::Vector3d x0, y0, z0;
  EquatorialBasis(pointing.ra_rad, pointing.dec_rad, &x0, &y0, &z0);
  return CamFromBasis(x0, y0, z0, pointing.roll_rad);
}

EquatorialPointing EquatorialFromCamFromIcrs(const Eigen::Quaterniond& cam_from_icrs) {
  const Eigen::Matrix3d rotation = cam_from_icrs.normalized().toRotationMatrix();
  const Eigen::Vector3d x = rotation.row(0).transpose();
  const Eigen::Vector3d z = rotation.row(2).transpose();
  EquatorialPointing pointing;
  RaDecOfIcrs(z, &pointing.ra_rad, &pointing.dec_rad);
  if (std::hypot(z.x(), z.y()) < kPoleTolerance) {
    // A celestial pole: roll 0, and the ra whose x0 = (sin ra, -cos ra, 0) is the camera x.
    pointing.ra_rad = WrapTwoPi(std::atan2(x.x(), -x.y()));
    pointing.roll_rad = 0.0;
    return pointing;
  }
  Eigen::Vector3d x0, y0, z0;
  EquatorialBasis(pointing.ra_rad, pointing.dec_rad, &x0, &y0, &z0);
  pointing.roll_rad = RollFromAxes(x, x0, y0);
  return pointing;
}

Eigen::Quaterniond CamFromMount(const MountOffset& offset) {
  const Eigen::Matrix3d mount_from_cam =
      Ry(offset.pan_rad) * Rx(offset.tilt_rad) * Rz(offset.roll_rad);
  return Eigen::Quaterniond(mount_from_cam.transpose()).normalized();
}

MountOffset MountOffsetFromCamFromMount(const Eigen::Quaterniond& cam_from_mount) {
  const Eigen::Matrix3d mount_from_cam = cam_from_mount.normalized().toRotationMatrix().transpose();
  // Boresight in the mount frame: (cos tilt sin pan, -sin tilt, cos tilt cos pan).
  const Eigen::Vector3d boresight = mount_from_cam.col(2);
  MountOffset offset;
  offset.pan_rad = std::atan2(boresight.x(), boresight.z());
  offset.tilt_rad = std::atan2(-boresight.y(), std::hypot(boresight.x(), boresight.z()));
  const Eigen::Matrix3d roll_part =
      (Ry(offset.pan_rad) * Rx(offset.tilt_rad)).transpose() * mount_from_cam;
  offset.roll_rad = WrapPi(std::atan2(roll_part(1, 0), roll_part(0, 0)));
  return offset;
}

double RotationAngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.normalized().angularDistance(b.normalized());
}

}  // namespace skyreg
