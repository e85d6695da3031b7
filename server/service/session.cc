#include "server/service/session.h"

#include <spdlog/logger.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <iterator>
#include <limits>

#include "server/service/conversions.h"
#include "server/service/frame_decoder.h"

namespace nerfvins::service {

namespace pb = ::nerfvins::v1;

namespace {

const char* MessageKindName(const pb::ClientMessage& m) {
  switch (m.msg_case()) {
    case pb::ClientMessage::kOpen:
      return "open";
    case pb::ClientMessage::kImu:
      return "imu";
    case pb::ClientMessage::kFrame:
      return "frame";
    case pb::ClientMessage::kEnd:
      return "end";
    default:
      return "an empty message";
  }
}

pb::TrackingState ToProtoTracking(estimator::TrackingState s) {
  switch (s) {
    case estimator::TrackingState::kInitializing:
      return pb::INITIALIZING;
    case estimator::TrackingState::kTracking:
      return pb::TRACKING;
    case estimator::TrackingState::kLost:
      return pb::LOST;
  }
  return pb::TRACKING_STATE_UNSPECIFIED;
}

std::shared_ptr<spdlog::logger> MakeSessionLogger(const std::string& id) {
  std::shared_ptr<spdlog::logger> def = spdlog::default_logger();
  auto log =
      std::make_shared<spdlog::logger>("session " + id, def->sinks().begin(), def->sinks().end());
  log->set_level(def->level());
  log->flush_on(spdlog::level::warn);
  return log;
}

std::string Seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", s);
  return buf;
}

// a + b, clamped to the int64 range.
int64_t SaturatingAdd(int64_t a, int64_t b) {
  int64_t r = 0;
  if (__builtin_add_overflow(a, b, &r))
    return b > 0 ? std::numeric_limits<int64_t>::max() : std::numeric_limits<int64_t>::min();
  return r;
}

Status CheckStamp(int64_t t_ns, const char* what) {
  if (t_ns > kMaxAbsStampNs || t_ns < -kMaxAbsStampNs)
    return InvalidArgumentError(std::string(what) + " stamp " + std::to_string(t_ns) +
                                " ns is out of range (|t| <= 2^62 ns)");
  return Status::Ok();
}

}  // namespace

SessionLimits SessionLimitsFrom(const ServerOptions& o) {
  SessionLimits l;
  l.frame_queue = o.queues.frames;
  l.imu_queue = o.queues.imu_samples;
  l.response_queue = o.queues.responses;
  l.open_timeout_s = o.limits.open_timeout_s;
  l.idle_timeout_s = o.limits.idle_timeout_s;
  l.slow_reader = o.limits.slow_reader == "drop_oldest" ? SlowReaderPolicy::kDropOldest
                                                        : SlowReaderPolicy::kEnd;
  l.slow_reader_timeout_s = o.limits.slow_reader_timeout_s;
  l.max_image_pixels = o.limits.max_image_pixels;
  return l;
}

Session::Session(std::string id, std::shared_ptr<const ServerResources> resources,
                 SessionLimits limits, bool threaded)
    : id_(std::move(id)),
      resources_(std::move(resources)),
      limits_(limits),
      threaded_(threaded),
      created_(Clock::now()),
      log_(MakeSessionLogger(id_)),
      last_input_(created_) {}

Session::~Session() {
  Detach();
  End(Status(StatusCode::kCancelled, "session destroyed"), false);
  Join();
}

void Session::Attach(std::shared_ptr<SessionTransport> transport) {
  std::lock_guard<std::mutex> lk(transport_mu_);
  transport_ = std::move(transport);
}

void Session::Detach() {
  std::shared_ptr<SessionTransport> old;
  {
    std::lock_guard<std::mutex> lk(transport_mu_);
    old.swap(transport_);
  }
}

std::shared_ptr<SessionTransport> Session::transport() const {
  std::lock_guard<std::mutex> lk(transport_mu_);
  return transport_;
}

void Session::Join() {
  if (worker_.joinable() && worker_.get_id() != std::this_thread::get_id()) worker_.join();
}

Status Session::final_status() const {
  std::lock_guard<std::mutex> lk(status_mu_);
  return final_status_;
}

// ---------------------------------------------------------------------------
// Reader side
// ---------------------------------------------------------------------------

Status Session::CheckImuBatch(const pb::ImuBatch& batch, std::vector<ImuSample>* out) {
  out->reserve(batch.samples_size());
  std::optional<int64_t> prev = last_imu_t_ns_;
  for (int i = 0; i < batch.samples_size(); ++i) {
    const pb::ImuSample& s = batch.samples(i);
    const std::string path = "imu.samples[" + std::to_string(i) + "]";
    NV_RETURN_IF_ERROR(CheckStamp(s.t_ns(), "imu"));
    Result<ImuSample> x = FromProto(s, path);
    if (!x.ok()) return x.status().WithContext("imu sample at " + std::to_string(s.t_ns()) + " ns");
    if (prev && x->t_ns <= *prev) {
      return FailedPreconditionError("imu stamp " + std::to_string(x->t_ns) + " ns (" + path +
                                     ") is " + (x->t_ns == *prev ? "equal to" : "before") +
                                     " the previous imu stamp " + std::to_string(*prev) +
                                     " ns; imu stamps must strictly increase");
    }
    prev = x->t_ns;
    out->push_back(*x);
  }
  last_imu_t_ns_ = prev;
  return Status::Ok();
}

Status Session::CheckFrame(const pb::Frame& frame) {
  NV_RETURN_IF_ERROR(CheckFrameHeader(frame, frame_width_, frame_height_));
  const int64_t t = frame.t_ns();
  NV_RETURN_IF_ERROR(CheckStamp(t, "frame"));
  if (last_frame_t_ns_ && t <= *last_frame_t_ns_) {
    return FailedPreconditionError(
        "frame stamp " + std::to_string(t) + " ns is " +
        (t == *last_frame_t_ns_ ? "equal to" : "before") + " the previous frame stamp " +
        std::to_string(*last_frame_t_ns_) + " ns; frame stamps must strictly increase");
  }
  if (!last_imu_t_ns_) {
    return FailedPreconditionError(
        "frame at " + std::to_string(t) +
        " ns arrived before any IMU sample: the session is not ready for "
        "frames (send the IMU up to a frame's time before the frame)");
  }
  // Saturating: stamps are bounded (CheckStamp) and so are the offset and the
  // tolerance, but no sum may wrap around past the check (issue 17, finding 10).
  const int64_t t_imu = SaturatingAdd(t, time_offset_ns_);
  if (t_imu > SaturatingAdd(*last_imu_t_ns_, imu_lead_tolerance_ns_)) {
    return FailedPreconditionError(
        "frame at " + std::to_string(t) + " ns (imu time " + std::to_string(t_imu) +
        " ns) is ahead of the IMU stream, whose newest sample is at " +
        std::to_string(*last_imu_t_ns_) + " ns (tolerance propagator.max_imu_extrapolation_s = " +
        std::to_string(static_cast<double>(imu_lead_tolerance_ns_) * 1e-9) +
        " s): the session is not ready for it (send the IMU up to a frame's time before the "
        "frame)");
  }
  last_frame_t_ns_ = t;
  return Status::Ok();
}

ReadAction Session::OnMessage(pb::ClientMessage&& msg, Clock::time_point received) {
  if (ended_) return ReadAction::kStop;
  Status err;
  ReadAction action = ReadAction::kContinue;
  bool start_worker = false;
  bool notify = false;
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    last_input_ = received;
    switch (phase_) {
      case Phase::kAwaitOpen:
        if (!msg.has_open()) {
          err = InvalidArgumentError(std::string("the first message of a Localize stream must be a "
                                                 "SessionOpen, got ") +
                                     MessageKindName(msg));
          break;
        }
        open_msg_ = std::move(*msg.mutable_open());
        phase_ = Phase::kOpening;
        read_paused_ = true;
        action = ReadAction::kPause;
        start_worker = true;
        break;
      case Phase::kOpening:
        err =
            FailedPreconditionError(std::string("got ") + MessageKindName(msg) +
                                    " before the session is ready (the SessionOpen is still being "
                                    "processed)");
        break;
      case Phase::kEnding:
        action = ReadAction::kStop;
        break;
      case Phase::kOpen:
        switch (msg.msg_case()) {
          case pb::ClientMessage::kOpen:
            err = FailedPreconditionError(
                "the session is already open: a stream carries one SessionOpen");
            break;
          case pb::ClientMessage::kImu: {
            std::vector<ImuSample> samples;
            err = CheckImuBatch(msg.imu(), &samples);
            if (!err.ok()) break;
            for (const ImuSample& s : samples) {
              if (imu_depth_ < limits_.imu_queue) {
                Event ev;
                ev.kind = Event::kImu;
                ev.imu = s;
                PushEventLocked(std::move(ev));
              } else {
                held_imu_.push_back(s);
              }
            }
            notify = !samples.empty();
            if (!held_imu_.empty()) {
              read_paused_ = true;
              action = ReadAction::kPause;
            }
            break;
          }
          case pb::ClientMessage::kFrame: {
            err = CheckFrame(msg.frame());
            if (!err.ok()) break;
            auto item = std::make_shared<FrameItem>();
            item->frame = std::move(*msg.mutable_frame());
            item->received = received;
            if (frame_depth_ >= limits_.frame_queue) {
              if (lossless_) {
                held_frame_ = std::move(item);
                read_paused_ = true;
                action = ReadAction::kPause;
                break;
              }
              // Latest-wins: drop the oldest queued frame (its IMU stays), O(1).
              if (!frames_.empty()) {
                events_.erase(frames_.front());
                frames_.pop_front();
                --frame_depth_;
                ++frames_dropped_;
              }
            }
            Event ev;
            ev.kind = Event::kFrame;
            ev.frame = std::move(item);
            PushEventLocked(std::move(ev));
            notify = true;
            break;
          }
          case pb::ClientMessage::kEnd: {
            Event ev;
            ev.kind = Event::kEnd;
            ev.reason = msg.end().reason().empty() ? std::string("client ended the session")
                                                   : SanitizeText(msg.end().reason(), 200);
            PushEventLocked(std::move(ev));
            phase_ = Phase::kEnding;
            action = ReadAction::kStop;
            notify = true;
            break;
          }
          default:
            err = InvalidArgumentError("empty ClientMessage: none of open, imu, frame, end is set");
            break;
        }
        break;
    }
  }
  if (!err.ok()) {
    End(err, true);
    return ReadAction::kStop;
  }
  if (start_worker && threaded_) worker_ = std::thread(&Session::WorkerMain, this);
  if (notify) in_cv_.notify_one();
  return action;
}

void Session::OnInputEnded() {
  bool before_open = false;
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    input_ended_ = true;
    before_open = phase_ == Phase::kAwaitOpen;
  }
  in_cv_.notify_one();
  if (before_open) End(InvalidArgumentError("the stream closed before a SessionOpen"), true);
}

void Session::Cancel(const std::string& why) { End(Status(StatusCode::kCancelled, why), false); }

void Session::Shutdown(const Status& status) { End(status, true); }

bool Session::CheckTimeouts(Clock::time_point now) {
  if (ended_) return false;
  Status timeout;
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    const double since_input = std::chrono::duration<double>(now - last_input_).count();
    if (phase_ == Phase::kAwaitOpen && since_input > limits_.open_timeout_s) {
      timeout = DeadlineExceededError(
          "no SessionOpen within " + Seconds(limits_.open_timeout_s) +
          " s of the stream's start (limits.open_timeout_s): the stream is closed and its "
          "session slot freed");
    } else if (phase_ == Phase::kOpen && !read_paused_ && since_input > limits_.idle_timeout_s) {
      timeout =
          DeadlineExceededError("no message for " + Seconds(since_input) +
                                " s (limits.idle_timeout_s = " + Seconds(limits_.idle_timeout_s) +
                                " s): the idle session is closed");
    }
  }
  if (timeout.ok()) return false;
  End(timeout, true);
  return true;
}

void Session::PushEventLocked(Event&& ev) {
  const Event::Kind kind = ev.kind;
  events_.push_back(std::move(ev));
  if (kind == Event::kFrame) {
    frames_.push_back(std::prev(events_.end()));
    ++frame_depth_;
  } else if (kind == Event::kImu) {
    ++imu_depth_;
  }
}

bool Session::AdmitHeldLocked() {
  while (!held_imu_.empty() && imu_depth_ < limits_.imu_queue) {
    Event ev;
    ev.kind = Event::kImu;
    ev.imu = held_imu_.front();
    held_imu_.pop_front();
    PushEventLocked(std::move(ev));
  }
  if (held_imu_.empty() && held_frame_ && frame_depth_ < limits_.frame_queue) {
    Event ev;
    ev.kind = Event::kFrame;
    ev.frame = std::move(held_frame_);
    PushEventLocked(std::move(ev));
  }
  const bool all_in = held_imu_.empty() && !held_frame_;
  if (all_in) last_input_ = Clock::now();  // the pause is over: idle time starts now
  return all_in;
}

// ---------------------------------------------------------------------------
// Writer side
// ---------------------------------------------------------------------------

bool Session::PopOutgoing(pb::ServerMessage* out) {
  {
    std::lock_guard<std::mutex> lk(out_mu_);
    if (outbox_.empty()) return false;
    *out = std::move(outbox_.front());
    outbox_.pop_front();
  }
  out_cv_.notify_one();
  return true;
}

bool Session::OutgoingEmpty() const {
  std::lock_guard<std::mutex> lk(out_mu_);
  return outbox_.empty();
}

bool Session::Emit(pb::ServerMessage&& msg, bool droppable) {
  bool stalled = false;
  {
    std::unique_lock<std::mutex> lk(out_mu_);
    if (ended_) return false;
    const auto full = [&] { return static_cast<int>(outbox_.size()) >= limits_.response_queue; };
    if (droppable && full()) {
      ++predicted_skipped_;
      return true;
    }
    if (full() && limits_.slow_reader == SlowReaderPolicy::kDropOldest) {
      // The oldest queued pose goes (the queue holds at most response_queue
      // messages, so this scan is bounded and off the frame path).
      for (auto it = outbox_.begin(); it != outbox_.end(); ++it) {
        if (it->has_pose() || it->has_predicted_pose()) {
          outbox_.erase(it);
          ++poses_dropped_;
          break;
        }
      }
    }
    const auto until =
        Clock::now() +
        std::chrono::microseconds(static_cast<int64_t>(limits_.slow_reader_timeout_s * 1e6));
    const bool room = out_cv_.wait_until(lk, until, [&] { return ended_.load() || !full(); });
    if (ended_) return false;
    if (!room) {
      stalled = true;
    } else {
      outbox_.push_back(std::move(msg));
    }
  }
  if (stalled) {
    End(ResourceExhaustedError("the client read no response for " +
                               Seconds(limits_.slow_reader_timeout_s) + " s while " +
                               std::to_string(limits_.response_queue) +
                               " were queued (limits.slow_reader = end): the session is closed"),
        false);
    return false;
  }
  if (auto t = transport()) t->OnOutgoing();
  return true;
}

void Session::End(const Status& raw_status, bool drain) {
  bool expected = false;
  if (!ended_.compare_exchange_strong(expected, true)) return;
  // What the client and the log see: capped, escaped, no server paths.
  const Status status =
      raw_status.ok()
          ? raw_status
          : Status(raw_status.code(), SanitizeText(ScrubPaths(raw_status.message()), 1024));
  {
    std::lock_guard<std::mutex> lk(status_mu_);
    final_status_ = status;
  }
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    phase_ = Phase::kEnding;
  }
  in_cv_.notify_all();
  { std::lock_guard<std::mutex> lk(out_mu_); }
  out_cv_.notify_all();
  if (status.ok()) {
    log_->info("ended: {} frames processed, {} dropped, {} poses dropped (slow reader)",
               frames_processed_.load(), frames_dropped_.load(), poses_dropped_.load());
  } else if (status.code() == StatusCode::kCancelled || status.code() == StatusCode::kUnavailable) {
    log_->info("ended: {}", status.ToString());
  } else {
    log_->warn("ended with error: {}", status.ToString());
  }
  if (auto t = transport()) t->OnFinish(status, drain);
}

// ---------------------------------------------------------------------------
// Worker
// ---------------------------------------------------------------------------

void Session::UpdateCpuTime() {
  timespec ts{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) == 0) {
    cpu_seconds_ = static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  }
}

void Session::WorkerMain() {
  try {
    Status s = DoOpen();
    if (!s.ok()) {
      End(s, true);
    } else {
      RunLoop(true);
    }
  } catch (const std::exception& e) {
    End(InternalError(std::string("session worker: unexpected exception: ") + e.what()), true);
  } catch (...) {
    End(InternalError("session worker: unexpected exception"), true);
  }
  UpdateCpuTime();
}

void Session::RunPendingWork() {
  if (threaded_) return;
  try {
    bool opening = false;
    {
      std::lock_guard<std::mutex> lk(in_mu_);
      opening = phase_ == Phase::kOpening;
    }
    if (opening) {
      Status s = DoOpen();
      if (!s.ok()) {
        End(s, true);
        return;
      }
    }
    RunLoop(false);
  } catch (const std::exception& e) {
    End(InternalError(std::string("session worker: unexpected exception: ") + e.what()), true);
  }
}

Status Session::DoOpen() {
  pb::SessionOpen open;
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    open = *open_msg_;
  }
  NV_ASSIGN_OR_RETURN(SessionSetup setup, ResolveSessionOpen(*resources_, open));
  const std::string map_id = setup.map_id;
  NV_ASSIGN_OR_RETURN(pipeline_, SessionPipeline::Create(std::move(setup.pipeline)));
  const CameraCalibration& calib = pipeline_->calibration();
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    frame_width_ = calib.camera.width();
    frame_height_ = calib.camera.height();
    time_offset_ns_ = static_cast<int64_t>(std::llround(calib.time_offset_s * 1e9));
    imu_lead_tolerance_ns_ = static_cast<int64_t>(
        std::llround(pipeline_->options().propagator.max_imu_extrapolation_s * 1e9));
    lossless_ = setup.lossless;
    send_predicted_ = setup.send_predicted_poses;
    client_name_ = SanitizeText(setup.client_name);
    map_id_ = map_id;
    if (phase_ == Phase::kOpening) phase_ = Phase::kOpen;
    last_input_ = Clock::now();  // opening (e.g. loading a map) is not idle time
  }
  log_->info(
      "opened: client '{}', {}x{} camera, preset '{}', {}{}{}", SanitizeText(setup.client_name),
      calib.camera.width(), calib.camera.height(), SanitizeText(setup.preset),
      map_id.empty() ? std::string("VIO only") : "map '" + map_id + "'",
      setup.lossless ? ", lossless" : "", open.has_initial_state() ? ", initial state given" : "");
  pb::ServerMessage info_msg;
  pb::SessionInfo* info = info_msg.mutable_session_info();
  info->set_session_id(id_);
  info->set_map_id(map_id);
  info->set_renderer_plugin(setup.renderer_plugin);
  info->set_descriptor_plugin(setup.descriptor_plugin);
  info->set_preset(setup.preset);
  info->set_server_version(NERFVINS_VERSION);
  info->set_frame_queue_capacity(limits_.frame_queue);
  info->set_lossless(setup.lossless);
  if (!Emit(std::move(info_msg), false)) return Status::Ok();  // ended meanwhile
  bool resume = false;
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    if (read_paused_ && phase_ == Phase::kOpen) {
      read_paused_ = false;
      resume = true;
    }
  }
  if (resume) {
    if (auto t = transport()) t->OnResumeReading();
  }
  return Status::Ok();
}

void Session::RunLoop(bool blocking) {
  while (!ended_) {
    Event ev;
    bool resume = false;
    {
      std::unique_lock<std::mutex> lk(in_mu_);
      if (blocking)
        in_cv_.wait(lk, [&] { return ended_.load() || !events_.empty() || input_ended_; });
      if (ended_) return;
      if (!events_.empty()) {
        ev = std::move(events_.front());
        events_.pop_front();
        if (ev.kind == Event::kImu) --imu_depth_;
        if (ev.kind == Event::kFrame) {
          frames_.pop_front();  // it indexed this event (frames are in queue order)
          --frame_depth_;
        }
        if (read_paused_ && phase_ == Phase::kOpen && AdmitHeldLocked()) {
          read_paused_ = false;
          resume = true;
        }
      } else if (input_ended_) {
        ev.kind = Event::kEnd;
        ev.reason = "the client closed the stream";
        phase_ = Phase::kEnding;
      } else {
        return;  // idle (synchronous mode)
      }
    }
    if (resume) {
      if (auto t = transport()) t->OnResumeReading();
    }
    if (!ProcessEvent(ev)) return;
    UpdateCpuTime();
  }
}

bool Session::ProcessEvent(Event& ev) {
  switch (ev.kind) {
    case Event::kImu:
      return ProcessImu(ev.imu);
    case Event::kFrame:
      return ProcessFrame(*ev.frame);
    case Event::kEnd: {
      pb::ServerMessage m;
      pb::SessionEnded* e = m.mutable_ended();
      e->set_reason(ev.reason);
      e->set_frames_processed(frames_processed_.load());
      e->set_frames_dropped(frames_dropped_.load());
      if (Emit(std::move(m), false)) End(Status::Ok(), true);
      return false;
    }
  }
  return false;
}

bool Session::ProcessImu(const ImuSample& s) {
  Status st = pipeline_->AddImu(s);
  ++imu_processed_;
  if (st.code() == StatusCode::kDataLoss) {
    int64_t suppressed = 0;
    if (warn_limiter_.Allow(&suppressed))
      log_->warn("{}{}", st.message(),
                 suppressed > 0
                     ? " (" + std::to_string(suppressed) + " similar warnings suppressed)"
                     : std::string());
  } else if (!st.ok()) {
    End(st, true);
    return false;
  }
  if (send_predicted_ && pipeline_->initialized()) {
    Result<PipelinePrediction> p = pipeline_->Predict(s.t_ns);
    if (p.ok()) {
      pb::ServerMessage m;
      pb::PredictedPose* pp = m.mutable_predicted_pose();
      pp->set_t_ns(p->predicted.t_ns);
      ToProto(p->predicted.T_world_imu, pp->mutable_t_world_imu());
      if (p->T_map_imu) ToProto(*p->T_map_imu, pp->mutable_t_map_imu());
      if (!Emit(std::move(m), true)) return false;
    }
  }
  return true;
}

bool Session::ProcessFrame(FrameItem& item) {
  const int64_t t_ns = item.frame.t_ns();
  Result<cv::Mat> image =
      DecodeFrame(item.frame, frame_width_, frame_height_, limits_.max_image_pixels);
  if (!image.ok()) {
    End(image.status(), true);
    return false;
  }
  item.frame.clear_data();  // free the encoded bytes early
  Result<PipelineOutput> out = pipeline_->AddFrame(t_ns, *image);
  if (!out.ok()) {
    End(out.status(), true);
    return false;
  }
  ++frames_processed_;
  const estimator::EstimatorOutput& e = out->estimate;
  pb::ServerMessage m;
  pb::PoseEstimate* p = m.mutable_pose();
  p->set_t_ns(t_ns);
  ToProto(e.T_world_imu, p->mutable_t_world_imu());
  if (out->T_map_imu) ToProto(*out->T_map_imu, p->mutable_t_map_imu());
  ToProto(e.v_world_imu, p->mutable_v_world_imu());
  CovarianceToProto(e.pose_covariance, p->mutable_covariance());
  p->set_tracking_state(ToProtoTracking(e.tracking));
  p->set_num_features(e.features.tracked);
  p->set_num_slam_features(e.features.slam);
  p->set_num_map_matches(out->num_map_matches);
  p->set_frames_dropped(frames_dropped_.load());
  ToProto(e.bias_gyro, p->mutable_gyro_bias());
  ToProto(e.bias_accel, p->mutable_accel_bias());
  p->set_latency_ms(
      std::chrono::duration<double, std::milli>(Clock::now() - item.received).count());
  return Emit(std::move(m), false);
}

SessionStats Session::Stats() const {
  SessionStats s;
  s.id = id_;
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    s.client_name = client_name_;
    s.map_id = map_id_;
    s.frame_queue_depth = frame_depth_;
    s.imu_queue_depth = imu_depth_;
    s.queued_events = static_cast<int>(events_.size());
    s.lossless = lossless_;
  }
  s.frames_processed = frames_processed_.load();
  s.frames_dropped = frames_dropped_.load();
  s.predicted_poses_skipped = predicted_skipped_.load();
  s.poses_dropped = poses_dropped_.load();
  s.imu_samples_processed = imu_processed_.load();
  s.cpu_seconds = cpu_seconds_.load();
  s.age_seconds = std::chrono::duration<double>(Clock::now() - created_).count();
  return s;
}

}  // namespace nerfvins::service
