#include "server/service/session_pipeline.h"

namespace nerfvins::service {

Result<std::unique_ptr<SessionPipeline>> SessionPipeline::Create(PipelineConfig config) {
  if (!config.localizer) return InvalidArgumentError("session pipeline: no localizer");
  const std::optional<Sim3d> T_map_world = config.localizer->T_map_world();
  return std::unique_ptr<SessionPipeline>(
      new SessionPipeline(std::move(config.localizer), T_map_world));
}

std::optional<SE3d> SessionPipeline::ToMap(const SE3d& T_world_imu) const {
  if (!T_map_world_) return std::nullopt;
  return *T_map_world_ * T_world_imu;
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
