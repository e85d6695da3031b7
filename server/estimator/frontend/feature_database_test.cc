#include "server/estimator/frontend/feature_database.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <thread>

namespace nerfvins {
namespace {

FeatureObservation Obs(int64_t t_ns, double u = 0.0) {
  FeatureObservation o;
  o.t_ns = t_ns;
  o.uv = Vec2(u, 2.0 * u);
  o.xy = Vec2(0.01 * u, 0.02 * u);
  return o;
}

std::vector<FeatureId> Ids(const std::vector<FeatureTrack>& tracks) {
  std::vector<FeatureId> ids;
  for (const auto& t : tracks) ids.push_back(t.id);
  return ids;
}

TEST(FeatureDatabase, AddAndGet) {
  FeatureDatabase db;
  EXPECT_EQ(db.size(), 0u);
  EXPECT_FALSE(db.Get(7).has_value());
  EXPECT_FALSE(db.Contains(7));
  db.AddObservation(7, Obs(10, 1.0));
  db.AddObservation(7, Obs(20, 2.0));
  db.AddObservation(3, Obs(20, 3.0));
  EXPECT_EQ(db.size(), 2u);
  EXPECT_TRUE(db.Contains(7));
  EXPECT_TRUE(db.Contains(3));
  EXPECT_FALSE(db.Contains(4));
  const auto t7 = db.Get(7);
  ASSERT_TRUE(t7.has_value());
  EXPECT_EQ(t7->id, 7u);
  ASSERT_EQ(t7->observations.size(), 2u);
  EXPECT_EQ(t7->observations[0].t_ns, 10);
  EXPECT_EQ(t7->observations[1].t_ns, 20);
  EXPECT_EQ(t7->observations[1].uv, Vec2(2.0, 4.0));
  EXPECT_EQ(t7->observations[1].xy, Vec2(0.02, 0.04));
}

TEST(FeatureDatabase, OlderOrEqualObservationIsIgnored) {
  FeatureDatabase db;
  db.AddObservation(1, Obs(20, 1.0));
  db.AddObservation(1, Obs(10, 2.0));  // older
  db.AddObservation(1, Obs(20, 3.0));  // same stamp
  const auto t = db.Get(1);
  ASSERT_TRUE(t.has_value());
  ASSERT_EQ(t->observations.size(), 1u);
  EXPECT_EQ(t->observations[0].uv.x(), 1.0);
}

TEST(FeatureDatabase, BatchAddFollowsTheSameRule) {
  FeatureDatabase db;
  db.AddObservations({{1, Obs(10)}, {2, Obs(10)}, {1, Obs(5)}, {1, Obs(30)}});
  EXPECT_EQ(db.size(), 2u);
  ASSERT_EQ(db.Get(1)->observations.size(), 2u);
  EXPECT_EQ(db.Get(1)->observations[1].t_ns, 30);
  EXPECT_EQ(db.Get(2)->observations.size(), 1u);
}

TEST(FeatureDatabase, TakeLostTracks) {
  FeatureDatabase db;
  db.AddObservation(5, Obs(10));
  db.AddObservation(2, Obs(10));
  db.AddObservation(2, Obs(20));
  db.AddObservation(9, Obs(20));
  db.AddObservation(4, Obs(15));
  // Last observation older than 20: tracks 4 and 5, sorted by id.
  auto lost = db.TakeLostTracks(20, /*remove=*/false);
  EXPECT_EQ(Ids(lost), (std::vector<FeatureId>{4, 5}));
  EXPECT_EQ(db.size(), 4u);
  lost = db.TakeLostTracks(20, /*remove=*/true);
  EXPECT_EQ(Ids(lost), (std::vector<FeatureId>{4, 5}));
  ASSERT_EQ(lost[1].observations.size(), 1u);
  EXPECT_EQ(lost[1].observations[0].t_ns, 10);
  EXPECT_EQ(db.size(), 2u);
  EXPECT_FALSE(db.Get(4).has_value());
  EXPECT_TRUE(db.Get(2).has_value());
  EXPECT_TRUE(db.TakeLostTracks(20, true).empty());
  EXPECT_EQ(Ids(db.TakeLostTracks(21, false)), (std::vector<FeatureId>{2, 9}));
}

TEST(FeatureDatabase, TracksObservedAt) {
  FeatureDatabase db;
  db.AddObservation(1, Obs(10));
  db.AddObservation(1, Obs(20));
  db.AddObservation(1, Obs(30));
  db.AddObservation(3, Obs(20));
  db.AddObservation(2, Obs(30));
  EXPECT_EQ(Ids(db.TracksObservedAt(20, false)), (std::vector<FeatureId>{1, 3}));
  EXPECT_EQ(Ids(db.TracksObservedAt(30, false)), (std::vector<FeatureId>{1, 2}));
  EXPECT_TRUE(db.TracksObservedAt(25, false).empty());  // exact stamps only
  EXPECT_TRUE(db.TracksObservedAt(5, false).empty());
  const auto taken = db.TracksObservedAt(20, /*remove=*/true);
  EXPECT_EQ(Ids(taken), (std::vector<FeatureId>{1, 3}));
  EXPECT_EQ(taken[0].observations.size(), 3u);  // the whole track is returned
  EXPECT_EQ(db.size(), 1u);
  EXPECT_TRUE(db.Get(2).has_value());
}

TEST(FeatureDatabase, TracksSeenAtWithLength) {
  FeatureDatabase db;
  for (int64_t t = 1; t <= 5; ++t) db.AddObservation(1, Obs(t));  // length 5
  for (int64_t t = 3; t <= 5; ++t) db.AddObservation(2, Obs(t));  // length 3
  db.AddObservation(3, Obs(5));                                   // length 1
  db.AddObservation(4, Obs(4));                                   // not at 5
  EXPECT_EQ(Ids(db.TracksSeenAtWithLength(5, 1)), (std::vector<FeatureId>{1, 2, 3}));
  EXPECT_EQ(Ids(db.TracksSeenAtWithLength(5, 3)), (std::vector<FeatureId>{1, 2}));
  EXPECT_EQ(Ids(db.TracksSeenAtWithLength(5, 4)), (std::vector<FeatureId>{1}));
  EXPECT_TRUE(db.TracksSeenAtWithLength(5, 6).empty());
  EXPECT_EQ(Ids(db.TracksSeenAtWithLength(4, 2)), (std::vector<FeatureId>{1, 2}));
  EXPECT_EQ(db.size(), 4u);  // const query
}

TEST(FeatureDatabase, RemoveObservationsBefore) {
  FeatureDatabase db;
  for (int64_t t = 10; t <= 50; t += 10) db.AddObservation(1, Obs(t));
  db.AddObservation(2, Obs(10));
  db.AddObservation(2, Obs(20));
  db.AddObservation(3, Obs(40));
  db.RemoveObservationsBefore(30);
  EXPECT_EQ(db.size(), 2u);  // track 2 became empty and went
  EXPECT_FALSE(db.Get(2).has_value());
  const auto t1 = db.Get(1);
  ASSERT_EQ(t1->observations.size(), 3u);
  EXPECT_EQ(t1->observations.front().t_ns, 30);  // 30 is not before 30
  EXPECT_EQ(db.Get(3)->observations.size(), 1u);
  db.RemoveObservationsBefore(1000);
  EXPECT_EQ(db.size(), 0u);
}

TEST(FeatureDatabase, RemoveObservationsAtErase) {
  FeatureDatabase db;
  for (int64_t t = 10; t <= 30; t += 10) db.AddObservation(1, Obs(t));
  db.AddObservation(2, Obs(20));
  db.AddObservation(3, Obs(30));
  db.RemoveObservationsAt(20);
  EXPECT_FALSE(db.Get(2).has_value());
  EXPECT_FALSE(db.Contains(2)) << "a track left empty is gone";
  const auto t1 = db.Get(1);
  ASSERT_EQ(t1->observations.size(), 2u);
  EXPECT_EQ(t1->observations[0].t_ns, 10);
  EXPECT_EQ(t1->observations[1].t_ns, 30);
  db.RemoveObservationsAt(25);  // no observation there: nothing changes
  EXPECT_EQ(db.Get(1)->observations.size(), 2u);
  db.Erase(1);
  EXPECT_FALSE(db.Get(1).has_value());
  EXPECT_FALSE(db.Contains(1));
  db.Erase(12345);  // absent: no-op
  EXPECT_EQ(db.size(), 1u);
  db.Clear();
  EXPECT_EQ(db.size(), 0u);
}

// One writer appends whole frames (a batch per image, as the tracker does) and
// prunes old ones like the filter; two readers query at the same time. Each
// reader checks invariants that only hold if every call is atomic.
TEST(FeatureDatabase, ConcurrentWriterAndReaders) {
  FeatureDatabase db;
  constexpr int kFrames = 3000;
  constexpr int kPerFrame = 40;
  constexpr int kWindow = 11;
  std::atomic<int64_t> latest{-1};
  std::atomic<bool> done{false};
  std::atomic<int> violations{0};
  std::atomic<long> queries{0};
  std::atomic<int> readers_ready{0};

  std::thread writer([&] {
    // Start once both readers are querying, so the calls really overlap.
    while (readers_ready.load() < 2) std::this_thread::yield();
    for (int64_t f = 0; f < kFrames; ++f) {
      std::vector<std::pair<FeatureId, FeatureObservation>> batch;
      // Tracks live for 8 frames: id = (f / 8) * kPerFrame + i.
      for (int i = 0; i < kPerFrame; ++i) {
        batch.push_back({static_cast<FeatureId>((f / 8) * kPerFrame + i), Obs(f, i)});
      }
      db.AddObservations(batch);
      latest.store(f);
      if (f >= kWindow) db.RemoveObservationsBefore(f - kWindow);
      if (f % 5 == 0) db.TakeLostTracks(f, /*remove=*/true);
    }
    done.store(true);
  });

  auto reader = [&] {
    bool first = true;
    while (first || !done.load()) {
      const int64_t f = std::max<int64_t>(latest.load(), 0);
      const auto at = db.TracksObservedAt(f, false);
      // The frame was added as one batch: either all of it is visible or
      // (after the pruning raced past it) none.
      if (!at.empty() && at.size() != static_cast<size_t>(kPerFrame)) ++violations;
      for (const auto& track : at) {
        for (size_t k = 1; k < track.observations.size(); ++k) {
          if (track.observations[k].t_ns <= track.observations[k - 1].t_ns) ++violations;
        }
      }
      for (const auto& track : db.TracksSeenAtWithLength(f, 2)) {
        if (track.observations.size() < 2) ++violations;
      }
      (void)db.TakeLostTracks(f, false);
      (void)db.Get(static_cast<FeatureId>((f / 8) * kPerFrame));
      (void)db.size();
      ++queries;
      if (first) ++readers_ready;
      first = false;
    }
  };
  std::thread reader1(reader);
  std::thread reader2(reader);
  writer.join();
  reader1.join();
  reader2.join();

  EXPECT_EQ(violations.load(), 0);
  EXPECT_GT(queries.load(), 0);
  // Final state is exactly what the single writer produced: the last frame's
  // tracks (ids of block (kFrames-1)/8) with their observations from frame
  // 2992 (block start) on, older frames pruned and lost tracks taken.
  db.TakeLostTracks(kFrames - 1, true);
  EXPECT_EQ(db.size(), static_cast<size_t>(kPerFrame));
  const FeatureId first = static_cast<FeatureId>(((kFrames - 1) / 8) * kPerFrame);
  const auto track = db.Get(first);
  ASSERT_TRUE(track.has_value());
  EXPECT_EQ(track->observations.size(), static_cast<size_t>((kFrames - 1) % 8 + 1));
  EXPECT_EQ(track->observations.back().t_ns, kFrames - 1);
}

}  // namespace
}  // namespace nerfvins
