#include "conesight/detect/network.h"

#include <stdexcept>

namespace conesight::detect {

std::string NetworkConfig::validate() const {
  if (std::string why = validate_shape(); !why.empty()) return why;
  if (static_cast<int>(anchors.size()) != num_heads * anchors_per_head) {
    return "anchors: need num_heads * anchors_per_head = " +
           std::to_string(num_heads * anchors_per_head) + " sizes, got " +
           std::to_string(anchors.size());
  }
  for (const auto& a : anchors) {
    if (!(a.width > 0) || !(a.height > 0)) return "anchors: sizes must be positive";
  }
  return {};
}

std::string NetworkConfig::validate_shape() const {
  if (num_classes < 1) return "num_classes: must be at least 1";
  if (stem_channels < 1) return "stem_channels: must be at least 1";
  if (stem_stride != 1 && stem_stride != 2) return "stem_stride: must be 1 or 2";
  if (num_heads < 1) return "num_heads: must be at least 1";
  if (static_cast<int>(stages.size()) < num_heads) {
    return "stages: need at least num_heads (" + std::to_string(num_heads) + ")";
  }
  for (std::size_t i = 0; i < stages.size(); ++i) {
    if (stages[i].channels < 4 || stages[i].channels % 4 != 0) {
      return "stages[" + std::to_string(i) + "].channels: must be a positive multiple of 4";
    }
    if (stages[i].blocks < 0) return "stages[" + std::to_string(i) + "].blocks: must be >= 0";
  }
  if (neck_convs != 1 && neck_convs != 3 && neck_convs != 5) return "neck_convs: must be 1, 3 or 5";
  if (anchors_per_head < 1) return "anchors_per_head: must be at least 1";
  if (input_width < 1 || input_height < 1 || input_width % max_stride() != 0 ||
      input_height % max_stride() != 0) {
    return "input_width, input_height: must be positive multiples of the largest stride (" +
           std::to_string(max_stride()) + ")";
  }
  if (!(leaky_slope >= 0 && leaky_slope < 1)) return "leaky_slope: must be in [0, 1)";
  if (!(xy_scale >= 1 && xy_scale <= 3)) return "xy_scale: must be in [1, 3]";
  return {};
}

int NetworkConfig::head_stride(int h) const {
  const int stage = static_cast<int>(stages.size()) - num_heads + h;
  return stem_stride << (stage + 1);
}

int NetworkConfig::max_stride() const { return stem_stride << static_cast<int>(stages.size()); }

double NetworkConfig::gflops(int width, int height) const {
  double flops = 0;
  auto conv = [&](int cin, int cout, int k, int stride_at_output) {
    const double hw = static_cast<double>(width) / stride_at_output *
                      (static_cast<double>(height) / stride_at_output);
    flops += 2.0 * k * k * cin * cout * hw;
  };
  conv(3, stem_channels, 3, stem_stride);
  int c = stem_channels;
  std::vector<int> out_channels;
  for (std::size_t i = 0; i < stages.size(); ++i) {
    const int s = stem_stride << (i + 1);
    conv(c, stages[i].channels, 3, s);
    c = stages[i].channels;
    for (int b = 0; b < stages[i].blocks; ++b) {
      conv(c, c / 2, 1, s);
      conv(c / 2, c, 3, s);
    }
    out_channels.push_back(c);
  }
  int lateral = 0;
  for (int h = num_heads - 1; h >= 0; --h) {
    const int stage = static_cast<int>(stages.size()) - num_heads + h;
    const int s = head_stride(h);
    const int cs = out_channels[stage];
    int cin = cs + lateral;
    for (int k = 0; k < neck_convs; ++k) {
      const int cout = k % 2 == 0 ? cs / 2 : cs;
      conv(cin, cout, k % 2 == 0 ? 1 : 3, s);
      cin = cout;
    }
    conv(cs / 2, cs, 3, s);
    conv(cs, head_channels(), 1, s);
    if (h > 0) {
      conv(cs / 2, cs / 4, 1, s);
      lateral = cs / 4;
    }
  }
  return flops / 1e9;
}

std::vector<BoxSize> default_anchors() {
  // conesight anchors -k 9 on the recipe's prepared synthetic training set (800x320).
  return {{3, 5}, {4, 9}, {7, 11}, {8, 17}, {12, 23}, {17, 33}, {25, 48}, {38, 72}, {62, 118}};
}

NetworkConfig compact_network() {
  NetworkConfig c;
  c.name = "compact";
  c.stem_channels = 16;
  c.stem_stride = 2;
  c.stages = {{24, 1}, {48, 2}, {96, 2}, {192, 1}};
  c.neck_convs = 1;
  c.anchors = default_anchors();
  return c;
}

NetworkConfig yolov3_network() {
  NetworkConfig c;
  c.name = "yolov3";
  c.stem_channels = 32;
  c.stem_stride = 1;
  c.stages = {{64, 1}, {128, 2}, {256, 8}, {512, 8}, {1024, 4}};
  c.neck_convs = 5;
  c.anchors = default_anchors();
  return c;
}

NetworkConfig tiny_network() {
  NetworkConfig c;
  c.name = "tiny";
  c.stem_channels = 8;
  c.stem_stride = 2;
  c.stages = {{16, 0}, {16, 1}, {32, 0}, {32, 0}};
  c.neck_convs = 1;
  c.anchors = default_anchors();
  return c;
}

NetworkConfig network_preset(const std::string& name) {
  if (name == "compact") return compact_network();
  if (name == "yolov3") return yolov3_network();
  if (name == "tiny") return tiny_network();
  throw std::invalid_argument("unknown network preset '" + name +
                              "' (known: compact, yolov3, tiny)");
}

nlohmann::json to_json(const NetworkConfig& c) {
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& s : c.stages) stages.push_back({{"channels", s.channels}, {"blocks", s.blocks}});
  nlohmann::json anchors = nlohmann::json::array();
  for (const auto& a : c.anchors) anchors.push_back({a.width, a.height});
  return {{"name", c.name},
          {"num_classes", c.num_classes},
          {"stem_channels", c.stem_channels},
          {"stem_stride", c.stem_stride},
          {"stages", stages},
          {"neck_convs", c.neck_convs},
          {"num_heads", c.num_heads},
          {"anchors_per_head", c.anchors_per_head},
          {"anchors", anchors},
          {"input_width", c.input_width},
          {"input_height", c.input_height},
          {"leaky_slope", c.leaky_slope},
          {"xy_scale", c.xy_scale}};
}

namespace {

template <typename T>
T get(const nlohmann::json& j, const char* key) {
  if (!j.contains(key)) throw std::invalid_argument(std::string("'") + key + "': missing");
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw std::invalid_argument(std::string("'") + key + "': wrong type");
  }
}

}  // namespace

NetworkConfig network_config_from_json(const nlohmann::json& j) {
  if (!j.is_object()) throw std::invalid_argument("network: not an object");
  NetworkConfig c;
  c.name = get<std::string>(j, "name");
  c.num_classes = get<int>(j, "num_classes");
  c.stem_channels = get<int>(j, "stem_channels");
  c.stem_stride = get<int>(j, "stem_stride");
  c.stages.clear();
  for (const auto& s : get<nlohmann::json>(j, "stages")) {
    c.stages.push_back({get<int>(s, "channels"), get<int>(s, "blocks")});
  }
  c.neck_convs = get<int>(j, "neck_convs");
  c.num_heads = get<int>(j, "num_heads");
  c.anchors_per_head = get<int>(j, "anchors_per_head");
  c.anchors.clear();
  for (const auto& a : get<nlohmann::json>(j, "anchors")) {
    if (!a.is_array() || a.size() != 2 || !a[0].is_number() || !a[1].is_number()) {
      throw std::invalid_argument("'anchors': each must be [width, height]");
    }
    c.anchors.push_back({a[0].get<double>(), a[1].get<double>()});
  }
  c.input_width = get<int>(j, "input_width");
  c.input_height = get<int>(j, "input_height");
  c.leaky_slope = get<double>(j, "leaky_slope");
  // Model files written before the key existed decode as YOLOv3 does.
  if (j.contains("xy_scale")) c.xy_scale = get<double>(j, "xy_scale");
  if (std::string why = c.validate(); !why.empty()) throw std::invalid_argument(why);
  return c;
}

}  // namespace conesight::detect
