#include "conesight/io/yolo_dataset.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

namespace conesight::io {
namespace {

namespace fs = std::filesystem;

bool is_image(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".bmp";
}

}  // namespace

YoloDataset open_yolo_dataset(const fs::path& dir) {
  const fs::path yaml = dir / "data.yaml";
  if (!fs::exists(yaml)) throw std::runtime_error(yaml.string() + ": missing (the class names)");
  YAML::Node root;
  try {
    root = YAML::LoadFile(yaml.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(yaml.string() + ": not valid YAML: " + e.what());
  }
  const YAML::Node names = root["names"];
  if (!names) throw std::runtime_error(yaml.string() + ": 'names' is missing");
  YoloDataset ds;
  ds.root = dir;
  if (names.IsSequence()) {
    for (const auto& n : names) ds.class_names.push_back(n.as<std::string>());
  } else if (names.IsMap()) {  // {0: blue_cone, 1: ...}
    std::vector<std::pair<int, std::string>> entries;
    for (const auto& kv : names)
      entries.emplace_back(kv.first.as<int>(), kv.second.as<std::string>());
    std::sort(entries.begin(), entries.end());
    for (std::size_t i = 0; i < entries.size(); ++i) {
      if (entries[i].first != static_cast<int>(i))
        throw std::runtime_error(yaml.string() + ": 'names' must number the classes 0..n-1");
      ds.class_names.push_back(entries[i].second);
    }
  } else {
    throw std::runtime_error(yaml.string() + ": 'names' must be a list or a map");
  }
  if (root["nc"] && root["nc"].as<int>() != static_cast<int>(ds.class_names.size()))
    throw std::runtime_error(yaml.string() + ": 'nc' is " + root["nc"].as<std::string>() +
                             " but 'names' has " + std::to_string(ds.class_names.size()));
  for (const std::string& n : ds.class_names) {
    const auto c = core::parse_cone_class(n);
    if (!c)
      throw std::runtime_error(yaml.string() + ": class name '" + n +
                               "' is not a cone class (expected e.g. blue_cone, yellow_cone, "
                               "orange_cone, large_orange_cone)");
    ds.class_map.push_back(*c);
  }
  const fs::path images = dir / "images";
  if (!fs::is_directory(images)) throw std::runtime_error(images.string() + ": no images folder");
  // Lexically, not fs::relative: that resolves symlinks, and a set whose images/ holds links
  // to files elsewhere would get paths that lead out of it and no label files.
  for (const auto& e : fs::recursive_directory_iterator(images))
    if (e.is_regular_file() && is_image(e.path()))
      ds.images.push_back(e.path().lexically_relative(dir));
  std::sort(ds.images.begin(), ds.images.end());
  return ds;
}

core::Result<YoloSample> load_yolo_sample(const YoloDataset& ds, std::size_t index,
                                          bool load_image) {
  const fs::path rel = ds.images.at(index);
  const fs::path image_path = ds.root / rel;
  YoloSample s;
  s.image_path = rel.string();
  cv::Mat img = cv::imread(image_path.string(), cv::IMREAD_COLOR);
  if (img.empty()) return core::fail(image_path.string() + ": cannot be read as an image");
  s.width = img.cols;
  s.height = img.rows;
  if (load_image) s.image = img;
  // labels/<same relative path below images/ with .txt>
  fs::path label_rel = rel.lexically_relative("images");
  label_rel.replace_extension(".txt");
  const fs::path label_path = ds.root / "labels" / label_rel;
  std::ifstream in(label_path);
  if (!in) return core::fail(label_path.string() + ": missing label file");
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    int cls = -1;
    double cx, cy, w, h;
    if (!(ls >> cls >> cx >> cy >> w >> h))
      return core::fail(label_path.string() + ":" + std::to_string(line_no) +
                        ": expected 'cls cx cy w h'");
    if (cls < 0 || cls >= static_cast<int>(ds.class_map.size()))
      return core::fail(label_path.string() + ":" + std::to_string(line_no) + ": class " +
                        std::to_string(cls) + " is not in data.yaml's names");
    if (!(w > 0 && h > 0 && w <= 1.5 && h <= 1.5))
      return core::fail(label_path.string() + ":" + std::to_string(line_no) +
                        ": box size must be in (0, 1]");
    // Normalised 0..1 spans the image edges, pixel edges run from -0.5 to W - 0.5.
    YoloBox b;
    b.cone_class = ds.class_map[cls];
    b.box = {(cx - w / 2) * s.width - 0.5, (cy - h / 2) * s.height - 0.5,
             (cx + w / 2) * s.width - 0.5, (cy + h / 2) * s.height - 0.5};
    s.boxes.push_back(b);
  }
  return s;
}

}  // namespace conesight::io
