#include "detector_loss.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

#include "conesight/detect/boxes.h"

namespace conesight::train::internal {

std::vector<Positive> assign_positives(const std::vector<std::vector<io::YoloBox>>& truth,
                                       const detect::NetworkConfig& cfg,
                                       const std::vector<std::pair<long, long>>& head_sizes,
                                       const LossGains& g) {
  const int A = cfg.anchors_per_head, K = cfg.num_heads * A;
  std::vector<Positive> out;
  std::set<std::pair<int, long>> taken;  // (head, flat index)
  // Neighbour cells come second: a slot that is some cone's own cell stays that cone's (in a
  // row of far cones the next cone's own cell is often this one's neighbour).
  std::vector<Positive> neighbours;
  for (std::size_t b = 0; b < truth.size(); ++b) {
    for (const auto& box : truth[b]) {
      const detect::BoxSize size{box.box.width(), box.box.height()};
      std::vector<std::pair<double, int>> by_fit;  // (size IoU, anchor), best first
      for (int k = 0; k < K; ++k) by_fit.emplace_back(detect::size_iou(size, cfg.anchors[k]), k);
      std::stable_sort(by_fit.begin(), by_fit.end(),
                       [](const auto& x, const auto& y) { return x.first > y.first; });
      bool have_best = false;
      for (const auto& [fit, k] : by_fit) {
        // The best free anchor always trains (two cones of one shape in one cell would
        // otherwise share a slot and pull it two ways); further ones only if they fit well.
        if (have_best && !(g.extra_anchor_iou > 0 && fit >= g.extra_anchor_iou)) break;
        const int h = k / A, a = k % A;
        const long H = head_sizes[h].first, W = head_sizes[h].second;
        const double stride = cfg.head_stride(h);
        detect::BoxEncoding e = detect::encode_box(box.box, cfg.anchors[k], stride);
        e.cell_x = std::clamp<int>(e.cell_x, 0, static_cast<int>(W) - 1);
        e.cell_y = std::clamp<int>(e.cell_y, 0, static_cast<int>(H) - 1);
        const auto slot = [&](int cell_x, int cell_y) {
          return ((static_cast<long>(b) * A + a) * H + cell_y) * W + cell_x;
        };
        const long idx = slot(e.cell_x, e.cell_y);
        if (!taken.insert({h, idx}).second) continue;
        const double cx = (box.box.x_min + box.box.x_max) / 2 + 0.5;
        const double cy = (box.box.y_min + box.box.y_max) / 2 + 0.5;
        const float ox = static_cast<float>(std::clamp(cx / stride - e.cell_x, 0.0, 1.0));
        const float oy = static_cast<float>(std::clamp(cy / stride - e.cell_y, 0.0, 1.0));
        const auto positive = [&](long at, float tx, float ty) {
          return Positive{h,
                          at,
                          tx,
                          ty,
                          static_cast<float>(e.tw),
                          static_cast<float>(e.th),
                          static_cast<float>(cfg.anchors[k].width / stride),
                          static_cast<float>(cfg.anchors[k].height / stride),
                          static_cast<long>(box.cone_class)};
        };
        out.push_back(positive(idx, ox, oy));
        have_best = true;
        if (!g.neighbour_cells || cfg.xy_scale < 2) continue;
        // The nearer neighbour on each axis sees the centre within half a cell of its edge,
        // an offset in (-0.5, 0] or [1, 1.5): the reach of xy_scale 2.
        const int nx = ox < 0.5f ? e.cell_x - 1 : e.cell_x + 1;
        const int ny = oy < 0.5f ? e.cell_y - 1 : e.cell_y + 1;
        if (nx >= 0 && nx < W) {
          neighbours.push_back(positive(slot(nx, e.cell_y), ox + (e.cell_x - nx), oy));
        }
        if (ny >= 0 && ny < H) {
          neighbours.push_back(positive(slot(e.cell_x, ny), ox, oy + (e.cell_y - ny)));
        }
      }
    }
  }
  for (const Positive& q : neighbours) {
    if (taken.insert({q.head, q.index}).second) out.push_back(q);
  }
  return out;
}

torch::Tensor decode_offset(const torch::Tensor& t, double xy_scale) {
  // At xy_scale 1 this is sigmoid(t) exactly (x * 1 and x - 0 round to x).
  return xy_scale * torch::sigmoid(t) - (xy_scale - 1) / 2;
}

namespace {

// (min corner, max corner) of [N, 4] boxes given as (centre x, centre y, width, height).
std::pair<torch::Tensor, torch::Tensor> corners(const torch::Tensor& b) {
  const torch::Tensor half = b.narrow(1, 2, 2) / 2;
  return {b.narrow(1, 0, 2) - half, b.narrow(1, 0, 2) + half};
}

}  // namespace

torch::Tensor box_iou(const torch::Tensor& a, const torch::Tensor& b) {
  const auto [a0, a1] = corners(a);
  const auto [b0, b1] = corners(b);
  const torch::Tensor overlap = (torch::min(a1, b1) - torch::max(a0, b0)).clamp_min(0);
  const torch::Tensor inter = overlap.select(1, 0) * overlap.select(1, 1);
  const torch::Tensor area_a = a.select(1, 2) * a.select(1, 3);
  const torch::Tensor area_b = b.select(1, 2) * b.select(1, 3);
  return inter / (area_a + area_b - inter + 1e-9);
}

torch::Tensor complete_iou(const torch::Tensor& pred, const torch::Tensor& truth) {
  constexpr double kEps = 1e-9;
  const auto [p0, p1] = corners(pred);
  const auto [t0, t1] = corners(truth);
  const torch::Tensor iou = box_iou(pred, truth);
  const torch::Tensor enclosing = torch::max(p1, t1) - torch::min(p0, t0);
  const torch::Tensor diagonal2 = enclosing.pow(2).sum(1) + kEps;
  const torch::Tensor distance2 = (pred.narrow(1, 0, 2) - truth.narrow(1, 0, 2)).pow(2).sum(1);
  const torch::Tensor v =
      (4 / (M_PI * M_PI)) * (torch::atan(truth.select(1, 2) / truth.select(1, 3)) -
                             torch::atan(pred.select(1, 2) / pred.select(1, 3)))
                                .pow(2);
  torch::Tensor alpha;
  {
    torch::NoGradGuard no_grad;
    // kEps keeps alpha finite at a perfect fit, where both 1 - IoU and v are 0.
    alpha = v / (1 - iou + v + kEps);
  }
  return iou - distance2 / diagonal2 - alpha * v;
}

LossTerms yolo_loss(const std::vector<torch::Tensor>& heads,
                    const std::vector<std::vector<io::YoloBox>>& truth,
                    const detect::NetworkConfig& cfg, const LossGains& g) {
  const int A = cfg.anchors_per_head, C = cfg.num_classes, per = 5 + C;
  const long B = heads.at(0).size(0);
  std::vector<std::pair<long, long>> head_sizes;
  for (const auto& t : heads) head_sizes.emplace_back(t.size(2), t.size(3));
  const std::vector<Positive> positives = assign_positives(truth, cfg, head_sizes, g);
  std::vector<torch::Tensor> pos_pred, bg_logits;
  std::vector<float> t_xy, t_wh, anchor_wh;
  std::vector<long> t_cls;
  for (int h = 0; h < cfg.num_heads; ++h) {
    const long H = heads[h].size(2), W = heads[h].size(3);
    const double stride = cfg.head_stride(h);
    // [B, A, per, H, W] -> [B, A, H, W, per]
    torch::Tensor p = heads[h].view({B, A, per, H, W}).permute({0, 1, 3, 4, 2}).contiguous();
    torch::Tensor flat = p.view({-1, per});
    std::vector<long> pos_index;
    for (const Positive& q : positives) {
      if (q.head != h) continue;
      pos_index.push_back(q.index);
      t_xy.insert(t_xy.end(), {q.tx, q.ty});
      t_wh.insert(t_wh.end(), {q.tw, q.th});
      anchor_wh.insert(anchor_wh.end(), {q.anchor_w, q.anchor_h});
      t_cls.push_back(q.cls);
    }
    // Background: not a positive, and the predicted box overlaps no cone by ignore_iou.
    torch::Tensor is_bg = torch::ones({B * A * H * W}, torch::kBool);
    {
      torch::NoGradGuard no_grad;
      const torch::Tensor gx = torch::arange(W, torch::kFloat32).view({1, 1, 1, W});
      const torch::Tensor gy = torch::arange(H, torch::kFloat32).view({1, 1, H, 1});
      std::vector<float> aw, ah;
      for (int a = 0; a < A; ++a) {
        aw.push_back(static_cast<float>(cfg.anchors[h * A + a].width));
        ah.push_back(static_cast<float>(cfg.anchors[h * A + a].height));
      }
      const torch::Tensor taw = torch::tensor(aw).view({1, A, 1, 1});
      const torch::Tensor tah = torch::tensor(ah).view({1, A, 1, 1});
      const torch::Tensor pd = p.detach();
      const torch::Tensor cx = (decode_offset(pd.select(4, 0), cfg.xy_scale) + gx) * stride - 0.5;
      const torch::Tensor cy = (decode_offset(pd.select(4, 1), cfg.xy_scale) + gy) * stride - 0.5;
      const torch::Tensor w = taw * torch::exp(pd.select(4, 2).clamp(-8, 8));
      const torch::Tensor hh = tah * torch::exp(pd.select(4, 3).clamp(-8, 8));
      const torch::Tensor x0 = (cx - w / 2).view({B, -1}), x1 = (cx + w / 2).view({B, -1});
      const torch::Tensor y0 = (cy - hh / 2).view({B, -1}), y1 = (cy + hh / 2).view({B, -1});
      torch::Tensor bg = is_bg.view({B, -1});
      for (long b = 0; b < B; ++b) {
        if (truth[b].empty()) continue;
        std::vector<float> tb;
        for (const auto& box : truth[b]) {
          tb.insert(tb.end(),
                    {static_cast<float>(box.box.x_min), static_cast<float>(box.box.y_min),
                     static_cast<float>(box.box.x_max), static_cast<float>(box.box.y_max)});
        }
        const torch::Tensor t = torch::tensor(tb).view({1, -1, 4});
        const torch::Tensor px0 = x0[b].view({-1, 1}), px1 = x1[b].view({-1, 1});
        const torch::Tensor py0 = y0[b].view({-1, 1}), py1 = y1[b].view({-1, 1});
        const torch::Tensor iw =
            (torch::min(px1, t.select(2, 2)) - torch::max(px0, t.select(2, 0))).clamp_min(0);
        const torch::Tensor ih =
            (torch::min(py1, t.select(2, 3)) - torch::max(py0, t.select(2, 1))).clamp_min(0);
        const torch::Tensor inter = iw * ih;
        const torch::Tensor area_p = (px1 - px0) * (py1 - py0);
        const torch::Tensor area_t =
            (t.select(2, 2) - t.select(2, 0)) * (t.select(2, 3) - t.select(2, 1));
        const torch::Tensor iou = inter / (area_p + area_t - inter + 1e-9);
        const torch::Tensor best = std::get<0>(iou.max(1));
        bg[b].masked_fill_(best >= g.ignore_iou, false);
      }
      if (!pos_index.empty()) {
        is_bg.index_fill_(0, torch::tensor(pos_index, torch::kLong), false);
      }
    }
    if (!pos_index.empty()) {
      pos_pred.push_back(flat.index_select(0, torch::tensor(pos_index, torch::kLong)));
    }
    bg_logits.push_back(flat.select(1, 4).masked_select(is_bg));
  }
  LossTerms L;
  const torch::Tensor zero = heads[0].sum() * 0;  // keeps the graph when a term is empty
  const torch::Tensor bg = torch::cat(bg_logits);
  L.bg = bg.numel() > 0 ? torch::binary_cross_entropy_with_logits(bg, torch::zeros_like(bg)) : zero;
  if (!pos_pred.empty()) {
    const torch::Tensor pp = torch::cat(pos_pred);
    const long P = pp.size(0);
    const torch::Tensor txy = torch::tensor(t_xy).view({P, 2});
    const torch::Tensor twh = torch::tensor(t_wh).view({P, 2});
    const torch::Tensor tcl = torch::tensor(t_cls, torch::kLong);
    const torch::Tensor offset = decode_offset(pp.narrow(1, 0, 2), cfg.xy_scale);
    L.xy = torch::mse_loss(offset, txy) * 2;  // MSE x + MSE y
    L.wh = torch::mse_loss(pp.narrow(1, 2, 2), twh) * 2;
    // Both boxes in cells of the positive's own cell: the offset and the anchor's size in
    // cells, as the decoder builds them (CIoU does not depend on the unit).
    const torch::Tensor awh = torch::tensor(anchor_wh).view({P, 2});
    const torch::Tensor pred_box =
        torch::cat({offset, awh * torch::exp(pp.narrow(1, 2, 2).clamp(-8, 8))}, 1);
    const torch::Tensor truth_box = torch::cat({txy, awh * torch::exp(twh)}, 1);
    torch::Tensor fg_target = torch::ones({P});
    if (g.iou_objectness) {
      torch::NoGradGuard no_grad;
      fg_target = box_iou(pred_box, truth_box).clamp(0, 1);
    }
    L.fg = torch::binary_cross_entropy_with_logits(pp.select(1, 4), fg_target);
    L.cls = torch::cross_entropy_loss(pp.narrow(1, 5, C), tcl);
    L.iou = (1 - complete_iou(pred_box, truth_box)).mean();
  } else {
    L.xy = L.wh = L.fg = L.cls = L.iou = zero;
  }
  L.total = g.cls * L.cls + g.bg * L.bg + g.fg * L.fg + g.xy * L.xy + g.wh * L.wh;
  // Added only when on, so that the paper's loss (gain 0) is the same computation as before.
  if (g.iou > 0) L.total = L.total + g.iou * L.iou;
  return L;
}

}  // namespace conesight::train::internal
