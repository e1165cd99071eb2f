#pragma once
// The file format of conesight's trained networks (internal, header-only: included only by
// the few .cpp files that already include libtorch). One libtorch archive holds a JSON header
// {"format", "version", "network", "metadata"} and the module's parameters and buffers by
// name, so that a file is checked (format, version, every weight's shape) before use and a
// wrong file is named with what is wrong.

#include <torch/torch.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>

namespace conesight::internal {

[[noreturn]] inline void model_file_error(const std::filesystem::path& path,
                                          const std::string& why) {
  throw std::runtime_error(path.string() + ": " + why);
}

/// Writes `header` and every parameter and buffer of `module` to `path` through a temporary
/// file renamed into place. Throws std::runtime_error naming the file.
inline void save_module_archive(const torch::nn::Module& module, const nlohmann::json& header,
                                const std::filesystem::path& path) {
  std::string names;
  c10::List<at::Tensor> tensors;
  for (const auto& p : module.named_parameters(true)) {
    names += p.key() + "\n";
    tensors.push_back(p.value().detach().clone());
  }
  for (const auto& b : module.named_buffers(true)) {
    names += b.key() + "\n";
    tensors.push_back(b.value().detach().clone());
  }
  torch::serialize::OutputArchive archive;
  archive.write("conesight", c10::IValue(header.dump()));
  archive.write("names", c10::IValue(names));
  archive.write("tensors", c10::IValue(tensors));
  const std::filesystem::path tmp = path.string() + ".tmp";
  try {
    archive.save_to(tmp.string());
  } catch (const c10::Error& e) {
    model_file_error(path, std::string("cannot write model: ") + e.what_without_backtrace());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) model_file_error(path, "cannot write model: " + ec.message());
}

/// A read archive: its header and its tensors by name.
struct ModuleArchive {
  nlohmann::json header;
  std::map<std::string, at::Tensor> tensors;
};

/// Reads a file of save_module_archive whose header says `format` and `version`; `what` names
/// the kind of model in messages ("detector", "keypoint"). Throws std::runtime_error naming
/// the file and the problem.
inline ModuleArchive read_module_archive(const std::filesystem::path& path,
                                         const std::string& format, int version,
                                         const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) model_file_error(path, "no such model file");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path.string());
  } catch (const c10::Error&) {
    model_file_error(path,
                     "not a conesight " + what + " model (cannot be read as a libtorch archive)");
  }
  c10::IValue header_v, names_v, tensors_v;
  if (!archive.try_read("conesight", header_v) || !header_v.isString()) {
    model_file_error(path, "not a conesight " + what + " model (no 'conesight' header)");
  }
  ModuleArchive a;
  try {
    a.header = nlohmann::json::parse(header_v.toStringRef());
  } catch (const nlohmann::json::exception&) {
    model_file_error(path, "corrupt model header");
  }
  if (a.header.value("format", "") != format) {
    model_file_error(path,
                     "not a " + what + " model (format '" + a.header.value("format", "") + "')");
  }
  if (a.header.value("version", 0) != version) {
    model_file_error(path, "model format version " + std::to_string(a.header.value("version", 0)) +
                               ", this build reads version " + std::to_string(version));
  }
  if (!archive.try_read("names", names_v) || !names_v.isString() ||
      !archive.try_read("tensors", tensors_v) || !tensors_v.isTensorList()) {
    model_file_error(path, "model has no weights");
  }
  std::istringstream names(names_v.toStringRef());
  const auto list = tensors_v.toTensorList();
  std::string name;
  std::size_t i = 0;
  while (std::getline(names, name)) {
    if (i >= list.size()) model_file_error(path, "model weights are truncated");
    a.tensors[name] = list.get(i++);
  }
  return a;
}

/// Copies the archive's tensors into `module`'s parameters and buffers; a missing weight or
/// one of another shape is an error naming the file and the weight.
inline void assign_module_weights(torch::nn::Module& module, const ModuleArchive& a,
                                  const std::filesystem::path& path) {
  auto shape = [](const torch::Tensor& t) {
    std::ostringstream s;
    s << t.sizes();
    return s.str();
  };
  torch::NoGradGuard no_grad;
  auto assign = [&](const std::string& name, torch::Tensor& target) {
    auto it = a.tensors.find(name);
    if (it == a.tensors.end()) model_file_error(path, "model has no weight '" + name + "'");
    if (it->second.sizes() != target.sizes()) {
      model_file_error(path, "weight '" + name + "' has shape " + shape(it->second) +
                                 ", the network expects " + shape(target));
    }
    target.copy_(it->second);
  };
  for (auto& p : module.named_parameters(true)) assign(p.key(), p.value());
  for (auto& b : module.named_buffers(true)) assign(b.key(), b.value());
}

}  // namespace conesight::internal
