#include "server/service/session_pipeline.h"

namespace nerfvins::service {

namespace {

// The map update (render beside the camera, match, fuse) is not in this
// server yet. Replace this refusal with the Localizer (Estimator + map
// updater) when it lands.
constexpr const char* kMapUpdateUnavailable =
    "map sessions are not available yet: this server has no map updater (the NeRF-VINS render / "
    "match / fuse step); open a VIO-only session (empty map_id)";

}  // namespace

Result<std::unique_ptr<SessionPipeline>> SessionPipeline::Create(PipelineConfig config) {
  if (config.map)
    return UnimplementedError(std::string("map '") + config.map->map.id +
                              "': " + kMapUpdateUnavailable);

  Result<std::unique_ptr<estimator::Estimator>> est =
      estimator::Estimator::Create(config.estimator, config.calibration, config.imu_noise);
  if (!est.ok()) {
    const Status& s = est.status();
    return Status(s.code() == StatusCode::kOk ? StatusCode::kInternal : s.code(), s.message());
  }
  if (config.initial_state) {
    const InitialStateValue& init = *config.initial_state;
    estimator::ImuState x;
    x.R_world_imu = init.T_world_imu.R();
    x.p_world_imu = init.T_world_imu.p();
    x.v_world_imu = init.v_world_imu;
    x.bias_gyro = init.bias_gyro;
    x.bias_accel = init.bias_accel;
    Status s;
    if (init.sigmas.size() == 15) {
      estimator::Mat15 P = estimator::Mat15::Zero();
      for (int i = 0; i < 15; ++i) P(i, i) = init.sigmas[i] * init.sigmas[i];
      s = (*est)->InitializeFromState(init.t_ns, x, &P);
    } else {
      s = (*est)->InitializeFromState(init.t_ns, x);
    }
    if (!s.ok()) return s.WithContext("open.initial_state");
  }
  return std::unique_ptr<SessionPipeline>(
      new SessionPipeline(std::move(*est), std::move(config.map)));
}

std::optional<SE3d> SessionPipeline::ToMap(const SE3d& T_world_imu) const {
  if (!map_) return std::nullopt;
  return map_->T_map_world * T_world_imu;
}

Status SessionPipeline::AddImu(const ImuSample& sample) { return estimator_->AddImu(sample); }

Result<PipelineOutput> SessionPipeline::AddFrame(int64_t t_ns, const cv::Mat& image) {
  NV_ASSIGN_OR_RETURN(estimator::EstimatorOutput est, estimator_->AddImage(t_ns, image));
  PipelineOutput out;
  out.estimate = std::move(est);
  if (estimator_->initialized()) out.T_map_imu = ToMap(out.estimate.T_world_imu);
  return out;
}

Result<PipelinePrediction> SessionPipeline::Predict(int64_t t_imu_ns) const {
  NV_ASSIGN_OR_RETURN(estimator::PredictedPose p, estimator_->PredictAt(t_imu_ns));
  PipelinePrediction out;
  out.predicted = p;
  out.T_map_imu = ToMap(p.T_world_imu);
  return out;
}

}  // namespace nerfvins::service
