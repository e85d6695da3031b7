#include "server/service/session_pipeline.h"

namespace nerfvins::service {

Result<std::unique_ptr<SessionPipeline>> SessionPipeline::Create(PipelineConfig config) {
  estimator::LocalizerOptions lo;
  lo.estimator = config.estimator;
  lo.map = config.map_updater;
  Result<std::unique_ptr<estimator::Localizer>> loc =
      estimator::Localizer::Create(lo, config.calibration, config.imu_noise);
  if (!loc.ok()) {
    const Status& s = loc.status();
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
      s = (*loc)->InitializeFromState(init.t_ns, x, &P);
    } else {
      s = (*loc)->InitializeFromState(init.t_ns, x);
    }
    if (!s.ok()) return s.WithContext("open.initial_state");
  }
  std::optional<Sim3d> T_map_world;
  if (config.map) {
    MapSessionContext& ctx = *config.map;
    T_map_world = ctx.T_map_world;
    Status s =
        (*loc)->EnableMap(std::move(ctx.renderer), std::move(ctx.descriptor), ctx.T_map_world);
    if (!s.ok()) return s.WithContext("map '" + ctx.map.id + "'");
  }
  return std::unique_ptr<SessionPipeline>(new SessionPipeline(std::move(*loc), T_map_world));
}

std::optional<SE3d> SessionPipeline::ToMap(const SE3d& T_world_imu) const {
  if (!T_map_world_) return std::nullopt;
  return *T_map_world_ * T_world_imu;
}

estimator::MapUpdaterStats SessionPipeline::map_stats() const {
  const estimator::MapUpdater* m = localizer_->map();
  return m ? m->stats() : estimator::MapUpdaterStats{};
}

Status SessionPipeline::AddImu(const ImuSample& sample) { return localizer_->AddImu(sample); }

Result<PipelineOutput> SessionPipeline::AddFrame(int64_t t_ns, const cv::Mat& image) {
  NV_ASSIGN_OR_RETURN(estimator::LocalizerOutput lo, localizer_->AddImage(t_ns, image));
  PipelineOutput out;
  out.estimate = std::move(lo.estimate);
  out.num_map_matches = lo.map_matches;
  if (localizer_->estimator().initialized()) out.T_map_imu = ToMap(out.estimate.T_world_imu);
  return out;
}

Result<PipelinePrediction> SessionPipeline::Predict(int64_t t_imu_ns) const {
  NV_ASSIGN_OR_RETURN(estimator::PredictedPose p, localizer_->estimator().PredictAt(t_imu_ns));
  PipelinePrediction out;
  out.predicted = p;
  out.T_map_imu = ToMap(p.T_world_imu);
  return out;
}

}  // namespace nerfvins::service
