#include "tests/integration/service/service_test_util.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "server/service/session_factory.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::service::testing {

ServerOptions TestServerOptions() {
  ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.plugins.host.use_env_path = false;
  o.plugins.host.search_dirs = {nerfvins::testkit::PluginDir()};
  o.plugins.default_descriptor = "";
  o.shutdown_deadline_s = 2.0;
  o.log_level = "warn";
  return o;
}

Result<TestServer> TryStartTestServer(const ServerOptions& options) {
  NV_ASSIGN_OR_RETURN(std::shared_ptr<const ServerResources> res, PrepareServerResources(options));
  NV_ASSIGN_OR_RETURN(std::unique_ptr<LocalizationServer> srv, LocalizationServer::Start(res));
  TestServer t;
  t.address = "127.0.0.1:" + std::to_string(srv->port());
  t.server = std::move(srv);
  return t;
}

TestServer StartTestServer(const ServerOptions& options) {
  Result<TestServer> t = TryStartTestServer(options);
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  if (!t.ok()) return TestServer();
  return std::move(*t);
}

std::unique_ptr<pb::Localization::Stub> MakeStub(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  // Separate connections per stub, so a test's streams do not share HTTP/2 flow control.
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return pb::Localization::NewStub(
      grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
}

// ---- RawStream ----------------------------------------------------------------

RawStream::RawStream(pb::Localization::Stub* stub, const std::string& token) {
  if (!token.empty()) ctx_.AddMetadata("authorization", "Bearer " + token);
  stream_ = stub->Localize(&ctx_);
  reader_ = std::thread(&RawStream::ReaderMain, this);
}

RawStream::~RawStream() {
  ctx_.TryCancel();
  Finish();
}

void RawStream::ReaderMain() {
  pb::ServerMessage m;
  while (stream_->Read(&m)) {
    std::lock_guard<std::mutex> lk(mu_);
    if (m.has_pose()) ++poses_;
    messages_.push_back(m);
    cv_.notify_all();
  }
  std::lock_guard<std::mutex> lk(mu_);
  ended_ = true;
  cv_.notify_all();
}

bool RawStream::Write(const pb::ClientMessage& m) { return stream_->Write(m); }

bool RawStream::WriteOpen(const pb::SessionOpen& open) {
  pb::ClientMessage m;
  *m.mutable_open() = open;
  return Write(m);
}

void RawStream::WritesDone() { stream_->WritesDone(); }

grpc::Status RawStream::Finish() {
  if (reader_.joinable()) reader_.join();
  std::lock_guard<std::mutex> lk(mu_);
  if (!finished_) {
    status_ = stream_->Finish();
    finished_ = true;
  }
  return status_;
}

bool RawStream::WaitPoses(int n, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lk(mu_);
  return cv_.wait_for(lk, timeout, [&] { return poses_ >= n || ended_; }) && poses_ >= n;
}

bool RawStream::WaitSessionInfo(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lk(mu_);
  cv_.wait_for(lk, timeout, [&] { return !messages_.empty() || ended_; });
  return !messages_.empty() && messages_[0].has_session_info();
}

int RawStream::poses() const {
  std::lock_guard<std::mutex> lk(mu_);
  return poses_;
}

bool RawStream::ended() const {
  std::lock_guard<std::mutex> lk(mu_);
  return ended_;
}

std::string RawStream::session_id() const {
  std::lock_guard<std::mutex> lk(mu_);
  return !messages_.empty() && messages_[0].has_session_info()
             ? messages_[0].session_info().session_id()
             : "";
}

std::vector<pb::ServerMessage> RawStream::messages() const {
  std::lock_guard<std::mutex> lk(mu_);
  return messages_;
}

void SendAll(RawStream& s, const SyntheticStream& data, const pb::SessionOpen& open) {
  ASSERT_TRUE(s.WriteOpen(open));
  for (const pb::ClientMessage& m : MakeDataMessages(data))
    if (!s.Write(m)) return;
  pb::ClientMessage end;
  end.mutable_end()->set_reason("test done");
  s.Write(end);
  s.WritesDone();
}

pb::GetStatusResponse GetStatus(pb::Localization::Stub* stub, const std::string& token) {
  grpc::ClientContext ctx;
  if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  pb::GetStatusResponse r;
  grpc::Status s = stub->GetStatus(&ctx, pb::GetStatusRequest(), &r);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return r;
}

}  // namespace nerfvins::service::testing
