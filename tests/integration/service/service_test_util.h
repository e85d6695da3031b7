// Helpers of the service integration tests: an in-process server on a free
// loopback port, raw Localize streams, a subprocess runner for the real
// binaries, and self-signed certificates made with openssl.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "nerfvins/v1/localization.grpc.pb.h"
#include "server/service/server.h"
#include "server/service/server_options.h"
#include "server/service/testing/synthetic_stream.h"
#include "tests/integration/service/process_util.h"

namespace nerfvins::service::testing {

namespace pb = ::nerfvins::v1;

/// Options for tests: port 0 on 127.0.0.1, no plugin search outside the
/// build tree, short shutdown deadline.
ServerOptions TestServerOptions();

/// A started in-process server.
struct TestServer {
  std::unique_ptr<LocalizationServer> server;
  std::string address;  ///< 127.0.0.1:<port>
};
/// Starts a server (fails the test on error).
TestServer StartTestServer(const ServerOptions& options);
/// The same, returning the error instead.
Result<TestServer> TryStartTestServer(const ServerOptions& options);

std::unique_ptr<pb::Localization::Stub> MakeStub(const std::string& address);

/// One raw Localize stream with a reader thread that records what arrives.
class RawStream {
 public:
  RawStream(pb::Localization::Stub* stub, const std::string& token = "");
  ~RawStream();
  bool Write(const pb::ClientMessage& m);
  bool WriteOpen(const pb::SessionOpen& open);
  void WritesDone();
  /// Waits for the stream to end and returns its status.
  grpc::Status Finish();
  /// Waits until at least `n` poses arrived or the stream ended (false on timeout).
  bool WaitPoses(int n, std::chrono::milliseconds timeout);
  bool WaitSessionInfo(std::chrono::milliseconds timeout);
  int poses() const;
  bool ended() const;
  std::string session_id() const;
  std::vector<pb::ServerMessage> messages() const;
  void Cancel() { ctx_.TryCancel(); }
  grpc::ClientContext& context() { return ctx_; }

 private:
  void ReaderMain();
  grpc::ClientContext ctx_;
  std::unique_ptr<grpc::ClientReaderWriter<pb::ClientMessage, pb::ServerMessage>> stream_;
  std::thread reader_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<pb::ServerMessage> messages_;
  int poses_ = 0;
  bool ended_ = false;
  bool finished_ = false;
  grpc::Status status_;
};

/// Sends the whole stream (open, data, end) on a RawStream.
void SendAll(RawStream& s, const SyntheticStream& data, const pb::SessionOpen& open);

/// GetStatus (fails the test on error).
pb::GetStatusResponse GetStatus(pb::Localization::Stub* stub, const std::string& token = "");

}  // namespace nerfvins::service::testing
