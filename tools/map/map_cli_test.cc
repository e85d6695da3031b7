// Runs the built nerfvins-map binary: --help everywhere, clear errors with a
// non-zero exit, and build -> render -> info on a tiny dataset.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "nerfvins/sdk/map_folder.h"
#include "tests/testkit/testkit.h"
#include "tools/map/test_dataset.h"

namespace nerfvins::map {
namespace {

struct CliRun {
  int rc = -1;
  std::string out, err;
};

std::string ReadAll(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

CliRun RunCli(const std::string& args) {
  static int n = 0;
  const std::string dir = testkit::MakeTempDir("map_cli_run" + std::to_string(n++));
  const std::string out = dir + "/stdout.txt", err = dir + "/stderr.txt";
  const std::string cmd =
      std::string("'") + NERFVINS_MAP_EXE + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadAll(out);
  r.err = ReadAll(err);
  return r;
}

TEST(MapCli, HelpEverywhere) {
  CliRun top = RunCli("--help");
  EXPECT_EQ(top.rc, 0);
  for (const char* s : {"build", "render", "info"}) EXPECT_NE(top.out.find(s), std::string::npos);
  CliRun b = RunCli("build --help");
  EXPECT_EQ(b.rc, 0);
  for (const char* opt : {"--dataset", "--renderer", "--out", "--config", "--poses",
                          "--target-count", "--min-translation", "--min-rotation", "--resolution",
                          "--scale", "--plugin-path", "--calib", "--force"})
    EXPECT_NE(b.out.find(opt), std::string::npos) << opt;
  CliRun r = RunCli("render --help");
  EXPECT_EQ(r.rc, 0);
  for (const char* opt : {"--map", "--pose", "--out", "--depth-out", "--width", "--height"})
    EXPECT_NE(r.out.find(opt), std::string::npos) << opt;
  CliRun i = RunCli("info --help");
  EXPECT_EQ(i.rc, 0);
  EXPECT_NE(i.out.find("--map"), std::string::npos);
  CliRun none = RunCli("");
  EXPECT_NE(none.rc, 0) << "a subcommand is required";
}

TEST(MapCli, BuildRenderInfoAndErrors) {
  const std::string dataset = testkit::MakeTempDir("map_cli_dataset");
  testing::TinyDatasetOptions to;
  to.frames = 30;
  ASSERT_TRUE(testing::WriteTinyDataset(dataset, to).ok());
  const std::string work = testkit::MakeTempDir("map_cli_work");
  const std::string plugins = " --plugin-path '" + testkit::PluginDir() + "'";

  CliRun missing =
      RunCli("build --dataset /nonexistent/ds --renderer keyframe --out '" + work + "/m0'");
  EXPECT_EQ(missing.rc, 1);
  EXPECT_NE(missing.err.find("/nonexistent/ds"), std::string::npos) << missing.err;

  CliRun unknown = RunCli("build --dataset '" + dataset + "' --renderer splat --out '" + work +
                          "/m1'" + plugins);
  EXPECT_EQ(unknown.rc, 1);
  EXPECT_NE(unknown.err.find("unknown renderer 'splat'"), std::string::npos) << unknown.err;
  EXPECT_NE(unknown.err.find("available renderers:"), std::string::npos) << unknown.err;
  EXPECT_NE(unknown.err.find("keyframe"), std::string::npos) << unknown.err;

  CliRun badres = RunCli("build --dataset '" + dataset + "' --renderer keyframe --out '" + work +
                         "/m2' --resolution 64by48" + plugins);
  EXPECT_EQ(badres.rc, 1);
  EXPECT_NE(badres.err.find("WxH"), std::string::npos) << badres.err;

  const std::string map = work + "/map";
  CliRun build = RunCli("build --dataset '" + dataset + "' --renderer keyframe --out '" + map +
                        "' --target-count 10 --resolution 64x48 --name cli_map" + plugins);
  ASSERT_EQ(build.rc, 0) << build.err;
  EXPECT_NE(build.out.find("keyframes:"), std::string::npos) << build.out;
  EXPECT_NE(build.err.find("[nerfvins-map]"), std::string::npos) << "progress on stderr";

  auto t = ReadTransformsJson(map + "/transforms.json");
  ASSERT_TRUE(t.ok());
  ASSERT_GE(t->frames.size(), 2u);
  const SE3d& T = t->frames[1].T_map_cam;
  std::ostringstream pose;
  pose.precision(17);
  pose << T.p().x() << " " << T.p().y() << " " << T.p().z() << " " << T.q().x() << " " << T.q().y()
       << " " << T.q().z() << " " << T.q().w();
  CliRun render = RunCli("render --map '" + map + "' --pose '" + pose.str() + "' --out '" + work +
                         "/view.png'" + plugins);
  ASSERT_EQ(render.rc, 0) << render.err;
  EXPECT_NE(render.out.find("T_map_rendered"), std::string::npos);
  const cv::Mat view = cv::imread(work + "/view.png", cv::IMREAD_COLOR);
  const cv::Mat kf = cv::imread(map + "/" + t->frames[1].file_path, cv::IMREAD_COLOR);
  ASSERT_FALSE(view.empty());
  EXPECT_EQ(cv::norm(view, kf, cv::NORM_INF), 0.0);

  CliRun badpose =
      RunCli("render --map '" + map + "' --pose '1 2 3' --out '" + work + "/x.png'" + plugins);
  EXPECT_EQ(badpose.rc, 1);
  EXPECT_NE(badpose.err.find("7 numbers"), std::string::npos) << badpose.err;
  CliRun nodepth = RunCli("render --map '" + map + "' --pose '" + pose.str() + "' --out '" + work +
                          "/y.png' --depth-out '" + work + "/d.png'" + plugins);
  EXPECT_EQ(nodepth.rc, 1);
  EXPECT_NE(nodepth.err.find("no depth"), std::string::npos) << nodepth.err;

  CliRun info = RunCli("info --map '" + map + "'");
  ASSERT_EQ(info.rc, 0) << info.err;
  EXPECT_NE(info.out.find("name:         cli_map"), std::string::npos) << info.out;
  EXPECT_NE(info.out.find("keyframes:    " + std::to_string(t->frames.size())), std::string::npos)
      << info.out;
  CliRun noinfo = RunCli("info --map '" + work + "'");
  EXPECT_EQ(noinfo.rc, 1);
  EXPECT_NE(noinfo.err.find("no map.yaml"), std::string::npos);

  CliRun exists =
      RunCli("build --dataset '" + dataset + "' --renderer keyframe --out '" + map + "'" + plugins);
  EXPECT_EQ(exists.rc, 1);
  EXPECT_NE(exists.err.find("--force"), std::string::npos) << exists.err;
}

}  // namespace
}  // namespace nerfvins::map
