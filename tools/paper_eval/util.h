// Small helpers shared by the paper evaluation's steps (paper_eval.cc) and its
// report (report.cc): the output layout, the machine and commit, text and JSON
// files, number formatting.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "nerfvins/sdk/status.h"

namespace nerfvins::bench {

/// The sequence that Table IV simulates with the changed scenes.
inline constexpr const char* kEnvSequence = "ar_table_02";

/// The method (runs/<method>/) and preset key of Table I's bicubic row: ORB on
/// the 1/3 render upscaled bicubically, against the FSRCNN rows.
inline constexpr const char* kTable1Bicubic = "table1_orb_bicubic";

/// The simulated dataset `name` under the output folder: OUT/sim/<name>.
inline std::filesystem::path SimDatasetDir(const std::filesystem::path& out,
                                           const std::string& name) {
  return out / "sim" / name;
}

/// /proc/loadavg's three averages ("unknown" when unreadable).
std::string ReadLoadAvg();

struct MachineInfo {
  std::string arch = "unknown", cpu = "unknown", kernel = "unknown";
  unsigned cores = 0;
};
/// uname, the CPU model of /proc/cpuinfo and std::thread::hardware_concurrency.
MachineInfo GetMachine();

/// HEAD of the git checkout at `source_dir` ("unknown" when there is none);
/// *dirty is set when tracked files have uncommitted changes.
std::string GitCommit(const std::string& source_dir, bool* dirty);

Status WriteText(const std::filesystem::path& path, const std::string& text);
Result<nlohmann::json> ReadJson(const std::filesystem::path& path);

/// `v` with `digits` decimals; "n/a" when not finite.
std::string Fixed(double v, int digits);
/// "2024-01-31 12:00:00 UTC".
std::string UtcNow();

}  // namespace nerfvins::bench
