#include "server/service/testing/synthetic_stream.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace nerfvins::service::testing {

namespace pb = ::nerfvins::v1;

SyntheticStream MakeSyntheticStream(const SyntheticStreamOptions& o) {
  SyntheticStream s;
  const double f = 0.8 * o.width;
  s.calibration.camera =
      *Camera::Create(o.width, o.height, f, f, 0.5 * (o.width - 1), 0.5 * (o.height - 1),
                      DistortionModel::kNone, Vec4::Zero());
  // Camera looking along the imu x axis (cam z = imu x, cam x = -imu y, cam y = -imu z).
  Mat3 R_imu_cam;
  R_imu_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  s.calibration.T_imu_cam = SE3d(R_imu_cam, Vec3(0.02, 0.0, 0.01));
  s.calibration.time_offset_s = 0.0;
  s.noise.gyro_noise_density = 1.7e-4;
  s.noise.gyro_random_walk = 2.0e-5;
  s.noise.accel_noise_density = 2.0e-3;
  s.noise.accel_random_walk = 3.0e-3;
  s.noise.rate_hz = o.imu_rate_hz;

  const SE3d T_world_imu(Quat::Identity(), Vec3(0.0, 0.0, 1.2));
  const Vec3 accel = T_world_imu.R().transpose() * Vec3(0.0, 0.0, 9.81);
  const int64_t dt_imu = static_cast<int64_t>(1e9 / o.imu_rate_hz);
  const int64_t t_end = o.t0_ns + static_cast<int64_t>(o.duration_s * 1e9);
  for (int64_t t = o.t0_ns; t <= t_end; t += dt_imu) {
    ImuSample x;
    x.t_ns = t;
    x.gyro = Vec3::Zero();
    x.accel = accel;
    s.imu.push_back(x);
  }
  const int64_t dt_cam = static_cast<int64_t>(1e9 / o.cam_rate_hz);
  for (int64_t t = o.t0_ns + dt_cam; t + dt_imu <= t_end; t += dt_cam) s.frame_t_ns.push_back(t);

  // A blob texture: random noise, blurred, contrast-stretched.
  cv::RNG rng(o.seed);
  cv::Mat noise(o.height / 4, o.width / 4, CV_8UC1);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat up;
  cv::resize(noise, up, cv::Size(o.width, o.height), 0, 0, cv::INTER_CUBIC);
  cv::GaussianBlur(up, up, cv::Size(3, 3), 0.8);
  cv::normalize(up, s.image, 0, 255, cv::NORM_MINMAX);

  s.initial_state.t_ns = o.t0_ns;
  s.initial_state.T_world_imu = T_world_imu;
  return s;
}

pb::SessionOpen MakeOpen(const SyntheticStream& s, bool with_initial_state) {
  pb::SessionOpen open;
  ToProto(s.calibration, open.mutable_calibration()->mutable_camera());
  ToProto(s.noise, open.mutable_calibration()->mutable_imu());
  if (with_initial_state) ToProto(s.initial_state, open.mutable_initial_state());
  open.set_client_name("synthetic");
  return open;
}

pb::Frame MakeFrame(const SyntheticStream& s, size_t i, pb::Frame::Encoding encoding) {
  pb::Frame f;
  f.set_t_ns(s.frame_t_ns.at(i));
  f.set_encoding(encoding);
  f.set_width(s.image.cols);
  f.set_height(s.image.rows);
  std::vector<uchar> buf;
  switch (encoding) {
    case pb::Frame::MONO8:
      f.set_data(s.image.data, s.image.total());
      break;
    case pb::Frame::RGB8: {
      cv::Mat rgb;
      cv::cvtColor(s.image, rgb, cv::COLOR_GRAY2RGB);
      f.set_data(rgb.data, rgb.total() * 3);
      break;
    }
    case pb::Frame::JPEG:
      cv::imencode(".jpg", s.image, buf, {cv::IMWRITE_JPEG_QUALITY, 95});
      f.set_data(buf.data(), buf.size());
      break;
    case pb::Frame::PNG:
      cv::imencode(".png", s.image, buf, {cv::IMWRITE_PNG_COMPRESSION, 1});
      f.set_data(buf.data(), buf.size());
      break;
    default:
      break;
  }
  return f;
}

std::vector<pb::ClientMessage> MakeDataMessages(const SyntheticStream& s, int imu_batch,
                                                pb::Frame::Encoding encoding) {
  std::vector<pb::ClientMessage> out;
  size_t k = 0;
  auto flush_imu_until = [&](int64_t t_ns) {
    while (k < s.imu.size() && s.imu[k].t_ns <= t_ns) {
      pb::ClientMessage m;
      for (int n = 0; n < imu_batch && k < s.imu.size() && s.imu[k].t_ns <= t_ns; ++n, ++k)
        ToProto(s.imu[k], m.mutable_imu()->add_samples());
      out.push_back(std::move(m));
    }
  };
  for (size_t i = 0; i < s.frame_t_ns.size(); ++i) {
    flush_imu_until(s.frame_t_ns[i] + static_cast<int64_t>(s.calibration.time_offset_s * 1e9));
    pb::ClientMessage m;
    *m.mutable_frame() = MakeFrame(s, i, encoding);
    out.push_back(std::move(m));
  }
  flush_imu_until(INT64_MAX);
  return out;
}

}  // namespace nerfvins::service::testing
