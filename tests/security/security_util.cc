#include "tests/security/security_util.h"

#include <signal.h>
#include <unistd.h>
#include <zlib.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/testkit/testkit.h"

namespace nerfvins::security {

using service::testing::MakeDataMessages;
using service::testing::MakeOpen;
using service::testing::ReadFileText;
using service::testing::Subprocess;
using service::testing::WaitFor;
using std::chrono::milliseconds;

std::string ServerExe() {
  if (const char* e = std::getenv("NV_SECURITY_SERVER_EXE"); e && *e) return e;
  return testkit::BinDir() + "/nerfvins-server";
}

bool Legacy() {
  const char* e = std::getenv("NV_SECURITY_LEGACY_CONFIG");
  return e && std::string(e) == "1";
}

std::string BaseConfig(const std::string& extra, const std::string& legacy_extra) {
  const std::string& more = Legacy() ? legacy_extra : extra;
  // (A key given twice would be read once: the defaults only where `more` has none.)
  std::string yaml =
      "log_level: info\n"
      "plugins: {use_env_path: false, use_default_dir: false, search_dirs: [\"" +
      testkit::PluginDir() + "\"], default_descriptor: \"\"}\n";
  if (more.find("max_sessions:") == std::string::npos) yaml += "max_sessions: 16\n";
  if (more.find("shutdown_deadline_s:") == std::string::npos) yaml += "shutdown_deadline_s: 3\n";
  return yaml + more;
}

ServerProcess::ServerProcess(const std::string& dir, const std::string& yaml,
                             std::vector<std::string> extra_args) {
  const std::string cfg = dir + "/server.yaml";
  std::ofstream(cfg) << yaml;
  const std::string port_file = dir + "/port.txt";
  std::filesystem::remove(port_file);
  std::vector<std::string> args = {"--config",    cfg,           "--listen",
                                   "127.0.0.1:0", "--port-file", port_file};
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  proc_ = std::make_unique<Subprocess>(ServerExe(), args, dir + "/server.log");
  const bool up = WaitFor(
      [&] { return std::filesystem::exists(port_file) || proc_->Wait(milliseconds(0)) >= 0; },
      milliseconds(30000));
  if (up && std::filesystem::exists(port_file))
    address_ = "127.0.0.1:" + std::to_string(std::stoi(ReadFileText(port_file)));
}

ServerProcess::~ServerProcess() {
  if (proc_ && proc_->Wait(milliseconds(0)) < 0) {
    proc_->Signal(SIGTERM);
    if (proc_->Wait(milliseconds(10000)) < 0) proc_->Signal(SIGKILL);
  }
}

bool ServerProcess::Alive() {
  if (proc_->Wait(milliseconds(0)) >= 0) return false;
  const std::string stat = ReadFileText("/proc/" + std::to_string(pid()) + "/stat");
  const size_t close = stat.rfind(')');
  return close != std::string::npos && close + 2 < stat.size() && stat[close + 2] != 'Z';
}

namespace {
long StatusKb(int pid, const std::string& key) {
  std::istringstream in(ReadFileText("/proc/" + std::to_string(pid) + "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key + ":", 0) == 0) return std::stol(line.substr(key.size() + 1));
  }
  return -1;
}
}  // namespace

long ServerProcess::PeakRssKb() const { return StatusKb(proc_->pid(), "VmHWM"); }
long ServerProcess::RssKb() const { return StatusKb(proc_->pid(), "VmRSS"); }

double ServerProcess::CpuSeconds() const {
  const std::string stat = ReadFileText("/proc/" + std::to_string(proc_->pid()) + "/stat");
  const size_t close = stat.rfind(')');
  if (close == std::string::npos) return -1;
  std::istringstream in(stat.substr(close + 2));
  std::string field;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && in >> field; ++i) {
    if (i == 14) utime = std::stod(field);
    if (i == 15) stime = std::stod(field);
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

std::shared_ptr<grpc::Channel> Channel(const std::string& address,
                                       const grpc::ChannelArguments& base) {
  grpc::ChannelArguments args = base;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // a connection of its own
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

std::unique_ptr<pb::Localization::Stub> Stub(const std::string& address) {
  return pb::Localization::NewStub(Channel(address));
}

const service::testing::SyntheticStream& SmallStream() {
  static const service::testing::SyntheticStream s = [] {
    service::testing::SyntheticStreamOptions o;
    o.width = 160;
    o.height = 120;
    o.duration_s = 4.0;
    return service::testing::MakeSyntheticStream(o);
  }();
  return s;
}

// ---- SideSession -----------------------------------------------------------

SideSession::SideSession(const std::string& address, const std::string& token)
    : address_(address), token_(token) {
  thread_ = std::thread(&SideSession::Run, this);
}

SideSession::~SideSession() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void SideSession::Run() {
  auto stub = Stub(address_);
  grpc::ClientContext ctx;
  if (!token_.empty()) ctx.AddMetadata("authorization", "Bearer " + token_);
  auto stream = stub->Localize(&ctx);
  std::thread reader([&] {
    pb::ServerMessage m;
    while (stream->Read(&m)) {
      if (m.has_pose()) ++poses_;
    }
  });
  const service::testing::SyntheticStream& s = SmallStream();
  pb::ClientMessage open;
  *open.mutable_open() = MakeOpen(s);
  open.mutable_open()->set_lossless(true);
  open.mutable_open()->set_client_name("side session");
  bool ok = stream->Write(open);
  // The sequence once, paced (25 ms per frame); then it keeps going past the
  // end of the sequence with fresh stamps until stopped (IMU continuing).
  const std::vector<pb::ClientMessage> msgs = MakeDataMessages(s);
  const int64_t period = s.imu.back().t_ns - s.imu.front().t_ns + 5'000'000;
  for (int rep = 0; ok && !(stop_ && rep > 0); ++rep) {
    for (const pb::ClientMessage& m0 : msgs) {
      pb::ClientMessage m = m0;
      if (m.has_imu()) {
        for (auto& x : *m.mutable_imu()->mutable_samples()) x.set_t_ns(x.t_ns() + rep * period);
      } else if (m.has_frame()) {
        m.mutable_frame()->set_t_ns(m.frame().t_ns() + rep * period);
        std::this_thread::sleep_for(milliseconds(25));
      }
      if (!stream->Write(m)) {
        ok = false;
        break;
      }
      if (m.has_frame()) ++frames_sent_;
    }
  }
  pb::ClientMessage end;
  end.mutable_end()->set_reason("side session done");
  if (ok) stream->Write(end);
  stream->WritesDone();
  reader.join();
  status_ = stream->Finish();
  if (!ok) error_ = "a write failed; ";
}

std::string SideSession::Finish() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  std::string e = error_;
  if (!status_.ok())
    e +=
        "ended with " + std::to_string(status_.error_code()) + " " + status_.error_message() + "; ";
  if (poses_ != frames_sent_)
    e += std::to_string(poses_) + " poses for " + std::to_string(frames_sent_) + " frames; ";
  if (frames_sent_ == 0) e += "no frame sent; ";
  return e;
}

// ---- Probe -------------------------------------------------------------------

Probe::Probe(pb::Localization::Stub* stub, const std::string& token) {
  if (!token.empty()) ctx_.AddMetadata("authorization", "Bearer " + token);
  stream_ = stub->Localize(&ctx_);
  reader_ = std::thread([this] {
    pb::ServerMessage m;
    while (stream_->Read(&m)) {
      if (m.has_session_info()) info_ = true;
      if (m.has_pose()) ++poses_;
    }
    ended_ = true;
  });
}

Probe::~Probe() {
  ctx_.TryCancel();
  if (reader_.joinable()) reader_.join();
  if (!finished_) stream_->Finish();
}

bool Probe::Open(const pb::SessionOpen& open) {
  pb::ClientMessage m;
  *m.mutable_open() = open;
  return Write(m);
}

grpc::Status Probe::Finish(std::chrono::milliseconds timeout) {
  stream_->WritesDone();
  if (!WaitFor([&] { return ended_.load(); }, timeout)) ctx_.TryCancel();
  if (reader_.joinable()) reader_.join();
  if (!finished_) {
    status_ = stream_->Finish();
    finished_ = true;
  }
  return status_;
}

bool Probe::WaitEnded(std::chrono::milliseconds timeout) {
  return WaitFor([&] { return ended_.load(); }, timeout);
}

bool Probe::WaitSessionInfo(std::chrono::milliseconds timeout) {
  return WaitFor([&] { return info_.load() || ended_.load(); }, timeout) && info_;
}

grpc::Status OpenAndFinish(const std::string& address, const pb::SessionOpen& open,
                           const std::string& token) {
  auto stub = Stub(address);
  Probe p(stub.get(), token);
  p.Open(open);
  // Should the open pass, its data follows (a session that then misbehaves).
  for (const pb::ClientMessage& m : MakeDataMessages(SmallStream()))
    if (p.ended() || !p.Write(m)) break;
  return p.Finish();
}

grpc::Status SendFrameAfterImu(const std::string& address, const pb::Frame& frame,
                               const pb::SessionOpen* open, const std::string& token) {
  auto stub = Stub(address);
  Probe p(stub.get(), token);
  const service::testing::SyntheticStream& s = SmallStream();
  p.Open(open ? *open : MakeOpen(s));
  if (!p.WaitSessionInfo(milliseconds(10000))) return p.Finish();
  for (const pb::ClientMessage& m : MakeDataMessages(s)) {
    if (m.has_frame()) break;
    p.Write(m);
  }
  pb::ClientMessage f;
  *f.mutable_frame() = frame;
  p.Write(f);
  return p.Finish();
}

std::string PngBomb(int side, int bit_depth) {
  auto be32 = [](std::string* out, uint32_t v) {
    for (int k = 3; k >= 0; --k) out->push_back(static_cast<char>((v >> (8 * k)) & 0xff));
  };
  auto chunk = [&](std::string* out, const char* type, const std::string& data) {
    be32(out, static_cast<uint32_t>(data.size()));
    std::string td = std::string(type, 4) + data;
    out->append(td);
    be32(out, static_cast<uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(td.data()),
                                          static_cast<uInt>(td.size()))));
  };
  std::string png("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  be32(&ihdr, static_cast<uint32_t>(side));
  be32(&ihdr, static_cast<uint32_t>(side));
  ihdr += static_cast<char>(bit_depth);
  ihdr += std::string("\0\0\0\0", 4);  // grey, deflate, no filter, no interlace
  chunk(&png, "IHDR", ihdr);
  // The rows: a filter byte and side * bit_depth / 8 zero bytes each.
  z_stream z{};
  deflateInit(&z, 9);
  const std::string row(1 + static_cast<size_t>(side) * bit_depth / 8, '\0');
  std::string idat;
  std::vector<unsigned char> buf(1 << 16);
  for (int y = 0; y <= side; ++y) {
    const bool last = y == side;
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(row.data()));
    z.avail_in = last ? 0 : static_cast<uInt>(row.size());
    do {
      z.next_out = buf.data();
      z.avail_out = static_cast<uInt>(buf.size());
      deflate(&z, last ? Z_FINISH : Z_NO_FLUSH);
      idat.append(reinterpret_cast<char*>(buf.data()), buf.size() - z.avail_out);
    } while (z.avail_out == 0);
  }
  deflateEnd(&z);
  chunk(&png, "IDAT", idat);
  chunk(&png, "IEND", "");
  return png;
}

int CountLines(const std::string& text, const std::string& needle) {
  std::istringstream in(text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) n += line.find(needle) != std::string::npos;
  return n;
}

}  // namespace nerfvins::security
