#include "tools/paper_eval/util.h"

#include <sys/utsname.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <thread>

namespace nerfvins::bench {
namespace fs = std::filesystem;
using nlohmann::json;

std::string ReadLoadAvg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  if (!(f >> a >> b >> c)) return "unknown";
  return a + " " + b + " " + c;
}

MachineInfo GetMachine() {
  MachineInfo m;
  struct utsname u;
  if (uname(&u) == 0) {
    m.arch = u.machine;
    m.kernel = std::string(u.sysname) + " " + u.release;
  }
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line)) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string key = line.substr(0, colon);
    key.erase(key.find_last_not_of(" \t") + 1);
    if (key == "model name" || key == "Model" || key == "Hardware") {
      std::string v = line.substr(colon + 1);
      v.erase(0, v.find_first_not_of(" \t"));
      if (!v.empty()) {
        m.cpu = v;
        if (key == "model name") break;
      }
    }
  }
  m.cores = std::thread::hardware_concurrency();
  return m;
}

namespace {

std::string Shell(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[256];
  while (fgets(buf, sizeof buf, p)) out += buf;
  pclose(p);
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

}  // namespace

std::string GitCommit(const std::string& source_dir, bool* dirty) {
  *dirty = false;
  if (source_dir.empty() || !fs::exists(fs::path(source_dir) / ".git")) return "unknown";
  const std::string q = "'" + source_dir + "'";
  std::string head = Shell("git -C " + q + " rev-parse HEAD 2>/dev/null");
  if (head.size() != 40) return "unknown";
  *dirty = !Shell("git -C " + q + " status --porcelain --untracked-files=no 2>/dev/null").empty();
  return head;
}

Status WriteText(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  if (!f) return InvalidArgumentError(path.string() + ": cannot open for writing");
  f << text;
  if (!f) return DataLossError(path.string() + ": write failed");
  return Status::Ok();
}

Result<json> ReadJson(const fs::path& path) {
  std::ifstream f(path);
  if (!f) return NotFoundError(path.string() + ": cannot open");
  try {
    return json::parse(f);
  } catch (const std::exception& e) {
    return DataLossError(path.string() + ": not valid JSON: " + e.what());
  }
}

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "n/a";
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << v;
  return os.str();
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&t));
  return buf;
}

}  // namespace nerfvins::bench
