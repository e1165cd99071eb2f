#pragma once
/// @file
/// Scratch space for tests that write files: one directory per test process under the
/// system's temporary directory (CTest runs each test in its own process, possibly in
/// parallel), removed when the process exits, so that test runs leave nothing behind.

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace conesight::testing {

/// This process's scratch root, `<temp>/conesight_test_<pid>`; removed with all it holds when
/// the process exits.
inline const std::filesystem::path& scratch_root() {
  struct Root {
    std::filesystem::path path;
    ~Root() {
      std::error_code ec;  // at exit: nothing to report to, and nothing to throw into
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Root root{std::filesystem::temp_directory_path() /
                         ("conesight_test_" + std::to_string(::getpid()))};
  return root.path;
}

/// An empty directory `<root>/<name>` (emptied when it exists).
inline std::filesystem::path scratch_dir(const std::string& name) {
  const std::filesystem::path p = scratch_root() / name;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

/// A path `<root>/<name>` for a file, its directory created, the file itself not.
inline std::filesystem::path scratch_file(const std::string& name) {
  const std::filesystem::path p = scratch_root() / name;
  std::filesystem::create_directories(p.parent_path());
  return p;
}

}  // namespace conesight::testing
