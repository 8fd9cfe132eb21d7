// track.json read back by a rerun and merged by concurrent runs: whatever is on disk — not
// JSON, not the schema's shape, a fit with a field of the wrong type, a frame entry without a
// frame number — costs at most a re-track (a warning), never the run.
#include <gtest/gtest.h>

#include <fstream>

#include "core/config.h"
#include "preprocess/track_file.h"
#include "tests/test_util.h"

namespace vbl::preprocess {
namespace {

ProbeCalibration Calibration() {
  ProbeCalibration cal;
  cal.width = cal.height = 256;
  cal.ball.cx = 128, cal.ball.cy = 127.5, cal.ball.radius = 100;
  return cal;
}

// A two-frame track as a run writes it, hashes recorded.
nlohmann::json TwoFrames(const nlohmann::json& key) {
  std::vector<TrackPoint> track(2);
  for (int i = 0; i < 2; ++i) {
    track[std::size_t(i)].frame = i + 1;
    track[std::size_t(i)].fit.found = true;
    track[std::size_t(i)].fit.cx = 128.25 + i, track[std::size_t(i)].fit.cy = 127.5, track[std::size_t(i)].fit.radius = 100;
    track[std::size_t(i)].fit.edge_points = 64;
    track[std::size_t(i)].cx = track[std::size_t(i)].fit.cx, track[std::size_t(i)].cy = 127.5;
    track[std::size_t(i)].status = "tracked";
  }
  return TrackJson(track, {"hash-1", "hash-2"}, key, Calibration());
}

void Write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(TrackFile, AWellFormedFileIsReused) {
  test::ScratchDir dir;
  const nlohmann::json key = TrackerKey(TrackerOptions{}, "probe-hash");
  MergeTrackFile(dir / "track.json", TwoFrames(key));
  const auto fits = LoadCachedFits(dir / "track.json", key, Calibration());
  ASSERT_EQ(fits.size(), 2u);
  EXPECT_EQ(fits.at(2).input, "hash-2");
  EXPECT_DOUBLE_EQ(fits.at(2).fit.cx, 129.25);
  // Another tracker key or reference: nothing to reuse.
  EXPECT_TRUE(LoadCachedFits(dir / "track.json", TrackerKey(TrackerOptions{}, "other"), Calibration()).empty());
  ProbeCalibration moved = Calibration();
  moved.ball.cx += 1;
  EXPECT_TRUE(LoadCachedFits(dir / "track.json", key, moved).empty());
}

TEST(TrackFile, MalformedFilesAreTrackedAgainNotFatal) {
  test::ScratchDir dir;
  const nlohmann::json key = TrackerKey(TrackerOptions{}, "probe-hash");
  const std::string path = dir / "track.json";
  nlohmann::json bad_fit = TwoFrames(key);
  bad_fit["frames"][1]["fit"]["center_px"] = "here";
  nlohmann::json no_frames = TwoFrames(key);
  no_frames["frames"] = {{"frame", 1}};
  for (const std::string& text : {std::string("{ not json"), std::string("[1, 2, 3]"), std::string("null"),
                                  bad_fit.dump(), no_frames.dump()}) {
    Write(path, text);
    std::map<int, CachedFit> fits;
    EXPECT_NO_THROW(fits = LoadCachedFits(path, key, Calibration())) << text;
    EXPECT_TRUE(fits.empty()) << text;
  }
}

TEST(TrackFile, MergingOverAMalformedFileKeepsTheNewFrames) {
  test::ScratchDir dir;
  const nlohmann::json key = TrackerKey(TrackerOptions{}, "probe-hash");
  const std::string path = dir / "track.json";
  // Not JSON: replaced.
  Write(path, "{ not json");
  EXPECT_NO_THROW(MergeTrackFile(path, TwoFrames(key)));
  EXPECT_EQ(ParseJsonFile(path)["frames"].size(), 2u);
  // Entries of an earlier run without a usable frame number are dropped; good ones kept.
  nlohmann::json old = TwoFrames(key);
  old["frames"][0]["frame"] = 7;
  old["frames"].push_back({{"frame", "eight"}});
  old["frames"].push_back(42);
  Write(path, old.dump());
  EXPECT_NO_THROW(MergeTrackFile(path, TwoFrames(key)));
  const nlohmann::json merged = ParseJsonFile(path);
  ASSERT_EQ(merged["frames"].size(), 3u);  // 1, 2 new; 7 kept
  EXPECT_EQ(merged["frames"][2]["frame"], 7);
  EXPECT_EQ(LoadCachedFits(path, key, Calibration()).size(), 3u);
}

}  // namespace
}  // namespace vbl::preprocess
