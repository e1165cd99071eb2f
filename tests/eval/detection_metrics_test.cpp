// Scope: eval detection metrics — AP with all-point interpolation on a hand-computed case,
// matching rules, min-height filtering, IoU by height, JSON keys.
#include "conesight/eval/detection_metrics.h"

#include <gtest/gtest.h>

namespace conesight::eval {
namespace {

using core::Box;
using core::ConeClass;

TEST(DetectionMetrics, AllPointApOnAHandComputedCase) {
  // 3 truths; by score: TP, FP, TP -> precision 1, 1/2, 2/3 at recall 1/3, 1/3, 2/3.
  // Envelope 1, 2/3, 2/3 -> AP = 1/3 * 1 + 1/3 * 2/3 = 5/9.
  EXPECT_NEAR(average_precision({true, false, true}, 3), 5.0 / 9.0, 1e-12);
  EXPECT_DOUBLE_EQ(average_precision({}, 3), 0.0);
  EXPECT_DOUBLE_EQ(average_precision({true, true}, 2), 1.0);
}

TEST(DetectionMetrics, PerfectDetectorScoresOne) {
  DetectionEvaluator ev;
  std::vector<TruthBox> truth = {{ConeClass::kBlue, {10, 10, 20, 40}},
                                 {ConeClass::kYellow, {50, 10, 60, 40}}};
  std::vector<detect::Detection> dets = {{ConeClass::kBlue, {10, 10, 20, 40}, 0.9},
                                         {ConeClass::kYellow, {50, 10, 60, 40}, 0.8}};
  ev.add_image(dets, truth);
  const DetectionMetrics m = ev.compute();
  EXPECT_DOUBLE_EQ(m.map50, 1.0);
  EXPECT_DOUBLE_EQ(m.precision, 1.0);
  EXPECT_DOUBLE_EQ(m.recall, 1.0);
  int matched = 0;
  for (const auto& b : m.median_iou_by_height)
    if (b.n) {
      EXPECT_DOUBLE_EQ(b.median_iou, 1.0);
      EXPECT_GE(30.0, b.lo_px);
      matched += b.n;
    }
  EXPECT_EQ(matched, 2);
}

TEST(DetectionMetrics, TheBoxOffsetsAreSignedMediansPerHeightBin) {
  // Three 20-px-tall cones (bin 20-30), detected shifted right by 1, 1 and 3 px, 2 px taller
  // at the bottom: medians +1 px in x, +1 px in y (half of the 2 px), width 0, height +2.
  DetectionEvaluator ev;
  std::vector<TruthBox> truth;
  std::vector<detect::Detection> dets;
  const double shift[] = {1, 3, 1};
  for (int i = 0; i < 3; ++i) {
    const double x = 100.0 * i;
    truth.push_back({ConeClass::kBlue, {x, 10, x + 14, 30}});
    dets.push_back({ConeClass::kBlue, {x + shift[i], 10, x + 14 + shift[i], 32}, 0.9});
  }
  // A 40-px cone detected 2 px left: its own bin, its own sign.
  truth.push_back({ConeClass::kYellow, {500, 10, 520, 50}});
  dets.push_back({ConeClass::kYellow, {498, 10, 518, 50}, 0.9});
  ev.add_image(dets, truth);
  const DetectionMetrics m = ev.compute();
  int seen = 0;
  for (const auto& b : m.median_iou_by_height) {
    if (b.lo_px == 20) {
      ASSERT_EQ(b.n, 3);
      EXPECT_DOUBLE_EQ(b.median_dx_px, 1.0);
      EXPECT_DOUBLE_EQ(b.median_dy_px, 1.0);
      EXPECT_DOUBLE_EQ(b.median_dw_px, 0.0);
      EXPECT_DOUBLE_EQ(b.median_dh_px, 2.0);
      ++seen;
    } else if (b.lo_px == 30) {
      ASSERT_EQ(b.n, 1);
      EXPECT_DOUBLE_EQ(b.median_dx_px, -2.0);
      EXPECT_DOUBLE_EQ(b.median_dh_px, 0.0);
      ++seen;
    } else {
      EXPECT_EQ(b.n, 0);
    }
  }
  EXPECT_EQ(seen, 2);
  for (const auto& b : m.median_iou_by_height) {
    EXPECT_EQ(b.truth, b.n) << "every cone was found";
    EXPECT_DOUBLE_EQ(b.recall, b.n ? 1.0 : 0.0);
  }
  const auto j = to_json(m);
  ASSERT_TRUE(j.contains("median_box_error_by_height"));
  EXPECT_DOUBLE_EQ(j["median_box_error_by_height"][2]["dh_px"].get<double>(), 2.0);
}

TEST(DetectionMetrics, RecallByHeightCountsTheConesFoundOfEachSize) {
  // Two 15-px cones, one found; a 100-px cone found only below the operating score; a 5-px
  // cone below min_height_px, counted nowhere.
  DetectionMetricsOptions o;
  o.min_height_px = 8;
  DetectionEvaluator ev(o);
  const std::vector<TruthBox> truth = {{ConeClass::kBlue, {10, 10, 20, 25}},
                                       {ConeClass::kBlue, {40, 10, 50, 25}},
                                       {ConeClass::kYellow, {100, 10, 160, 110}},
                                       {ConeClass::kYellow, {300, 10, 303, 15}}};
  const std::vector<detect::Detection> dets = {{ConeClass::kBlue, {10, 10, 20, 25}, 0.9},
                                               {ConeClass::kYellow, {100, 10, 160, 110}, 0.1}};
  ev.add_image(dets, truth);
  const DetectionMetrics m = ev.compute();
  for (const auto& b : m.median_iou_by_height) {
    if (b.lo_px == 10) {
      EXPECT_EQ(b.truth, 2);
      EXPECT_EQ(b.n, 1);
      EXPECT_DOUBLE_EQ(b.recall, 0.5);
    } else if (b.lo_px == 80) {
      EXPECT_EQ(b.truth, 1);
      EXPECT_EQ(b.n, 0);
      EXPECT_DOUBLE_EQ(b.recall, 0.0);
    } else {
      EXPECT_EQ(b.truth, 0) << "bin " << b.lo_px;
    }
  }
  const auto j = to_json(m);
  ASSERT_TRUE(j.contains("recall_by_height"));
  EXPECT_EQ(j["recall_by_height"][1]["truth"].get<int>(), 2);
  EXPECT_EQ(j["recall_by_height"][1]["found"].get<int>(), 1);
  EXPECT_DOUBLE_EQ(j["recall_by_height"][1]["recall"].get<double>(), 0.5);
}

TEST(DetectionMetrics, FalsePositivesByHeightBinTheDetectionsOwnBoxes) {
  // A 15-px cone found; a 15-px box on nothing; a 60-px box on nothing; a 60-px box half on
  // a 50-px cone of its class (poorly placed, not background); a 100-px box on nothing below
  // the operating score (not a false positive at it); a 5-px box below min_height_px (ignored).
  DetectionMetricsOptions o;
  o.min_height_px = 8;
  DetectionEvaluator ev(o);
  const std::vector<TruthBox> truth = {{ConeClass::kBlue, {10, 10, 20, 25}},
                                       {ConeClass::kYellow, {400, 10, 440, 60}}};
  const std::vector<detect::Detection> dets = {
      {ConeClass::kBlue, {10, 10, 20, 25}, 0.9},    {ConeClass::kBlue, {100, 10, 110, 25}, 0.8},
      {ConeClass::kBlue, {200, 10, 240, 70}, 0.7},  {ConeClass::kYellow, {420, 30, 460, 90}, 0.7},
      {ConeClass::kBlue, {600, 10, 660, 110}, 0.1}, {ConeClass::kBlue, {700, 10, 703, 15}, 0.9}};
  ev.add_image(dets, truth);
  const DetectionMetrics m = ev.compute();
  EXPECT_EQ(m.false_positives.background, 2);
  EXPECT_EQ(m.false_positives.poorly_placed, 1);
  int total = 0;
  for (const auto& b : m.median_iou_by_height) {
    total += b.false_positives;
    if (b.lo_px == 10) {
      EXPECT_EQ(b.false_positives, 1);
      EXPECT_EQ(b.false_positives_background, 1);
    } else if (b.lo_px == 50) {
      EXPECT_EQ(b.false_positives, 2);
      EXPECT_EQ(b.false_positives_background, 1);
    } else {
      EXPECT_EQ(b.false_positives, 0) << "bin " << b.lo_px;
    }
  }
  EXPECT_EQ(total, 3);
  const auto j = to_json(m);
  ASSERT_TRUE(j.contains("false_positives_by_height"));
  EXPECT_EQ(j["false_positives_by_height"][4]["lo_px"].get<double>(), 50);
  EXPECT_EQ(j["false_positives_by_height"][4]["false_positives"].get<int>(), 2);
  EXPECT_EQ(j["false_positives_by_height"][4]["background"].get<int>(), 1);
}

TEST(DetectionMetrics, AConeFoundInTheWrongColourIsConfusedNotMissed) {
  DetectionEvaluator ev;  // operating score 0.5
  std::vector<TruthBox> truth = {{ConeClass::kLargeOrange, {10, 10, 30, 50}},
                                 {ConeClass::kBlue, {100, 10, 110, 30}},
                                 {ConeClass::kYellow, {200, 10, 210, 30}},
                                 {ConeClass::kYellow, {300, 10, 310, 30}}};
  std::vector<detect::Detection> dets = {
      {ConeClass::kOrange, {11, 10, 31, 50}, 0.9},    // the large cone as a small one
      {ConeClass::kYellow, {200, 10, 210, 30}, 0.2},  // right, but under the operating score
      {ConeClass::kYellow, {300, 10, 310, 30}, 0.8},  // right
      {ConeClass::kBlue, {300, 40, 310, 60}, 0.8},    // nowhere near a blue truth
  };
  ev.add_image(dets, truth);
  const DetectionMetrics m = ev.compute();
  const int large = static_cast<int>(ConeClass::kLargeOrange);
  const int orange = static_cast<int>(ConeClass::kOrange);
  const int blue = static_cast<int>(ConeClass::kBlue);
  const int yellow = static_cast<int>(ConeClass::kYellow);
  EXPECT_EQ(m.confused[large][orange], 1);
  EXPECT_EQ(m.missed[large], 0);
  EXPECT_EQ(m.missed[blue], 1);
  EXPECT_EQ(m.missed[yellow], 1);
  int confused = 0;
  for (const auto& row : m.confused)
    for (int n : row) confused += n;
  EXPECT_EQ(confused, 1);
  const auto j = to_json(m);
  EXPECT_EQ(j["confusion"]["large_orange_cone"]["orange_cone"].get<int>(), 1);
  EXPECT_EQ(j["confusion"]["blue_cone"]["missed"].get<int>(), 1);
  // The false positives: the orange box on the large cone (wrong class), the blue box on
  // nothing (background); the low-scored yellow one is below the operating score.
  EXPECT_EQ(m.false_positives.wrong_class, 1);
  EXPECT_EQ(m.false_positives.background, 1);
  EXPECT_EQ(m.false_positives.duplicate, 0);
  EXPECT_EQ(m.false_positives.poorly_placed, 0);
  EXPECT_EQ(j["false_positives"]["background"].get<int>(), 1);
}

TEST(DetectionMetrics, FalsePositivesAreToldApartByWhatTheyLieOn) {
  DetectionEvaluator ev;
  std::vector<TruthBox> truth = {{ConeClass::kBlue, {10, 10, 20, 40}},
                                 {ConeClass::kBlue, {100, 10, 110, 40}}};
  std::vector<detect::Detection> dets = {
      {ConeClass::kBlue, {10, 10, 20, 40}, 0.9},    // TP
      {ConeClass::kBlue, {11, 10, 21, 40}, 0.8},    // duplicate of the matched cone
      {ConeClass::kBlue, {100, 20, 110, 60}, 0.7},  // the other cone, IoU 0.4: poorly placed
      {ConeClass::kBlue, {300, 10, 310, 40}, 0.6},  // background
  };
  ev.add_image(dets, truth);
  const auto fp = ev.compute().false_positives;
  EXPECT_EQ(fp.duplicate, 1);
  EXPECT_EQ(fp.poorly_placed, 1);
  EXPECT_EQ(fp.background, 1);
  EXPECT_EQ(fp.wrong_class, 0);
}

TEST(DetectionMetrics, WrongClassDuplicatesAndSmallBoxes) {
  DetectionMetricsOptions o;
  o.min_height_px = 8;
  DetectionEvaluator ev(o);
  std::vector<TruthBox> truth = {{ConeClass::kBlue, {10, 10, 20, 40}},
                                 {ConeClass::kBlue, {100, 10, 103, 14}}};  // 4 px: ignored
  std::vector<detect::Detection> dets = {
      {ConeClass::kYellow, {10, 10, 20, 40}, 0.95},  // right place, wrong colour: FP
      {ConeClass::kBlue, {10, 10, 20, 40}, 0.9},     // TP
      {ConeClass::kBlue, {11, 10, 21, 40}, 0.8},     // duplicate of a matched truth: FP
      {ConeClass::kBlue, {100, 10, 103, 14}, 0.7},   // too small: ignored
  };
  ev.add_image(dets, truth);
  const DetectionMetrics m = ev.compute();
  EXPECT_EQ(m.truth_count[0], 1);
  EXPECT_DOUBLE_EQ(m.ap[0], 1.0);  // blue: TP first, then an FP after full recall
  EXPECT_DOUBLE_EQ(m.ap[1], 0.0);  // yellow: no truth -> not in the mean
  EXPECT_DOUBLE_EQ(m.map50, 1.0);
  EXPECT_NEAR(m.precision, 1.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(m.recall, 1.0);
  const auto j = to_json(m);
  for (const char* k : {"map50", "precision", "recall", "per_class", "median_iou_by_height"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_TRUE(j["per_class"].contains("large_orange_cone"));
  EXPECT_TRUE(j["median_iou_by_height"][0].contains("median_iou"));
}

}  // namespace
}  // namespace conesight::eval

namespace conesight::eval {
namespace {

TEST(DetectionMetrics, BoxesNearTheMinimumHeightAreNeitherMissedNorFalse) {
  DetectionMetricsOptions o;
  o.min_height_px = 8;
  DetectionEvaluator ev(o);
  const std::vector<TruthBox> truth = {{ConeClass::kBlue, {10, 10, 15, 18.5}},     // 8.5 px
                                       {ConeClass::kYellow, {40, 10, 45, 17.5}}};  // 7.5 px
  const std::vector<detect::Detection> dets = {
      {ConeClass::kBlue, {10, 10.5, 15, 18.1}, 0.9},   // 7.6 px, but it found a counted cone
      {ConeClass::kYellow, {40, 9.5, 45, 18.0}, 0.8},  // 8.5 px on an ignored cone: ignored
      {ConeClass::kYellow, {200, 10, 205, 17}, 0.7},   // 7 px, matches nothing: ignored
  };
  ev.add_image(dets, truth);
  const DetectionMetrics m = ev.compute();
  EXPECT_EQ(m.truth_count[0] + m.truth_count[1], 1);
  EXPECT_DOUBLE_EQ(m.map50, 1.0);
  EXPECT_DOUBLE_EQ(m.precision, 1.0);
  EXPECT_DOUBLE_EQ(m.recall, 1.0);
}

TEST(DetectionMetrics, AConeHiddenBehindANearerConeCanBeIgnored) {
  // Two large orange cones one behind the other: the near one's box (bottom edge lower) hides
  // 60 % of the far one's; the detector, with NMS, reports the near one only.
  const std::vector<TruthBox> truth = {{ConeClass::kLargeOrange, {100, 40, 130, 100}},
                                       {ConeClass::kLargeOrange, {112, 36, 136, 92}},
                                       {ConeClass::kBlue, {300, 40, 320, 70}}};
  const std::vector<detect::Detection> dets = {
      {ConeClass::kLargeOrange, {101, 41, 130, 100}, 0.9},
      {ConeClass::kLargeOrange, {113, 37, 136, 92}, 0.2},  // the hidden one, if reported: not false
      {ConeClass::kBlue, {300, 40, 320, 70}, 0.8}};
  DetectionMetricsOptions counted;
  DetectionEvaluator all(counted);
  all.add_image({dets[0], dets[2]}, truth);
  EXPECT_DOUBLE_EQ(all.compute().ap[static_cast<int>(ConeClass::kLargeOrange)], 0.5);
  EXPECT_EQ(all.compute().ignored_overlapped, 0);

  DetectionMetricsOptions o;
  o.ignore_overlapped_iou = 0.3;
  ASSERT_GT(core::iou(truth[0].box, truth[1].box), 0.3);
  for (const auto& seen : {std::vector<detect::Detection>{dets[0], dets[2]}, dets}) {
    DetectionEvaluator ev(o);
    ev.add_image(seen, truth);
    const DetectionMetrics m = ev.compute();
    EXPECT_EQ(m.ignored_overlapped, 1);
    EXPECT_EQ(m.truth_count[static_cast<int>(ConeClass::kLargeOrange)], 1);
    EXPECT_DOUBLE_EQ(m.map50, 1.0);
    EXPECT_DOUBLE_EQ(m.precision, 1.0);
  }
  // Less overlap than asked for: both count.
  o.ignore_overlapped_iou = 0.9;
  DetectionEvaluator strict(o);
  strict.add_image({dets[0], dets[2]}, truth);
  EXPECT_EQ(strict.compute().ignored_overlapped, 0);
}

}  // namespace
}  // namespace conesight::eval
