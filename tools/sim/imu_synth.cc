#include "tools/sim/imu_synth.h"

#include <cmath>
#include <sstream>

#include "tools/sim/random.h"

namespace nerfvins::sim {
namespace {

std::string Num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

Status CheckNonNegative(const char* key, double v) {
  if (!(v >= 0.0) || !std::isfinite(v))
    return InvalidArgumentError(std::string("imu.") + key + " must be finite and >= 0, got " +
                                Num(v));
  return Status::Ok();
}

}  // namespace

Status ImuSynthOptions::Validate() const {
  if (!(rate_hz > 0.0 && rate_hz <= 10000.0))
    return InvalidArgumentError("imu.rate_hz must be in (0, 10000], got " + Num(rate_hz));
  NV_RETURN_IF_ERROR(CheckNonNegative("gyroscope_noise_density", noise.gyro_noise_density));
  NV_RETURN_IF_ERROR(CheckNonNegative("gyroscope_random_walk", noise.gyro_random_walk));
  NV_RETURN_IF_ERROR(CheckNonNegative("accelerometer_noise_density", noise.accel_noise_density));
  NV_RETURN_IF_ERROR(CheckNonNegative("accelerometer_random_walk", noise.accel_random_walk));
  if (!initial_bias_gyro.allFinite())
    return InvalidArgumentError("imu.initial_bias_gyro must be finite");
  if (!initial_bias_accel.allFinite())
    return InvalidArgumentError("imu.initial_bias_accel must be finite");
  if (use_sensor_matrices && (!gyro_matrix.allFinite() || !accel_matrix.allFinite()))
    return InvalidArgumentError("imu.gyro_matrix / accel_matrix must be finite");
  return Status::Ok();
}

Result<ImuSynthOutput> SynthesizeImu(const SE3Spline& spline, int64_t t_origin_ns,
                                     int64_t begin_offset_ns, int64_t end_offset_ns,
                                     const ImuSynthOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (end_offset_ns < begin_offset_ns)
    return InvalidArgumentError("imu: end (" + std::to_string(end_offset_ns) +
                                " ns) is before begin (" + std::to_string(begin_offset_ns) +
                                " ns)");
  const double rate = options.rate_hz;
  const double dt = 1.0 / rate;
  const double sigma_g =
      options.add_white_noise ? options.noise.gyro_noise_density * std::sqrt(rate) : 0.0;
  const double sigma_a =
      options.add_white_noise ? options.noise.accel_noise_density * std::sqrt(rate) : 0.0;
  const double walk_g =
      options.add_bias_walk ? options.noise.gyro_random_walk * std::sqrt(dt) : 0.0;
  const double walk_a =
      options.add_bias_walk ? options.noise.accel_random_walk * std::sqrt(dt) : 0.0;

  GaussianRng rng(options.seed);
  auto normal3 = [&rng]() {
    const double x = rng.Normal();
    const double y = rng.Normal();
    const double z = rng.Normal();
    return Vec3(x, y, z);
  };

  ImuSynthOutput out;
  const double span_s = NsToSec(end_offset_ns - begin_offset_ns);
  const size_t expected = static_cast<size_t>(std::floor(span_s * rate)) + 1;
  out.imu.reserve(expected);
  out.groundtruth.reserve(expected);

  Vec3 bg = options.initial_bias_gyro;
  Vec3 ba = options.initial_bias_accel;
  for (int64_t k = 0;; ++k) {
    const int64_t offset_ns =
        begin_offset_ns + static_cast<int64_t>(std::llround(static_cast<double>(k) * 1e9 / rate));
    if (offset_ns > end_offset_ns) break;
    const double t_s = NsToSec(offset_ns);
    if (t_s > spline.t_max()) break;
    if (t_s < spline.t_min()) continue;  // before the spline: no sample
    auto st = spline.Evaluate(t_s);
    if (!st.ok()) return st.status();

    ImuSample s;
    s.t_ns = t_origin_ns + offset_ns;
    const Vec3 ng = normal3();
    const Vec3 na = normal3();
    if (options.use_sensor_matrices) {
      s.gyro = options.gyro_matrix * st->omega_body + bg + sigma_g * ng;
      s.accel = options.accel_matrix * st->specific_force_body + ba + sigma_a * na;
    } else {
      s.gyro = st->omega_body + bg + sigma_g * ng;
      s.accel = st->specific_force_body + ba + sigma_a * na;
    }
    out.imu.push_back(s);

    GroundTruthState gt;
    gt.t_ns = s.t_ns;
    gt.T_world_imu = st->T_world_body;
    gt.v_world_imu = st->v_world;
    gt.bias_gyro = bg;
    gt.bias_accel = ba;
    out.groundtruth.push_back(gt);

    const Vec3 wg = normal3();
    const Vec3 wa = normal3();
    bg += walk_g * wg;
    ba += walk_a * wa;
  }
  if (out.imu.empty())
    return OutOfRangeError("imu: no sample inside the spline range [" + Num(spline.t_min()) + ", " +
                           Num(spline.t_max()) + "] s for the requested interval [" +
                           Num(NsToSec(begin_offset_ns)) + ", " + Num(NsToSec(end_offset_ns)) +
                           "] s");
  return out;
}

}  // namespace nerfvins::sim
