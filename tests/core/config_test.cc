#include <gtest/gtest.h>

#include <fstream>

#include "core/config.h"
#include "core/error.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

using test::ErrorOf;

constexpr const char* kRig = R"({
  "schema": "vbl.rig/1",
  "fps": 30,
  "sensors": [
    {"id": "s0", "gain": 0.5, "exposure_us": 10000},
    {"id": "s1", "gain": 0.5, "exposure_us": 10000, "roi": [0, 0, 64, 64]}
  ],
  "sync": {"tolerance_us": 200}
})";

TEST(Config, ReadsTypedFieldsAndNestedObjects) {
  ConfigFile file = ConfigFile::FromText(kRig, "rig.json", "vbl.rig", 1);
  ConfigNode& root = file.root();
  EXPECT_EQ(file.version(), 1);
  EXPECT_EQ(root.Integer("fps", 25, 1, 1000), 30);
  auto sensors = root.Array("sensors");
  ASSERT_EQ(sensors.size(), 2u);
  for (auto& s : sensors) {
    s.Required<std::string>("id");
    s.Number("gain", 1.0, 0.0, 100.0);
    s.Required<int>("exposure_us");
    s.Optional<std::vector<int>>("roi", {});
  }
  EXPECT_EQ(root.Object("sync").Number("tolerance_us", 0, 0, 1e6), 200);
  EXPECT_NO_THROW(root.Finish());
}

TEST(Config, UnknownFieldsAreRejectedWithTheirPointer) {
  ConfigFile file = ConfigFile::FromText(kRig, "rig.json", "vbl.rig", 1);
  ConfigNode& root = file.root();
  root.Required<int>("fps");
  for (auto& s : root.Array("sensors")) {
    s.Required<std::string>("id");
    s.Required<double>("gain");
    s.Required<int>("exposure_us");  // "roi" of sensor 1 is left unread
  }
  root.Object("sync").Required<double>("tolerance_us");
  const std::string msg = ErrorOf([&] { root.Finish(); });
  EXPECT_NE(msg.find("rig.json: /sensors/1/roi: unknown field"), std::string::npos) << msg;
}

TEST(Config, TypeAndRangeErrorsNameFileAndField) {
  ConfigFile file = ConfigFile::FromText(
      R"({"schema": "vbl.rig/1", "fps": "thirty", "gain": -3, "mode": "fast", "n": 2.5})",
      "rig.json", "vbl.rig", 1);
  ConfigNode& r = file.root();
  EXPECT_EQ(ErrorOf([&] { r.Integer("fps", 1, 1, 100); }),
            "rig.json: /fps: expected an integer, got a string");
  EXPECT_EQ(ErrorOf([&] { r.Number("gain", 1, 0, 10); }),
            "rig.json: /gain: -3 is out of range [0, 10]");
  EXPECT_EQ(ErrorOf([&] { r.Choice("mode", "ml", {"ml", "lpa"}); }),
            "rig.json: /mode: 'fast' is not one of: ml, lpa");
  EXPECT_EQ(ErrorOf([&] { r.Required<int>("n"); }),
            "rig.json: /n: expected an integer, got a number");
  EXPECT_EQ(ErrorOf([&] { r.Required<int>("absent"); }),
            "rig.json: /absent: required field is missing");
}

// A number beyond double names the file (it was an internal error without it); an array
// element's error points at the element (it read "/center_px~10"); a number of 300 digits is
// shown in 6 significant digits, so the error stays one short line.
TEST(Config, OverflowArrayElementsAndHugeNumbersAreNamedPlainly) {
  EXPECT_EQ(ErrorOf([] { ConfigFile::FromText(R"({"schema": "vbl.rig/1", "fps": 1e400})", "rig.json", "vbl.rig", 1); }),
            "rig.json: invalid JSON: number overflow parsing '1e400'");
  ConfigFile file = ConfigFile::FromText(
      R"({"schema": "vbl.probe/1", "center_px": [3, "x"], "a/b": ["y"], "big": 1)" + std::string(300, '0') +
          R"(, "huge_int": 9999999999999, "unsigned": 18000000000000000000})",
      "probe.json", "vbl.probe", 1);
  ConfigNode& r = file.root();
  EXPECT_EQ(ErrorOf([&] { r.Required<std::vector<double>>("center_px"); }),
            "probe.json: /center_px/1: expected a number, got a string");
  EXPECT_EQ(ErrorOf([&] { r.Required<std::vector<double>>("a/b"); }), "probe.json: /a~1b/0: expected a number, got a string");
  const std::string huge = ErrorOf([&] { r.Number("big", 1, 0, 10); });
  EXPECT_EQ(huge, "probe.json: /big: 1e+300 is out of range [0, 10]");
  EXPECT_EQ(ErrorOf([&] { r.Required<int>("huge_int"); }), "probe.json: /huge_int: integer 9999999999999 out of range");
  EXPECT_EQ(ErrorOf([&] { r.Required<int>("unsigned"); }), "probe.json: /unsigned: integer 18000000000000000000 out of range");
}

TEST(Config, SchemaIsChecked) {
  EXPECT_NE(ErrorOf([] { ConfigFile::FromText(R"({"fps": 1})", "a.json", "vbl.rig", 1); })
                .find("/schema: required field is missing"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              ConfigFile::FromText(R"({"schema": "vbl.probe/1"})", "a.json", "vbl.rig", 1);
            }).find("is not a vbl.rig file"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              ConfigFile::FromText(R"({"schema": "vbl.rig/2"})", "a.json", "vbl.rig", 1);
            }).find("version 2 is not supported"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              ConfigFile::FromText(R"({"schema": "vbl.rig/x"})", "a.json", "vbl.rig", 1);
            }).find("must be a number"),
            std::string::npos);
}

TEST(Config, SyntaxErrorsNameLineAndColumn) {
  const std::string msg = ErrorOf([] {
    ConfigFile::FromText("{\n  \"schema\": \"vbl.rig/1\",\n  \"fps\": ,\n}", "rig.json",
                         "vbl.rig", 1);
  });
  EXPECT_EQ(msg.rfind("rig.json:3:", 0), 0u) << msg;
  test::ScratchDir dir;
  EXPECT_NE(ErrorOf([&] { ConfigFile(dir / "absent.json", "vbl.rig", 1); }).find("cannot open"),
            std::string::npos);
  std::ofstream(dir / "list.json") << "[1, 2]";
  EXPECT_NE(ErrorOf([&] { ConfigFile(dir / "list.json", "vbl.rig", 1); })
                .find("expected an object, got an array"),
            std::string::npos);
}

}  // namespace
}  // namespace vbl
