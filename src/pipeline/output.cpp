#include "conesight/pipeline/output.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace conesight::pipeline {
namespace {

namespace fs = std::filesystem;

int open_truncated(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    throw std::runtime_error(path.string() + ": cannot create (" + std::strerror(errno) + ")");
  return fd;
}

std::string csv_rows(const FrameResult& f) {
  std::string out;
  char buf[512];
  for (const Landmark& l : f.landmarks) {
    const core::Vec3 s = l.sigma_m();
    const char* sources = (l.sources & kFromMono) && (l.sources & kFromStereo) ? "mono+stereo"
                          : (l.sources & kFromMono)                            ? "mono"
                                                                               : "stereo";
    std::snprintf(buf, sizeof(buf), "%d,%lld,%s,%s,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%s\n",
                  f.index, static_cast<long long>(f.stamp_ns),
                  std::string(core::cone_class_name(l.cone_class)).c_str(), l.size_class().c_str(),
                  l.p_cone_in_vehicle.x(), l.p_cone_in_vehicle.y(), l.p_cone_in_vehicle.z(), s.x(),
                  s.y(), s.z(), l.confidence, sources);
    out += buf;
  }
  return out;
}

}  // namespace

LandmarkWriter::LandmarkWriter(const fs::path& dir, bool csv, bool fsync)
    : jsonl_path_(dir / kLandmarksFile), fsync_(fsync) {
  jsonl_fd_ = open_truncated(jsonl_path_);
  if (csv) {
    csv_path_ = dir / kLandmarksCsvFile;
    try {
      csv_fd_ = open_truncated(csv_path_);
      write_all(csv_fd_,
                "index,stamp_ns,class,size,x_m,y_m,z_m,sigma_x_m,sigma_y_m,sigma_z_m,confidence,"
                "sources\n",
                csv_path_);
    } catch (...) {
      ::close(jsonl_fd_);
      if (csv_fd_ >= 0) ::close(csv_fd_);
      throw;
    }
  }
}

LandmarkWriter::~LandmarkWriter() {
  if (jsonl_fd_ >= 0) ::close(jsonl_fd_);
  if (csv_fd_ >= 0) ::close(csv_fd_);
}

void LandmarkWriter::write_all(int fd, const std::string& bytes, const fs::path& path) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(path.string() + ": write failed (" + std::strerror(errno) + ")");
    }
    done += static_cast<std::size_t>(n);
  }
  if (fsync_) ::fsync(fd);
}

void LandmarkWriter::write(const FrameResult& frame) {
  // One write() of the whole line: a reader sees whole lines or, after a crash mid-write, a
  // truncated last line that read_landmarks drops. No user-space buffer holds data back.
  write_all(jsonl_fd_, frame_to_json(frame).dump() + "\n", jsonl_path_);
  if (csv_fd_ >= 0) {
    const std::string rows = csv_rows(frame);
    if (!rows.empty()) write_all(csv_fd_, rows, csv_path_);
  }
  ++frames_;
}

LandmarkFileContents read_landmarks(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot read");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  LandmarkFileContents out;
  // Only newline-terminated lines are complete: the writer ends each frame with its newline in
  // the same write(), so an unterminated tail is a frame cut off mid-write.
  std::size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) {
      out.truncated_last_line = true;
      break;
    }
    ++line_no;
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (line.empty()) continue;
    try {
      out.frames.push_back(nlohmann::json::parse(line));
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(file.string() + ":" + std::to_string(line_no) + ": invalid JSON (" +
                               e.what() + ")");
    }
  }
  return out;
}

}  // namespace conesight::pipeline
