#pragma once
/// @file
/// Formula Student track layouts: random autocross loops, acceleration, skidpad, and cone maps
/// read from CSV files. World frame: ground plane z = 0, metres.

#include <cstdint>
#include <string>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"

namespace conesight::sim {

/// The FS dynamic events' layouts, or a cone map read from a CSV file (kFile).
enum class TrackKind { kAutocross, kAcceleration, kSkidpad, kFile };

/// Parses "autocross", "acceleration", "skidpad"; throws std::invalid_argument otherwise.
TrackKind parse_track_kind(const std::string& name);
/// The name parse_track_kind reads; kFile gives "file", which it does not (a map needs a path).
std::string track_kind_name(TrackKind kind);

/// A cone on the track map.
struct ConePlacement {
  int id = -1;  ///< sequential from 0 within the track; ConeInstance::id keeps it
  /// By the rules: blue on the left, yellow on the right of the driving direction.
  core::ConeClass cone_class = core::ConeClass::kBlue;
  core::Vec2 position{0, 0};  ///< world xy, m
};

/// A track: cones and the line the car drives.
struct Track {
  std::string name;  ///< "autocross-<seed>", "acceleration", "skidpad" or the CSV file's stem
  TrackKind kind = TrackKind::kAutocross;  ///< kFile for a map read from CSV
  std::vector<core::Vec2> centreline;      ///< driving line, world xy, m, spaced <= 0.5 m
  bool closed = true;                      ///< centreline is a loop
  double width = 3.5;                      ///< distance between the left and right cone rows, m
  std::vector<ConePlacement> cones;        ///< map positions; build_scene adds jitter and pose
  /// Index into centreline where the car starts (start/finish or staging).
  int start_index = 0;
};

/// How tracks are generated.
struct TrackOptions {
  TrackKind kind = TrackKind::kAutocross;  ///< kFile reads `file`; skidpad uses no option
  double min_width = 3.0;                  ///< rules: track at least 3 m wide
  /// Autocross draws its width in [min_width, max_width] m; acceleration clamps 4.9 m into it.
  double max_width = 5.0;
  double max_cone_spacing = 5.0;  ///< rules: cones at most 5 m apart along a side
  double min_cone_spacing = 2.0;  ///< autocross: closest spacing, in tight corners, m
  double autocross_length = 250;  ///< approximate loop length, m
  double min_turn_radius = 4.5;   ///< tightest hairpin at the centreline, m
  std::string file;               ///< for kFile: a CSV cone map (see docs/sim-world.md)

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Generates a track deterministically from the seed. Throws std::invalid_argument on
/// invalid options and std::runtime_error naming the file for an unreadable cone map.
Track generate_track(const TrackOptions& options, std::uint64_t seed);

/// Reads a cone map CSV (formats of shared/data/tracks: `tag,x,y` with tags left/right/big,
/// or `colour,x,y,...` with blue/yellow/orange/big_orange) and derives the centreline.
/// Throws std::runtime_error naming the file, line and problem.
Track load_track_csv(const std::string& path);

}  // namespace conesight::sim
