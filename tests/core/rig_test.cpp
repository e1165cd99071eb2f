// Scope: core rig — the paper's default rig, YAML round trip and load-time errors.
#include "conesight/core/rig.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "conesight/core/result.h"

namespace conesight::core {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("CONESIGHT_SOURCE_DIR");
  return dir ? dir : ".";
}

TEST(Rig, DefaultRigIsThePapers) {
  const Rig rig = default_rig();
  EXPECT_EQ(rig.validate(), "");
  EXPECT_NEAR(rig.stereo_baseline(), 0.10, 1e-12);
  const CameraModel left = rig.camera("stereo_left").model();
  EXPECT_EQ(left.width(), 800);
  EXPECT_EQ(left.height(), 320);
  EXPECT_NEAR(left.intrinsics().fx, 12e-3 / 9e-6, 1e-9);  // 12 mm on 2x binned 4.5 um pixels
  const CameraModel mono = rig.camera("mono").model();
  EXPECT_EQ(mono.width(), 1600);
  EXPECT_EQ(mono.height(), 640);
  EXPECT_NEAR(mono.intrinsics().fx, 3.5e-3 / 5.86e-6, 1e-9);
  // Optical z axis points forward (vehicle x) and slightly down.
  const Vec3 forward = rig.camera("mono").T_vehicle_camera.linear() * Vec3::UnitZ();
  EXPECT_GT(forward.x(), 0.99);
  EXPECT_LT(forward.z(), 0.0);
  // The horizon (a far point ahead at camera height) is inside the image, near its top.
  const auto& T = rig.camera("stereo_left").T_vehicle_camera;
  const Vec3 far_ahead = T.inverse() * Vec3(1000.0, 0.05, T.translation().z());
  const auto horizon = left.project(far_ahead);
  ASSERT_TRUE(horizon);
  EXPECT_GT(horizon->y(), 0.0);
  EXPECT_LT(horizon->y(), left.height() * 0.25);
}

TEST(Rig, YamlRoundTrip) {
  const Rig rig = default_rig();
  const Rig back = parse_rig(rig_to_yaml(rig), "roundtrip");
  ASSERT_EQ(back.cameras.size(), rig.cameras.size());
  EXPECT_EQ(back.stereo.left, rig.stereo.left);
  EXPECT_EQ(back.mono, rig.mono);
  for (const auto& [name, c] : rig.cameras) {
    const CameraConfig& b = back.camera(name);
    EXPECT_NEAR(b.sensor.fx, c.sensor.fx, 1e-9);
    EXPECT_NEAR(b.sensor.cy, c.sensor.cy, 1e-9);
    EXPECT_EQ(b.binning, c.binning);
    EXPECT_EQ(b.roi.y_offset, c.roi.y_offset);
    EXPECT_TRUE(b.T_vehicle_camera.isApprox(c.T_vehicle_camera, 1e-9)) << name;
    EXPECT_EQ(b.sensor.distortion, c.sensor.distortion);
  }
}

TEST(Rig, ShippedPaperRigFileEqualsDefault) {
  const std::string path = source_dir() + "/configs/rigs/paper_rig.yaml";
  if (!std::ifstream(path)) GTEST_SKIP() << "no " << path;
  const Rig file = load_rig(path);
  const Rig def = default_rig();
  for (const auto& [name, c] : def.cameras) {
    EXPECT_TRUE(file.camera(name).T_vehicle_camera.isApprox(c.T_vehicle_camera, 1e-9));
    EXPECT_NEAR(file.camera(name).model().intrinsics().fx, c.model().intrinsics().fx, 1e-9);
  }
}

// Each broken rig must raise a ConfigError whose message names the file, the key and why.
struct BadRig {
  const char* what;
  std::string (*edit)(std::string);
  const char* key;
  const char* reason;
};

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) s.replace(pos, from.size(), to);
  return s;
}

TEST(Rig, ErrorsNameFileKeyAndReason) {
  const std::string good = rig_to_yaml(default_rig());
  const std::vector<BadRig> cases = {
      {"unknown key", [](std::string s) { return replace(s, "binning_x:", "binnig_x:"); },
       "binnig_x", "unknown key"},
      {"negative focal length",
       [](std::string s) { return replace(s, "data: [2666", "data: [-2666"); }, "camera_matrix",
       "positive"},
      {"missing camera", [](std::string s) { return replace(s, "mono: mono", "mono: front_mono"); },
       "mono", "missing camera"},
      {"wrong type",
       [](std::string s) { return replace(s, "trigger_rate_hz: 20", "trigger_rate_hz: fast"); },
       "trigger_rate_hz", "number"},
      {"short list",
       [](std::string s) {
         // Drop the first number of the first translation.
         const auto at = s.find("translation_m: [") + 16;
         return s.erase(at, s.find(", ", at) + 2 - at);
       },
       "translation_m", "3 numbers"},
  };
  for (const auto& c : cases) {
    const std::string text = c.edit(good);
    try {
      parse_rig(text, "my_car.yaml");
      ADD_FAILURE() << c.what << ": no error";
    } catch (const ConfigError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("my_car.yaml"), std::string::npos) << c.what << ": " << msg;
      EXPECT_NE(msg.find(c.key), std::string::npos) << c.what << ": " << msg;
      EXPECT_NE(msg.find(c.reason), std::string::npos) << c.what << ": " << msg;
    }
  }
}

TEST(Rig, MissingFileAndEmptyFile) {
  EXPECT_THROW(load_rig("/nonexistent/rig.yaml"), ConfigError);
  try {
    parse_rig("", "empty.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("empty.yaml"), std::string::npos);
  }
}

}  // namespace
}  // namespace conesight::core
