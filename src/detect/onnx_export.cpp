// Writes a conesight network as an ONNX model (opset 11) with raw YOLO heads, plus the
// sidecar .json the OpenCV DNN backend reads. No ONNX library is packaged for C++ on Debian,
// and the few messages needed (model, graph, node, attribute, tensor, value info) are small,
// so the protobuf wire format is written here directly (onnx.proto3 field numbers).
// Batch norms are folded into their convolutions by the inference path's own fuse().
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "conesight/detect/detector.h"
#include "yolo_net.h"

namespace conesight::detect {
namespace {

/// One protobuf message being written (wire types: 0 varint, 2 length-delimited, 5 fixed32).
class Message {
 public:
  Message& integer(int field, std::int64_t v) {
    key(field, 0);
    varint(static_cast<std::uint64_t>(v));
    return *this;
  }
  Message& bytes(int field, const std::string& s) {
    key(field, 2);
    varint(s.size());
    buf_ += s;
    return *this;
  }
  Message& message(int field, const Message& m) { return bytes(field, m.buf_); }
  Message& real(int field, float v) {
    key(field, 5);
    char b[4];
    std::memcpy(b, &v, 4);  // protobuf's fixed32 is little-endian, as are x86 and ARM
    buf_.append(b, 4);
    return *this;
  }
  const std::string& data() const { return buf_; }

 private:
  void key(int field, int wire) { varint((static_cast<std::uint64_t>(field) << 3) | wire); }
  void varint(std::uint64_t v) {
    while (v >= 0x80) {
      buf_.push_back(static_cast<char>((v & 0x7f) | 0x80));
      v >>= 7;
    }
    buf_.push_back(static_cast<char>(v));
  }
  std::string buf_;
};

// "t12", "n3", "w7": value, node and initializer names. (Not `"t" + std::to_string(i)`: GCC 12
// warns falsely (-Wrestrict) on that at -O3.)
std::string numbered(char prefix, std::size_t i) {
  std::string s(1, prefix);
  s += std::to_string(i);
  return s;
}

// onnx.proto field numbers and enums.
constexpr int kFloat = 1;  // TensorProto.DataType FLOAT
enum AttrType { kAttrFloat = 1, kAttrInt = 2, kAttrString = 3, kAttrInts = 7 };

Message attr_ints(const std::string& name, const std::vector<std::int64_t>& v) {
  Message a;
  a.bytes(1, name);
  for (auto x : v) a.integer(8, x);
  a.integer(20, kAttrInts);
  return a;
}
Message attr_int(const std::string& name, std::int64_t v) {
  Message a;
  a.bytes(1, name).integer(3, v).integer(20, kAttrInt);
  return a;
}
Message attr_float(const std::string& name, float v) {
  Message a;
  a.bytes(1, name).real(2, v).integer(20, kAttrFloat);
  return a;
}
Message attr_string(const std::string& name, const std::string& v) {
  Message a;
  a.bytes(1, name).bytes(4, v).integer(20, kAttrString);
  return a;
}

Message value_info(const std::string& name, const std::vector<std::int64_t>& dims) {
  Message shape;
  for (auto d : dims) shape.message(1, Message().integer(1, d));
  Message tensor_type;
  tensor_type.integer(1, kFloat).message(2, shape);
  Message type;
  type.message(1, tensor_type);
  Message v;
  v.bytes(1, name).message(2, type);
  return v;
}

class OnnxWriter {
 public:
  /// conv + folded batch norm + leaky ReLU; returns the output's name.
  std::string conv_bn(const internal::ConvBn& c, const std::string& in) {
    // The weights ConvBnImpl::fuse() folded (export_onnx fuses the loaded network first).
    const std::string y = conv(in, c->fused_weight, c->fused_bias, c->kernel, c->stride);
    return node("LeakyRelu", {y}, {attr_float("alpha", static_cast<float>(c->slope))});
  }
  std::string head(const torch::nn::Conv2d& c, const std::string& in) {
    return conv(in, c->weight, c->bias, 1, 1);
  }
  std::string add(const std::string& a, const std::string& b) { return node("Add", {a, b}, {}); }
  std::string concat(const std::vector<std::string>& in) {
    return node("Concat", in, {attr_int("axis", 1)});
  }
  std::string upsample2(const std::string& in) {
    const std::string roi = initializer(torch::zeros({0}));
    const std::string scales = initializer(torch::tensor({1.0f, 1.0f, 2.0f, 2.0f}));
    return node("Resize", {in, roi, scales},
                {attr_string("mode", "nearest"),
                 attr_string("coordinate_transformation_mode", "asymmetric"),
                 attr_string("nearest_mode", "floor")});
  }
  /// Renames a value into a graph output (an Identity node).
  void output(const std::string& value, const std::string& name,
              const std::vector<std::int64_t>& dims) {
    graph_.message(1, Message()
                          .bytes(1, value)
                          .bytes(2, name)
                          .bytes(3, numbered('n', nodes_++))
                          .bytes(4, "Identity"));
    outputs_.emplace_back(name, dims);
  }
  std::string model(const std::string& input, const std::vector<std::int64_t>& input_dims,
                    const std::string& graph_name) {
    Message graph = graph_;
    graph.bytes(2, graph_name);
    for (const Message& t : initializers_) graph.message(5, t);
    graph.message(11, value_info(input, input_dims));
    for (const auto& [name, dims] : outputs_) graph.message(12, value_info(name, dims));
    Message m;
    m.integer(1, 6);  // IR version 6 (ONNX 1.7), the one that goes with opset 11
    m.bytes(2, "conesight");
    m.message(8, Message().bytes(1, "").integer(2, 11));
    m.message(7, graph);
    return m.data();
  }

 private:
  std::string conv(const std::string& in, const torch::Tensor& w, const torch::Tensor& b,
                   int kernel, int stride) {
    const std::int64_t p = kernel / 2;
    return node("Conv", {in, initializer(w), initializer(b)},
                {attr_ints("kernel_shape", {kernel, kernel}), attr_ints("pads", {p, p, p, p}),
                 attr_ints("strides", {stride, stride})});
  }
  std::string initializer(const torch::Tensor& t) {
    const torch::Tensor c = t.detach().to(torch::kFloat32).contiguous();
    const std::string name = numbered('w', initializers_.size());
    Message m;
    for (auto d : c.sizes()) m.integer(1, d);
    m.integer(2, kFloat);
    m.bytes(8, name);
    m.bytes(9, c.numel() == 0 ? std::string()
                              : std::string(reinterpret_cast<const char*>(c.data_ptr<float>()),
                                            static_cast<std::size_t>(c.numel()) * sizeof(float)));
    initializers_.push_back(m);
    return name;
  }
  std::string node(const std::string& op, const std::vector<std::string>& in,
                   const std::vector<Message>& attrs) {
    const std::string out = numbered('t', nodes_);
    Message n;
    for (const auto& i : in) n.bytes(1, i);
    n.bytes(2, out).bytes(3, numbered('n', nodes_++)).bytes(4, op);
    for (const auto& a : attrs) n.message(5, a);
    graph_.message(1, n);
    return out;
  }
  Message graph_;  // nodes so far (field 1)
  std::vector<Message> initializers_;
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> outputs_;
  std::size_t nodes_ = 0;
};

}  // namespace

void export_onnx(const std::filesystem::path& model, const std::filesystem::path& out_stem) {
  internal::LoadedModel m = internal::load_model(model);
  const NetworkConfig& cfg = m.config;
  auto& net = m.net;
  net->fuse();
  OnnxWriter w;
  // The same walk as YoloNetImpl::forward.
  std::string x = w.conv_bn(net->stem, "images");
  std::vector<std::string> features;
  for (std::size_t i = 0; i < cfg.stages.size(); ++i) {
    x = w.conv_bn(net->downsample[i], x);
    for (auto& b : net->blocks[i]) x = w.add(x, w.conv_bn(b->expand, w.conv_bn(b->reduce, x)));
    features.push_back(x);
  }
  const int n_stages = static_cast<int>(cfg.stages.size());
  std::vector<std::string> heads(cfg.num_heads);
  std::string up;
  for (int h = cfg.num_heads - 1; h >= 0; --h) {
    std::string y = features[n_stages - cfg.num_heads + h];
    if (!up.empty()) y = w.concat({up, y});  // upsampled first, as the network does
    for (auto& n : net->neck[h]) y = w.conv_bn(n, y);
    heads[h] = w.head(net->head[h], w.conv_bn(net->pre_head[h], y));
    if (h > 0) up = w.upsample2(w.conv_bn(net->lateral[h], y));
  }
  for (int h = 0; h < cfg.num_heads; ++h) {
    w.output(heads[h], std::string("head").append(std::to_string(h)),
             {1, cfg.head_channels(), cfg.input_height / cfg.head_stride(h),
              cfg.input_width / cfg.head_stride(h)});
  }
  std::error_code ec;
  if (!out_stem.parent_path().empty()) {
    std::filesystem::create_directories(out_stem.parent_path(), ec);
  }
  const std::string onnx = w.model("images", {1, 3, cfg.input_height, cfg.input_width}, cfg.name);
  internal::write_file(out_stem.string() + ".onnx", onnx.data(), onnx.size());
  const std::string side =
      nlohmann::json{{"network", to_json(cfg)}, {"source", model.filename().string()}}.dump(2);
  internal::write_file(out_stem.string() + ".json", side.data(), side.size());
}

}  // namespace conesight::detect
