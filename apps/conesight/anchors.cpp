// `conesight anchors`: YOLO anchors by k-means on a dataset's boxes.

#include "conesight/detect/anchors.h"

#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include "commands.h"
#include "conesight/io/yolo_dataset.h"

namespace conesight::cli {
namespace {

struct AnchorFlags {
  std::string data;
  int k = 9;
  std::string out;
  std::uint64_t seed = 1;
  double min_height = 2;
};

void run_anchors(const AnchorFlags& f) {
  if (f.k < 1) throw UserError("anchors: -k must be at least 1");
  const io::YoloDataset ds = io::open_yolo_dataset(f.data);
  std::vector<detect::BoxSize> boxes;
  int skipped_images = 0;
  for (std::size_t i = 0; i < ds.images.size(); ++i) {
    const auto s = io::load_yolo_sample(ds, i, false);
    if (!s.ok()) {
      std::cerr << "anchors: skipping " << s.error().message << "\n";
      ++skipped_images;
      continue;
    }
    for (const auto& b : s->boxes)
      if (b.box.height() >= f.min_height) boxes.push_back({b.box.width(), b.box.height()});
    if ((i + 1) % 100 == 0) std::cerr << "\ranchors: read " << i + 1 << "/" << ds.images.size();
  }
  std::cerr << "\ranchors: " << boxes.size() << " boxes from " << ds.images.size() - skipped_images
            << " images\n";
  if (boxes.empty()) throw UserError("anchors: " + f.data + ": no boxes");
  const detect::AnchorResult r = detect::kmeans_anchors(boxes, f.k, f.seed);
  std::ostringstream line;
  for (std::size_t i = 0; i < r.anchors.size(); ++i)
    line << (i ? ",  " : "") << std::fixed << std::setprecision(1) << r.anchors[i].width << ","
         << r.anchors[i].height;
  std::cout << line.str() << "\n";
  std::cerr << "anchors: mean IoU of a box with its best anchor " << std::setprecision(3)
            << r.mean_best_iou << "\n";
  if (!f.out.empty()) {
    std::ofstream out(f.out);
    out << "# conesight anchors -k " << f.k << " --data " << f.data << " (pixels: width,height)\n"
        << "# mean best IoU " << r.mean_best_iou << "\n"
        << "anchors: [";
    for (std::size_t i = 0; i < r.anchors.size(); ++i)
      out << (i ? ", " : "") << "[" << r.anchors[i].width << ", " << r.anchors[i].height << "]";
    out << "]\n";
    if (!out) throw UserError("anchors: cannot write " + f.out);
    std::cerr << "anchors: wrote " << f.out << "\n";
  }
}

}  // namespace

void add_anchors_command(CLI::App& app) {
  auto flags = std::make_shared<AnchorFlags>();
  CLI::App* cmd = app.add_subcommand(
      "anchors",
      "YOLO anchor boxes by k-means (1 - IoU distance) on the boxes of a YOLO dataset, in "
      "pixels of its images; prints 'w,h' pairs smallest first.");
  cmd->add_option("--data", flags->data, "YOLO dataset (data.yaml, images/, labels/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("-k", flags->k, "Number of anchors (9 for three YOLOv3 scales)");
  cmd->add_option("--out", flags->out, "Also write the anchors as YAML here");
  cmd->add_option("--seed", flags->seed, "Seed of the k-means++ initialisation");
  cmd->add_option("--min-height", flags->min_height, "Ignore boxes lower than this, px (2)");
  cmd->callback([flags] { run_anchors(*flags); });
}

}  // namespace conesight::cli
