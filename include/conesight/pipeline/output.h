#pragma once
/// @file
/// The pipeline's output files: landmarks.jsonl (one JSON object per frame, written with one
/// write() call and flushed to the kernel per frame, so a crash or kill loses nothing already
/// processed) and optionally landmarks.csv (one row per landmark). Format: docs/pipeline.md.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "conesight/pipeline/landmark.h"

namespace conesight::pipeline {

/// Name of the JSON Lines file inside the output directory.
inline constexpr const char* kLandmarksFile = "landmarks.jsonl";
/// Name of the CSV file inside the output directory.
inline constexpr const char* kLandmarksCsvFile = "landmarks.csv";

/// Appends frames to landmarks.jsonl (and landmarks.csv) as they are processed. Not
/// thread-safe.
class LandmarkWriter {
 public:
  /// Creates (truncates) the files in `dir`, which must exist. Throws std::runtime_error naming
  /// the file when it cannot be created.
  LandmarkWriter(const std::filesystem::path& dir, bool csv, bool fsync);
  /// Closes the files; every frame written is already with the kernel (no user-space buffer).
  ~LandmarkWriter();
  /// Not copyable: the writer owns its file descriptors.
  LandmarkWriter(const LandmarkWriter&) = delete;
  LandmarkWriter& operator=(const LandmarkWriter&) = delete;  ///< not copyable either

  /// Writes one frame: one line of JSON (and its CSV rows), each in a single write() call.
  /// Throws std::runtime_error naming the file when the write fails (disk full).
  void write(const FrameResult& frame);
  /// Frames written so far.
  int frames() const { return frames_; }

 private:
  void write_all(int fd, const std::string& bytes, const std::filesystem::path& path);
  std::filesystem::path jsonl_path_, csv_path_;
  int jsonl_fd_ = -1, csv_fd_ = -1;
  bool fsync_ = false;
  int frames_ = 0;
};

/// Result of reading a landmarks.jsonl back.
struct LandmarkFileContents {
  std::vector<nlohmann::json> frames;  ///< the complete lines, parsed
  /// True when the last line was cut off (a run killed mid-write); it is not in `frames`.
  bool truncated_last_line = false;
};

/// Reads landmarks.jsonl. A truncated (unterminated, unparsable) last line is dropped and
/// flagged. Throws std::runtime_error naming the file and line for a missing file or an
/// invalid complete line.
LandmarkFileContents read_landmarks(const std::filesystem::path& file);

}  // namespace conesight::pipeline
