#include "server/estimator/zupt.h"

#include <cmath>
#include <sstream>

#include "server/estimator/feature_update.h"

namespace nerfvins::estimator {

Status ZuptOptions::Validate(const std::string& prefix) const {
  auto err = [&](const std::string& field, const std::string& rule, double v) {
    std::ostringstream os;
    os << prefix << "." << field << " must be " << rule << ", got " << v;
    return InvalidArgumentError(os.str());
  };
  // Upper bounds: session overrides come from clients (issue 17).
  if (!(max_velocity_mps > 0 && max_velocity_mps <= 1e3))
    return err("max_velocity_mps", "in (0, 1000]", max_velocity_mps);
  if (!(chi2_multiplier >= 0 && chi2_multiplier <= 1e6))
    return err("chi2_multiplier", "in [0, 1e6]", chi2_multiplier);
  if (!(noise_multiplier > 0 && noise_multiplier <= 1e6))
    return err("noise_multiplier", "in (0, 1e6]", noise_multiplier);
  if (!(velocity_sigma > 0 && velocity_sigma <= 100))
    return err("velocity_sigma", "in (0, 100]", velocity_sigma);
  if (std::isnan(max_disparity_px)) return err("max_disparity_px", "a number", max_disparity_px);
  return Status::Ok();
}

Result<bool> ZuptUpdater::TryUpdate(State* state, const std::vector<ImuKnot>& knots,
                                    double disparity_px, std::string* why) {
  std::ostringstream os;
  os.precision(3);
  if (options_.max_disparity_px > 0 && disparity_px >= 0 &&
      disparity_px > options_.max_disparity_px) {
    os << "disparity " << disparity_px << " px above max_disparity_px";
    *why = os.str();
    return false;
  }
  const double speed = state->imu.v_world_imu.norm();
  if (speed > options_.max_velocity_mps) {
    os << "speed " << speed << " m/s above max_velocity_mps";
    *why = os.str();
    return false;
  }
  // Samples strictly inside plus the end (the start knot belongs to the last interval).
  const int n = static_cast<int>(knots.size()) > 1 ? static_cast<int>(knots.size()) - 1
                                                   : static_cast<int>(knots.size());
  const int first = static_cast<int>(knots.size()) - n;
  const int rows = 6 * n + 3;
  const double rate = noise_.rate_hz > 0 ? noise_.rate_hz : 200.0;
  const double sg = options_.noise_multiplier * noise_.gyro_noise_density * std::sqrt(rate);
  const double sa = options_.noise_multiplier * noise_.accel_noise_density * std::sqrt(rate);
  MatrixXd H = MatrixXd::Zero(rows, 15);
  VectorXd r(rows);
  VectorXd sig(rows);
  const Mat3 Rt = state->imu.R_world_imu.transpose();
  const Vec3 up_imu = Rt * Vec3(0, 0, gravity_);
  for (int i = 0; i < n; ++i) {
    const ImuKnot& k = knots[first + i];
    const int row = 6 * i;
    r.segment<3>(row) = k.gyro - state->imu.bias_gyro;
    H.block<3, 3>(row, 9) = Mat3::Identity();
    sig.segment<3>(row).setConstant(sg);
    r.segment<3>(row + 3) = k.accel - state->imu.bias_accel - up_imu;
    H.block<3, 3>(row + 3, 0) = Skew(up_imu);
    H.block<3, 3>(row + 3, 12) = Mat3::Identity();
    sig.segment<3>(row + 3).setConstant(sa);
  }
  r.tail<3>() = -state->imu.v_world_imu;
  H.block<3, 3>(rows - 3, 6) = Mat3::Identity();
  sig.tail<3>().setConstant(options_.velocity_sigma);
  // Whiten.
  for (int i = 0; i < rows; ++i) {
    H.row(i) /= sig[i];
    r[i] /= sig[i];
  }
  std::vector<const StateVariable*> vars{&state->imu_var()};
  if (options_.chi2_multiplier > 0) {
    const double d2 = WhitenedMahalanobis(*state, vars, H, r);
    const double thr = options_.chi2_multiplier * chi2_.Quantile(rows);
    if (!(d2 <= thr)) {
      os << "chi2 " << d2 << " above " << thr;
      *why = os.str();
      return false;
    }
  }
  CompressMeasurements(&H, &r);
  NV_RETURN_IF_ERROR(state->EkfUpdateIsotropic(vars, H, r, 1.0));
  why->clear();
  return true;
}

}  // namespace nerfvins::estimator
