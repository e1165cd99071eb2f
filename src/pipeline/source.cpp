#include "conesight/pipeline/source.h"

#include <chrono>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace conesight::pipeline {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

SourceEvent event(SourceStatus s, std::string message) {
  SourceEvent e;
  e.status = s;
  e.message = std::move(message);
  return e;
}

class RecordingSource final : public FrameSource {
 public:
  RecordingSource(const fs::path& dir, const RecordingSourceOptions& o)
      : dir_(dir), options_(o), reader_(std::make_unique<io::RecordingReader>(dir)) {}

  SourceEvent next() override {
    while (true) {
      if (position_ < reader_->size()) {
        const auto t0 = Clock::now();
        const int pos = position_++;
        auto frame = reader_->frame(pos, options_.load);
        if (!frame.ok()) {
          SourceEvent e = event(SourceStatus::kCorrupt, frame.error().message);
          e.load_ms = ms_since(t0);
          return e;
        }
        SourceEvent e;
        e.status = SourceStatus::kFrame;
        e.frame = std::move(frame).value();
        e.load_ms = ms_since(t0);
        return e;
      }
      if (!options_.follow || reader_->complete() || ended_)
        return end("end of " + (dir_ / io::kIndexFile).string() + " after " +
                   std::to_string(reader_->size()) + " frames");
      // Follow a recording that is still being written: re-read its index.
      const auto waited_since = Clock::now();
      bool grew = false;
      while (ms_since(waited_since) < options_.stall_timeout_ms) {
        std::this_thread::sleep_for(std::chrono::milliseconds(options_.poll_ms));
        try {
          auto fresh = std::make_unique<io::RecordingReader>(dir_);
          if (fresh->size() > reader_->size() || fresh->complete()) {
            reader_ = std::move(fresh);
            grew = true;
            break;
          }
        } catch (const std::exception&) {
          // A half-written metadata file: try again on the next poll.
        }
      }
      if (grew) {
        stalls_ = 0;
        continue;
      }
      if (++stalls_ >= options_.max_stalls)
        return end((dir_ / io::kIndexFile).string() + ": no new frame after " +
                   std::to_string(stalls_) + " stalls; giving up");
      return event(SourceStatus::kStall, (dir_ / io::kIndexFile).string() + ": no new frame for " +
                                             std::to_string(options_.stall_timeout_ms) + " ms");
    }
  }
  const core::Rig& rig() const override { return reader_->rig(); }
  std::string describe() const override {
    return "recording " + dir_.string() + " (" + std::to_string(reader_->size()) + " frames" +
           (reader_->complete() ? "" : ", incomplete") + ")";
  }
  std::vector<std::string> warnings() const override { return reader_->warnings(); }

 private:
  SourceEvent end(std::string message) {
    ended_ = true;
    return event(SourceStatus::kEnd, std::move(message));
  }
  fs::path dir_;
  RecordingSourceOptions options_;
  std::unique_ptr<io::RecordingReader> reader_;
  int position_ = 0;
  int stalls_ = 0;
  bool ended_ = false;
};

/// Shared by the single-camera sources: turns an image and a host stamp into a frame.
class SingleCameraBase : public FrameSource {
 public:
  explicit SingleCameraBase(const CaptureSourceOptions& o) : options_(o) {
    if (options_.camera.empty()) options_.camera = options_.rig.mono;
    if (options_.camera.empty())
      throw std::runtime_error("the rig has no mono camera: name the camera of the images");
    model_ = options_.rig.camera(options_.camera).model();
  }
  const core::Rig& rig() const override { return options_.rig; }

 protected:
  /// A frame of the camera, or a kCorrupt event naming `what` when the image is unusable.
  SourceEvent make_frame(cv::Mat image, core::TimeNs stamp, const std::string& what) {
    if (image.empty()) return event(SourceStatus::kCorrupt, what + ": empty or unreadable image");
    if (image.depth() != CV_8U) return event(SourceStatus::kCorrupt, what + ": not an 8-bit image");
    if (image.channels() == 1) cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
    if (image.channels() == 4) cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
    if (image.cols != model_.width() || image.rows != model_.height())
      return event(SourceStatus::kCorrupt,
                   what + ": image is " + std::to_string(image.cols) + "x" +
                       std::to_string(image.rows) + ", camera '" + options_.camera + "' delivers " +
                       std::to_string(model_.width()) + "x" + std::to_string(model_.height()));
    if (last_stamp_ && stamp <= *last_stamp_)
      return event(SourceStatus::kCorrupt, what + ": stamp " + std::to_string(stamp) +
                                               " ns does not increase (previous " +
                                               std::to_string(*last_stamp_) + " ns)");
    last_stamp_ = stamp;
    SourceEvent e;
    e.status = SourceStatus::kFrame;
    e.frame.index = index_++;
    e.frame.stereo_stamp_ns = stamp;
    io::CameraRecord rec;
    rec.camera = options_.camera;
    rec.image = std::move(image);
    rec.host_stamp_ns = stamp;
    e.frame.cameras.push_back(std::move(rec));
    return e;
  }

  CaptureSourceOptions options_;
  core::CameraModel model_;
  std::optional<core::TimeNs> last_stamp_;
  int index_ = 0;
};

class ImageFolderSource final : public SingleCameraBase {
 public:
  ImageFolderSource(const fs::path& dir, const CaptureSourceOptions& o)
      : SingleCameraBase(o), dir_(dir) {
    fs::path stamps;
    for (const char* name : {"stamps.txt", "stamps.csv"})
      if (fs::exists(dir / name)) stamps = dir / name;
    if (stamps.empty())
      throw std::runtime_error((dir / "stamps.txt").string() +
                               ": missing (one line per image: <file> <stamp ns>)");
    std::ifstream in(stamps);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
      for (char& c : line)
        if (c == ',' || c == '\t') c = ' ';
      std::istringstream ls(line);
      std::string file, stamp_text;
      if (!(ls >> file)) continue;  // blank or comment line
      long long stamp = 0;
      std::size_t used = 0;
      if (!(ls >> stamp_text)) {
        throw std::runtime_error(stamps.string() + ":" + std::to_string(n) +
                                 ": expected '<file> <stamp ns>'");
      }
      try {
        stamp = std::stoll(stamp_text, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != stamp_text.size())
        throw std::runtime_error(stamps.string() + ":" + std::to_string(n) + ": stamp '" +
                                 stamp_text + "' is not an integer count of nanoseconds");
      entries_.push_back({file, stamp});
    }
    stamp_file_ = stamps;
  }
  SourceEvent next() override {
    if (position_ >= entries_.size())
      return event(SourceStatus::kEnd, "end of " + stamp_file_.string());
    const auto t0 = Clock::now();
    const auto& [file, stamp] = entries_[position_++];
    const fs::path path = dir_ / file;
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) {
      SourceEvent e = event(SourceStatus::kCorrupt, path.string() + ": no such image file");
      e.load_ms = ms_since(t0);
      return e;
    }
    cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
    SourceEvent e = make_frame(std::move(image), stamp, path.string());
    e.load_ms = ms_since(t0);
    return e;
  }
  std::string describe() const override {
    return "image folder " + dir_.string() + " (" + std::to_string(entries_.size()) + " images)";
  }

 private:
  fs::path dir_, stamp_file_;
  std::vector<std::pair<std::string, core::TimeNs>> entries_;
  std::size_t position_ = 0;
};

class CaptureSource final : public SingleCameraBase {
 public:
  CaptureSource(std::unique_ptr<cv::VideoCapture> cap, std::string name, bool live,
                const CaptureSourceOptions& o)
      : SingleCameraBase(o), cap_(std::move(cap)), name_(std::move(name)), live_(live) {}
  SourceEvent next() override {
    if (ended_) return event(SourceStatus::kEnd, name_ + ": ended");
    const auto t0 = Clock::now();
    cv::Mat image;
    bool ok = false;
    try {
      ok = cap_->read(image);
    } catch (const cv::Exception&) {
      // A backend error (unplugged camera, broken stream) is a failed read, not a crash.
      ok = false;
      image.release();
    }
    if (!ok || image.empty()) {
      if (!live_) {
        ended_ = true;
        return event(SourceStatus::kEnd,
                     name_ + ": end of video after " + std::to_string(index_) + " frames");
      }
      if (++failed_ >= options_.max_failed_reads) {
        ended_ = true;
        return event(SourceStatus::kEnd,
                     name_ + ": " + std::to_string(failed_) + " failed reads in a row; giving up");
      }
      return event(SourceStatus::kStall, name_ + ": no frame (read failed)");
    }
    failed_ = 0;
    core::TimeNs stamp = 0;
    if (live_) {
      stamp = std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
                  .count();
    } else {
      stamp = static_cast<core::TimeNs>(cap_->get(cv::CAP_PROP_POS_MSEC) * 1e6);
      if (last_stamp_ && stamp <= *last_stamp_) stamp = *last_stamp_ + 1;  // containers w/o pts
    }
    SourceEvent e = make_frame(std::move(image), stamp, name_ + " frame " + std::to_string(index_));
    e.load_ms = ms_since(t0);
    return e;
  }
  std::string describe() const override { return (live_ ? "camera " : "video ") + name_; }

 private:
  std::unique_ptr<cv::VideoCapture> cap_;
  std::string name_;
  bool live_ = false;
  bool ended_ = false;
  int failed_ = 0;
};

}  // namespace

std::string source_status_name(SourceStatus s) {
  switch (s) {
    case SourceStatus::kFrame:
      return "frame";
    case SourceStatus::kCorrupt:
      return "corrupt";
    case SourceStatus::kStall:
      return "stall";
    case SourceStatus::kEnd:
      return "end";
  }
  return "?";
}

std::unique_ptr<FrameSource> open_recording(const fs::path& dir,
                                            const RecordingSourceOptions& options) {
  return std::make_unique<RecordingSource>(dir, options);
}

std::unique_ptr<FrameSource> open_image_folder(const fs::path& dir,
                                               const CaptureSourceOptions& options) {
  return std::make_unique<ImageFolderSource>(dir, options);
}

std::unique_ptr<FrameSource> open_video(const fs::path& file, const CaptureSourceOptions& options) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec))
    throw std::runtime_error(file.string() + ": no such video file");
  auto cap = std::make_unique<cv::VideoCapture>(file.string());
  if (!cap->isOpened()) throw std::runtime_error(file.string() + ": OpenCV cannot open this video");
  return std::make_unique<CaptureSource>(std::move(cap), file.string(), false, options);
}

std::unique_ptr<FrameSource> open_camera(int device, const CaptureSourceOptions& options) {
  auto cap = std::make_unique<cv::VideoCapture>(device);
  if (!cap->isOpened())
    throw std::runtime_error("camera " + std::to_string(device) + ": cannot be opened");
  return std::make_unique<CaptureSource>(std::move(cap), "device " + std::to_string(device), true,
                                         options);
}

}  // namespace conesight::pipeline
