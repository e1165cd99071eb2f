#include "conesight/core/rig.h"

#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "conesight/core/result.h"

namespace conesight::core {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Strict YAML reading: every key is known, every value has the right type, and each error
// names the file and the full key path.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& reason) const {
    throw ConfigError(source_, key, reason);
  }

  void only_keys(const YAML::Node& node, const std::string& path,
                 const std::set<std::string>& allowed) const {
    if (!node.IsMap()) fail(path, "must be a mapping");
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      if (!allowed.count(key)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(join(path, key), "unknown key (allowed: " + list + ")");
      }
    }
  }

  const YAML::Node require(const YAML::Node& node, const std::string& path,
                           const std::string& key) const {
    const YAML::Node child = node[key];
    if (!child) fail(join(path, key), "missing");
    return child;
  }

  double number(const YAML::Node& node, const std::string& path) const {
    if (!node.IsScalar()) fail(path, "must be a number");
    try {
      const double v = node.as<double>();
      if (!std::isfinite(v)) fail(path, "must be finite");
      return v;
    } catch (const YAML::Exception&) {
      fail(path, "must be a number (got '" + node.Scalar() + "')");
    }
  }

  int integer(const YAML::Node& node, const std::string& path) const {
    const double v = number(node, path);
    if (v != std::floor(v) || std::abs(v) > 1e9) fail(path, "must be an integer");
    return static_cast<int>(v);
  }

  std::string text(const YAML::Node& node, const std::string& path) const {
    if (!node.IsScalar()) fail(path, "must be a string");
    return node.Scalar();
  }

  std::vector<double> numbers(const YAML::Node& node, const std::string& path,
                              std::size_t count) const {
    if (!node.IsSequence()) fail(path, "must be a list of " + std::to_string(count) + " numbers");
    if (node.size() != count)
      fail(path, "must have " + std::to_string(count) + " numbers (got " +
                     std::to_string(node.size()) + ")");
    std::vector<double> out;
    for (std::size_t i = 0; i < node.size(); ++i)
      out.push_back(number(node[i], path + "[" + std::to_string(i) + "]"));
    return out;
  }

  // An OpenCV-style matrix {rows, cols, data}.
  std::vector<double> matrix(const YAML::Node& node, const std::string& path, int rows,
                             int cols) const {
    only_keys(node, path, {"rows", "cols", "data"});
    const int r = integer(require(node, path, "rows"), join(path, "rows"));
    const int c = integer(require(node, path, "cols"), join(path, "cols"));
    if (r != rows || c != cols)
      fail(path, "must be " + std::to_string(rows) + "x" + std::to_string(cols) + " (got " +
                     std::to_string(r) + "x" + std::to_string(c) + ")");
    return numbers(require(node, path, "data"), join(path, "data"),
                   static_cast<std::size_t>(rows * cols));
  }

  static std::string join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }

 private:
  std::string source_;
};

CameraConfig parse_camera(const Reader& r, const YAML::Node& node, const std::string& name) {
  const std::string path = "cameras." + name;
  r.only_keys(node, path,
              {"image_width", "image_height", "camera_matrix", "distortion_model",
               "distortion_coefficients", "pixel_size_um", "focal_length_mm", "binning_x",
               "binning_y", "roi", "T_vehicle_camera"});
  CameraConfig cam;
  cam.name = name;
  auto key = [&](const std::string& k) { return Reader::join(path, k); };
  cam.sensor.width = r.integer(r.require(node, path, "image_width"), key("image_width"));
  cam.sensor.height = r.integer(r.require(node, path, "image_height"), key("image_height"));
  if (cam.sensor.width <= 0) r.fail(key("image_width"), "must be positive");
  if (cam.sensor.height <= 0) r.fail(key("image_height"), "must be positive");

  const auto K = r.matrix(r.require(node, path, "camera_matrix"), key("camera_matrix"), 3, 3);
  cam.sensor.fx = K[0];
  cam.sensor.cx = K[2];
  cam.sensor.fy = K[4];
  cam.sensor.cy = K[5];
  if (!(cam.sensor.fx > 0)) r.fail(key("camera_matrix"), "focal length fx must be positive");
  if (!(cam.sensor.fy > 0)) r.fail(key("camera_matrix"), "focal length fy must be positive");
  if (K[1] != 0 || K[3] != 0 || K[6] != 0 || K[7] != 0 || K[8] != 1)
    r.fail(key("camera_matrix"), "must be [fx 0 cx; 0 fy cy; 0 0 1] (no skew)");

  if (node["distortion_model"]) {
    const std::string model = r.text(node["distortion_model"], key("distortion_model"));
    if (model != "plumb_bob" && model != "radtan")
      r.fail(key("distortion_model"), "unsupported '" + model + "' (supported: plumb_bob)");
  }
  if (node["distortion_coefficients"]) {
    const auto D = r.matrix(node["distortion_coefficients"], key("distortion_coefficients"), 1, 5);
    for (int i = 0; i < 5; ++i) cam.sensor.distortion[i] = D[i];
  }
  if (node["pixel_size_um"]) {
    cam.pixel_size_um = r.number(node["pixel_size_um"], key("pixel_size_um"));
    if (!(cam.pixel_size_um > 0)) r.fail(key("pixel_size_um"), "must be positive");
  }
  if (node["focal_length_mm"]) {
    cam.focal_length_mm = r.number(node["focal_length_mm"], key("focal_length_mm"));
    if (!(cam.focal_length_mm > 0)) r.fail(key("focal_length_mm"), "must be positive");
  }
  int bx = 1, by = 1;
  if (node["binning_x"]) bx = r.integer(node["binning_x"], key("binning_x"));
  if (node["binning_y"]) by = r.integer(node["binning_y"], key("binning_y"));
  if (bx < 1) r.fail(key("binning_x"), "must be >= 1");
  if (by < 1) r.fail(key("binning_y"), "must be >= 1");
  if (bx != by) r.fail(key("binning_y"), "must equal binning_x (only square binning)");
  cam.binning = bx;

  if (node["roi"]) {
    const YAML::Node roi = node["roi"];
    const std::string rp = key("roi");
    r.only_keys(roi, rp, {"x_offset", "y_offset", "width", "height"});
    auto field = [&](const char* k) { return roi[k] ? r.integer(roi[k], Reader::join(rp, k)) : 0; };
    cam.roi = {field("x_offset"), field("y_offset"), field("width"), field("height")};
    if (cam.roi.x_offset < 0 || cam.roi.y_offset < 0 || cam.roi.width < 0 || cam.roi.height < 0)
      r.fail(rp, "offsets and size must not be negative");
    const int w = cam.roi.width ? cam.roi.width : cam.sensor.width - cam.roi.x_offset;
    const int h = cam.roi.height ? cam.roi.height : cam.sensor.height - cam.roi.y_offset;
    if (cam.roi.x_offset + w > cam.sensor.width || cam.roi.y_offset + h > cam.sensor.height ||
        w <= 0 || h <= 0)
      r.fail(rp, "window lies outside the " + std::to_string(cam.sensor.width) + "x" +
                     std::to_string(cam.sensor.height) + " image");
  }

  const YAML::Node T = r.require(node, path, "T_vehicle_camera");
  const std::string tp = key("T_vehicle_camera");
  r.only_keys(T, tp, {"translation_m", "rpy_deg"});
  const auto t = r.numbers(r.require(T, tp, "translation_m"), Reader::join(tp, "translation_m"), 3);
  const auto rpy = r.numbers(r.require(T, tp, "rpy_deg"), Reader::join(tp, "rpy_deg"), 3);
  cam.T_vehicle_camera = Transform::Identity();
  cam.T_vehicle_camera.linear() =
      rotation_from_rpy(rpy[0] * kDeg, rpy[1] * kDeg, rpy[2] * kDeg) * rotation_body_from_optical();
  cam.T_vehicle_camera.translation() = Vec3(t[0], t[1], t[2]);

  const std::string why = cam.sensor.validate();
  if (!why.empty()) r.fail(path, why);
  return cam;
}

CameraConfig make_camera(const std::string& name, int width, int height, double pixel_um,
                         double focal_mm, std::array<double, 5> distortion, int binning, Roi roi,
                         const Vec3& t, double pitch_deg) {
  CameraConfig c;
  c.name = name;
  c.sensor.width = width;
  c.sensor.height = height;
  c.sensor.fx = c.sensor.fy = focal_mm * 1000.0 / pixel_um;
  c.sensor.cx = (width - 1) / 2.0;
  c.sensor.cy = (height - 1) / 2.0;
  c.sensor.distortion = distortion;
  c.pixel_size_um = pixel_um;
  c.focal_length_mm = focal_mm;
  c.binning = binning;
  c.roi = roi;
  c.T_vehicle_camera.linear() =
      rotation_from_rpy(0.0, pitch_deg * kDeg, 0.0) * rotation_body_from_optical();
  c.T_vehicle_camera.translation() = t;
  return c;
}

}  // namespace

CameraModel CameraConfig::model() const {
  CameraModel m(sensor);
  const int w = roi.width ? roi.width : sensor.width - roi.x_offset;
  const int h = roi.height ? roi.height : sensor.height - roi.y_offset;
  if (roi.x_offset != 0 || roi.y_offset != 0 || w != sensor.width || h != sensor.height)
    m = m.cropped(roi.x_offset, roi.y_offset, w, h);
  return m.binned(binning);
}

const CameraConfig& Rig::camera(const std::string& name) const {
  const auto it = cameras.find(name);
  if (it == cameras.end()) throw std::out_of_range("rig has no camera '" + name + "'");
  return it->second;
}

double Rig::stereo_baseline() const {
  if (stereo.left.empty()) return 0.0;
  return (camera(stereo.left).T_vehicle_camera.translation() -
          camera(stereo.right).T_vehicle_camera.translation())
      .norm();
}

std::string Rig::validate() const {
  if (cameras.empty()) return "cameras: the rig has no camera";
  if (stereo.left.empty() != stereo.right.empty()) return "stereo: needs both 'left' and 'right'";
  for (const std::string* n : {&stereo.left, &stereo.right, &mono}) {
    if (!n->empty() && !cameras.count(*n)) return "no camera named '" + *n + "' in cameras";
  }
  if (!stereo.left.empty()) {
    if (stereo.left == stereo.right) return "stereo: left and right must differ";
    const CameraModel l = camera(stereo.left).model();
    const CameraModel r = camera(stereo.right).model();
    if (l.width() != r.width() || l.height() != r.height())
      return "stereo: left and right images must have the same size";
    if (stereo_baseline() < 1e-3) return "stereo: baseline must be at least 1 mm";
  }
  if (!(trigger_rate_hz > 0)) return "trigger_rate_hz: must be positive";
  if (stereo.left.empty() && mono.empty())
    return "the rig needs a 'stereo' pair or a 'mono' camera";
  return "";
}

Rig default_rig() {
  Rig rig;
  rig.name = "paper_rig";
  rig.trigger_rate_hz = 20.0;
  // Stereo: Basler daA1600-60 (1600x1200, 4.5 um) + 12 mm lenses, 1600x640 read-out window
  // starting a little above the horizon, 2x binned on sensor to 800x320, pitched 3 deg down.
  const Roi stereo_roi{0, 380, 1600, 640};
  rig.cameras["stereo_left"] = make_camera("stereo_left", 1600, 1200, 4.5, 12.0, {0, 0, 0, 0, 0}, 2,
                                           stereo_roi, {0.80, 0.05, 1.15}, 3.0);
  rig.cameras["stereo_right"] = make_camera("stereo_right", 1600, 1200, 4.5, 12.0, {0, 0, 0, 0, 0},
                                            2, stereo_roi, {0.80, -0.05, 1.15}, 3.0);
  // Mono: Point Grey GS3-U3-23S6C (1920x1200, 5.86 um) + 3.5 mm lens, 1600x640 window with the
  // horizon near its top; mild barrel distortion as wide lenses have.
  rig.cameras["mono"] = make_camera("mono", 1920, 1200, 5.86, 3.5, {-0.03, 0.004, 0, 0, 0}, 1,
                                    {160, 520, 1600, 640}, {0.80, 0.0, 1.22}, 2.0);
  rig.stereo = {"stereo_left", "stereo_right"};
  rig.mono = "mono";
  return rig;
}

Rig parse_rig(const std::string& yaml_text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source, "", std::string("not valid YAML: ") + e.what());
  }
  Reader r(source);
  if (!root || root.IsNull()) r.fail("", "the file is empty");
  r.only_keys(root, "", {"name", "trigger_rate_hz", "cameras", "stereo", "mono"});
  Rig rig;
  if (root["name"]) rig.name = r.text(root["name"], "name");
  if (root["trigger_rate_hz"]) {
    rig.trigger_rate_hz = r.number(root["trigger_rate_hz"], "trigger_rate_hz");
    if (!(rig.trigger_rate_hz > 0)) r.fail("trigger_rate_hz", "must be positive");
  }
  const YAML::Node cams = r.require(root, "", "cameras");
  if (!cams.IsMap() || cams.size() == 0) r.fail("cameras", "must map camera names to cameras");
  for (const auto& kv : cams) {
    const std::string name = kv.first.as<std::string>();
    rig.cameras[name] = parse_camera(r, kv.second, name);
  }
  if (root["stereo"]) {
    r.only_keys(root["stereo"], "stereo", {"left", "right"});
    rig.stereo.left = r.text(r.require(root["stereo"], "stereo", "left"), "stereo.left");
    rig.stereo.right = r.text(r.require(root["stereo"], "stereo", "right"), "stereo.right");
    for (const auto& [k, n] :
         {std::pair{"stereo.left", rig.stereo.left}, std::pair{"stereo.right", rig.stereo.right}}) {
      if (!rig.cameras.count(n)) r.fail(k, "names a missing camera '" + n + "'");
    }
  }
  if (root["mono"]) {
    rig.mono = r.text(root["mono"], "mono");
    if (!rig.cameras.count(rig.mono)) r.fail("mono", "names a missing camera '" + rig.mono + "'");
  }
  const std::string why = rig.validate();
  if (!why.empty()) r.fail("", why);
  return rig;
}

Rig load_rig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, "", "cannot open the rig file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_rig(ss.str(), path);
}

namespace {
// Shortest text that reads back to the same double, so written rigs stay readable.
std::string num(double v) {
  if (v == 0.0) v = 0.0;  // no "-0"
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}
std::vector<std::string> nums(std::initializer_list<double> values) {
  std::vector<std::string> out;
  for (double v : values) out.push_back(num(v));
  return out;
}
}  // namespace

std::string rig_to_yaml(const Rig& rig) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "name" << YAML::Value << rig.name;
  out << YAML::Key << "trigger_rate_hz" << YAML::Value << num(rig.trigger_rate_hz);
  if (!rig.stereo.left.empty()) {
    out << YAML::Key << "stereo" << YAML::Value << YAML::BeginMap << YAML::Key << "left"
        << YAML::Value << rig.stereo.left << YAML::Key << "right" << YAML::Value << rig.stereo.right
        << YAML::EndMap;
  }
  if (!rig.mono.empty()) out << YAML::Key << "mono" << YAML::Value << rig.mono;
  out << YAML::Key << "cameras" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, c] : rig.cameras) {
    out << YAML::Key << name << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "image_width" << YAML::Value << c.sensor.width;
    out << YAML::Key << "image_height" << YAML::Value << c.sensor.height;
    out << YAML::Key << "camera_matrix" << YAML::Value << YAML::BeginMap << YAML::Key << "rows"
        << YAML::Value << 3 << YAML::Key << "cols" << YAML::Value << 3 << YAML::Key << "data"
        << YAML::Value << YAML::Flow
        << nums({c.sensor.fx, 0, c.sensor.cx, 0, c.sensor.fy, c.sensor.cy, 0, 0, 1})
        << YAML::EndMap;
    out << YAML::Key << "distortion_model" << YAML::Value << "plumb_bob";
    out << YAML::Key << "distortion_coefficients" << YAML::Value << YAML::BeginMap << YAML::Key
        << "rows" << YAML::Value << 1 << YAML::Key << "cols" << YAML::Value << 5 << YAML::Key
        << "data" << YAML::Value << YAML::Flow
        << nums({c.sensor.distortion[0], c.sensor.distortion[1], c.sensor.distortion[2],
                 c.sensor.distortion[3], c.sensor.distortion[4]})
        << YAML::EndMap;
    if (c.pixel_size_um > 0)
      out << YAML::Key << "pixel_size_um" << YAML::Value << num(c.pixel_size_um);
    if (c.focal_length_mm > 0)
      out << YAML::Key << "focal_length_mm" << YAML::Value << num(c.focal_length_mm);
    out << YAML::Key << "binning_x" << YAML::Value << c.binning;
    out << YAML::Key << "binning_y" << YAML::Value << c.binning;
    out << YAML::Key << "roi" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key
        << "x_offset" << YAML::Value << c.roi.x_offset << YAML::Key << "y_offset" << YAML::Value
        << c.roi.y_offset << YAML::Key << "width" << YAML::Value << c.roi.width << YAML::Key
        << "height" << YAML::Value << c.roi.height << YAML::EndMap;
    const Mat3 R_vehicle_body =
        c.T_vehicle_camera.linear() * rotation_body_from_optical().transpose();
    const Vec3 rpy = rpy_from_rotation(R_vehicle_body) / kDeg;
    const Vec3 t = c.T_vehicle_camera.translation();
    out << YAML::Key << "T_vehicle_camera" << YAML::Value << YAML::BeginMap << YAML::Key
        << "translation_m" << YAML::Value << YAML::Flow << nums({t.x(), t.y(), t.z()}) << YAML::Key
        << "rpy_deg" << YAML::Value << YAML::Flow << nums({rpy.x(), rpy.y(), rpy.z()})
        << YAML::EndMap;
    out << YAML::EndMap;
  }
  out << YAML::EndMap << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace conesight::core
