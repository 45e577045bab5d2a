// skyreg/calibrate/calibrate_report.h: derived numbers of a calibration (internal header of calibrate).
#pragma once

#include "skyreg/calibrate/calibrate.h"

namespace skyreg::calibrate_internal {

// Sets result->cam_from_icrs from result->cam_from_enu when problem.frame is given: the
// boresight to astrometric ICRS (ObservedToIcrs), then EnuFromIcrsRotationNear there over the
// half-diagonal field.
void FillCamFromIcrs(const CalibrationProblem& problem, CalibrationResult* result);

// Fills result->uncertainty from the refined model and result->covariance (first-order
// propagation; central differences for the mount and equatorial angles).
void FillUncertainty(const CalibrationProblem& problem,
                     const IntrinsicsParamSet& solved,
                     CalibrationResult* result);

}  // namespace skyreg::calibrate_internal
