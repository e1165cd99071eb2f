#include "conesight/train/augment.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace conesight::train {

std::string AugmentOptions::validate() const {
  if (!(scale_min > 0 && scale_max >= scale_min))
    return "scale_min, scale_max: need 0 < min <= max";
  if (!(aspect >= 0 && aspect < 1)) return "aspect: must be in [0, 1)";
  auto prob = [](double p) { return p >= 0 && p <= 1; };
  if (!prob(flip_probability) || !prob(blur_probability) || !prob(noise_probability) ||
      !prob(jpeg_probability) || !prob(occlusion_probability) || !prob(distractor_probability) ||
      !prob(haze_probability) || !prob(mosaic_probability) || !prob(camera_response_probability) ||
      !prob(motion_blur_probability)) {
    return "probabilities must be in 0..1";
  }
  if (!(hue_shift_deg >= 0 && hue_shift_deg <= 20)) {
    return "hue_shift_deg: must be in 0..20 (more turns yellow into orange)";
  }
  if (!(saturation >= 0 && saturation < 1) || !(value >= 0 && value < 1)) {
    return "saturation, value: must be in [0, 1)";
  }
  if (!(haze_strength >= 0 && haze_strength < 1)) return "haze_strength: must be in [0, 1)";
  if (!(white_balance >= 0 && white_balance <= 0.2)) {
    return "white_balance: must be in [0, 0.2] (more turns yellow into orange)";
  }
  if (!(max_gamma >= 1 && max_gamma <= 3)) return "max_gamma: must be in [1, 3]";
  if (max_motion_blur_px < 3 || max_motion_blur_px > 31) {
    return "max_motion_blur_px: must be in 3..31";
  }
  if (max_distractors < 1 || max_distractors > 50) return "max_distractors: must be in 1..50";
  if (!(min_visible_fraction > 0 && min_visible_fraction <= 1)) {
    return "min_visible_fraction: must be in (0, 1]";
  }
  return {};
}

void add_haze(cv::Mat& img, const AugmentOptions& o, core::Rng& rng) {
  const double strength = rng.uniform(0.4, 1.0) * o.haze_strength;
  const double grey = rng.uniform(150, 240);
  const cv::Vec3d air(grey + rng.uniform(-6, 6), grey + rng.uniform(-6, 6),
                      grey + rng.uniform(-6, 6));
  for (int y = 0; y < img.rows; ++y) {
    const double w = strength * (1.0 - static_cast<double>(y) / img.rows);
    auto* row = img.ptr<cv::Vec3b>(y);
    for (int x = 0; x < img.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        row[x][c] = cv::saturate_cast<uchar>((1 - w) * row[x][c] + w * air[c]);
      }
    }
  }
}

void add_camera_response(cv::Mat& img, const AugmentOptions& o, core::Rng& rng) {
  double gain[3];
  for (double& g : gain) g = rng.uniform(1 - o.white_balance, 1 + o.white_balance);
  const double log_gamma = std::log(o.max_gamma);
  const double gamma = std::exp(rng.uniform(-log_gamma, log_gamma));
  cv::Mat lut(1, 256, CV_8UC3);
  for (int i = 0; i < 256; ++i) {
    cv::Vec3b& entry = lut.at<cv::Vec3b>(i);
    for (int c = 0; c < 3; ++c) {
      const double v = std::min(1.0, i * gain[c] / 255.0);
      entry[c] = cv::saturate_cast<uchar>(255 * std::pow(v, gamma));
    }
  }
  cv::LUT(img, lut, img);
}

void add_motion_blur(cv::Mat& img, const AugmentOptions& o, core::Rng& rng) {
  // Odd lengths only: an even line cannot be centred on the pixel grid and would shift the image
  // (and every box) by half a pixel.
  const int length = 3 + 2 * rng.uniform_int(0, (o.max_motion_blur_px - 3) / 2);
  const double angle = rng.uniform(-20, 20) * CV_PI / 180;
  // A line of pixel centres from -half to +half through the middle of an odd square kernel,
  // splatted bilinearly from samples placed in pairs about the middle: the kernel is point
  // symmetric, so the blur moves no centroid (cv::line's rounded end points and anti-aliasing
  // left it up to 0.2 px off at some angles).
  const double half = (length - 1) / 2.0;
  const int size = length + 2;
  const double c = (size - 1) / 2.0;
  cv::Mat kernel = cv::Mat::zeros(size, size, CV_32F);
  const int samples = 8 * length;
  for (int i = 0; i <= samples; ++i) {
    const double t = -half + 2 * half * i / samples;
    const double x = c + t * std::cos(angle), y = c + t * std::sin(angle);
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    for (int dy = 0; dy <= 1; ++dy) {
      for (int dx = 0; dx <= 1; ++dx) {
        const double w = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
        if (w > 0) kernel.at<float>(y0 + dy, x0 + dx) += static_cast<float>(w);
      }
    }
  }
  kernel /= cv::sum(kernel)[0];
  cv::filter2D(img, img, -1, kernel, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
}

void augment_photometric(cv::Mat& img, const AugmentOptions& o, core::Rng& rng) {
  cv::Mat hsv;
  cv::cvtColor(img, hsv, cv::COLOR_BGR2HSV);
  const int dh = static_cast<int>(std::lround(rng.uniform(-o.hue_shift_deg, o.hue_shift_deg) / 2));
  const double ds = rng.uniform(1 - o.saturation, 1 + o.saturation);
  const double dv = rng.uniform(1 - o.value, 1 + o.value);
  cv::Mat lut(1, 256, CV_8UC3);
  for (int i = 0; i < 256; ++i) {
    lut.at<cv::Vec3b>(i) = {static_cast<uchar>(((i + dh) % 180 + 180) % 180),
                            cv::saturate_cast<uchar>(i * ds), cv::saturate_cast<uchar>(i * dv)};
  }
  cv::LUT(hsv, lut, hsv);
  cv::cvtColor(hsv, img, cv::COLOR_HSV2BGR);
  if (rng.bernoulli(o.blur_probability)) {
    cv::GaussianBlur(img, img, cv::Size(0, 0), rng.uniform(0.4, 1.2));
  }
  if (rng.bernoulli(o.noise_probability)) {
    cv::Mat noise(img.size(), CV_16SC3);
    // A seeded OpenCV generator: cv::randn would draw from the global one and break
    // same-seed-same-run.
    cv::RNG noise_rng(rng.next_u64());
    noise_rng.fill(noise, cv::RNG::NORMAL, 0, rng.uniform(2, 7));
    cv::Mat sum;
    img.convertTo(sum, CV_16SC3);
    sum += noise;
    sum.convertTo(img, CV_8UC3);
  }
  if (rng.bernoulli(o.jpeg_probability)) {
    std::vector<uchar> buf;
    cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, rng.uniform_int(35, 90)});
    img = cv::imdecode(buf, cv::IMREAD_COLOR);
  }
}

namespace {

void occlude(cv::Mat& img, const std::vector<io::YoloBox>& boxes, core::Rng& rng) {
  if (boxes.empty()) return;
  const int n = std::min<int>(2, static_cast<int>(boxes.size()));
  for (int k = 0; k < n; ++k) {
    const core::Box& b = boxes[rng.uniform_int(0, static_cast<int>(boxes.size()) - 1)].box;
    const double f = rng.uniform(0.15, 0.4);
    cv::Rect r;
    const int x0 = static_cast<int>(std::ceil(b.x_min)), x1 = static_cast<int>(std::floor(b.x_max));
    const int y0 = static_cast<int>(std::ceil(b.y_min)), y1 = static_cast<int>(std::floor(b.y_max));
    if (x1 - x0 < 2 || y1 - y0 < 2) continue;
    const int w = x1 - x0 + 1, h = y1 - y0 + 1;
    switch (rng.uniform_int(0, 2)) {  // from the left, the right or the bottom
      case 0:
        r = {x0, y0, std::max(1, static_cast<int>(w * f)), h};
        break;
      case 1:
        r = {x1 + 1 - std::max(1, static_cast<int>(w * f)), y0,
             std::max(1, static_cast<int>(w * f)), h};
        break;
      default:
        r = {x0, y1 + 1 - std::max(1, static_cast<int>(h * f)), w,
             std::max(1, static_cast<int>(h * f))};
    }
    r &= cv::Rect(0, 0, img.cols, img.rows);
    if (r.area() == 0) continue;
    img(r).setTo(cv::Scalar(rng.uniform(20, 200), rng.uniform(20, 200), rng.uniform(20, 200)));
  }
}

// Colours a distractor is drawn in: the cones' own (what the detector must learn to refuse
// when the shape is wrong) and the overlays' and signs' usual ones. BGR.
const cv::Scalar kDistractorColours[] = {
    {200, 90, 20},   {30, 200, 240}, {20, 120, 250}, {40, 40, 220},  {60, 200, 60},
    {240, 240, 240}, {30, 30, 30},   {200, 200, 60}, {160, 60, 200}, {90, 170, 230}};

cv::Scalar distractor_colour(core::Rng& rng) {
  const cv::Scalar& c = kDistractorColours[rng.uniform_int(0, std::size(kDistractorColours) - 1)];
  auto j = [&](double v) { return std::clamp(v + rng.uniform(-30, 30), 0.0, 255.0); };
  return {j(c[0]), j(c[1]), j(c[2])};
}

cv::Point random_point(const cv::Mat& img, core::Rng& rng) {
  return {rng.uniform_int(0, img.cols - 1), rng.uniform_int(0, img.rows - 1)};
}

// One distractor into `layer`, its footprint into `mask`.
void draw_distractor(cv::Mat& layer, cv::Mat& mask, core::Rng& rng) {
  const cv::Scalar colour = distractor_colour(rng);
  const double size = std::exp(rng.uniform(std::log(6.0), std::log(120.0)));  // px
  const cv::Point c = random_point(layer, rng);
  auto both = [&](auto&& draw) {
    draw(layer, colour);
    draw(mask, cv::Scalar(255));
  };
  switch (rng.uniform_int(0, 4)) {
    case 0: {  // an overlay curve: a track map's line, a speed trace
      std::vector<cv::Point> pts;
      const double r = size * rng.uniform(0.5, 2.0), phase = rng.uniform(0, 6.3);
      const double wobble = rng.uniform(0.1, 0.5), turns = rng.uniform(0.5, 1.0);
      for (int i = 0; i <= 60; ++i) {
        const double t = phase + turns * 6.2832 * i / 60.0;
        const double rr = r * (1 + wobble * std::sin(3 * t + phase));
        pts.emplace_back(c.x + static_cast<int>(rr * std::cos(t)),
                         c.y + static_cast<int>(0.6 * rr * std::sin(t)));
      }
      const int thickness = rng.uniform_int(1, 3);
      both([&](cv::Mat& m, const cv::Scalar& s) {
        cv::polylines(m, pts, false, s, thickness, cv::LINE_AA);
      });
      break;
    }
    case 1: {  // text: lap times, a speed, a sponsor
      std::string text;
      const int n = rng.uniform_int(1, 6);
      for (int i = 0; i < n; ++i) {
        text += rng.bernoulli(0.6) ? static_cast<char>('0' + rng.uniform_int(0, 9))
                                   : static_cast<char>('A' + rng.uniform_int(0, 25));
      }
      const double scale = std::clamp(size / 40.0, 0.3, 2.5);
      const int thickness = rng.uniform_int(1, 3);
      both([&](cv::Mat& m, const cv::Scalar& s) {
        cv::putText(m, text, c, cv::FONT_HERSHEY_SIMPLEX, scale, s, thickness, cv::LINE_AA);
      });
      break;
    }
    case 2: {  // a button, a light, a round sign
      const cv::Size axes(std::max(2, static_cast<int>(size * rng.uniform(0.2, 0.6))),
                          std::max(2, static_cast<int>(size * rng.uniform(0.2, 0.6))));
      const double angle = rng.uniform(0, 180);
      both([&](cv::Mat& m, const cv::Scalar& s) {
        cv::ellipse(m, c, axes, angle, 0, 360, s, cv::FILLED, cv::LINE_AA);
      });
      break;
    }
    case 3: {  // a sign, a banner, a panel: a rectangle, upright or lying
      const cv::RotatedRect r(
          cv::Point2f(c), cv::Size2f(size * rng.uniform(0.2, 1.0), size * rng.uniform(0.2, 1.0)),
          static_cast<float>(rng.uniform(-20, 20)));
      cv::Point2f v[4];
      r.points(v);
      const std::vector<cv::Point> pts(v, v + 4);
      both([&](cv::Mat& m, const cv::Scalar& s) { cv::fillConvexPoly(m, pts, s, cv::LINE_AA); });
      break;
    }
    default: {  // a glove, a bag, a bush: an irregular blob of 5..9 corners
      std::vector<cv::Point> pts;
      const int n = rng.uniform_int(5, 9);
      for (int i = 0; i < n; ++i) {
        const double t = 6.2832 * (i + rng.uniform(-0.3, 0.3)) / n;
        const double rr = 0.5 * size * rng.uniform(0.5, 1.0);
        pts.emplace_back(c.x + static_cast<int>(rr * std::cos(t)),
                         c.y + static_cast<int>(rr * std::sin(t)));
      }
      both([&](cv::Mat& m, const cv::Scalar& s) {
        cv::fillPoly(m, std::vector<std::vector<cv::Point>>{pts}, s, cv::LINE_AA);
      });
    }
  }
}

}  // namespace

void add_distractors(cv::Mat& img, const std::vector<io::YoloBox>& boxes, const AugmentOptions& o,
                     core::Rng& rng) {
  if (img.empty()) return;
  cv::Mat layer(img.size(), CV_8UC3, cv::Scalar::all(0));
  cv::Mat mask(img.size(), CV_8UC1, cv::Scalar(0));
  const int n = rng.uniform_int(1, o.max_distractors);
  for (int i = 0; i < n; ++i) draw_distractor(layer, mask, rng);
  // The cones stay as labelled: nothing is drawn on a box or within 2 px of it.
  for (const auto& b : boxes) {
    const cv::Rect r = cv::Rect(cv::Point(static_cast<int>(std::floor(b.box.x_min)) - 2,
                                          static_cast<int>(std::floor(b.box.y_min)) - 2),
                                cv::Point(static_cast<int>(std::ceil(b.box.x_max)) + 3,
                                          static_cast<int>(std::ceil(b.box.y_max)) + 3)) &
                       cv::Rect(0, 0, img.cols, img.rows);
    if (r.area() > 0) mask(r).setTo(0);
  }
  // See-through like an overlay or solid like a sign.
  const double alpha = rng.bernoulli(0.5) ? 1.0 : rng.uniform(0.5, 0.9);
  cv::Mat blended;
  cv::addWeighted(layer, alpha, img, 1 - alpha, 0, blended);
  blended.copyTo(img, mask);
}

AugmentedSample augment(const cv::Mat& image, const std::vector<io::YoloBox>& boxes, int out_w,
                        int out_h, const AugmentOptions& o, core::Rng& rng) {
  double sx = 1, sy = 1;
  bool flip = false;
  if (o.enabled) {
    const double s = std::exp(rng.uniform(std::log(o.scale_min), std::log(o.scale_max)));
    sx = s * rng.uniform(1 - o.aspect, 1 + o.aspect);
    sy = s;
    flip = rng.bernoulli(o.flip_probability);
  }
  const int sw = std::max(1, static_cast<int>(std::lround(image.cols * sx)));
  const int sh = std::max(1, static_cast<int>(std::lround(image.rows * sy)));
  cv::Mat scaled;
  if (sw == image.cols && sh == image.rows) {
    scaled = image;
  } else {
    cv::resize(image, scaled, cv::Size(sw, sh), 0, 0,
               sw < image.cols ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  // Offset of the scaled image on the canvas: anywhere it fits, or any crop of it.
  int tx = 0, ty = 0;
  if (o.enabled) {
    tx = sw <= out_w ? rng.uniform_int(0, out_w - sw) : -rng.uniform_int(0, sw - out_w);
    ty = sh <= out_h ? rng.uniform_int(0, out_h - sh) : -rng.uniform_int(0, sh - out_h);
  }
  AugmentedSample out;
  const cv::Scalar fill =
      o.enabled ? cv::Scalar(rng.uniform(60, 180), rng.uniform(60, 180), rng.uniform(60, 180))
                : cv::Scalar(127, 127, 127);
  out.image = cv::Mat(out_h, out_w, CV_8UC3, fill);
  const cv::Rect dst = cv::Rect(tx, ty, sw, sh) & cv::Rect(0, 0, out_w, out_h);
  if (dst.area() > 0) {
    scaled(cv::Rect(dst.x - tx, dst.y - ty, dst.width, dst.height)).copyTo(out.image(dst));
  }
  const double fx = static_cast<double>(sw) / image.cols, fy = static_cast<double>(sh) / image.rows;
  for (const auto& b : boxes) {
    // Box edges in edge coordinates (+0.5), scaled, shifted, back to conesight's convention.
    core::Box t{(b.box.x_min + 0.5) * fx + tx - 0.5, (b.box.y_min + 0.5) * fy + ty - 0.5,
                (b.box.x_max + 0.5) * fx + tx - 0.5, (b.box.y_max + 0.5) * fy + ty - 0.5};
    const double area = t.area();
    core::Box c{std::max(t.x_min, -0.5), std::max(t.y_min, -0.5), std::min(t.x_max, out_w - 0.5),
                std::min(t.y_max, out_h - 0.5)};
    if (area <= 0 || c.area() < o.min_visible_fraction * area) continue;
    if (c.height() < o.min_box_height_px || c.width() < 1) continue;
    if (flip) c = {out_w - 1 - c.x_max, c.y_min, out_w - 1 - c.x_min, c.y_max};
    out.boxes.push_back({b.cone_class, c});
  }
  if (flip) cv::flip(out.image, out.image, 1);
  if (o.enabled) {
    // Drawn before the photometric step, so that they blur and compress as the scene does.
    // No draw at all when off, so that runs without distractors repeat their random stream.
    if (o.distractor_probability > 0 && rng.bernoulli(o.distractor_probability)) {
      add_distractors(out.image, out.boxes, o, rng);
    }
    // In the scene, before the camera's colour, blur, noise and JPEG; no coin when off.
    if (o.haze_probability > 0 && rng.bernoulli(o.haze_probability)) add_haze(out.image, o, rng);
    // The camera's own smear and colours next, before the shared photometric jitter.
    if (o.motion_blur_probability > 0 && rng.bernoulli(o.motion_blur_probability)) {
      add_motion_blur(out.image, o, rng);
    }
    if (o.camera_response_probability > 0 && rng.bernoulli(o.camera_response_probability)) {
      add_camera_response(out.image, o, rng);
    }
    augment_photometric(out.image, o, rng);
    if (rng.bernoulli(o.occlusion_probability)) occlude(out.image, out.boxes, rng);
  }
  return out;
}

AugmentedSample augment_mosaic(const std::array<cv::Mat, 4>& images,
                               const std::array<std::vector<io::YoloBox>, 4>& boxes, int out_w,
                               int out_h, const AugmentOptions& o, core::Rng& rng) {
  // The cut stays in the middle half so that no rectangle is a sliver a cone cannot fit in.
  const int cx = rng.uniform_int(out_w / 4, out_w - out_w / 4);
  const int cy = rng.uniform_int(out_h / 4, out_h - out_h / 4);
  const cv::Rect cells[4] = {{0, 0, cx, cy},
                             {cx, 0, out_w - cx, cy},
                             {0, cy, cx, out_h - cy},
                             {cx, cy, out_w - cx, out_h - cy}};
  AugmentedSample out;
  out.image = cv::Mat(out_h, out_w, CV_8UC3);
  for (int k = 0; k < 4; ++k) {
    const cv::Rect& r = cells[k];
    AugmentedSample part = augment(images[k], boxes[k], r.width, r.height, o, rng);
    part.image.copyTo(out.image(r));
    for (auto& b : part.boxes) {
      b.box = {b.box.x_min + r.x, b.box.y_min + r.y, b.box.x_max + r.x, b.box.y_max + r.y};
      out.boxes.push_back(b);
    }
  }
  return out;
}

}  // namespace conesight::train
