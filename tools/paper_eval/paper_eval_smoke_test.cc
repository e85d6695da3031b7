// Smoke test of nerfvins-paper-eval: the executable on its --smoke
// configuration (ar_table_02 only, 3 s, descriptors orb + akaze, every
// method) in its default world (d455), then the checks that every table,
// figure and results.json exist, hold numbers where the method ran, and that
// a second call resumes (skips every step) and writes the same tables. The
// first call runs two steps at a time (--jobs 2), the resuming one the
// default single step. The --jobs test runs in the clean world.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>

#include "tests/testkit/testkit.h"

namespace {
namespace fs = std::filesystem;

std::string ReadFile(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// Runs a command, returns its exit status and its output (stdout + stderr).
int RunCommand(const std::string& cmd, std::string* output) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) *output += buf;
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// The table row whose first cell starts with `label`.
std::string Row(const std::string& table, const std::string& label) {
  std::istringstream in(table);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("| " + label, 0) == 0) return line;
  }
  return "";
}

const std::regex kAte(R"(\d+\.\d{3} / \d+\.\d{2})");  // "deg / cm"

TEST(PaperEvalSmokeTest, WritesTablesWithNumbersAndResumes) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_02.txt");
  NV_REQUIRE_SHARED(fsrcnn, "models/fsrcnn/FSRCNN_x3.pb");
  const std::string out = nerfvins::testkit::MakeTempDir("paper_eval_smoke");
  const std::string cmd = std::string(NERFVINS_PAPER_EVAL_EXE) + " --smoke --out " + out +
                          " --shared " + nerfvins::testkit::SharedDir() + " --plugin-dir " +
                          nerfvins::testkit::PluginDir();
  std::string log;
  ASSERT_EQ(RunCommand(cmd + " --jobs 2", &log), 0) << log;
  EXPECT_NE(log.find("[ 1/"), std::string::npos) << "a progress line per step\n" << log;
  // The runs whose timings Table III quotes ran alone, the others two at a time.
  EXPECT_NE(log.find("run vio ar_table_02 (alone) ..."), std::string::npos) << log;
  EXPECT_NE(log.find("run async_mesh ar_table_02 (alone) ..."), std::string::npos) << log;
  EXPECT_NE(log.find("run table1_orb ar_table_02 ..."), std::string::npos) << log;

  for (const char* f :
       {"table1.md", "table2.md", "table3.md", "table4.md", "README.md", "results.json",
        "figures/recall.png", "figures/rpe_trans.png", "figures/rpe_rot.png",
        "presets/map_sync.yaml", "presets/table1_orb.yaml"}) {
    EXPECT_TRUE(fs::exists(fs::path(out) / f)) << f;
  }
  const std::string t1 = ReadFile(fs::path(out) / "table1.md");
  const std::string t2 = ReadFile(fs::path(out) / "table2.md");
  const std::string t3 = ReadFile(fs::path(out) / "table3.md");
  const std::string t4 = ReadFile(fs::path(out) / "table4.md");
  for (const char* d : {"orb", "akaze", "orb, bicubic"}) {
    const std::string row = Row(t1, d);
    EXPECT_TRUE(std::regex_search(row, kAte)) << "Table I row " << d << ": " << row;
  }
  for (const char* m :
       {"VIO only (align none)", "VIO only (align posyaw)", "NeRF-VINS, renderer_mesh",
        "Keyframe baseline", "Depth-aided", "Single-shot relocalization"}) {
    const std::string row = Row(t2, m);
    EXPECT_TRUE(std::regex_search(row, kAte)) << "Table II row " << m << ": " << row;
  }
  EXPECT_NE(Row(t2, "NeRF-VINS, renderer_nerf").find("not run: no --nerf-map"), std::string::npos);
  for (const char* s : {"Tracking", "Rendering", "Descriptor extraction", "Local matching",
                        "Update", "Total (VIO thread)"}) {
    const std::string row = Row(t3, s);
    EXPECT_TRUE(std::regex_search(row, std::regex(R"(\d+\.\d\d \(\d+\.\d\d\))")))
        << "Table III " << s << ": " << row;
  }
  EXPECT_NE(t3.find("cores"), std::string::npos);
  const std::string env = Row(t4, "NeRF-VINS, renderer_mesh");
  EXPECT_EQ(
      std::distance(std::sregex_iterator(env.begin(), env.end(), kAte), std::sregex_iterator()), 5)
      << "Table IV: default, whiteboard, table_moved, evening, lamp: " << env;
  EXPECT_NE(t2.find("the d455 world"), std::string::npos) << t2;
  EXPECT_NE(ReadFile(fs::path(out) / "presets" / "map_sync.yaml").find("ar_table_map_d455.yaml"),
            std::string::npos);
  // The d455 sims write the Kalibr files a user has (perturbed) and the truth beside them.
  EXPECT_TRUE(fs::exists(fs::path(out) / "sim" / "ar_table_02" / "truth" / "realism.yaml"));

  // results.json: every number, and the mesh oracle beats VIO without alignment.
  const nlohmann::json r = nlohmann::json::parse(ReadFile(fs::path(out) / "results.json"));
  ASSERT_TRUE(r.contains("runs"));
  const auto& mesh = r["runs"]["mesh"]["ar_table_02"];
  const auto& vio = r["runs"]["vio"]["ar_table_02"];
  ASSERT_TRUE(mesh.contains("eval_none")) << mesh.dump();
  ASSERT_TRUE(vio.contains("eval_none")) << vio.dump();
  EXPECT_GT(mesh["timing"]["map"]["applied"].get<double>(), 0);
  EXPECT_LT(mesh["eval_none"]["ate"]["trans_cm"]["rmse"].get<double>(), 2.0);
  EXPECT_EQ(r["plan"]["realism"], "d455");
  EXPECT_GT(r["reloc"]["ar_table_02"]["evaluated"].get<int>(), 0);
  EXPECT_NE(r.value("commit", ""), "");

  // Resume: nothing is redone, and the report rebuilt from the same step outputs
  // has the same Tables I, II and IV (Table III's caption has the load average).
  std::string log2;
  ASSERT_EQ(RunCommand(cmd, &log2), 0) << log2;
  EXPECT_EQ(log2.find(" ...\n"), std::string::npos) << "a step ran again:\n" << log2;
  EXPECT_NE(log2.find("skipped (outputs exist)"), std::string::npos) << log2;
  EXPECT_EQ(ReadFile(fs::path(out) / "table1.md"), t1);
  EXPECT_EQ(ReadFile(fs::path(out) / "table2.md"), t2);
  EXPECT_EQ(ReadFile(fs::path(out) / "table4.md"), t4);

  // One output folder holds one world: the clean world is refused there.
  std::string log3;
  EXPECT_EQ(RunCommand(cmd + " --realism clean", &log3), 2) << log3;
  EXPECT_NE(log3.find("holds the step outputs of the 'd455' world"), std::string::npos) << log3;
}

// --jobs changes only what runs beside what: with synchronous map updates the
// trajectories are the same, byte for byte, as a single-step call's (the
// asynchronous run is left out: its updates depend on timing).
TEST(PaperEvalSmokeTest, JobsDoNotChangeTrajectories) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_02.txt");
  NV_REQUIRE_SHARED(fsrcnn, "models/fsrcnn/FSRCNN_x3.pb");
  const std::string base = std::string(NERFVINS_PAPER_EVAL_EXE) +
                           " --smoke --realism clean --descriptors orb --shared " +
                           nerfvins::testkit::SharedDir() + " --plugin-dir " +
                           nerfvins::testkit::PluginDir();
  const std::string one = nerfvins::testkit::MakeTempDir("paper_eval_jobs1");
  const std::string two = nerfvins::testkit::MakeTempDir("paper_eval_jobs2");
  std::string log1, log2;
  ASSERT_EQ(RunCommand(base + " --jobs 1 --out " + one, &log1), 0) << log1;
  ASSERT_EQ(RunCommand(base + " --jobs 2 --out " + two, &log2), 0) << log2;
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(fs::path(one) / "runs")) {
    if (e.path().extension() != ".txt" || e.path().parent_path().filename() == "async_mesh")
      continue;
    const fs::path other = fs::path(two) / fs::relative(e.path(), one);
    ASSERT_TRUE(fs::exists(other)) << other;
    const std::string a = ReadFile(e.path()), b = ReadFile(other);
    EXPECT_FALSE(a.empty()) << e.path();
    EXPECT_TRUE(a == b) << e.path() << " differs between --jobs 1 and --jobs 2";
    ++compared;
  }
  EXPECT_GE(compared, 8) << "vio, mesh, keyframe, depth, table1_orb and the Table IV runs";
}

TEST(PaperEvalSmokeTest, RejectsBadJobs) {
  const std::string out = nerfvins::testkit::MakeTempDir("paper_eval_badjobs");
  std::string log;
  const int rc =
      RunCommand(std::string(NERFVINS_PAPER_EVAL_EXE) + " --smoke --jobs 0 --out " + out, &log);
  EXPECT_EQ(rc, 2) << log;
  EXPECT_NE(log.find("--jobs must be in [1, 64], got 0"), std::string::npos) << log;
}

TEST(PaperEvalSmokeTest, ClearErrorForMissingSharedData) {
  const std::string out = nerfvins::testkit::MakeTempDir("paper_eval_noshared");
  std::string log;
  const int rc = RunCommand(std::string(NERFVINS_PAPER_EVAL_EXE) + " --smoke --out " + out +
                                " --shared " + out + "/nonexistent",
                            &log);
  EXPECT_EQ(rc, 2) << log;
  EXPECT_NE(log.find("shared data folder was not found"), std::string::npos) << log;
}

}  // namespace
