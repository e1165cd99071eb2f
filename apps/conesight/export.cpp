// `conesight export detector`: a conesight .pt detector as a Darknet or ONNX network for OpenCV
// DNN and other runtimes.

#include <iostream>
#include <memory>

#include "commands.h"
#include "conesight/detect/detector.h"

namespace conesight::cli {

void add_export_command(CLI::App& app) {
  CLI::App* ex = app.add_subcommand("export", "Convert trained models for other runtimes.");
  ex->require_subcommand(1);
  auto model = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto yolo = std::make_shared<bool>(false);
  auto format = std::make_shared<std::string>("darknet");
  CLI::App* det = ex->add_subcommand(
      "detector",
      "Write a .pt detector as Darknet OUT.cfg + OUT.weights (+ OUT.json, the head layout), "
      "which OpenCV DNN (conesight's second backend) and Darknet run, or as OUT.onnx + "
      "OUT.json (--format onnx) for OpenCV DNN, ONNX Runtime or TensorRT.");
  det->add_option("--format", *format, "darknet (default) or onnx")
      ->check(CLI::IsMember({"darknet", "onnx"}));
  det->add_option("--model", *model, "conesight .pt detector")
      ->required()
      ->check(CLI::ExistingFile);
  det->add_option("--out", *out, "Output path without extension")->required();
  det->add_flag("--yolo-layers", *yolo,
                "End each head in a Darknet [yolo] layer and write OUT.names (a Darknet YOLOv3 "
                "as Darknet itself runs it) instead of the raw heads and OUT.json");
  det->callback([model, out, yolo, format] {
    if (*format == "onnx") {
      if (*yolo) throw UserError("export detector: --yolo-layers is for --format darknet only");
      detect::export_onnx(*model, *out);
      std::cerr << "export detector: wrote " << *out << ".onnx, .json\n";
      return;
    }
    detect::export_darknet(*model, *out, *yolo);
    std::cerr << "export detector: wrote " << *out << ".cfg, .weights, "
              << (*yolo ? ".names" : ".json") << "\n";
  });
}

}  // namespace conesight::cli
