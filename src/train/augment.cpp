#include "conesight/train/augment.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace conesight::train {

std::string AugmentOptions::validate() const {
  if (!(scale_min > 0 && scale_max >= scale_min))
    return "scale_min, scale_max: need 0 < min <= max";
  if (!(aspect >= 0 && aspect < 1)) return "aspect: must be in [0, 1)";
  auto prob = [](double p) { return p >= 0 && p <= 1; };
  if (!prob(flip_probability) || !prob(blur_probability) || !prob(noise_probability) ||
      !prob(jpeg_probability) || !prob(occlusion_probability)) {
    return "probabilities must be in 0..1";
  }
  if (!(hue_shift_deg >= 0 && hue_shift_deg <= 20)) {
    return "hue_shift_deg: must be in 0..20 (more turns yellow into orange)";
  }
  if (!(saturation >= 0 && saturation < 1) || !(value >= 0 && value < 1)) {
    return "saturation, value: must be in [0, 1)";
  }
  if (!(min_visible_fraction > 0 && min_visible_fraction <= 1)) {
    return "min_visible_fraction: must be in (0, 1]";
  }
  return {};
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

}  // namespace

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
    augment_photometric(out.image, o, rng);
    if (rng.bernoulli(o.occlusion_probability)) occlude(out.image, out.boxes, rng);
  }
  return out;
}

}  // namespace conesight::train
