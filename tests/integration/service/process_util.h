// Process and file helpers of the service tests (no server code linked):
// polling, a subprocess runner for the real binaries, openssl certificates.
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace nerfvins::service::testing {

/// Polls `pred` every 10 ms until true or the timeout; returns the final value.
bool WaitFor(const std::function<bool()>& pred, std::chrono::milliseconds timeout);

/// A child process (fork + exec) with stdout+stderr to a file.
class Subprocess {
 public:
  Subprocess(const std::string& exe, const std::vector<std::string>& args,
             const std::string& log_path);
  ~Subprocess();  ///< SIGKILL if still running
  int pid() const { return pid_; }
  void Signal(int sig);
  /// Exit code (>= 0), 128 + signal when killed, -1 on timeout.
  int Wait(std::chrono::milliseconds timeout);
  std::string Log() const;

 private:
  int pid_ = -1;
  std::string log_path_;
  int exit_code_ = -2;
};

/// Runs a command to completion; returns the exit code, output in *out.
int RunCommand(const std::string& exe, const std::vector<std::string>& args, std::string* out,
               std::chrono::milliseconds timeout = std::chrono::milliseconds(30000));

/// Writes a self-signed certificate for CN=localhost / IP 127.0.0.1 into
/// dir/<name>.crt + dir/<name>.key with openssl (false if openssl fails).
bool MakeSelfSignedCert(const std::string& dir, const std::string& name, std::string* log);

std::string ReadFileText(const std::string& path);

}  // namespace nerfvins::service::testing
