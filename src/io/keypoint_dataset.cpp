#include "conesight/io/keypoint_dataset.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

namespace conesight::io {

namespace fs = std::filesystem;
using Points = std::array<core::Vec2, core::kNumKeypoints>;

namespace {

[[noreturn]] void fail(const fs::path& p, const std::string& why) {
  throw std::runtime_error(p.string() + ": " + why);
}

// Splits a CSV line with double-quoted fields.
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (char c : line) {
    if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      out.emplace_back();
    } else if (c != '\r') {
      out.back() += c;
    }
  }
  return out;
}

bool parse_point(const std::string& s, core::Vec2& p) {
  double x = 0, y = 0;
  char open = 0, comma = 0, close = 0;
  std::istringstream in(s);
  in >> std::ws >> open >> x >> std::ws >> comma >> y >> std::ws >> close;
  if (!in || open != '[' || comma != ',' || close != ']') return false;
  p = {x, y};
  return true;
}

KeypointDataset read_csv(const fs::path& csv) {
  std::ifstream in(csv);
  if (!in) fail(csv, "cannot read");
  KeypointDataset d;
  d.format = "rektnet-csv";
  d.image_dir =
      fs::exists(csv.parent_path() / "images") ? csv.parent_path() / "images" : csv.parent_path();
  std::string line;
  int row = 0;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty() || line == "\r") continue;
    std::vector<std::string> f = csv_fields(line);
    if (row == 1 && !f.empty() && f[0].find('.') == std::string::npos) continue;  // header
    if (f.size() < 1 + core::kNumKeypoints) {
      fail(csv, "row " + std::to_string(row) + ": " + std::to_string(f.size() - 1) +
                    " keypoints, expected 7");
    }
    KeypointEntry e;
    e.image = f[0];
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      if (!parse_point(f[1 + k], e.points[k])) {
        fail(csv, "row " + std::to_string(row) + ": keypoint " + std::to_string(k + 1) + " ('" +
                      f[1 + k] + "') is not \"[x, y]\"");
      }
    }
    d.entries.push_back(e);
  }
  return d;
}

KeypointDataset read_label_studio(const fs::path& json) {
  std::ifstream in(json);
  if (!in) fail(json, "cannot read");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    fail(json, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_array()) fail(json, "expected a list of entries");
  KeypointDataset d;
  d.format = "label-studio";
  d.image_dir = fs::exists(json.parent_path() / "images") ? json.parent_path() / "images"
                                                          : json.parent_path();
  for (std::size_t i = 0; i < j.size(); ++i) {
    const auto& e = j[i];
    const std::string where = "entry " + std::to_string(i);
    if (!e.contains("img") || !e["img"].is_string()) fail(json, where + ": no \"img\"");
    const std::string img = e["img"];
    if (!e.contains("kp-1") || !e["kp-1"].is_array() ||
        e["kp-1"].size() != static_cast<std::size_t>(core::kNumKeypoints)) {
      fail(json, where + " (" + img + "): needs 7 points in \"kp-1\", has " +
                     std::to_string(e.contains("kp-1") ? e["kp-1"].size() : 0));
    }
    Points pts;
    double w = 0, h = 0;
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      const auto& p = e["kp-1"][k];
      try {
        w = p.at("original_width").get<double>();
        h = p.at("original_height").get<double>();
        // Percent of the image, from its edge -> pixel centres at integers.
        pts[k] = {p.at("x").get<double>() / 100.0 * w - 0.5,
                  p.at("y").get<double>() / 100.0 * h - 0.5};
      } catch (const nlohmann::json::exception&) {
        fail(json, where + " (" + img + "): point " + std::to_string(k + 1) +
                       " needs x, y, original_width, original_height");
      }
    }
    KeypointEntry entry;
    entry.image = img;
    entry.points = canonical_keypoint_order(pts, w, h, &entry.axis_ordered);
    d.entries.push_back(entry);
  }
  return d;
}

}  // namespace

KeypointDataset open_keypoint_dataset(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    if (fs::exists(path / "keypoints.csv")) return read_csv(path / "keypoints.csv");
    if (fs::exists(path / "ann.json")) return read_label_studio(path / "ann.json");
    fail(path, "no keypoints.csv (RektNet CSV) or ann.json (Label Studio) in it");
  }
  if (!fs::exists(path, ec)) fail(path, "no such file or directory");
  if (path.extension() == ".csv") return read_csv(path);
  if (path.extension() == ".json") return read_label_studio(path);
  fail(path, "unknown keypoint label format (expected .csv or .json)");
}

core::Result<KeypointSample> load_keypoint_sample(const KeypointDataset& d, std::size_t index) {
  KeypointSample s;
  s.entry = d.entries.at(index);
  const fs::path p = d.image_dir / s.entry.image;
  std::error_code ec;
  if (!fs::exists(p, ec)) return core::fail(p.string() + ": missing image");
  s.image = cv::imread(p.string(), cv::IMREAD_COLOR);
  if (s.image.empty()) return core::fail(p.string() + ": cannot decode image (corrupt?)");
  return s;
}

Points canonical_keypoint_order(const Points& in, double width, double height, bool* axis_ordered) {
  Points out;
  if (width <= height) {
    if (axis_ordered) *axis_ordered = false;
    std::array<int, 7> idx;
    std::iota(idx.begin(), idx.end(), 0);
    std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return in[a].y() < in[b].y(); });
    out[0] = in[idx[0]];
    for (int pair = 0; pair < 3; ++pair) {
      core::Vec2 a = in[idx[1 + 2 * pair]], b = in[idx[2 + 2 * pair]];
      if (b.x() < a.x()) std::swap(a, b);
      out[1 + 2 * pair] = a;
      out[2 + 2 * pair] = b;
    }
    return out;
  }
  if (axis_ordered) *axis_ordered = true;
  // Principal axis of the points.
  core::Vec2 mean = core::Vec2::Zero();
  for (const auto& p : in) mean += p / 7.0;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : in) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  core::Vec2 d = es.eigenvectors().col(1);
  // The apex is alone at its end of the axis; the base has two points side by side.
  std::array<int, 7> idx;
  std::iota(idx.begin(), idx.end(), 0);
  auto along = [&](int i) { return (in[i] - mean).dot(d); };
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return along(a) < along(b); });
  const double gap_low = along(idx[1]) - along(idx[0]);
  const double gap_high = along(idx[6]) - along(idx[5]);
  if (gap_high > gap_low) {  // apex at the high end: flip so that d points apex -> base
    d = -d;
    std::reverse(idx.begin(), idx.end());
  }
  const core::Vec2 left(-d.y(), d.x());  // for an upright cone (d = +y) this is -x
  out[0] = in[idx[0]];
  for (int pair = 0; pair < 3; ++pair) {
    core::Vec2 a = in[idx[1 + 2 * pair]], b = in[idx[2 + 2 * pair]];
    if ((b - a).dot(left) > 0) std::swap(a, b);  // a is the left one
    out[1 + 2 * pair] = a;
    out[2 + 2 * pair] = b;
  }
  return out;
}

}  // namespace conesight::io
