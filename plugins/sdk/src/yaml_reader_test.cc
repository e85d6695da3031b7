#include "nerfvins/sdk/yaml_reader.h"

#include <gtest/gtest.h>

namespace nerfvins {
namespace {

struct Opts {
  int num_features = 200;
  double threshold = 1.5;
  std::string mode = "fast";
  bool enabled = false;
  std::vector<double> v;
};

Status Load(const std::string& text, Opts* o) {
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseString(text, "<test>"));
  YamlReader r(root, "tracker");
  NV_RETURN_IF_ERROR(r.Get("num_features", &o->num_features));
  NV_RETURN_IF_ERROR(r.Get("threshold", &o->threshold));
  NV_RETURN_IF_ERROR(r.Get("mode", &o->mode));
  YamlReader sub;
  NV_RETURN_IF_ERROR(r.Child("extra", &sub));
  NV_RETURN_IF_ERROR(sub.Get("enabled", &o->enabled));
  NV_RETURN_IF_ERROR(sub.Get("v", &o->v));
  NV_RETURN_IF_ERROR(sub.Finish());
  return r.Finish();
}

TEST(YamlReader, ReadsKeysAndKeepsDefaults) {
  Opts o;
  ASSERT_TRUE(Load("num_features: 150\nextra: {enabled: true, v: [1, 2.5]}\n", &o).ok());
  EXPECT_EQ(o.num_features, 150);
  EXPECT_DOUBLE_EQ(o.threshold, 1.5);
  EXPECT_EQ(o.mode, "fast");
  EXPECT_TRUE(o.enabled);
  ASSERT_EQ(o.v.size(), 2u);
  EXPECT_DOUBLE_EQ(o.v[1], 2.5);
  Opts empty;
  EXPECT_TRUE(Load("", &empty).ok());
}

TEST(YamlReader, UnknownKeyNamesPathAndSuggests) {
  Opts o;
  const Status s = Load("num_feature: 10\n", &o);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "tracker.num_feature: unknown key (did you mean 'num_features'?)");
  const Status nested = Load("extra: {enabld: true}\n", &o);
  EXPECT_EQ(nested.message(), "tracker.extra.enabld: unknown key (did you mean 'enabled'?)");
}

TEST(YamlReader, WrongTypesNamePath) {
  Opts o;
  Status s = Load("num_features: many\n", &o);
  EXPECT_EQ(s.message(), "tracker.num_features: expected an integer, found 'many'");
  s = Load("threshold: [1]\n", &o);
  EXPECT_EQ(s.message(), "tracker.threshold: expected a number, found a list");
  s = Load("extra: {v: [1, x]}\n", &o);
  EXPECT_EQ(s.message(), "tracker.extra.v[1]: expected a number, found 'x'");
  s = Load("threshold: .nan\n", &o);
  EXPECT_NE(s.message().find("must be finite"), std::string::npos);
  s = Load("- 1\n- 2\n", &o);
  EXPECT_EQ(s.message(), "tracker: expected a mapping, found a list");
}

TEST(YamlReader, ParseErrorsNameOriginAndLine) {
  auto r = YamlReader::ParseString("a: 1\nb: [1, 2\n", "cfg.yaml");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("cfg.yaml:"), std::string::npos);
  EXPECT_EQ(YamlReader::ParseFile("/nonexistent/x.yaml").status().code(), StatusCode::kNotFound);
}

TEST(YamlReader, Matrix) {
  auto root = YamlReader::ParseString(
      "T: [[1,0,0,1],[0,1,0,2],[0,0,1,3],[0,0,0,1]]\nbad: [1,2,3]\n", "<t>");
  ASSERT_TRUE(root.ok());
  YamlReader r(*root, "");
  Eigen::MatrixXd T;
  ASSERT_TRUE(r.GetMatrix("T", 4, 4, &T).ok());
  EXPECT_DOUBLE_EQ(T(1, 3), 2.0);
  EXPECT_EQ(r.GetMatrix("bad", 2, 2, &T).message(), "bad: expected 4 numbers, found 3");
}

}  // namespace
}  // namespace nerfvins
