#include "nerfvins/client.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <deque>
#include <fstream>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "nerfvins/client_proto.h"
#include "nerfvins/v1/localization.grpc.pb.h"
#include "server/service/conversions.h"

namespace nerfvins::client {

namespace pb = ::nerfvins::v1;
using service::FromProto;
using service::ToProto;

namespace {

Status FromGrpc(const grpc::Status& s) {
  if (s.ok()) return Status::Ok();
  return Status(static_cast<StatusCode>(static_cast<int>(s.error_code())), s.error_message());
}

std::chrono::system_clock::time_point Deadline(double s) {
  return std::chrono::system_clock::now() +
         std::chrono::microseconds(static_cast<int64_t>(s * 1e6));
}

SE3d PoseOf(const pb::Pose& p) {
  Result<SE3d> r = FromProto(p, "pose");
  return r.ok() ? *r : SE3d();
}

PoseUpdate FromProtoPose(const pb::PoseEstimate& e) {
  PoseUpdate p;
  p.t_ns = e.t_ns();
  p.T_world_imu = PoseOf(e.t_world_imu());
  if (e.has_t_map_imu()) p.T_map_imu = PoseOf(e.t_map_imu());
  p.v_world_imu = Vec3(e.v_world_imu().x(), e.v_world_imu().y(), e.v_world_imu().z());
  if (e.covariance_size() == 36)
    for (int i = 0; i < 36; ++i) p.covariance(i / 6, i % 6) = e.covariance(i);
  p.tracking = static_cast<TrackingState>(std::clamp(static_cast<int>(e.tracking_state()), 0, 3));
  p.num_features = e.num_features();
  p.num_slam_features = e.num_slam_features();
  p.num_map_matches = e.num_map_matches();
  p.frames_dropped = e.frames_dropped();
  p.latency_ms = e.latency_ms();
  p.bias_gyro = Vec3(e.gyro_bias().x(), e.gyro_bias().y(), e.gyro_bias().z());
  p.bias_accel = Vec3(e.accel_bias().x(), e.accel_bias().y(), e.accel_bias().z());
  return p;
}

pb::Frame::Encoding ToProtoEncoding(FrameEncoding e) {
  switch (e) {
    case FrameEncoding::kMono8:
      return pb::Frame::MONO8;
    case FrameEncoding::kRgb8:
      return pb::Frame::RGB8;
    case FrameEncoding::kJpeg:
      return pb::Frame::JPEG;
    case FrameEncoding::kPng:
      return pb::Frame::PNG;
  }
  return pb::Frame::ENCODING_UNSPECIFIED;
}

}  // namespace

const char* TrackingStateName(TrackingState s) {
  switch (s) {
    case TrackingState::kInitializing:
      return "initializing";
    case TrackingState::kTracking:
      return "tracking";
    case TrackingState::kLost:
      return "lost";
    default:
      return "unspecified";
  }
}

// ---------------------------------------------------------------------------
// Client
// ---------------------------------------------------------------------------

struct Client::Impl {
  ConnectOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::Localization::Stub> stub;

  void Prepare(grpc::ClientContext* ctx) const {
    if (!options.token.empty()) ctx->AddMetadata("authorization", "Bearer " + options.token);
  }
};

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Client::~Client() = default;

const ConnectOptions& Client::options() const { return impl_->options; }

Result<std::unique_ptr<Client>> Client::Connect(const ConnectOptions& options) {
  if (options.address.empty()) return InvalidArgumentError("client: the server address is empty");
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  args.SetMaxSendMessageSize(options.max_message_bytes);
  std::shared_ptr<grpc::ChannelCredentials> creds;
  if (options.tls) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = options.tls_root_certs_pem;
    creds = grpc::SslCredentials(ssl);
    if (!options.tls_server_name.empty()) args.SetSslTargetNameOverride(options.tls_server_name);
  } else {
    creds = grpc::InsecureChannelCredentials();
  }
  impl->channel = grpc::CreateCustomChannel(options.address, creds, args);
  if (options.connect_timeout_s > 0 &&
      !impl->channel->WaitForConnected(Deadline(options.connect_timeout_s))) {
    return UnavailableError(
        "cannot connect to " + options.address + " within " +
        std::to_string(options.connect_timeout_s) + " s" +
        (options.tls ? " (TLS: check the server's certificate and the roots)" : ""));
  }
  impl->stub = pb::Localization::NewStub(impl->channel);
  return std::unique_ptr<Client>(new Client(std::move(impl)));
}

Result<ServerStatusInfo> Client::GetStatus(double timeout_s) {
  grpc::ClientContext ctx;
  impl_->Prepare(&ctx);
  ctx.set_deadline(Deadline(timeout_s));
  pb::GetStatusResponse r;
  grpc::Status s = impl_->stub->GetStatus(&ctx, pb::GetStatusRequest(), &r);
  if (!s.ok()) return FromGrpc(s);
  ServerStatusInfo out;
  out.server_version = r.server_version();
  out.uptime_seconds = r.uptime_seconds();
  out.active_sessions = r.active_sessions();
  out.max_sessions = r.max_sessions();
  out.sessions_total = r.sessions_total();
  for (const pb::SessionStatus& x : r.sessions()) {
    SessionStatusInfo i;
    i.session_id = x.session_id();
    i.client_name = x.client_name();
    i.map_id = x.map_id();
    i.frame_queue_depth = x.frame_queue_depth();
    i.imu_queue_depth = x.imu_queue_depth();
    i.frames_processed = x.frames_processed();
    i.frames_dropped = x.frames_dropped();
    i.cpu_seconds = x.cpu_seconds();
    i.age_seconds = x.age_seconds();
    out.sessions.push_back(i);
  }
  return out;
}

Result<std::vector<MapDescription>> Client::ListMaps(double timeout_s) {
  grpc::ClientContext ctx;
  impl_->Prepare(&ctx);
  ctx.set_deadline(Deadline(timeout_s));
  pb::ListMapsResponse r;
  grpc::Status s = impl_->stub->ListMaps(&ctx, pb::ListMapsRequest(), &r);
  if (!s.ok()) return FromGrpc(s);
  std::vector<MapDescription> out;
  for (const pb::MapInfo& m : r.maps())
    out.push_back(
        {m.id(), m.renderer_plugin(), m.descriptor_plugin(), m.num_keyframes(), m.description()});
  return out;
}

Result<std::vector<PluginDescription>> Client::ListPlugins(double timeout_s) {
  grpc::ClientContext ctx;
  impl_->Prepare(&ctx);
  ctx.set_deadline(Deadline(timeout_s));
  pb::ListPluginsResponse r;
  grpc::Status s = impl_->stub->ListPlugins(&ctx, pb::ListPluginsRequest(), &r);
  if (!s.ok()) return FromGrpc(s);
  std::vector<PluginDescription> out;
  for (const pb::PluginInfo& p : r.plugins()) {
    PluginDescription d;
    d.name = p.name();
    d.kind = p.kind();
    d.version = p.version();
    d.description = p.description();
    d.abi_major = p.abi_major();
    d.abi_minor = p.abi_minor();
    d.path = p.path();
    out.push_back(std::move(d));
  }
  return out;
}

// ---------------------------------------------------------------------------
// Session
// ---------------------------------------------------------------------------

struct Session::Impl {
  grpc::ClientContext ctx;
  std::unique_ptr<grpc::ClientReaderWriter<pb::ClientMessage, pb::ServerMessage>> stream;
  SessionInfo info;
  SessionCallbacks callbacks;
  int imu_batch_size = 20;
  int queue_capacity = 256;

  // Writes (write_mu).
  std::mutex write_mu;
  bool write_failed = false;  ///< a Write returned false: the stream is over
  bool half_closed = false;   ///< Close() sent the end
  bool reader_finished = false;
  pb::ClientMessage imu_msg;  ///< the batch being filled

  // Reads (mu).
  std::thread reader;
  mutable std::mutex mu;
  std::condition_variable cv;
  std::deque<PoseUpdate> queue;
  bool done = false;
  Status final_status;
  std::optional<SessionSummary> summary;
  std::atomic<bool> cancelled{false};
  std::atomic<int64_t> poses{0};
  std::atomic<int64_t> frames{0};

  void ReaderMain() {
    pb::ServerMessage m;
    while (stream->Read(&m)) {
      if (m.has_pose()) {
        PoseUpdate p = FromProtoPose(m.pose());
        ++poses;
        if (callbacks.on_pose) {
          callbacks.on_pose(p);
        } else {
          std::unique_lock<std::mutex> lk(mu);
          cv.wait(lk, [&] {
            return static_cast<int>(queue.size()) < queue_capacity || cancelled.load();
          });
          if (cancelled) break;
          queue.push_back(std::move(p));
          cv.notify_all();
        }
      } else if (m.has_predicted_pose()) {
        if (callbacks.on_predicted_pose) {
          PredictedPoseUpdate p;
          p.t_ns = m.predicted_pose().t_ns();
          p.T_world_imu = PoseOf(m.predicted_pose().t_world_imu());
          if (m.predicted_pose().has_t_map_imu())
            p.T_map_imu = PoseOf(m.predicted_pose().t_map_imu());
          callbacks.on_predicted_pose(p);
        }
      } else if (m.has_ended()) {
        std::lock_guard<std::mutex> lk(mu);
        summary = SessionSummary{m.ended().reason(), m.ended().frames_processed(),
                                 m.ended().frames_dropped()};
      }
    }
    grpc::Status st;
    {
      std::lock_guard<std::mutex> lk(write_mu);
      reader_finished = true;
      st = stream->Finish();
    }
    {
      std::lock_guard<std::mutex> lk(mu);
      done = true;
      final_status = FromGrpc(st);
    }
    cv.notify_all();
  }

  /// After a failed write: the server's final status (waits for the reader).
  Status StreamOver() {
    std::unique_lock<std::mutex> lk(mu);
    cv.wait_for(lk, std::chrono::seconds(10), [&] { return done; });
    if (!done)
      return UnavailableError("the stream broke and the server sent no status within 10 s");
    if (!final_status.ok()) return final_status;
    return FailedPreconditionError("the session is over (the server ended the stream)");
  }

  /// Under write_mu. Returns false if the stream is over (then release the
  /// lock and call StreamOver()).
  bool WriteLocked(const pb::ClientMessage& m) {
    if (write_failed || reader_finished) return false;
    if (!stream->Write(m)) {
      write_failed = true;
      return false;
    }
    return true;
  }

  bool FlushImuLocked() {
    if (imu_msg.imu().samples_size() == 0) return true;
    const bool ok = WriteLocked(imu_msg);
    imu_msg.Clear();
    return ok;
  }
};

Session::Session(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Session::~Session() {
  if (!impl_) return;
  if (!done()) Cancel();
  if (impl_->reader.joinable()) {
    if (impl_->reader.get_id() == std::this_thread::get_id()) {
      impl_->reader.detach();  // destroyed from its own callback: the thread ends right after
      (void)impl_.release();   // the reader thread still uses it: leaked by design
      return;
    }
    impl_->reader.join();
  }
}

const SessionInfo& Session::info() const { return impl_->info; }

Status Session::PushImu(const ImuSample& sample) { return PushImu(std::vector<ImuSample>{sample}); }

Status Session::PushImu(const std::vector<ImuSample>& samples) {
  {
    std::lock_guard<std::mutex> lk(impl_->write_mu);
    if (impl_->half_closed) return FailedPreconditionError("PushImu after Close()");
    bool ok = true;
    for (const ImuSample& s : samples) {
      ToProto(s, impl_->imu_msg.mutable_imu()->add_samples());
      if (impl_->imu_msg.imu().samples_size() >= impl_->imu_batch_size)
        ok = impl_->FlushImuLocked();
      if (!ok) break;
    }
    if (ok) return Status::Ok();
  }
  return impl_->StreamOver();
}

Status Session::Flush() {
  {
    std::lock_guard<std::mutex> lk(impl_->write_mu);
    if (impl_->FlushImuLocked()) return Status::Ok();
  }
  return impl_->StreamOver();
}

Status Session::PushFrame(const FrameData& frame) {
  pb::ClientMessage m;
  pb::Frame* f = m.mutable_frame();
  f->set_t_ns(frame.t_ns);
  f->set_encoding(ToProtoEncoding(frame.encoding));
  f->set_width(frame.width);
  f->set_height(frame.height);
  f->set_data(frame.data);
  {
    std::lock_guard<std::mutex> lk(impl_->write_mu);
    if (impl_->half_closed) return FailedPreconditionError("PushFrame after Close()");
    if (impl_->FlushImuLocked() && impl_->WriteLocked(m)) {
      ++impl_->frames;
      return Status::Ok();
    }
  }
  return impl_->StreamOver();
}

Status Session::PushImage(int64_t t_ns, const uint8_t* pixels, int width, int height, int channels,
                          FrameEncoding encoding, int jpeg_quality) {
  if (pixels == nullptr || width <= 0 || height <= 0 || (channels != 1 && channels != 3))
    return InvalidArgumentError(
        "PushImage: need pixels, width/height > 0 and 1 or 3 channels, got " +
        std::to_string(width) + "x" + std::to_string(height) + "x" + std::to_string(channels));
  if (jpeg_quality < 1 || jpeg_quality > 100)
    return InvalidArgumentError("PushImage: jpeg_quality must be in [1, 100], got " +
                                std::to_string(jpeg_quality));
  FrameData f;
  f.t_ns = t_ns;
  f.width = width;
  f.height = height;
  const size_t bytes = static_cast<size_t>(width) * height * channels;
  if (encoding == FrameEncoding::kMono8 || encoding == FrameEncoding::kRgb8) {
    if ((encoding == FrameEncoding::kMono8) != (channels == 1))
      return InvalidArgumentError("PushImage: MONO8 needs 1 channel and RGB8 3 channels");
    f.encoding = encoding;
    f.data.assign(reinterpret_cast<const char*>(pixels), bytes);
    return PushFrame(f);
  }
  cv::Mat img(height, width, channels == 1 ? CV_8UC1 : CV_8UC3, const_cast<uint8_t*>(pixels));
  cv::Mat to_encode = img;
  if (channels == 3) cv::cvtColor(img, to_encode, cv::COLOR_RGB2BGR);  // imencode expects BGR
  std::vector<uchar> buf;
  const bool jpeg = encoding == FrameEncoding::kJpeg;
  std::vector<int> params = jpeg ? std::vector<int>{cv::IMWRITE_JPEG_QUALITY, jpeg_quality}
                                 : std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, 1};
  try {
    if (!cv::imencode(jpeg ? ".jpg" : ".png", to_encode, buf, params))
      return InternalError("PushImage: encoding failed");
  } catch (const cv::Exception& e) {
    return InternalError(std::string("PushImage: encoding failed: ") + e.what());
  }
  f.encoding = encoding;
  f.data.assign(reinterpret_cast<const char*>(buf.data()), buf.size());
  return PushFrame(f);
}

std::optional<PoseUpdate> Session::PopPose(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lk(impl_->mu);
  impl_->cv.wait_for(lk, timeout, [&] { return !impl_->queue.empty() || impl_->done; });
  if (impl_->queue.empty()) return std::nullopt;
  PoseUpdate p = std::move(impl_->queue.front());
  impl_->queue.pop_front();
  impl_->cv.notify_all();
  return p;
}

Status Session::Close(const std::string& reason) {
  {
    std::lock_guard<std::mutex> lk(impl_->write_mu);
    if (!impl_->half_closed && !impl_->write_failed && !impl_->reader_finished) {
      impl_->half_closed = true;
      pb::ClientMessage end;
      end.mutable_end()->set_reason(reason);
      if (impl_->FlushImuLocked() && impl_->WriteLocked(end)) impl_->stream->WritesDone();
    }
  }
  // (From inside a callback the reader cannot be joined; the status then
  // becomes final once the callback returns.)
  if (impl_->reader.joinable() && impl_->reader.get_id() != std::this_thread::get_id())
    impl_->reader.join();
  return final_status();
}

void Session::Cancel() {
  impl_->cancelled = true;
  impl_->ctx.TryCancel();
  impl_->cv.notify_all();
  if (impl_->reader.joinable() && impl_->reader.get_id() != std::this_thread::get_id())
    impl_->reader.join();
}

bool Session::done() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return impl_->done;
}

Status Session::final_status() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return impl_->final_status;
}

std::optional<SessionSummary> Session::summary() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return impl_->summary;
}

int64_t Session::poses_received() const { return impl_->poses.load(); }
int64_t Session::frames_sent() const { return impl_->frames.load(); }

// ---------------------------------------------------------------------------
// Opening
// ---------------------------------------------------------------------------

pb::SessionOpen BuildSessionOpen(const SessionOptions& o) {
  pb::SessionOpen open;
  if (!o.calibration_name.empty()) {
    open.set_calibration_name(o.calibration_name);
  } else if (o.camera) {
    ToProto(*o.camera, open.mutable_calibration()->mutable_camera());
    ToProto(o.imu_noise, open.mutable_calibration()->mutable_imu());
  }
  open.set_map_id(o.map_id);
  if (o.T_map_world) ToProto(*o.T_map_world, open.mutable_t_map_world());
  open.set_initial_state_in_map(o.initial_state_in_map);
  if (o.initial_state) {
    service::InitialStateValue v;
    v.t_ns = o.initial_state->t_ns;
    v.T_world_imu = o.initial_state->T_world_imu;
    v.v_world_imu = o.initial_state->v_world_imu;
    v.bias_gyro = o.initial_state->bias_gyro;
    v.bias_accel = o.initial_state->bias_accel;
    v.sigmas = o.initial_state->sigmas;
    ToProto(v, open.mutable_initial_state());
  }
  open.set_preset(o.preset);
  open.set_estimator_overrides_yaml(o.estimator_overrides_yaml);
  open.mutable_plugins()->set_renderer_plugin(o.renderer_plugin);
  open.mutable_plugins()->set_descriptor_plugin(o.descriptor_plugin);
  open.set_send_predicted_poses(o.send_predicted_poses);
  open.set_lossless(o.lossless);
  open.set_client_name(o.client_name);
  return open;
}

Result<std::unique_ptr<Session>> OpenSessionImpl(Client& client, const std::string& open_bytes,
                                                 const SessionCallbacks& callbacks,
                                                 int imu_batch_size, int receive_queue_capacity) {
  if (imu_batch_size < 1 || imu_batch_size > 10000)
    return InvalidArgumentError("imu_batch_size must be in [1, 10000], got " +
                                std::to_string(imu_batch_size));
  if (receive_queue_capacity < 1)
    return InvalidArgumentError("receive_queue_capacity must be >= 1, got " +
                                std::to_string(receive_queue_capacity));
  auto impl = std::make_unique<Session::Impl>();
  impl->callbacks = callbacks;
  impl->imu_batch_size = imu_batch_size;
  impl->queue_capacity = receive_queue_capacity;
  client.impl_->Prepare(&impl->ctx);
  impl->stream = client.impl_->stub->Localize(&impl->ctx);
  pb::ClientMessage m;
  if (!m.mutable_open()->ParseFromString(open_bytes))
    return InternalError("client: bad SessionOpen bytes");
  const bool wrote = impl->stream->Write(m);
  pb::ServerMessage first;
  if (!wrote || !impl->stream->Read(&first)) {
    Status s = FromGrpc(impl->stream->Finish());
    if (s.ok()) return InternalError("the server ended the stream without a SessionInfo");
    return s;
  }
  if (!first.has_session_info()) {
    impl->ctx.TryCancel();
    impl->stream->Finish();
    return InternalError("protocol error: the server's first message is not a SessionInfo");
  }
  const pb::SessionInfo& i = first.session_info();
  impl->info = SessionInfo{i.session_id(),           i.map_id(),  i.renderer_plugin(),
                           i.descriptor_plugin(),    i.preset(),  i.server_version(),
                           i.frame_queue_capacity(), i.lossless()};
  Session::Impl* raw = impl.get();
  impl->reader = std::thread([raw] { raw->ReaderMain(); });
  return std::unique_ptr<Session>(new Session(std::move(impl)));
}

Result<std::unique_ptr<Session>> Client::OpenSession(const SessionOptions& options,
                                                     SessionCallbacks callbacks) {
  if (options.calibration_name.empty() && !options.camera)
    return InvalidArgumentError("SessionOptions: set camera (+ imu_noise) or calibration_name");
  return OpenSessionImpl(*this, BuildSessionOpen(options).SerializeAsString(), callbacks,
                         options.imu_batch_size, options.receive_queue_capacity);
}

Result<std::unique_ptr<Session>> OpenSession(Client& client, const pb::SessionOpen& open,
                                             SessionCallbacks callbacks, int imu_batch_size,
                                             int receive_queue_capacity) {
  return OpenSessionImpl(client, open.SerializeAsString(), callbacks, imu_batch_size,
                         receive_queue_capacity);
}

Result<std::string> ResolveBearerToken(const std::string& token_flag, const std::string& token_file,
                                       bool tls, std::vector<std::string>* warnings) {
  std::string token;
  if (!token_file.empty()) {
    if (!token_flag.empty())
      return InvalidArgumentError("--token and --token-file exclude each other");
    std::ifstream in(token_file);
    if (!in) return NotFoundError("cannot read the token file " + token_file);
    std::string line;
    while (std::getline(in, line)) {
      const size_t b = line.find_first_not_of(" \t\r");
      if (b == std::string::npos || line[b] == '#') continue;
      const size_t e = line.find_last_not_of(" \t\r");
      token = line.substr(b, e - b + 1);
      break;
    }
    if (token.empty())
      return InvalidArgumentError("the token file " + token_file + " holds no token");
  } else if (!token_flag.empty()) {
    token = token_flag;
    if (warnings)
      warnings->push_back(
          "a token given with --token is visible to other users of this machine (ps); prefer "
          "--token-file or $NERFVINS_TOKEN");
  } else if (const char* env = std::getenv("NERFVINS_TOKEN"); env && *env) {
    token = env;
  }
  if (!token.empty() && !tls && warnings)
    warnings->push_back(
        "sending the bearer token over PLAINTEXT (no --tls): anyone on the path can read it");
  return token;
}

}  // namespace nerfvins::client
