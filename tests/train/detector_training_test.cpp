// Scope: train — the five-term loss (zero at a perfect prediction, positive otherwise), a tiny
// network overfitting a handful of images, same seed same run, resume equals an uninterrupted
// run, the Darknet export running identically in OpenCV DNN, and bad data/config/model files.
#include "conesight/train/detector_training.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "conesight/core/random.h"
#include "conesight/core/result.h"
#include "conesight/detect/detector.h"
#include "conesight/eval/detection_metrics.h"
#include "conesight/io/dataset_prepare.h"
#include "detect/yolo_net.h"
#include "support/scratch.h"
#include "train/detector_loss.h"
#include "train/training_util.h"

namespace conesight::train {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) { return testing::scratch_dir("train/" + name); }

// A YOLO dataset of n W x H images with 2-3 cone-like triangles each (blue, yellow, orange).
fs::path write_dataset(const std::string& name, int n, int w, int h, std::uint64_t seed) {
  const fs::path dir = scratch(name);
  fs::create_directories(dir / "images");
  fs::create_directories(dir / "labels");
  std::ofstream(dir / "data.yaml")
      << "nc: 4\nnames: [blue_cone, yellow_cone, orange_cone, large_orange_cone]\n";
  core::Rng rng(seed);
  const cv::Scalar colours[3] = {{200, 70, 20}, {20, 210, 230}, {10, 110, 250}};
  for (int i = 0; i < n; ++i) {
    cv::Mat img(h, w, CV_8UC3, cv::Scalar(70, 110, 90));
    cv::Mat noise(h, w, CV_8UC3);
    cv::RNG(seed + i).fill(noise, cv::RNG::UNIFORM, 0, 30);
    img += noise;
    std::ofstream labels(dir / "labels" / (std::to_string(i) + ".txt"));
    const int cones = rng.uniform_int(2, 3);
    for (int k = 0; k < cones; ++k) {
      const int cls = rng.uniform_int(0, 2);
      const int ch = rng.uniform_int(14, 26), cw = ch * 2 / 3;
      const int x0 = (k * w) / cones + rng.uniform_int(2, w / cones - cw - 2);
      const int y0 = rng.uniform_int(2, h - ch - 2);
      const std::vector<cv::Point> tri = {
          {x0, y0 + ch - 1}, {x0 + cw - 1, y0 + ch - 1}, {x0 + (cw - 1) / 2, y0}};
      cv::fillConvexPoly(img, tri, colours[cls]);
      cv::line(img, {x0 + cw / 4, y0 + ch / 2}, {x0 + 3 * cw / 4, y0 + ch / 2},
               cv::Scalar(240, 240, 240), 2);
      labels << cls << ' '  // blue, yellow, orange: data.yaml's order
             << (x0 + cw / 2.0) / w << ' ' << (y0 + ch / 2.0) / h << ' ' << double(cw) / w << ' '
             << double(ch) / h << '\n';
    }
    cv::imwrite((dir / "images" / (std::to_string(i) + ".png")).string(), img);
  }
  return dir;
}

detect::NetworkConfig small_net(int w, int h) {
  detect::NetworkConfig c = detect::tiny_network();
  c.input_width = w;
  c.input_height = h;
  return c;
}

DetectorTrainOptions quick_options(const fs::path& data, const fs::path& out, int w, int h) {
  DetectorTrainOptions o;
  o.train_data = {data};
  o.out = out;
  o.network = small_net(w, h);
  o.augment.enabled = false;
  o.batch_size = 2;
  o.epochs = 3;
  o.warmup_steps = 0;
  o.learning_rate = 3e-3;
  o.checkpoint_every = 1000;
  o.log_every = 1000;
  // One thread: ctest runs tests side by side, and two libtorch threads spin-wait against any
  // other process on the second core (a 4 s test took 6 minutes that way).
  o.threads = 1;
  return o;
}

void quiet(const std::string&) {}

// --- the loss --------------------------------------------------------------------------

struct PerfectHeads {
  std::vector<torch::Tensor> heads;
  std::vector<std::vector<io::YoloBox>> truth;
};

PerfectHeads perfect(const detect::NetworkConfig& c) {
  PerfectHeads p;
  const int A = c.anchors_per_head, per = 5 + c.num_classes;
  p.truth = {{{core::ConeClass::kYellow, {10.2, 4.1, 17.9, 16.3}},
              {core::ConeClass::kBlue, {30.0, 2.0, 52.5, 30.2}}}};
  for (int h = 0; h < c.num_heads; ++h) {
    const int H = c.input_height / c.head_stride(h), W = c.input_width / c.head_stride(h);
    torch::Tensor t = torch::zeros({1, A, per, H, W});
    t.select(2, 4).fill_(-40);  // confident background everywhere
    p.heads.push_back(t);
  }
  for (const auto& b : p.truth[0]) {
    int best = 0;
    double best_iou = -1;
    for (int k = 0; k < c.num_heads * A; ++k) {
      const double v = detect::size_iou({b.box.width(), b.box.height()}, c.anchors[k]);
      if (v > best_iou) best_iou = v, best = k;
    }
    const int h = best / A, a = best % A;
    const auto e = detect::encode_box(b.box, c.anchors[best], c.head_stride(h));
    auto cell = p.heads[h][0][a];
    cell[0][e.cell_y][e.cell_x] = e.tx;
    cell[1][e.cell_y][e.cell_x] = e.ty;
    cell[2][e.cell_y][e.cell_x] = e.tw;
    cell[3][e.cell_y][e.cell_x] = e.th;
    cell[4][e.cell_y][e.cell_x] = 40;
    for (int k = 0; k < c.num_classes; ++k) {
      cell[5 + k][e.cell_y][e.cell_x] = k == static_cast<int>(b.cone_class) ? 40 : -40;
    }
  }
  for (auto& t : p.heads) {
    t = t.view({1, A * per, t.size(3), t.size(4)}).clone().set_requires_grad(true);
  }
  return p;
}

double max_grad(const std::vector<torch::Tensor>& heads) {
  double m = 0;
  for (const auto& t : heads) m = std::max(m, t.grad().abs().max().item<double>());
  return m;
}

TEST(DetectorLoss, ZeroWithZeroGradientAtAPerfectPrediction) {
  const detect::NetworkConfig c = small_net(64, 32);
  PerfectHeads p = perfect(c);
  LossGains g;
  g.extra_anchor_iou = 0;  // perfect() fills the best anchor of each cone only
  internal::LossTerms L = internal::yolo_loss(p.heads, p.truth, c, g);
  L.total.backward();
  // float32: sigmoid(logit(f)) returns f to ~1e-8, which is what is left of the gradient.
  EXPECT_LT(L.total.item<double>(), 1e-7);
  EXPECT_LT(max_grad(p.heads), 1e-6);
  // The positives were found: the foreground term is defined and ~0, not the empty fallback.
  EXPECT_LT(L.fg.item<double>(), 1e-9);
}

TEST(DetectorLoss, PositiveAndPullingBackWhenAnyTermIsWrong) {
  const detect::NetworkConfig c = small_net(64, 32);
  LossGains g;
  g.extra_anchor_iou = 0;
  // Each perturbation moves one term off its optimum.
  const std::vector<std::pair<std::string, std::function<void(torch::Tensor&)>>> cases = {
      {"xy", [](torch::Tensor& t) { t.add_(0.7); }},  // shifts every channel incl. x, y
      {"bg", [](torch::Tensor& t) { t[0][4][0][0] = 3.0; }},
  };
  for (const auto& [name, change] : cases) {
    PerfectHeads p = perfect(c);
    {
      torch::NoGradGuard ng;
      for (auto& t : p.heads) change(t);
    }
    internal::LossTerms L = internal::yolo_loss(p.heads, p.truth, c, g);
    L.total.backward();
    EXPECT_GT(L.total.item<double>(), 1e-4) << name;
    EXPECT_GT(max_grad(p.heads), 1e-5) << name;
  }
  // A wrong class alone: only the class term rises.
  PerfectHeads p = perfect(c);
  internal::LossTerms ok = internal::yolo_loss(p.heads, p.truth, c, g);
  LossGains only_cls{1, 0, 0, 0, 0, 0.5, 0};
  {
    torch::NoGradGuard ng;
    for (auto& t : p.heads) {  // swaps which class is confident, at every anchor
      for (int a = 0; a < c.anchors_per_head; ++a)
        t.narrow(1, a * (5 + c.num_classes) + 5, 4).neg_();
    }
  }
  internal::LossTerms bad = internal::yolo_loss(p.heads, p.truth, c, only_cls);
  EXPECT_GT(bad.cls.item<double>(), 10.0);
  EXPECT_NEAR(bad.total.item<double>(), bad.cls.item<double>(), 1e-9);
  EXPECT_LT(ok.cls.item<double>(), 1e-9);
}

TEST(DetectorLoss, CompleteIouOfKnownPairs) {
  // (centre x, centre y, width, height)
  auto ciou = [](std::vector<float> a, std::vector<float> b) {
    return internal::complete_iou(torch::tensor(a).view({1, 4}), torch::tensor(b).view({1, 4}))
        .item<double>();
  };
  EXPECT_NEAR(ciou({1, 1, 2, 2}, {1, 1, 2, 2}), 1.0, 1e-6);
  // Shifted by half a width: IoU 2 / 6, enclosing box 3 x 2 (diagonal^2 13), distance^2 1.
  EXPECT_NEAR(ciou({1, 1, 2, 2}, {2, 1, 2, 2}), 1.0 / 3 - 1.0 / 13, 1e-6);
  // Same centre, twice as tall: IoU 0.5 less alpha * v for the aspects 1 and 0.5.
  const double v = 4 / (M_PI * M_PI) * std::pow(std::atan(0.5) - std::atan(1.0), 2);
  EXPECT_NEAR(ciou({1, 1, 2, 2}, {1, 1, 2, 4}), 0.5 - v / (0.5 + v) * v, 1e-6);
  // Apart: below zero, and lower the farther apart.
  EXPECT_LT(ciou({1, 1, 2, 2}, {5, 1, 2, 2}), 0);
  EXPECT_LT(ciou({1, 1, 2, 2}, {9, 1, 2, 2}), ciou({1, 1, 2, 2}, {5, 1, 2, 2}));
}

TEST(DetectorLoss, IouTermVanishesAtAPerfectPredictionAndPullsAMovedBoxBack) {
  const detect::NetworkConfig c = small_net(64, 32);
  LossGains g;
  g.extra_anchor_iou = 0;
  g.iou = 1.0;
  PerfectHeads p = perfect(c);
  internal::LossTerms L = internal::yolo_loss(p.heads, p.truth, c, g);
  EXPECT_LT(L.iou.item<double>(), 1e-6);
  EXPECT_LT(L.total.item<double>(), 1e-6);
  // (IoU has a kink at its optimum, so its gradient there is a subgradient, not zero.)

  // One box channel (0 x, 1 y, 2 w, 3 h) moved by delta at every anchor: the term alone rises,
  // and its gradient on that channel points back (the sign of delta), never away, and leaves
  // objectness and classes alone.
  LossGains only_iou{0, 0, 0, 0, 0, 0.5, 0, 1.0};
  for (const auto& [channel, delta] : std::vector<std::pair<int, float>>{
           {0, 1.0f}, {0, -1.0f}, {1, 0.8f}, {2, 0.5f}, {3, -0.5f}}) {
    SCOPED_TRACE("channel " + std::to_string(channel) + " moved by " + std::to_string(delta));
    PerfectHeads moved = perfect(c);
    {
      torch::NoGradGuard ng;
      for (auto& t : moved.heads) {
        for (int a = 0; a < c.anchors_per_head; ++a)
          t.select(1, a * (5 + c.num_classes) + channel).add_(delta);
      }
    }
    internal::LossTerms S = internal::yolo_loss(moved.heads, moved.truth, c, only_iou);
    S.total.backward();
    EXPECT_GT(S.iou.item<double>(), 0.01);
    EXPECT_NEAR(S.total.item<double>(), S.iou.item<double>(), 1e-9);
    double toward = 0, away = 0, other = 0;
    for (const auto& t : moved.heads) {
      for (int a = 0; a < c.anchors_per_head; ++a) {
        const int base = a * (5 + c.num_classes);
        const torch::Tensor signed_grad = t.grad().select(1, base + channel) * (delta > 0 ? 1 : -1);
        toward += signed_grad.clamp_min(0).sum().item<double>();
        away += signed_grad.clamp_max(0).abs().sum().item<double>();
        other += t.grad().narrow(1, base + 4, 1 + c.num_classes).abs().sum().item<double>();
      }
    }
    EXPECT_GT(toward, 1e-4);
    EXPECT_EQ(away, 0);
    EXPECT_EQ(other, 0);

    // Off (the default gain 0) it is still reported but is no part of the total.
    LossGains off;
    off.extra_anchor_iou = 0;
    internal::LossTerms O = internal::yolo_loss(moved.heads, moved.truth, c, off);
    EXPECT_NEAR(O.iou.item<double>(), S.iou.item<double>(), 1e-9);
    EXPECT_NEAR(O.total.item<double>(),
                off.cls * O.cls.item<double>() + off.bg * O.bg.item<double>() +
                    off.fg * O.fg.item<double>() + off.xy * O.xy.item<double>() +
                    off.wh * O.wh.item<double>(),
                1e-6);
  }
}

TEST(DetectorLoss, IouObjectnessTargetsEachBoxsOverlap) {
  const detect::NetworkConfig c = small_net(64, 32);
  LossGains g{0, 0, 1, 0, 0, 0.5, 0};  // the foreground term alone
  g.iou_objectness = true;
  PerfectHeads p = perfect(c);
  internal::LossTerms L = internal::yolo_loss(p.heads, p.truth, c, g);
  L.total.backward();
  EXPECT_LT(L.total.item<double>(), 1e-7);  // perfect boxes: target 1, met
  EXPECT_LT(max_grad(p.heads), 1e-6);
  // Every box twice as wide (log ratio + ln 2): IoU 0.5, so a confident objectness is pushed
  // down towards it, and only through the objectness channel.
  PerfectHeads wide = perfect(c);
  {
    torch::NoGradGuard ng;
    for (auto& t : wide.heads) {
      for (int a = 0; a < c.anchors_per_head; ++a)
        t.select(1, a * (5 + c.num_classes) + 2).add_(std::log(2.0));
    }
  }
  internal::LossTerms W = internal::yolo_loss(wide.heads, wide.truth, c, g);
  W.total.backward();
  // BCE(sigmoid(40), 0.5) = 40 * 0.5 + log(1 + e^-40) per positive.
  EXPECT_NEAR(W.fg.item<double>(), 20.0, 1e-3);
  double obj_grad = 0, box_grad = 0;
  for (const auto& t : wide.heads) {
    for (int a = 0; a < c.anchors_per_head; ++a) {
      const int base = a * (5 + c.num_classes);
      obj_grad += t.grad().select(1, base + 4).sum().item<double>();
      box_grad += t.grad().narrow(1, base, 4).abs().sum().item<double>();
    }
  }
  EXPECT_GT(obj_grad, 0.1);  // gradient descent lowers the logit
  EXPECT_EQ(box_grad, 0);    // the target carries no gradient to the box
  // The paper's target (1) sees nothing wrong with the same objectness.
  g.iou_objectness = false;
  EXPECT_LT(internal::yolo_loss(wide.heads, wide.truth, c, g).fg.item<double>(), 1e-9);
}

// Anchors growing by 1.5x (neighbours' size IoU 0.44), except that anchor 2 is anchor 1
// grown by 10 % (size IoU 0.83 with it).
detect::NetworkConfig spaced_anchors(const detect::NetworkConfig& base) {
  detect::NetworkConfig c = base;
  for (std::size_t k = 0; k < c.anchors.size(); ++k) {
    c.anchors[k] = {4 * std::pow(1.5, k), 6 * std::pow(1.5, k)};
  }
  c.anchors[2] = {c.anchors[1].width * 1.1, c.anchors[1].height * 1.1};
  return c;
}

std::vector<std::pair<long, long>> head_sizes(const detect::NetworkConfig& c) {
  std::vector<std::pair<long, long>> s;
  for (int h = 0; h < c.num_heads; ++h) {
    s.emplace_back(c.input_height / c.head_stride(h), c.input_width / c.head_stride(h));
  }
  return s;
}

TEST(DetectorLoss, TwoConesOfOneShapeInOneCellTrainTwoSlots) {
  const detect::NetworkConfig c = spaced_anchors(small_net(64, 32));
  const double w = c.anchors[0].width, h = c.anchors[0].height;
  // Two cones 1 px apart: the same cell of the finest head, the same best anchor (0).
  const std::vector<std::vector<io::YoloBox>> truth = {
      {{core::ConeClass::kBlue, {20, 10, 20 + w, 10 + h}},
       {core::ConeClass::kYellow, {21, 10, 21 + w, 10 + h}}}};
  LossGains g;
  g.extra_anchor_iou = 0;  // the best anchor of each cone only
  const auto pos = internal::assign_positives(truth, c, head_sizes(c), g);
  ASSERT_EQ(pos.size(), 2u);
  EXPECT_EQ(pos[0].cls, static_cast<long>(core::ConeClass::kBlue));
  EXPECT_EQ(pos[1].cls, static_cast<long>(core::ConeClass::kYellow));
  EXPECT_FALSE(pos[0].head == pos[1].head && pos[0].index == pos[1].index);
  // The first keeps its best anchor: log ratios 0 to it.
  EXPECT_NEAR(pos[0].tw, 0, 1e-6);
  EXPECT_NEAR(pos[0].th, 0, 1e-6);
  EXPECT_GT(std::abs(pos[1].tw) + std::abs(pos[1].th), 0.1);
}

TEST(DetectorLoss, ExtraAnchorsTrainOnlyWhereTheShapeFits) {
  const detect::NetworkConfig c = spaced_anchors(small_net(64, 32));
  const double w = c.anchors[1].width, h = c.anchors[1].height;
  const std::vector<std::vector<io::YoloBox>> truth = {
      {{core::ConeClass::kOrange, {30, 8, 30 + w, 8 + h}}}};
  LossGains g;
  g.extra_anchor_iou = 0;
  EXPECT_EQ(internal::assign_positives(truth, c, head_sizes(c), g).size(), 1u);
  g.extra_anchor_iou = 0.6;  // anchor 2 fits by 0.83, the others by <= 0.44
  const auto pos = internal::assign_positives(truth, c, head_sizes(c), g);
  ASSERT_EQ(pos.size(), 2u);
  EXPECT_NEAR(pos[1].tw, std::log(1 / 1.1), 1e-5);
  g.extra_anchor_iou = 0.9;
  EXPECT_EQ(internal::assign_positives(truth, c, head_sizes(c), g).size(), 1u);
}

TEST(DetectorLoss, NeighbourCellsTrainTheTwoNearestCellsWithOffsetsPastTheirEdges) {
  detect::NetworkConfig c = spaced_anchors(small_net(64, 32));
  c.xy_scale = 2;
  const double w = c.anchors[0].width, h = c.anchors[0].height;  // head 0 (stride 8), anchor 0
  // Centre at cell (3, 2) of the 8 x 4 grid, a quarter of a cell from its left edge and a
  // quarter from its bottom: the neighbours are the cell to the left and the one below.
  const double cx = 3.25 * 8 - 0.5, cy = 2.75 * 8 - 0.5;
  const std::vector<std::vector<io::YoloBox>> truth = {
      {{core::ConeClass::kYellow, {cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2}}}};
  LossGains g;
  g.extra_anchor_iou = 0;
  EXPECT_EQ(internal::assign_positives(truth, c, head_sizes(c), g).size(), 1u);
  g.neighbour_cells = true;
  const auto pos = internal::assign_positives(truth, c, head_sizes(c), g);
  ASSERT_EQ(pos.size(), 3u);
  const long W = 8;
  const std::vector<std::tuple<long, float, float>> want = {// (cell index, tx, ty)
                                                            {2 * W + 3, 0.25f, 0.75f},
                                                            {2 * W + 2, 1.25f, 0.75f},
                                                            {3 * W + 3, 0.25f, -0.25f}};
  for (std::size_t i = 0; i < want.size(); ++i) {
    SCOPED_TRACE("positive " + std::to_string(i));
    EXPECT_EQ(pos[i].head, 0);
    EXPECT_EQ(pos[i].index, std::get<0>(want[i]));
    EXPECT_NEAR(pos[i].tx, std::get<1>(want[i]), 1e-5);
    EXPECT_NEAR(pos[i].ty, std::get<2>(want[i]), 1e-5);
    EXPECT_EQ(pos[i].cls, static_cast<long>(core::ConeClass::kYellow));
  }
  // YOLOv3's decoding cannot reach those offsets: no neighbours then.
  detect::NetworkConfig narrow = c;
  narrow.xy_scale = 1;
  EXPECT_EQ(internal::assign_positives(truth, narrow, head_sizes(c), g).size(), 1u);
  // At the image's edge the missing neighbour is left out.
  const double ex = 0.25 * 8 - 0.5;
  const std::vector<std::vector<io::YoloBox>> edge = {
      {{core::ConeClass::kBlue, {ex - w / 2, cy - h / 2, ex + w / 2, cy + h / 2}}}};
  EXPECT_EQ(internal::assign_positives(edge, c, head_sizes(c), g).size(), 2u);
  // A cone's own cell stays its own when it is also the neighbour of a cone listed earlier
  // (a row of far cones): the earlier cone's left neighbour is the later one's cell.
  const std::vector<std::vector<io::YoloBox>> row = {
      {truth[0][0],
       {core::ConeClass::kBlue, {cx - 8 - w / 2, cy - h / 2, cx - 8 + w / 2, cy + h / 2}}}};
  const auto in_row = internal::assign_positives(row, c, head_sizes(c), g);
  ASSERT_EQ(in_row.size(), 5u);  // cell (2, 2) is the second cone's, not a neighbour of the first
  for (const auto& q : in_row) {
    if (q.index == 2 * W + 2) {
      EXPECT_EQ(q.cls, static_cast<long>(core::ConeClass::kBlue));
      EXPECT_NEAR(q.tx, 0.25f, 1e-5);
    }
  }

  // All three cells predicting the cone exactly: the loss and its gradient vanish, and each
  // cell decodes to the cone's box.
  const int A = c.anchors_per_head, per = 5 + c.num_classes;
  std::vector<torch::Tensor> heads;
  for (int k = 0; k < c.num_heads; ++k) {
    torch::Tensor t = torch::zeros(
        {1, A, per, c.input_height / c.head_stride(k), c.input_width / c.head_stride(k)});
    t.select(2, 4).fill_(-40);
    heads.push_back(t);
  }
  const auto logit = [](double p) { return std::log(p / (1 - p)); };
  for (const auto& q : pos) {
    const long x = q.index % W, y = q.index / W;  // batch 0, anchor 0
    auto cell = heads[0][0][0];
    const double tx = logit((q.tx + 0.5) / 2), ty = logit((q.ty + 0.5) / 2);
    cell[0][y][x] = tx;
    cell[1][y][x] = ty;
    cell[2][y][x] = q.tw;
    cell[3][y][x] = q.th;
    cell[4][y][x] = 40;
    for (int k = 0; k < c.num_classes; ++k) cell[5 + k][y][x] = k == q.cls ? 40 : -40;
    detect::BoxEncoding e;
    e.tx = tx, e.ty = ty, e.tw = q.tw, e.th = q.th;
    e.cell_x = static_cast<int>(x), e.cell_y = static_cast<int>(y);
    const core::Box b = detect::decode_box(e, c.anchors[0], c.head_stride(0), c.xy_scale);
    EXPECT_NEAR(b.x_min, truth[0][0].box.x_min, 1e-4);
    EXPECT_NEAR(b.y_max, truth[0][0].box.y_max, 1e-4);
  }
  for (auto& t : heads) {
    t = t.view({1, A * per, t.size(3), t.size(4)}).clone().set_requires_grad(true);
  }
  internal::LossTerms L = internal::yolo_loss(heads, truth, c, g);
  L.total.backward();
  EXPECT_LT(L.total.item<double>(), 1e-7);
  EXPECT_LT(max_grad(heads), 1e-6);
  EXPECT_LT(L.fg.item<double>(), 1e-9);
  // Decoded as YOLOv3 would, the same outputs miss the neighbours' offsets: the x / y term
  // is then positive.
  EXPECT_GT(internal::yolo_loss(heads, truth, narrow, g).xy.item<double>(), 1e-3);
}

// --- training --------------------------------------------------------------------------

eval::DetectionMetrics score(const fs::path& model, const fs::path& data) {
  detect::DetectorOptions o;
  o.score_threshold = 0.01;
  detect::Detector det = detect::Detector::load(model, o);
  return eval::evaluate_detector(det, {io::open_yolo_dataset(data)}, {}, quiet).metrics;
}

TEST(DetectorTraining, ATinyNetworkOverfitsAHandfulOfImages) {
  const fs::path data = write_dataset("overfit_data", 4, 128, 64, 5);
  DetectorTrainOptions o = quick_options(data, scratch("overfit_out"), 128, 64);
  o.epochs = 120;  // 240 steps of 2 images
  o.learning_rate = 5e-3;
  const TrainResult r = train_detector(o, quiet);
  ASSERT_TRUE(fs::exists(r.model));
  EXPECT_EQ(r.steps, 240);
  EXPECT_LT(r.epochs.back().loss, 0.5 * r.epochs.front().loss);
  // Seen images: essentially every cone found, with the right colour.
  EXPECT_GT(score(r.model, data).map50, 0.9);

  // The same images squeezed to half their width (as some exports store 16:9 frames): fed
  // to the detector stretched back (input scale 2, 1), the detections are mapped into the
  // squeezed images' pixels and match their labels; left squeezed, the cones are half as
  // wide as the network learnt.
  io::PrepareOptions squeeze;
  squeeze.scale = 1;
  squeeze.stretch_x = 0.5;
  squeeze.tile_width = 64;
  squeeze.tile_height = 64;
  squeeze.min_box_height_px = 0;
  const fs::path squeezed = scratch("overfit_squeezed");
  io::prepare_yolo_dataset(io::open_yolo_dataset(data), squeezed, squeeze);
  detect::DetectorOptions dopt;
  dopt.score_threshold = 0.01;
  detect::Detector det = detect::Detector::load(r.model, dopt);
  eval::DetectorInputOptions stretch_back;
  stretch_back.scale_x = 2;
  const double map_back = eval::evaluate_detector(det, {io::open_yolo_dataset(squeezed)}, {}, quiet,
                                                  nullptr, stretch_back)
                              .metrics.map50;
  const double map_as_stored = score(r.model, squeezed).map50;
  EXPECT_GT(map_back, 0.8);
  EXPECT_GT(map_back, map_as_stored + 0.2) << "as stored: " << map_as_stored;
  // An ignore mask over the left half: the cones there leave the score on both sides (the
  // rest are still found), and a mask of another shape than the images skips each image.
  cv::Mat left_half(64, 128, CV_8UC1, cv::Scalar(0));
  left_half.colRange(0, 64).setTo(255);  // pixels 0..63: box edges -0.5..63.5
  eval::DetectorInputOptions masked;
  masked.ignore_mask.emplace(left_half);
  const auto with_mask =
      eval::evaluate_detector(det, {io::open_yolo_dataset(data)}, {}, quiet, nullptr, masked);
  int left_cones = 0, all_cones = 0;
  const io::YoloDataset set = io::open_yolo_dataset(data);
  for (std::size_t i = 0; i < set.images.size(); ++i) {
    const auto sample = io::load_yolo_sample(set, i);
    ASSERT_TRUE(sample.ok()) << sample.error().message;
    for (const auto& b : sample->boxes) {
      ++all_cones;
      const double left = std::clamp((63.5 - b.box.x_min) / b.box.width(), 0.0, 1.0);
      ASSERT_TRUE(left < 0.4 || left > 0.6) << "a box near the middle: pick another seed";
      left_cones += left > 0.5;
    }
  }
  ASSERT_GT(left_cones, 0);
  ASSERT_LT(left_cones, all_cones);
  EXPECT_EQ(with_mask.masked_truth, left_cones);
  EXPECT_GE(with_mask.masked_detections, left_cones);
  EXPECT_GT(with_mask.metrics.map50, 0.9);
  eval::DetectorInputOptions square;
  square.ignore_mask.emplace(cv::Mat(64, 64, CV_8UC1, cv::Scalar(255)));
  const auto skipped =
      eval::evaluate_detector(det, {io::open_yolo_dataset(data)}, {}, quiet, nullptr, square);
  EXPECT_EQ(skipped.images, 0);
  EXPECT_EQ(skipped.skipped, 4);
  eval::DetectorInputOptions bad;
  bad.scale_y = 0;
  EXPECT_THROW(
      eval::evaluate_detector(det, {io::open_yolo_dataset(squeezed)}, {}, quiet, nullptr, bad),
      std::invalid_argument);
}

TEST(DetectorTraining, SameSeedSameRunAndResumeContinuesExactly) {
  const fs::path data = write_dataset("resume_data", 6, 96, 64, 9);
  DetectorTrainOptions a = quick_options(data, scratch("run_a"), 96, 64);
  a.augment.enabled = true;  // augmentation must be reproducible too
  const TrainResult ra = train_detector(a, quiet);
  DetectorTrainOptions a2 = a;
  a2.out = scratch("run_a2");
  const TrainResult ra2 = train_detector(a2, quiet);
  ASSERT_EQ(ra2.epochs.size(), 3u);
  EXPECT_DOUBLE_EQ(ra.epochs[2].loss, ra2.epochs[2].loss);
  // The same run interrupted after 4 of 9 steps (mid-epoch), then resumed.
  DetectorTrainOptions b = a;
  b.out = scratch("run_b");
  b.stop_after_steps = 4;
  const TrainResult rb1 = train_detector(b, quiet);
  EXPECT_EQ(rb1.steps, 4);
  EXPECT_TRUE(fs::exists(b.out / "checkpoint" / "state.json"));
  b.stop_after_steps = 0;
  b.resume = true;
  const TrainResult rb = train_detector(b, quiet);
  EXPECT_EQ(rb.steps, ra.steps);
  // Epoch 3 ran whole after the resume in both: same mean loss.
  ASSERT_EQ(ra.epochs.size(), 3u);
  ASSERT_EQ(rb.epochs.size(), 3u);
  EXPECT_DOUBLE_EQ(ra.epochs[2].loss, rb.epochs[2].loss);
  // Same weights: same detections.
  cv::Mat img = cv::imread((data / "images" / "0.png").string());
  detect::DetectorOptions o;
  o.score_threshold = 0.0;
  const auto da = detect::Detector::load(ra.model, o).detect(img);
  const auto db = detect::Detector::load(rb.model, o).detect(img);
  ASSERT_TRUE(da.ok() && db.ok());
  ASSERT_EQ(da->size(), db->size());
  for (std::size_t i = 0; i < da->size(); ++i) {
    EXPECT_NEAR((*da)[i].score, (*db)[i].score, 1e-6);
    EXPECT_NEAR((*da)[i].box.x_min, (*db)[i].box.x_min, 1e-4);
  }
  // The CSV log has a header and one row per epoch.
  std::ifstream csv(b.out / "log.csv");
  std::string line;
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 4);
}

TEST(DetectorTraining, MosaicRunsRepeatWithTheSeedAndDifferFromPlainOnes) {
  const fs::path data = write_dataset("mosaic_data", 6, 96, 64, 9);
  DetectorTrainOptions a = quick_options(data, scratch("mosaic_a"), 96, 64);
  a.augment.enabled = true;
  a.augment.mosaic_probability = 1;
  const TrainResult ra = train_detector(a, quiet);
  DetectorTrainOptions a2 = a;
  a2.out = scratch("mosaic_a2");
  const TrainResult ra2 = train_detector(a2, quiet);
  ASSERT_EQ(ra.epochs.size(), 3u);
  ASSERT_EQ(ra2.epochs.size(), 3u);
  EXPECT_DOUBLE_EQ(ra.epochs[2].loss, ra2.epochs[2].loss);
  EXPECT_TRUE(std::isfinite(ra.epochs[2].loss));
  DetectorTrainOptions plain = a;
  plain.out = scratch("mosaic_plain");
  plain.augment.mosaic_probability = 0;
  const TrainResult rp = train_detector(plain, quiet);
  ASSERT_EQ(rp.epochs.size(), 3u);
  EXPECT_NE(ra.epochs[0].loss, rp.epochs[0].loss);
  std::ifstream in(a.out / "options.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("augment_mosaic_probability").get<double>(), 1.0);
}

// --- the weights' moving average -----------------------------------------------------------

TEST(WeightAverage, BlendsParametersAndStatisticsAndRampsItsDecay) {
  torch::manual_seed(3);
  torch::nn::Sequential live(torch::nn::Linear(3, 2), torch::nn::BatchNorm1d(2));
  torch::nn::Sequential average(torch::nn::Linear(3, 2), torch::nn::BatchNorm1d(2));
  const auto p_live = live->parameters(), p_avg = average->parameters();
  std::vector<torch::Tensor> before;
  for (const auto& p : p_avg) before.push_back(p.detach().clone());
  {
    torch::NoGradGuard g;
    live->buffers()[0].fill_(2.0);  // running mean
  }
  const torch::Tensor mean_before = average->buffers()[0].clone();
  internal::update_average(*average, *live, 0.75);
  for (std::size_t i = 0; i < p_avg.size(); ++i) {
    EXPECT_TRUE(torch::allclose(p_avg[i], 0.75 * before[i] + 0.25 * p_live[i]));
  }
  EXPECT_TRUE(torch::allclose(average->buffers()[0], 0.75 * mean_before + 0.5));
  // The integer batch counter is copied, not blended.
  EXPECT_EQ(average->buffers()[2].item<int64_t>(), live->buffers()[2].item<int64_t>());
  // Decay 0 copies.
  internal::update_average(*average, *live, 0.0);
  EXPECT_TRUE(torch::equal(p_avg[0], p_live[0]));
  // Early steps follow the weights closely; later ones reach the decay and stay there.
  EXPECT_NEAR(internal::average_decay_at(0.999, 0), 0.1, 1e-12);
  EXPECT_NEAR(internal::average_decay_at(0.999, 90), 0.91, 1e-12);
  EXPECT_DOUBLE_EQ(internal::average_decay_at(0.999, 100000), 0.999);
  torch::nn::Sequential other(torch::nn::Linear(3, 4), torch::nn::BatchNorm1d(4));
  EXPECT_THROW(internal::update_average(*other, *live, 0.5), std::invalid_argument);
}

TEST(WeightAverage, TheModelIsTheAverageAndResumeKeepsIt) {
  const fs::path data = write_dataset("ema_data", 6, 96, 64, 11);
  DetectorTrainOptions plain = quick_options(data, scratch("ema_plain"), 96, 64);
  const TrainResult rp = train_detector(plain, quiet);
  DetectorTrainOptions a = plain;
  a.out = scratch("ema_a");
  a.ema_decay = 0.9;
  const TrainResult ra = train_detector(a, quiet);
  EXPECT_TRUE(fs::exists(a.out / "checkpoint" / "ema.pt"));
  // The same steps (same losses), but model.pt holds other weights: the average.
  ASSERT_EQ(ra.epochs.size(), 3u);
  EXPECT_DOUBLE_EQ(ra.epochs[2].loss, rp.epochs[2].loss);
  const auto raw = detect::internal::load_model(a.out / "checkpoint" / "model.pt").net;
  const auto avg = detect::internal::load_model(ra.model).net;
  const auto plain_net = detect::internal::load_model(rp.model).net;
  EXPECT_TRUE(torch::equal(raw->parameters()[0], plain_net->parameters()[0]));
  EXPECT_FALSE(torch::allclose(avg->parameters()[0], raw->parameters()[0]));
  // ... and it has moved from the initial weights toward the trained ones.
  const fs::path init_file = scratch("ema_init") / "init.pt";
  write_untrained_model(raw->config, a.seed, init_file);
  const auto init = detect::internal::load_model(init_file).net;
  const torch::Tensor w0 = init->parameters()[0], w_raw = raw->parameters()[0];
  ASSERT_FALSE(torch::allclose(w0, w_raw));
  EXPECT_LT((avg->parameters()[0] - w_raw).norm().item<double>(),
            0.5 * (w0 - w_raw).norm().item<double>());
  // Interrupted mid-epoch and resumed: the same average.
  DetectorTrainOptions b = a;
  b.out = scratch("ema_b");
  b.stop_after_steps = 4;
  train_detector(b, quiet);
  b.stop_after_steps = 0;
  b.resume = true;
  const TrainResult rb = train_detector(b, quiet);
  const auto avg_b = detect::internal::load_model(rb.model).net;
  const auto pa = avg->parameters(), pb = avg_b->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::allclose(pa[i], pb[i]));
  DetectorTrainOptions bad = a;
  bad.ema_decay = 1.0;
  EXPECT_NE(bad.validate().find("ema_decay"), std::string::npos);
}

// The exported network gives the native one's detections (each has its twin), on an image
// of the training size and on one that needs padding.
void expect_same_detections(const fs::path& native_model, const fs::path& exported,
                            const fs::path& data) {
  detect::DetectorOptions opt;
  opt.score_threshold = 0.002;  // a barely trained net: low scores
  opt.nms_iou_threshold = 1.0;  // no suppression, so that tiny differences cannot flip it
  opt.max_detections = 5000;
  detect::Detector native = detect::Detector::load(native_model, opt);
  detect::Detector dnn = detect::Detector::load(exported, opt);
  EXPECT_EQ(dnn.backend(), "opencv-dnn");
  cv::Mat img = cv::imread((data / "images" / "1.png").string());
  cv::Mat odd;  // a size that needs padding
  cv::copyMakeBorder(img, odd, 0, 7, 0, 11, cv::BORDER_REFLECT);
  for (const cv::Mat& im : {img, odd}) {
    const auto a = native.detect(im), b = dnn.detect(im);
    ASSERT_TRUE(a.ok() && b.ok()) << (b.ok() ? "" : b.error().message);
    ASSERT_GT(a->size(), 0u);
    // Same count up to detections sitting on the threshold; each has its twin.
    EXPECT_NEAR(static_cast<double>(a->size()), static_cast<double>(b->size()),
                0.01 * a->size() + 1);
    int twins = 0;
    for (const auto& d : *a) {
      for (const auto& e : *b) {
        if (d.cone_class == e.cone_class && std::abs(d.score - e.score) < 1e-3 &&
            std::abs(d.box.x_min - e.box.x_min) < 0.05 &&
            std::abs(d.box.y_max - e.box.y_max) < 0.05) {
          ++twins;
          break;
        }
      }
    }
    EXPECT_GE(twins, static_cast<int>(0.99 * a->size()));
  }
}

TEST(DetectorTraining, DarknetExportRunsTheSameInOpenCvDnn) {
  const fs::path data = write_dataset("export_data", 4, 96, 64, 13);
  DetectorTrainOptions o = quick_options(data, scratch("export_run"), 96, 64);
  o.epochs = 2;  // batch-norm statistics away from their initial values
  const TrainResult r = train_detector(o, quiet);
  const fs::path stem = scratch("export_out") / "tiny";
  detect::export_darknet(r.model, stem);
  expect_same_detections(r.model, stem.string() + ".cfg", data);
  // The same network through ONNX (no other tool here writes ONNX files).
  const fs::path onnx = scratch("export_onnx") / "tiny";
  detect::export_onnx(r.model, onnx);
  expect_same_detections(r.model, onnx.string() + ".onnx", data);
}

TEST(DetectorTraining, NeighbourCellsWidenTheDecodingAndTheExportsKeepIt) {
  const fs::path data = write_dataset("neighbour_data", 4, 96, 64, 19);
  DetectorTrainOptions o = quick_options(data, scratch("neighbour_run"), 96, 64);
  o.epochs = 2;
  o.gains.neighbour_cells = true;
  const TrainResult r = train_detector(o, quiet);
  EXPECT_EQ(detect::internal::load_model(r.model).net->config.xy_scale, 2.0);
  const fs::path stem = scratch("neighbour_out") / "tiny";
  detect::export_darknet(r.model, stem);
  expect_same_detections(r.model, stem.string() + ".cfg", data);
  detect::export_onnx(r.model, stem);
  expect_same_detections(r.model, stem.string() + ".onnx", data);
}

TEST(DetectorTraining, AFourthHeadAtStrideFourTrainsAndExports) {
  // Every stage gets a head, the finest at stride 4 (network.num_heads), with anchors from
  // k-means for all four: the native network and both exports agree.
  const fs::path data = write_dataset("four_heads_data", 8, 96, 64, 17);  // >= 12 box sizes
  DetectorTrainOptions o = quick_options(data, scratch("four_heads_run"), 96, 64);
  o.network.num_heads = 4;
  o.epochs = 2;
  ASSERT_EQ(o.validate(), "");
  const TrainResult r = train_detector(o, quiet);
  const detect::NetworkConfig cfg = detect::internal::load_model(r.model).net->config;
  ASSERT_EQ(cfg.num_heads, 4);
  EXPECT_EQ(cfg.head_stride(0), 4);
  EXPECT_EQ(cfg.head_stride(3), 32);
  ASSERT_EQ(cfg.anchors.size(), 12u);
  for (std::size_t i = 1; i < cfg.anchors.size(); ++i) {
    EXPECT_LE(cfg.anchors[i - 1].width * cfg.anchors[i - 1].height,
              cfg.anchors[i].width * cfg.anchors[i].height);
  }
  const fs::path stem = scratch("four_heads_out") / "tiny4";
  detect::export_darknet(r.model, stem);
  expect_same_detections(r.model, stem.string() + ".cfg", data);
  detect::export_onnx(r.model, stem);
  expect_same_detections(r.model, stem.string() + ".onnx", data);
  // Without k-means the preset's 9 anchors cannot fill 4 heads of 3: said so.
  o.anchors_from_data = false;
  EXPECT_NE(o.validate().find("anchors_from_data"), std::string::npos) << o.validate();
}

TEST(DetectorTraining, DarknetYoloLayersAreDecodedByOpenCv) {
  // The path of a team's own Darknet YOLOv3: [yolo] layers, a .names file, OpenCV decoding.
  const fs::path data = write_dataset("yolo_data", 4, 96, 64, 29);
  DetectorTrainOptions o = quick_options(data, scratch("yolo_run"), 96, 64);
  o.epochs = 2;
  const TrainResult r = train_detector(o, quiet);
  // OpenCV's [yolo] decoding zeroes scores below 0.2 and two epochs leave objectness near its
  // 0.01 prior: raise every objectness bias so that there is something to compare.
  detect::internal::LoadedModel m = detect::internal::load_model(r.model);
  {
    torch::NoGradGuard ng;
    for (auto& h : m.net->head) {
      for (int a = 0; a < m.config.anchors_per_head; ++a) h->bias[a * 9 + 4] += 5.0;
    }
  }
  // Both decodings: YOLOv3's, and the wider one of Darknet's scale_x_y (xy_scale 2).
  for (const double xy_scale : {1.0, 2.0}) {
    SCOPED_TRACE("xy_scale " + std::to_string(xy_scale));
    m.net->config.xy_scale = xy_scale;
    const fs::path out = scratch("yolo_out_" + std::to_string(static_cast<int>(xy_scale)));
    const fs::path raised = out / "raised.pt";
    detect::internal::save_model(m.net, {}, raised);
    const fs::path stem = out / "v3";
    detect::export_darknet(raised, stem, true);
    ASSERT_TRUE(fs::exists(stem.string() + ".names"));
    detect::DetectorOptions opt;
    opt.score_threshold = 0.002;
    opt.nms_iou_threshold = 1.0;
    opt.max_detections = 5000;
    detect::Detector native = detect::Detector::load(raised, opt);
    detect::Detector dnn = detect::Detector::load(stem.string() + ".cfg", opt);
    cv::Mat img = cv::imread((data / "images" / "2.png").string());
    const auto a = native.detect(img), b = dnn.detect(img);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_GT(b->size(), 0u);
    // Scores differ (logistic vs softmax classes), boxes and the winning class must not.
    int twins = 0;
    for (const auto& e : *b) {
      for (const auto& d : *a) {
        if (d.cone_class == e.cone_class && std::abs(d.box.x_min - e.box.x_min) < 0.05 &&
            std::abs(d.box.y_min - e.box.y_min) < 0.05 &&
            std::abs(d.box.x_max - e.box.x_max) < 0.05 &&
            std::abs(d.box.y_max - e.box.y_max) < 0.05) {
          ++twins;
          break;
        }
      }
    }
    EXPECT_GE(twins, static_cast<int>(0.95 * b->size())) << b->size() << " opencv detections";
  }
}

// --- bad input ---------------------------------------------------------------------------

TEST(DetectorTraining, BadSamplesAreSkippedWithTheirFileNamed) {
  const fs::path data = write_dataset("bad_data", 4, 96, 64, 17);
  std::ofstream(data / "images" / "1.png", std::ios::trunc) << "corrupt";
  fs::remove(data / "labels" / "2.txt");
  DetectorTrainOptions o = quick_options(data, scratch("bad_out"), 96, 64);
  o.epochs = 1;
  std::string log;
  const TrainResult r = train_detector(o, [&](const std::string& l) { log += l + "\n"; });
  EXPECT_GE(r.steps, 1);
  EXPECT_NE(log.find("2.txt"), std::string::npos) << log;
  EXPECT_NE(log.find("1.png"), std::string::npos) << log;
}

TEST(DetectorTraining, UnknownClassNameAndBadOptionsAreClearErrors) {
  const fs::path data = write_dataset("class_data", 1, 96, 64, 21);
  std::ofstream(data / "data.yaml", std::ios::trunc) << "nc: 1\nnames: [traffic_light]\n";
  DetectorTrainOptions o = quick_options(data, scratch("class_out"), 96, 64);
  try {
    train_detector(o, quiet);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("data.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("traffic_light"), std::string::npos) << e.what();
  }
  o.optimizer = "rmsprop";
  EXPECT_THROW(train_detector(o, quiet), std::invalid_argument);
}

TEST(DetectorModel, WrongShapeIsAClearError) {
  // Weights of the tiny network under the description of the compact one.
  detect::internal::YoloNet net(small_net(64, 32));
  net->config = detect::compact_network();
  const fs::path path = scratch("shape") / "wrong.pt";
  detect::internal::save_model(net, {}, path);
  try {
    detect::Detector::load(path);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("wrong.pt: weight 'stem.conv.weight' has shape [8, 3, 3, 3], the network "
                     "expects [16, 3, 3, 3]"),
              std::string::npos)
        << m;
  }
}

TEST(TrainConfig, UnknownKeysAndBadValuesNameTheKey) {
  const fs::path dir = scratch("config");
  auto error_of = [&](const std::string& yaml) {
    std::ofstream(dir / "c.yaml", std::ios::trunc) << yaml;
    DetectorTrainOptions o;
    try {
      load_train_config(dir / "c.yaml", o);
    } catch (const core::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of("epoch: 3\n").find("c.yaml: 'epoch': unknown key"), std::string::npos);
  EXPECT_NE(error_of("loss: {bg: -1}\n").find("'loss.bg': must be >= 0"), std::string::npos);
  EXPECT_NE(error_of("loss: {iou: -0.5}\n").find("'loss.iou': must be >= 0"), std::string::npos);
  EXPECT_NE(error_of("network: {preset: huge}\n").find("'network.preset'"), std::string::npos);
  EXPECT_NE(error_of("batch_size: many\n").find("'batch_size': wrong type"), std::string::npos);
  EXPECT_NE(error_of("ema_decay: 1.5\n").find("'ema_decay': must be in [0, 1)"), std::string::npos);
  EXPECT_NE(error_of("loss: {neighbour_cells: maybe}\n").find("'loss.neighbour_cells': wrong type"),
            std::string::npos);
  EXPECT_NE(error_of("network: {xy_scale: 0.5}\n").find("xy_scale: must be in [1, 3]"),
            std::string::npos);
  EXPECT_NE(error_of("augment: {mosaic_probability: 2}\n").find("'augment': probabilities"),
            std::string::npos);
  EXPECT_NE(error_of("augment: {white_balance: 0.5}\n").find("'augment': white_balance"),
            std::string::npos);
  EXPECT_NE(error_of("augment: {max_motion_blur_px: 1}\n").find("max_motion_blur_px"),
            std::string::npos);
  EXPECT_EQ(error_of("augment: {camera_response_probability: 0.5, white_balance: 0.1, max_gamma: "
                     "1.2, motion_blur_probability: 0.2, max_motion_blur_px: 9}\n"),
            "no error");
  {
    DetectorTrainOptions cam;
    load_train_config(dir / "c.yaml", cam);
    EXPECT_EQ(cam.augment.camera_response_probability, 0.5);
    EXPECT_EQ(cam.augment.white_balance, 0.1);
    EXPECT_EQ(cam.augment.max_gamma, 1.2);
    EXPECT_EQ(cam.augment.motion_blur_probability, 0.2);
    EXPECT_EQ(cam.augment.max_motion_blur_px, 9);
  }
  EXPECT_EQ(error_of("epochs: 3\nnetwork: {preset: tiny, xy_scale: 2}\n"
                     "loss: {cls: 2, iou: 0.4, neighbour_cells: true, iou_objectness: true}\n"),
            "no error");
  DetectorTrainOptions o;
  load_train_config(dir / "c.yaml", o);
  EXPECT_EQ(o.epochs, 3);
  EXPECT_EQ(o.network.name, "tiny");
  EXPECT_EQ(o.network.xy_scale, 2);
  EXPECT_EQ(o.gains.cls, 2);
  EXPECT_EQ(o.gains.iou, 0.4);
  EXPECT_TRUE(o.gains.neighbour_cells);
  EXPECT_TRUE(o.gains.iou_objectness);
  // The head count may change without anchors (k-means fills them), but not past the stages.
  EXPECT_EQ(error_of("network: {preset: compact, num_heads: 4, anchors_per_head: 2}\n"),
            "no error");
  DetectorTrainOptions four;
  load_train_config(dir / "c.yaml", four);
  EXPECT_EQ(four.network.num_heads, 4);
  EXPECT_EQ(four.network.anchors_per_head, 2);
  EXPECT_NE(error_of("network: {num_heads: 5}\n").find("'network': stages: need at least"),
            std::string::npos);
  EXPECT_NE(error_of("network: {anchors_per_head: 0}\n").find("anchors_per_head"),
            std::string::npos);
}

}  // namespace
}  // namespace conesight::train
