// Scope: detect — network descriptions (presets, validation, JSON round trip, FLOPs), raw
// head decoding against the box encoding, and loading models: good ones run on both
// backends, bad files give errors naming the file.
#include "conesight/detect/detector.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "conesight/detect/network.h"
#include "conesight/train/detector_training.h"
#include "support/scratch.h"

namespace conesight::detect {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) { return testing::scratch_file("detector/" + name); }

TEST(Network, PresetsAreValidAndRoundTripThroughJson) {
  for (const std::string name : {"compact", "yolov3", "tiny"}) {
    const NetworkConfig c = network_preset(name);
    EXPECT_EQ(c.validate(), "") << name;
    const NetworkConfig back = network_config_from_json(to_json(c));
    EXPECT_EQ(to_json(back), to_json(c)) << name;
    EXPECT_EQ(c.head_stride(0), 8) << name;
    EXPECT_EQ(c.head_stride(2), 32) << name;
    EXPECT_EQ(c.max_stride(), 32) << name;
  }
  EXPECT_THROW(network_preset("yolov9"), std::invalid_argument);
}

TEST(Network, FlopsMatchAHandCount) {
  // One stem conv and one stage, one head: count the multiply-adds by hand.
  NetworkConfig c;
  c.stem_channels = 4;
  c.stem_stride = 2;
  c.stages = {{8, 1}};
  c.num_heads = 1;
  c.neck_convs = 1;
  c.anchors = {{4, 8}, {8, 16}, {16, 32}};
  c.input_width = 64;
  c.input_height = 32;
  ASSERT_EQ(c.validate(), "");
  const double s2 = 32 * 16, s4 = 16 * 8;              // output pixels at stride 2 and 4
  const double macs = 9 * 3 * 4 * s2 + 9 * 4 * 8 * s4  // stem, downsample
                      + (8 * 4 + 9 * 4 * 8) * s4       // residual block
                      + 8 * 4 * s4 + 9 * 4 * 8 * s4    // neck 1x1, pre-head 3x3
                      + 8 * 27 * s4;                   // head
  EXPECT_NEAR(c.gflops(64, 32), 2 * macs / 1e9, 1e-12);
}

TEST(Network, ValidationNamesTheProblem) {
  NetworkConfig c = compact_network();
  c.anchors.pop_back();
  EXPECT_NE(c.validate().find("anchors"), std::string::npos);
  c = compact_network();
  c.stages.resize(2);
  EXPECT_NE(c.validate().find("stages"), std::string::npos);
  nlohmann::json j = to_json(compact_network());
  j.erase("anchors");
  try {
    network_config_from_json(j);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'anchors': missing"), std::string::npos);
  }
}

TEST(Decode, RecoversTheEncodedBoxAndClass) {
  const NetworkConfig c = compact_network();
  const int per = 5 + c.num_classes;
  // Heads for a 64x32 image: strides 8, 16, 32 -> grids 8x4, 4x2, 2x1; all cells silent.
  std::vector<std::vector<float>> data;
  std::vector<HeadView> views;
  for (int h = 0; h < 3; ++h) {
    const int rows = 32 / c.head_stride(h), cols = 64 / c.head_stride(h);
    data.emplace_back(static_cast<std::size_t>(c.head_channels()) * rows * cols, -20.0f);
  }
  // One cone of anchor 4 (head 1, anchor 1), class yellow, box centred in cell (2, 1).
  const core::Box truth{30.2, 13.1, 41.7, 30.4};
  const BoxEncoding e = encode_box(truth, c.anchors[4], c.head_stride(1));
  const int rows = 2, cols = 4, a = 1;
  auto at = [&](int ch) -> float& {
    return data[1][(static_cast<std::size_t>(a * per + ch) * rows + e.cell_y) * cols + e.cell_x];
  };
  at(0) = static_cast<float>(e.tx);
  at(1) = static_cast<float>(e.ty);
  at(2) = static_cast<float>(e.tw);
  at(3) = static_cast<float>(e.th);
  at(4) = 6.0f;       // objectness 0.9975
  at(5 + 1) = 10.0f;  // yellow
  for (int h = 0; h < 3; ++h) {
    views.push_back(
        {data[h].data(), c.head_channels(), 32 / c.head_stride(h), 64 / c.head_stride(h)});
  }
  const auto dets = decode_heads(views, c, 0.5, 64, 32);
  ASSERT_EQ(dets.size(), 1u);
  EXPECT_EQ(dets[0].cone_class, core::ConeClass::kYellow);
  EXPECT_NEAR(dets[0].box.x_min, truth.x_min, 1e-4);
  EXPECT_NEAR(dets[0].box.y_max, truth.y_max, 1e-4);
  // score = sigmoid(6) * softmax: the other three class logits are -20.
  EXPECT_NEAR(dets[0].score, 1 / (1 + std::exp(-6.0)), 1e-6);
  // Above the cone's score nothing is left.
  EXPECT_TRUE(decode_heads(views, c, 0.999, 64, 32).empty());
  views.pop_back();
  EXPECT_THROW(decode_heads(views, c, 0.5, 64, 32), std::invalid_argument);
}

TEST(Decode, AWiderCentreRangeReachesPastTheCell) {
  // xy_scale 2: offset = 2 sigmoid(t) - 0.5, so a cell also places centres up to half a cell
  // beyond each of its edges (Darknet's scale_x_y, YOLOv5).
  const BoxSize anchor{10, 14};
  const core::Box truth{30.2, 13.1, 41.7, 30.4};
  for (const double s : {1.0, 1.2, 2.0}) {
    const BoxEncoding e = encode_box(truth, anchor, 16, s);
    const core::Box back = decode_box(e, anchor, 16, s);
    EXPECT_NEAR(back.x_min, truth.x_min, 1e-9) << s;
    EXPECT_NEAR(back.y_max, truth.y_max, 1e-9) << s;
  }
  BoxEncoding e;  // sigmoid(t) = 0.9 at cell (1, 1): offsets 1.3, past the cell's far edge
  e.tx = e.ty = std::log(0.9 / 0.1);
  e.cell_x = e.cell_y = 1;
  const core::Box b = decode_box(e, anchor, 16, 2.0);
  EXPECT_NEAR((b.x_min + b.x_max) / 2, 2.3 * 16 - 0.5, 1e-9);
  EXPECT_NEAR((b.y_min + b.y_max) / 2, 2.3 * 16 - 0.5, 1e-9);
  // decode_heads uses the network's own range.
  NetworkConfig c = compact_network();
  c.xy_scale = 2;
  const int rows = 32 / c.head_stride(0), cols = 64 / c.head_stride(0);
  std::vector<std::vector<float>> data;
  std::vector<HeadView> views;
  for (int h = 0; h < 3; ++h) {
    data.emplace_back(static_cast<std::size_t>(c.head_channels()) * (32 / c.head_stride(h)) *
                          (64 / c.head_stride(h)),
                      -20.0f);
  }
  const BoxEncoding t = encode_box(truth, c.anchors[0], c.head_stride(0), 2.0);
  const float values[] = {static_cast<float>(t.tx), static_cast<float>(t.ty),
                          static_cast<float>(t.tw), static_cast<float>(t.th), 6.0f};
  for (int ch = 0; ch < 5; ++ch) {
    data[0][(static_cast<std::size_t>(ch) * rows + t.cell_y) * cols + t.cell_x] = values[ch];
  }
  data[0][(static_cast<std::size_t>(5) * rows + t.cell_y) * cols + t.cell_x] = 10.0f;
  for (int h = 0; h < 3; ++h) {
    views.push_back(
        {data[h].data(), c.head_channels(), 32 / c.head_stride(h), 64 / c.head_stride(h)});
  }
  const auto dets = decode_heads(views, c, 0.5, 64, 32);
  ASSERT_EQ(dets.size(), 1u);
  EXPECT_NEAR(dets[0].box.x_min, truth.x_min, 1e-4);
  EXPECT_NEAR(dets[0].box.y_max, truth.y_max, 1e-4);
}

TEST(Network, TheCentreRangeIsStoredAndOlderFilesReadAsYolov3) {
  NetworkConfig c = compact_network();
  c.xy_scale = 2;
  EXPECT_EQ(network_config_from_json(to_json(c)).xy_scale, 2.0);
  nlohmann::json j = to_json(c);
  j.erase("xy_scale");  // a model file written before the key existed
  EXPECT_EQ(network_config_from_json(j).xy_scale, 1.0);
  c.xy_scale = 0.5;
  EXPECT_NE(c.validate().find("xy_scale"), std::string::npos) << c.validate();
}

TEST(Detector, BadModelFilesGiveErrorsNamingTheFile) {
  auto message = [](const fs::path& p) {
    try {
      Detector::load(p);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const fs::path missing = scratch("missing.pt");
  EXPECT_NE(message(missing).find("missing.pt: no such model file"), std::string::npos);
  const fs::path junk = scratch("junk.pt");
  std::ofstream(junk) << "not a model";
  EXPECT_NE(message(junk).find("junk.pt: not a conesight detector model"), std::string::npos);
  const fs::path other = scratch("model.tflite");
  std::ofstream(other) << "x";
  EXPECT_NE(message(other).find("unknown model type"), std::string::npos);
  const fs::path cfg = scratch("lonely.cfg");
  std::ofstream(cfg) << "[net]\n";
  EXPECT_NE(message(cfg).find("lonely.weights: missing"), std::string::npos);
  DetectorOptions bad;
  bad.nms_iou_threshold = 0;
  EXPECT_THROW(Detector::load(junk, bad), std::invalid_argument);
  bad = {};
  bad.box_fusion_iou = 1.5;
  EXPECT_NE(bad.validate().find("box_fusion_iou"), std::string::npos);
  EXPECT_THROW(Detector::load(junk, bad), std::invalid_argument);
  bad = {};
  bad.soft_nms_sigma = -0.1;
  EXPECT_NE(bad.validate().find("soft_nms_sigma"), std::string::npos);
  bad = {};
  bad.soft_nms_max_iou = 0;
  EXPECT_NE(bad.validate().find("soft_nms_max_iou"), std::string::npos);
}

TEST(Detector, RunsBatchesAndReportsBadImagesPerImage) {
  const fs::path model = scratch("tiny.pt");
  train::write_untrained_model(tiny_network(), 3, model);
  DetectorOptions o;
  o.score_threshold = 0.0;  // an untrained net: keep everything, NMS bounds the count
  o.max_detections = 7;
  Detector det = Detector::load(model, o);
  EXPECT_EQ(det.backend(), "libtorch");
  cv::Mat a(100, 70, CV_8UC3, cv::Scalar(90, 120, 140)), grey(64, 64, CV_8UC1, cv::Scalar(50));
  const auto out = det.detect({a, cv::Mat(), grey, a});
  ASSERT_EQ(out.size(), 4u);
  ASSERT_TRUE(out[0].ok());
  EXPECT_FALSE(out[1].ok());
  EXPECT_NE(out[1].error().message.find("empty image"), std::string::npos);
  ASSERT_TRUE(out[2].ok());
  ASSERT_TRUE(out[3].ok());
  EXPECT_LE(out[0]->size(), 7u);
  // The same image gives the same detections in a batch of two; boxes lie in the image.
  ASSERT_EQ(out[0]->size(), out[3]->size());
  for (std::size_t i = 0; i < out[0]->size(); ++i) {
    EXPECT_NEAR((*out[0])[i].score, (*out[3])[i].score, 1e-5);
    EXPECT_GE((*out[0])[i].box.x_min, -0.5);
    EXPECT_LE((*out[0])[i].box.x_max, 69.5);
    EXPECT_LE((*out[0])[i].box.y_max, 99.5);
  }
}

// The near pass runs the image shrunk: on an image that is another one doubled (each pixel 2x2),
// the half-size pass sees exactly that other image, so its boxes must be that image's boxes
// mapped onto the doubled one, only those at least near_pass_min_height_px tall, and only on an
// image at least near_pass_min_image_height_px tall.
TEST(Detector, NearPassAddsTheShrunkImagesBoxesMappedBack) {
  const fs::path model = scratch("tiny_near.pt");
  train::write_untrained_model(tiny_network(), 5, model);
  DetectorOptions o;
  o.score_threshold = 0.0;  // untrained: keep every box, so that each one can be compared
  o.nms_iou_threshold = 1.0;
  o.box_fusion_iou = 0;
  o.max_detections = 100000;
  o.near_pass_scale = 0;
  cv::Mat small(64, 96, CV_8UC3);
  cv::randu(small, 0, 255);
  cv::Mat doubled;
  cv::resize(small, doubled, cv::Size(), 2, 2, cv::INTER_NEAREST);
  Detector det = Detector::load(model, o);
  const auto plain = det.detect(doubled);
  const auto of_small = det.detect(small);
  ASSERT_TRUE(plain.ok());
  ASSERT_TRUE(of_small.ok());
  std::vector<Detection> mapped;
  for (Detection d : *of_small) {
    for (double* e : {&d.box.x_min, &d.box.x_max, &d.box.y_min, &d.box.y_max}) *e = *e * 2 + 0.5;
    mapped.push_back(d);
  }
  ASSERT_GE(mapped.size(), 2u);
  std::vector<double> heights;
  for (const auto& d : mapped) heights.push_back(d.box.height());
  std::nth_element(heights.begin(), heights.begin() + heights.size() / 2, heights.end());
  const double min_height = heights[heights.size() / 2];

  o.near_pass_scale = 0.5;
  o.near_pass_min_height_px = min_height;
  o.near_pass_min_image_height_px = doubled.rows + 1;  // too small an image: no near pass
  det.set_options(o);
  const auto gated = det.detect(doubled);
  ASSERT_TRUE(gated.ok());
  EXPECT_EQ(gated->size(), plain->size());
  o.near_pass_min_image_height_px = doubled.rows;
  det.set_options(o);
  const auto both = det.detect(doubled);
  ASSERT_TRUE(both.ok());
  auto found = [&](const Detection& want) {
    for (const auto& d : *both) {
      if (d.cone_class == want.cone_class && std::abs(d.score - want.score) < 1e-5 &&
          std::abs(d.box.x_min - want.box.x_min) < 1e-3 &&
          std::abs(d.box.x_max - want.box.x_max) < 1e-3 &&
          std::abs(d.box.y_min - want.box.y_min) < 1e-3 &&
          std::abs(d.box.y_max - want.box.y_max) < 1e-3) {
        return true;
      }
    }
    return false;
  };
  std::size_t tall = 0;
  for (const auto& d : mapped) {
    if (d.box.height() >= min_height) {
      ++tall;
      EXPECT_TRUE(found(d)) << "near-pass box of height " << d.box.height() << " missing";
    }
  }
  ASSERT_GT(tall, 0u);
  ASSERT_LT(tall, mapped.size());
  EXPECT_EQ(both->size(), plain->size() + tall);
  for (const auto& d : *plain) EXPECT_TRUE(found(d));

  DetectorOptions bad;
  bad.near_pass_scale = 1.0;
  EXPECT_NE(bad.validate().find("near_pass_scale"), std::string::npos);
  bad.near_pass_scale = -0.5;
  EXPECT_NE(bad.validate().find("near_pass_scale"), std::string::npos);
  bad = {};
  bad.near_pass_min_height_px = -1;
  EXPECT_NE(bad.validate().find("near_pass_min_height_px"), std::string::npos);
  bad = {};
  bad.near_pass_min_image_height_px = -1;
  EXPECT_NE(bad.validate().find("near_pass_min_image_height_px"), std::string::npos);
  EXPECT_THROW(det.set_options(bad), std::invalid_argument);
}

}  // namespace
}  // namespace conesight::detect
