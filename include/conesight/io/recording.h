#pragma once
/// @file
/// The conesight recording: a directory with the rig, per-camera PNG images, an index of
/// frames with their stamps, ground truth and dense stereo depth. Format reference:
/// docs/recording-format.md. The simulator writes it; a team can write the same layout from its
/// own logs (only rig.yaml, recording.json, frames.jsonl and the images are required).

#include <cstdint>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "conesight/core/geometry.h"
#include "conesight/core/labels.h"
#include "conesight/core/result.h"
#include "conesight/core/rig.h"
#include "conesight/core/time.h"
#include "conesight/io/files.h"

namespace conesight::sim {
struct SimFrame;  ///< conesight/sim/simulator.h; only the sim conversions below need it
struct Track;     ///< conesight/sim/track.h
struct Scene;     ///< conesight/sim/scene.h
}  // namespace conesight::sim

namespace conesight::io {

/// Version of the directory layout written by RecordingWriter; readers accept <= this.
inline constexpr int kRecordingFormatVersion = 1;

/// File names inside a recording directory.
inline constexpr const char* kMetadataFile = "recording.json";
inline constexpr const char* kRigFile = "rig.yaml";        ///< required; docs/rig-format.md
inline constexpr const char* kIndexFile = "frames.jsonl";  ///< required; one line per trigger
inline constexpr const char* kTrackFile = "track.json";    ///< optional cone map (TrackMap)

/// One camera's image at one trigger, with its stamps and (optionally) ground truth.
struct CameraRecord {
  std::string camera;  ///< rig camera name
  /// CV_8UC3 BGR or CV_8UC1 as delivered; empty when not delivered or not loaded.
  cv::Mat image;
  /// False when the frame was lost before reaching the host (then there is no image).
  bool delivered = true;
  /// The exposure stamp in the host clock, for cameras synchronised to it (stereo via PTP), ns.
  std::optional<core::TimeNs> host_stamp_ns;
  /// The exposure stamp on the camera's own clock (mono camera), ns.
  std::optional<core::TimeNs> camera_stamp_ns;
  /// Host time at which the frame arrived (mono camera over USB), ns.
  std::optional<core::TimeNs> host_receive_ns;
  /// Ground truth: the true exposure time in the host clock, when known, ns.
  std::optional<core::TimeNs> exposure_true_ns;
  /// Ground-truth labels of this image, when the recording has them.
  std::optional<core::ImageLabels> labels;
  /// Ground truth: the camera's optical frame to world at exposure, when known.
  std::optional<core::Transform> T_world_camera;
  /// Path of the image relative to the recording directory (set by writer and reader).
  std::string image_path;
};

/// The car's pose at one trigger (ground truth or the team's own state estimate).
struct VehiclePose {
  core::TimeNs t_ns = 0;                                          ///< host time of the pose, ns
  core::Transform T_world_vehicle = core::Transform::Identity();  ///< vehicle -> world
  double speed = 0;                                               ///< m/s along vehicle x
  double yaw_rate = 0;                                            ///< rad/s
  core::Vec3 velocity_world{0, 0, 0};                             ///< m/s, world frame
  core::Vec3 angular_velocity_world{0, 0, 0};                     ///< rad/s, world frame
};

/// Everything recorded at one hardware trigger.
struct FrameRecord {
  int index = 0;  ///< trigger index; strictly increasing within a recording
  /// The trigger's stamp in the host clock (the stereo pair's PTP stamp), ns. Strictly
  /// increasing within a recording.
  core::TimeNs stereo_stamp_ns = 0;
  /// Ground truth: the true exposure time (host clock) of the trigger, when known, ns.
  std::optional<core::TimeNs> exposure_true_ns;
  std::vector<CameraRecord> cameras;  ///< sorted by camera name
  /// Dense depth of the stereo left camera: CV_32FC1, z in the optical frame, metres;
  /// 0 or +inf = no surface. Empty when the recording has none or it was not loaded.
  cv::Mat depth;
  /// Dense disparity of the stereo left camera: CV_32FC1, pixels; 0 = none. Empty as above.
  cv::Mat disparity;
  std::optional<VehiclePose> vehicle;  ///< pose of the car, when known

  /// The record of a camera, or nullptr when this frame has none.
  const CameraRecord* camera(std::string_view name) const;
};

/// Descriptive data of a recording (recording.json).
struct RecordingMetadata {
  int version = kRecordingFormatVersion;      ///< layout version
  std::string source = "conesight simulate";  ///< what produced it (free text)
  std::string conesight_version;              ///< version of the writer (filled by the writer)
  std::optional<std::uint64_t> seed;          ///< simulation seed, when simulated
  std::string track;                          ///< track name or description
  int frames_planned = 0;                     ///< frames the producer meant to write (0 = unknown)
  int frame_count = 0;                        ///< frames in the index (set by the writer)
  bool complete = false;                      ///< true when the writer was closed properly
  std::map<std::string, std::string> notes;   ///< free key/value information
};

/// A cone of the track map (track.json).
struct MapCone {
  int id = -1;  ///< cone id, as in the labels
  /// track.json `class`, a project class name (core::parse_cone_class).
  core::ConeClass cone_class = core::ConeClass::kBlue;
  core::Vec3 position{0, 0, 0};  ///< base centre, world frame, m
  bool knocked_over = false;     ///< lying on its side; optional in track.json (false)
};

/// The cone map of a recording's track (track.json).
struct TrackMap {
  std::string name;    ///< e.g. "autocross"
  bool closed = true;  ///< the centreline is a loop
  double width = 0;    ///< nominal track width, m (0 = unknown)
  /// In track.json's order; `cones` is a required key there, but may be an empty list.
  std::vector<MapCone> cones;
  std::vector<core::Vec2> centreline;  ///< driving line, world xy, m (may be empty)
};

/// The track map of a simulated world: the cones where the scene put them (with position
/// jitter and knocked-over state) when `scene` is given, else where the track put them.
TrackMap track_map_from_sim(const sim::Track& track, const sim::Scene* scene = nullptr);

/// A simulator frame as a FrameRecord: stamps assigned by camera role (stereo cameras get
/// host_stamp_ns = the PTP stamp; the mono camera gets its own-clock stamp, receive time and
/// delivered flag), true exposure times, labels, poses, depth and disparity. Cameras that are
/// neither stereo nor mono are treated as host-synchronised like the stereo pair.
FrameRecord frame_record_from_sim(const sim::SimFrame& frame, const core::Rig& rig);

/// How a RecordingWriter writes.
struct WriterOptions {
  /// zlib level 0..9 of all PNGs, or -1 for OpenCV's fast mode (level 1 with the RLE strategy
  /// and the sub filter: about 2x faster than an explicit level 1, and smaller on noisy images).
  int png_compression = -1;
  bool write_depth = true;   ///< write depth/disparity PNGs when frames carry them
  bool write_labels = true;  ///< write labels/<index>.json when frames carry labels
  bool fsync = false;        ///< fsync the index after each frame (power-loss safety)

  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// Streams a recording to a directory, frame by frame. After each write() the directory is a
/// valid recording of the frames written so far: every file is written atomically (temporary
/// file + rename) before the frame's index line is appended (in one write call), so an
/// interrupted simulation leaves a readable recording up to its last complete frame.
/// Not thread-safe: call from one thread at a time.
class RecordingWriter {
 public:
  /// Starts a recording in `dir`, which must be missing or empty (see
  /// prepare_output_directory() to clear an old one). Writes rig.yaml, recording.json
  /// (complete = false) and an empty frames.jsonl. Throws RecordingError naming the file on
  /// failure and std::invalid_argument for invalid options or rig.
  RecordingWriter(const std::filesystem::path& dir, const core::Rig& rig,
                  RecordingMetadata metadata, WriterOptions options = {});
  /// Finishes as an interrupted recording (complete = false) when close() was not called.
  /// Never throws.
  ~RecordingWriter();
  /// Neither copyable nor movable: it owns the open index file and the recording's state.
  RecordingWriter(const RecordingWriter&) = delete;
  /// Not assignable either (see the copy constructor).
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  /// Writes track.json. Throws RecordingError on failure.
  void write_track(const TrackMap& track);

  /// Appends one frame: images (<camera>/<index 6 digits>.png), labels, depth, disparity,
  /// then its index line. Throws RecordingError when the frame does not fit the recording
  /// (index or stereo stamp not increasing, camera not in the rig, image size not the rig's)
  /// or a file cannot be written; the recording stays valid up to the previous frame.
  void write(const FrameRecord& frame);
  /// Appends a simulator frame (frame_record_from_sim with this writer's rig).
  void write(const sim::SimFrame& frame);

  /// Marks the recording complete (recording.json: complete = true, frame_count). Further
  /// writes are errors. Throws RecordingError on failure.
  void close();

  /// Frames written so far.
  int frames_written() const { return frames_written_; }
  /// The recording directory.
  const std::filesystem::path& directory() const { return dir_; }

 private:
  void write_metadata(bool complete);

  std::filesystem::path dir_;
  core::Rig rig_;
  RecordingMetadata metadata_;
  WriterOptions options_;
  int index_fd_ = -1;
  int frames_written_ = 0;
  std::optional<int> last_index_;
  std::optional<core::TimeNs> last_stamp_;
  std::map<std::string, core::TimeNs> last_camera_stamp_;
  bool closed_ = false;
};

/// What RecordingReader::frame() loads besides the index data.
struct LoadOptions {
  bool images = true;  ///< decode the PNG images
  bool labels = true;  ///< read labels/<index>.json
  bool depth = true;   ///< decode depth and disparity PNGs
};

/// Opens a recording and gives its frames lazily. Validates the directory at open: a missing
/// or unparsable recording.json, rig.yaml or frames.jsonl, a malformed index line, a camera not
/// in the rig, indices or stamps that do not increase are errors thrown as RecordingError
/// naming the file (and line). A truncated last index line of an incomplete (interrupted)
/// recording is dropped with a warning. Problems with one frame's files (a missing or
/// corrupt image) are returned by frame() as errors naming the file. Thread-safe for
/// concurrent frame() calls.
class RecordingReader {
 public:
  /// Opens and validates `dir`. Throws RecordingError.
  explicit RecordingReader(const std::filesystem::path& dir);

  /// The recording directory.
  const std::filesystem::path& directory() const { return dir_; }
  /// The rig of the recording (rig.yaml).
  const core::Rig& rig() const { return rig_; }
  /// recording.json; frame_count is the number of readable index lines.
  const RecordingMetadata& metadata() const { return metadata_; }
  /// Number of frames in the index.
  int size() const { return static_cast<int>(entries_.size()); }
  /// False when the writer was interrupted (the index is a valid prefix).
  bool complete() const { return metadata_.complete; }
  /// Non-fatal problems found at open (e.g. a dropped truncated last line).
  const std::vector<std::string>& warnings() const { return warnings_; }
  /// The track map, when the recording has track.json.
  const std::optional<TrackMap>& track() const { return track_; }

  /// The index data of frame `position` (0-based line), without images, labels or depth.
  /// Precondition: 0 <= position < size() (throws std::out_of_range otherwise).
  const FrameRecord& entry(int position) const;
  /// Frame `position` with the parts `load` asks for, or an error naming the file that is
  /// missing or unreadable. Precondition as entry().
  core::Result<FrameRecord> frame(int position, const LoadOptions& load = {}) const;

  /// Relative path of the labels file of a frame ("" when it has none).
  const std::string& labels_path(int position) const;

 private:
  struct Paths {
    std::string labels, depth, disparity;
    int line = 0;
  };
  std::filesystem::path dir_;
  core::Rig rig_;
  RecordingMetadata metadata_;
  std::vector<FrameRecord> entries_;
  std::vector<Paths> paths_;
  std::vector<std::string> warnings_;
  std::optional<TrackMap> track_;
};

}  // namespace conesight::io
