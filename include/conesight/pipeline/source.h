#pragma once
/// @file
/// Where frames come from: a recording directory (docs/recording-format.md), a folder of
/// images with a stamp file, a video file or a live camera (OpenCV capture). A source hands
/// out one frame at a time as it comes; an end, a stall or a corrupt frame is an event with a
/// message, never an exception or a crash.

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "conesight/core/rig.h"
#include "conesight/io/recording.h"

namespace conesight::pipeline {

/// What next() delivered.
enum class SourceStatus {
  kFrame,    ///< a frame (possibly with some cameras not delivered)
  kCorrupt,  ///< this frame could not be read (missing or undecodable image): skip it
  kStall,    ///< nothing new within the source's stall timeout (it may still come)
  kEnd,      ///< no more frames
};
/// "frame", "corrupt", "stall", "end".
std::string source_status_name(SourceStatus s);

/// One event of a source.
struct SourceEvent {
  /// Which of the fields below are filled.
  SourceStatus status = SourceStatus::kEnd;
  io::FrameRecord frame;  ///< the frame (kFrame only)
  std::string message;    ///< what happened (kCorrupt, kStall, kEnd), naming the file
  double load_ms = 0;     ///< time spent reading and decoding, ms
};

/// A stream of frames. Not thread-safe.
class FrameSource {
 public:
  /// Sources are owned through std::unique_ptr<FrameSource> (the open_* functions).
  virtual ~FrameSource() = default;
  /// The next event. After kEnd every call returns kEnd again.
  virtual SourceEvent next() = 0;
  /// The rig the frames belong to (cameras, roles, stamps).
  virtual const core::Rig& rig() const = 0;
  /// A one-line description for logs ("recording rec/ (120 frames)").
  virtual std::string describe() const = 0;
  /// Non-fatal problems found when opening (e.g. a dropped truncated index line).
  virtual std::vector<std::string> warnings() const { return {}; }
};

/// Options of a recording source.
struct RecordingSourceOptions {
  /// Keep reading while the recording is incomplete (a simulation or logger still writing):
  /// at the end of the index it re-reads the index every `poll_ms` and reports a kStall each
  /// `stall_timeout_ms` without a new frame; the `max_stalls`-th in a row ends it (as kEnd). When
  /// false, the end of the index is the end.
  bool follow = false;
  int poll_ms = 50;             ///< between re-reads of the index, ms
  int stall_timeout_ms = 1000;  ///< without a new frame before a kStall, ms
  int max_stalls = 5;           ///< stalls in a row that end the source (the last one as kEnd)
  io::LoadOptions load{true, true, false};  ///< labels are kept for evaluation; depth is not
};

/// Reads a recording frame by frame (images decoded per frame, never all at once). Opening
/// throws io::RecordingError for a recording the reader refuses (missing files, a malformed or
/// truncated index line other than the last of an interrupted recording, stamps or indices
/// that do not increase); a frame whose image is missing or unreadable is a kCorrupt event.
std::unique_ptr<FrameSource> open_recording(const std::filesystem::path& dir,
                                            const RecordingSourceOptions& options = {});

/// Options of an image folder, video file or live camera source: one camera of `rig`.
struct CaptureSourceOptions {
  core::Rig rig = core::default_rig();  ///< the rig the camera belongs to
  /// Which rig camera the images are (default: the rig's mono camera). Images must have its
  /// delivered size (after crop and binning); other sizes are kCorrupt frames.
  std::string camera;
  /// Live camera: a read() that fails this many times in a row ends the source; each failure
  /// is a kStall.
  int max_failed_reads = 20;
};

/// A folder of images with a stamp file (`stamps.txt` or `stamps.csv`: one line per image,
/// `<file name> <host stamp ns>` separated by a space or a comma, '#' starts a comment), in
/// the order of the file. Throws std::runtime_error naming the file when the stamp file is
/// missing or a line is malformed; a missing or unreadable image is a kCorrupt event; stamps
/// that do not increase are kCorrupt events for those lines.
std::unique_ptr<FrameSource> open_image_folder(const std::filesystem::path& dir,
                                               const CaptureSourceOptions& options = {});

/// A video file (any container OpenCV's capture reads); stamps from the video's position in
/// ns. Throws std::runtime_error naming the file when it cannot be opened.
std::unique_ptr<FrameSource> open_video(const std::filesystem::path& file,
                                        const CaptureSourceOptions& options = {});

/// A live camera by OpenCV device index; stamps are host receive times (steady clock, ns).
/// Throws std::runtime_error when the device cannot be opened.
std::unique_ptr<FrameSource> open_camera(int device, const CaptureSourceOptions& options = {});

}  // namespace conesight::pipeline
