// nerfvins-client stream, in-process: the option rules for a map session's
// alignment, and the --init gt start (GroundTruthStartOf) with the frames
// before the initial state left out of the stream.
#include "client/cli/stream.h"

#include <gtest/gtest.h>

namespace nerfvins::client {
namespace {

StreamOptions MapSession(InitMode init, const std::string& alignment) {
  StreamOptions o;
  o.dataset_dir = "/some/dataset";
  o.map_id = "room";
  o.init = init;
  o.map_alignment = alignment;
  return o;
}

TEST(StreamOptionsTest, AMapSessionInitializedStaticallyNeedsAnAlignment) {
  EXPECT_TRUE(MapSession(InitMode::kGroundTruth, "").Validate().ok());
  const Status none = MapSession(InitMode::kStatic, "").Validate();
  EXPECT_EQ(none.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(none.message().find("needs --map-alignment"), std::string::npos) << none.message();
  EXPECT_TRUE(MapSession(InitMode::kStatic, "identity").Validate().ok());
  EXPECT_TRUE(MapSession(InitMode::kStatic, "1 2 3 0 0 0 1").Validate().ok());
  const Status bad = MapSession(InitMode::kStatic, "1 2 3").Validate();
  EXPECT_NE(bad.message().find("--map-alignment"), std::string::npos) << bad.message();
  EXPECT_FALSE(MapSession(InitMode::kGroundTruth, "identity").Validate().ok())
      << "with --init gt the session is in the map's world already";
  StreamOptions vio = MapSession(InitMode::kStatic, "identity");
  vio.map_id.clear();
  EXPECT_FALSE(vio.Validate().ok()) << "--map-alignment without --map";
}

TEST(StreamOrderTest, FramesBeforeTheGroundTruthStartAreNotSent) {
  // IMU from t = 117 ns every 50 ns; ground truth every 100 ns from 100; frames at 90, 150,
  // 230, 330 (imu clock, time offset 0). The frame at 150 would start from the state at 100,
  // which precedes the first IMU sample, so the stream starts at the frame at 230.
  AslDataset ds;
  ds.root = "/mem";
  for (int64_t t = 117; t <= 500; t += 50) {
    ImuSample s;
    s.t_ns = t;
    ds.imu.push_back(s);
  }
  for (int64_t t = 100; t <= 400; t += 100) {
    GroundTruthState g;
    g.t_ns = t;
    ds.groundtruth.push_back(g);
  }
  for (int64_t t : {90, 150, 230, 330}) ds.cam0.push_back({t, "f.png"});
  const Result<InitialState> init = PickGroundTruthInitialState(ds, 0.0);
  ASSERT_TRUE(init.ok()) << init.status().ToString();
  EXPECT_EQ(init->t_ns, 200);
  const Result<std::vector<StreamEvent>> order = BuildStreamOrder(ds, 0.0, init->t_ns, 3.0, 0);
  ASSERT_TRUE(order.ok()) << order.status().ToString();
  std::vector<size_t> frames;
  for (const StreamEvent& e : *order)
    if (e.is_frame) frames.push_back(e.index);
  EXPECT_EQ(frames, (std::vector<size_t>{2, 3}));
  EXPECT_FALSE(order->front().is_frame);
  EXPECT_LE(order->front().t_imu_ns, 200) << "the IMU starts at or before the state";
}

}  // namespace
}  // namespace nerfvins::client
