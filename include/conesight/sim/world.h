#pragma once
/// @file
/// Dressing a track as a world: cone poses and wear, clutter around the track, ground and
/// lighting, all randomised by seed (domain randomisation).

#include <cstdint>
#include <string>

#include "conesight/sim/renderer.h"
#include "conesight/sim/scene.h"
#include "conesight/sim/track.h"

namespace conesight::sim {

/// How much the world varies between seeds.
struct WorldOptions {
  double lean_probability = 0.05;        ///< cones that lean a few degrees
  double knocked_probability = 0.01;     ///< cones lying on their side
  double max_position_jitter_m = 0.05;   ///< cones not exactly where the map says
  double dirt_max = 0.6;                 ///< dirt drawn uniformly in [0, dirt_max]
  int clutter_objects = 60;              ///< objects around the track
  double clutter_min_clearance_m = 2.0;  ///< no clutter closer than this to a cone
  bool randomize_environment = true;     ///< time of day, weather, overcast, textures
  bool randomize_sensor = true;          ///< exposure, noise, white balance, JPEG
  double max_lean_deg = 6.0;             ///< leaning cones tilt uniformly in [2, max] degrees
  /// Share of the orange and large orange cones drawn as common traffic cones instead of
  /// the rules' cones with two thin bands (teams and events race on both): a small one gets
  /// one broad white band from 30-45 % to 65-82 % of the height, a large one two, from
  /// 18-32 % to 40-48 % and from 55-65 % to 74-86 %. 0 (default) draws no number, so worlds
  /// stay as they were. For detector data only: such cones' keypoint labels do not follow
  /// their bands.
  double traffic_cone_probability = 0.0;
  /// Share of all cones drawn as another maker's cone instead of the rules' shape and shade
  /// (real sets show slimmer cones with smaller plates, lighter blues, dark tips): the plate
  /// 0.6-1 of the rules' side, the body's radius at the plate 0.75-1 of the rules', the body
  /// colour up to all the way to the class's other common shade (blue: sky blue; yellow:
  /// lemon; orange: red-orange), and on 40 % of them a dark top, 8-20 % of the height. The
  /// height and the colour class stay. 0 (default) draws no number, so worlds stay as they
  /// were. For detector data only: such cones' keypoint labels and the PnP model are the
  /// rules' shape.
  double cone_variety_probability = 0.0;

  /// Empty when valid, otherwise "key: reason" with the allowed range.
  std::string validate() const;
};

/// Builds the scene for a track. Deterministic in the seed.
Scene build_scene(const Track& track, const WorldOptions& options, std::uint64_t seed);

/// Randomised sensor settings for a recording (the same for all its frames, as a real camera
/// keeps its settings): exposure, noise levels, white balance, optional JPEG.
SensorOptions randomize_sensor(const SensorOptions& base, const Environment& env,
                               std::uint64_t seed);

}  // namespace conesight::sim
