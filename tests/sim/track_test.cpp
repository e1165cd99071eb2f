// Scope: sim track generators and the CSV cone-map loader — the Formula Student layout rules
// (sides, colours, spacing, width, start/finish), geometry (no self-intersection, turn
// radius), determinism, and error messages for bad files.
#include "conesight/sim/track.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>

#include "support/scratch.h"

namespace conesight::sim {
namespace {

using core::ConeClass;
using core::Vec2;

double cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

Vec2 tangent(const Track& t, int i) {
  const int n = static_cast<int>(t.centreline.size());
  const int a = t.closed ? (i - 1 + n) % n : std::max(i - 1, 0);
  const int b = t.closed ? (i + 1) % n : std::min(i + 1, n - 1);
  return (t.centreline[b] - t.centreline[a]).normalized();
}

int nearest_centre(const Track& t, const Vec2& p) {
  int best = 0;
  for (int i = 1; i < static_cast<int>(t.centreline.size()); ++i) {
    if ((t.centreline[i] - p).squaredNorm() < (t.centreline[best] - p).squaredNorm()) best = i;
  }
  return best;
}

// +1 when p lies left of the driving direction at its nearest centreline point, -1 right.
int side_of(const Track& t, const Vec2& p) {
  const int i = nearest_centre(t, p);
  return cross(tangent(t, i), p - t.centreline[i]) > 0 ? 1 : -1;
}

bool seg_cross(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const double d1 = cross(b - a, c - a), d2 = cross(b - a, d - a);
  const double d3 = cross(d - c, a - c), d4 = cross(d - c, b - c);
  return d1 * d2 < 0 && d3 * d4 < 0;
}

bool polyline_self_intersects(const std::vector<Vec2>& p, bool closed) {
  const int n = static_cast<int>(p.size());
  const int segs = closed ? n : n - 1;
  for (int i = 0; i < segs; ++i) {
    for (int j = i + 2; j < segs; ++j) {
      if (closed && i == 0 && j == segs - 1) continue;
      if (seg_cross(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n])) return true;
    }
  }
  return false;
}

double max_step(const std::vector<Vec2>& p, bool closed) {
  double m = 0;
  for (std::size_t i = 1; i < p.size(); ++i) m = std::max(m, (p[i] - p[i - 1]).norm());
  if (closed) m = std::max(m, (p.front() - p.back()).norm());
  return m;
}

// Cones of one side ordered along the loop; returns the largest gap between neighbours.
double max_side_gap(const Track& t, int side) {
  std::vector<std::pair<int, Vec2>> row;
  for (const ConePlacement& c : t.cones) {
    if (side_of(t, c.position) == side) row.push_back({nearest_centre(t, c.position), c.position});
  }
  std::sort(row.begin(), row.end(), [](auto& a, auto& b) { return a.first < b.first; });
  double gap = 0;
  for (std::size_t i = 1; i < row.size(); ++i) {
    gap = std::max(gap, (row[i].second - row[i - 1].second).norm());
  }
  if (t.closed && row.size() > 1)
    gap = std::max(gap, (row.front().second - row.back().second).norm());
  return gap;
}

std::string data_dir() {
  const char* src = std::getenv("CONESIGHT_SOURCE_DIR");
  return std::string(src ? src : ".") + "/../shared/data/tracks";
}

TEST(TrackKind, ParsesNamesAndRejectsOthers) {
  EXPECT_EQ(parse_track_kind("autocross"), TrackKind::kAutocross);
  EXPECT_EQ(parse_track_kind("acceleration"), TrackKind::kAcceleration);
  EXPECT_EQ(parse_track_kind("skidpad"), TrackKind::kSkidpad);
  EXPECT_THROW(parse_track_kind("trackdrive"), std::invalid_argument);
  for (TrackKind k : {TrackKind::kAutocross, TrackKind::kAcceleration, TrackKind::kSkidpad}) {
    EXPECT_EQ(parse_track_kind(track_kind_name(k)), k);
  }
}

TEST(TrackOptions, ValidateNamesTheKey) {
  EXPECT_EQ(TrackOptions{}.validate(), "");
  TrackOptions o;
  o.min_width = 2.5;
  EXPECT_NE(o.validate().find("min_width"), std::string::npos);
  o = {};
  o.max_cone_spacing = 1.0;
  EXPECT_NE(o.validate().find("max_cone_spacing"), std::string::npos);
  o = {};
  o.min_turn_radius = 1.0;
  EXPECT_NE(o.validate().find("min_turn_radius"), std::string::npos);
  o = {};
  o.kind = TrackKind::kFile;
  EXPECT_NE(o.validate().find("file"), std::string::npos);
  EXPECT_THROW(generate_track(o, 0), std::invalid_argument);
}

class AutocrossRules : public ::testing::TestWithParam<int> {};

TEST_P(AutocrossRules, HoldForSeed) {
  const TrackOptions o;
  const std::uint64_t seed = static_cast<std::uint64_t>(GetParam());
  const Track t = generate_track(o, seed);
  SCOPED_TRACE("seed " + std::to_string(seed));
  ASSERT_TRUE(t.closed);
  ASSERT_GT(t.centreline.size(), 100u);
  EXPECT_LE(max_step(t.centreline, true), 0.5 + 1e-9);
  EXPECT_GE(t.width, o.min_width);
  EXPECT_GE(t.width, 3.0);
  EXPECT_LE(t.width, o.max_width);

  // Length close to the requested one.
  double len = 0;
  for (std::size_t i = 0; i < t.centreline.size(); ++i) {
    len += (t.centreline[(i + 1) % t.centreline.size()] - t.centreline[i]).norm();
  }
  EXPECT_NEAR(len, o.autocross_length, 0.05 * o.autocross_length);

  // Geometry: no self-intersection of the centreline or of either track edge.
  std::vector<Vec2> left, right;
  const int n = static_cast<int>(t.centreline.size());
  for (int i = 0; i < n; ++i) {
    const Vec2 nrm(-tangent(t, i).y(), tangent(t, i).x());
    left.push_back(t.centreline[i] + 0.5 * t.width * nrm);
    right.push_back(t.centreline[i] - 0.5 * t.width * nrm);
  }
  EXPECT_FALSE(polyline_self_intersects(t.centreline, true));
  EXPECT_FALSE(polyline_self_intersects(left, true));
  EXPECT_FALSE(polyline_self_intersects(right, true));

  // Turn radius from the circle through points 1.5 m before and after.
  double min_radius = 1e9;
  for (int i = 0; i < n; ++i) {
    const Vec2 a = t.centreline[(i - 3 + n) % n], b = t.centreline[i],
               c = t.centreline[(i + 3) % n];
    const double k =
        2 * std::abs(cross(b - a, c - b)) / ((b - a).norm() * (c - b).norm() * (c - a).norm());
    min_radius = std::min(min_radius, 1.0 / std::max(k, 1e-12));
  }
  EXPECT_GE(min_radius, o.min_turn_radius * 0.98);

  // Cones: ids sequential, blue left, yellow right, all on the edges, none on the lane.
  std::set<int> ids;
  int big = 0, small_orange = 0;
  for (const ConePlacement& c : t.cones) {
    ids.insert(c.id);
    if (c.cone_class == ConeClass::kBlue) {
      EXPECT_EQ(side_of(t, c.position), 1) << c.id;
    }
    if (c.cone_class == ConeClass::kYellow) {
      EXPECT_EQ(side_of(t, c.position), -1) << c.id;
    }
    const double d = (t.centreline[nearest_centre(t, c.position)] - c.position).norm();
    EXPECT_NEAR(d, 0.5 * t.width, 0.05) << "cone " << c.id << " off the track edge";
    const double to_start = (c.position - t.centreline[t.start_index]).norm();
    if (c.cone_class == ConeClass::kLargeOrange) {
      ++big;
      EXPECT_LT(to_start, 0.5 * t.width + 1.0) << "large orange away from the timing line";
    }
    if (c.cone_class == ConeClass::kOrange) {
      ++small_orange;
      EXPECT_LT(to_start, 12.0) << "small orange away from start/finish";
    }
  }
  EXPECT_EQ(ids.size(), t.cones.size());
  EXPECT_EQ(*ids.begin(), 0);
  EXPECT_EQ(*ids.rbegin(), static_cast<int>(t.cones.size()) - 1);
  EXPECT_EQ(big, 4);
  EXPECT_GE(small_orange, 4);

  // Spacing <= 5 m along each side; the rows are at least the width apart everywhere.
  EXPECT_LE(max_side_gap(t, 1), o.max_cone_spacing + 1e-6);
  EXPECT_LE(max_side_gap(t, -1), o.max_cone_spacing + 1e-6);
  std::vector<int> sides;
  for (const ConePlacement& c : t.cones) sides.push_back(side_of(t, c.position));
  double closest = 1e9;
  for (std::size_t a = 0; a < t.cones.size(); ++a) {
    for (std::size_t b = 0; b < t.cones.size(); ++b) {
      if (sides[a] == 1 && sides[b] == -1) {
        closest = std::min(closest, (t.cones[a].position - t.cones[b].position).norm());
      }
    }
  }
  // Cones sit on chords of the 0.5 m sampled edge, inside the true curve by the sagitta
  // s^2 / (8 R) on the tightest inner edge.
  const double sag = 0.25 / (8 * (o.min_turn_radius - 0.5 * o.max_width));
  EXPECT_GE(closest, o.min_width - 2 * sag);
}

INSTANTIATE_TEST_SUITE_P(ManySeeds, AutocrossRules, ::testing::Range(0, 40));

TEST(Autocross, DenserConesInCorners) {
  // Gaps between neighbouring blue cones where the centreline turns tightly (R < 12 m) are
  // shorter on average than on near-straights (R > 40 m).
  double corner_gap = 0, straight_gap = 0;
  int corner_n = 0, straight_n = 0;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    const Track t = generate_track({}, seed);
    const int n = static_cast<int>(t.centreline.size());
    std::vector<std::pair<int, Vec2>> blue;
    for (const ConePlacement& c : t.cones)
      if (c.cone_class == ConeClass::kBlue)
        blue.push_back({nearest_centre(t, c.position), c.position});
    std::sort(blue.begin(), blue.end(), [](auto& a, auto& b) { return a.first < b.first; });
    for (std::size_t i = 1; i < blue.size(); ++i) {
      const int m = nearest_centre(t, 0.5 * (blue[i].second + blue[i - 1].second));
      const Vec2 a = t.centreline[(m - 3 + n) % n], b = t.centreline[m],
                 c = t.centreline[(m + 3) % n];
      const double k =
          2 * std::abs(cross(b - a, c - b)) / ((b - a).norm() * (c - b).norm() * (c - a).norm());
      const double gap = (blue[i].second - blue[i - 1].second).norm();
      if (k > 1.0 / 12) corner_gap += gap, ++corner_n;
      if (k < 1.0 / 40) straight_gap += gap, ++straight_n;
    }
  }
  ASSERT_GT(corner_n, 10);
  ASSERT_GT(straight_n, 10);
  EXPECT_LT(corner_gap / corner_n, 0.8 * straight_gap / straight_n);
}

TEST(Autocross, DeterministicInSeed) {
  const Track a = generate_track({}, 7), b = generate_track({}, 7), c = generate_track({}, 8);
  ASSERT_EQ(a.cones.size(), b.cones.size());
  for (std::size_t i = 0; i < a.cones.size(); ++i) {
    EXPECT_EQ(a.cones[i].position, b.cones[i].position);
    EXPECT_EQ(a.cones[i].cone_class, b.cones[i].cone_class);
  }
  EXPECT_EQ(a.centreline, b.centreline);
  EXPECT_NE(a.centreline, c.centreline);
}

TEST(Autocross, RespectsWidthAndSpacingOptions) {
  TrackOptions o;
  o.min_width = 4.5;
  o.max_width = 4.5;
  o.max_cone_spacing = 3.0;
  o.autocross_length = 400;
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    const Track t = generate_track(o, seed);
    EXPECT_DOUBLE_EQ(t.width, 4.5);
    EXPECT_LE(max_side_gap(t, 1), 3.0 + 1e-6);
    EXPECT_LE(max_side_gap(t, -1), 3.0 + 1e-6);
  }
}

TEST(Acceleration, LayoutFollowsTheRules) {
  TrackOptions o;
  o.kind = TrackKind::kAcceleration;
  const Track t = generate_track(o, 0);
  EXPECT_FALSE(t.closed);
  EXPECT_LE(max_step(t.centreline, false), 0.5 + 1e-9);
  // Timing lines: large orange cones in two groups, 75 m apart.
  std::vector<double> xs;
  for (const ConePlacement& c : t.cones)
    if (c.cone_class == ConeClass::kLargeOrange) xs.push_back(c.position.x());
  ASSERT_EQ(xs.size(), 8u);
  std::sort(xs.begin(), xs.end());
  const double start = 0.25 * (xs[0] + xs[1] + xs[2] + xs[3]);
  const double finish = 0.25 * (xs[4] + xs[5] + xs[6] + xs[7]);
  EXPECT_NEAR(finish - start, 75.0, 1e-9);
  // The car starts behind the start line and drives towards the finish.
  EXPECT_LT(t.centreline[t.start_index].x(), start);
  EXPECT_GT(t.centreline.back().x(), finish + 50.0);
  int brake_orange = 0;
  for (const ConePlacement& c : t.cones) {
    if (c.cone_class == ConeClass::kBlue) {
      EXPECT_EQ(side_of(t, c.position), 1);
      EXPECT_GT(c.position.x(), start);
      EXPECT_LT(c.position.x(), finish);
    }
    if (c.cone_class == ConeClass::kYellow) {
      EXPECT_EQ(side_of(t, c.position), -1);
    }
    if (c.cone_class == ConeClass::kOrange && c.position.x() > finish) ++brake_orange;
  }
  EXPECT_GE(brake_orange, 20);
  EXPECT_GE(t.width, 3.0);
  EXPECT_LE(max_side_gap(t, 1), 5.0 + 1e-6);
  EXPECT_LE(max_side_gap(t, -1), 5.0 + 1e-6);
}

TEST(Skidpad, CirclesAndColours) {
  TrackOptions o;
  o.kind = TrackKind::kSkidpad;
  const Track t = generate_track(o, 0);
  EXPECT_FALSE(t.closed);
  EXPECT_DOUBLE_EQ(t.width, 3.0);
  EXPECT_LE(max_step(t.centreline, false), 0.5 + 1e-9);
  const Vec2 right_c(9.125, 15.0), left_c(-9.125, 15.0);
  int inner = 0, outer = 0, big = 0;
  for (const ConePlacement& c : t.cones) {
    const double dr = (c.position - right_c).norm(), dl = (c.position - left_c).norm();
    const bool on_inner_r = std::abs(dr - 7.625) < 1e-9, on_outer_r = std::abs(dr - 10.625) < 1e-9;
    const bool on_inner_l = std::abs(dl - 7.625) < 1e-9, on_outer_l = std::abs(dl - 10.625) < 1e-9;
    if (c.cone_class == ConeClass::kBlue) {
      // Right circle driven clockwise: blue outside; left circle counter-clockwise: inside.
      EXPECT_TRUE(on_outer_r || on_inner_l) << c.position.transpose();
    }
    if (c.cone_class == ConeClass::kYellow) {
      EXPECT_TRUE(on_inner_r || on_outer_l) << c.position.transpose();
    }
    inner += on_inner_r || on_inner_l;
    outer += on_outer_r || on_outer_l;
    if (c.cone_class == ConeClass::kLargeOrange) {
      ++big;
      EXPECT_NEAR(c.position.y(), 15.0, 0.6);
      EXPECT_NEAR(std::abs(c.position.x()), 1.5, 1e-9);
    }
  }
  EXPECT_EQ(inner, 32);
  EXPECT_EQ(outer, 26);
  EXPECT_EQ(big, 4);
  // Inner diameter 15.25 m, lane 3 m: the drive path runs on the 9.125 m circles.
  int on_circle = 0;
  for (const Vec2& p : t.centreline) {
    const double r = std::min((p - right_c).norm(), (p - left_c).norm());
    if (p.y() > 1.0 && p.y() < 29.0 && std::abs(p.x()) > 0.3) {
      EXPECT_NEAR(r, 9.125, 0.01);
      ++on_circle;
    }
  }
  EXPECT_GT(on_circle, 200);
  // Along the drive, blue is left and yellow right (cross product with the path direction).
  for (int i = 0; i < static_cast<int>(t.centreline.size()); ++i) {
    const Vec2 c = t.centreline[i];
    // Skip the crossing of the eight and the lanes, where both circles' cones meet.
    if ((c - Vec2(0, 15)).norm() < 6.0 || std::abs(c.x()) < 0.3) continue;
    const Vec2 tan = tangent(t, i);
    for (int side : {1, -1}) {
      const Vec2 probe = c + side * 1.5 * Vec2(-tan.y(), tan.x());
      const ConePlacement* nearest = nullptr;
      for (const ConePlacement& cone : t.cones) {
        if (!nearest || (cone.position - probe).norm() < (nearest->position - probe).norm()) {
          nearest = &cone;
        }
      }
      // Orange lines the lanes; otherwise the nearest cone on the left is blue, right yellow.
      EXPECT_NE(nearest->cone_class, side > 0 ? ConeClass::kYellow : ConeClass::kBlue)
          << "at " << c.transpose();
      if ((c - Vec2(0, 15)).norm() < 9.0) continue;  // exit-lane orange cones nearby
      EXPECT_EQ(nearest->cone_class, side > 0 ? ConeClass::kBlue : ConeClass::kYellow)
          << "at " << c.transpose();
    }
  }
  // Spacing: inner circles 3 m, outer 4.2 m.
  for (const ConePlacement& a : t.cones) {
    if (a.cone_class != ConeClass::kBlue && a.cone_class != ConeClass::kYellow) continue;
    double nearest = 1e9;
    for (const ConePlacement& b : t.cones)
      if (b.id != a.id) nearest = std::min(nearest, (a.position - b.position).norm());
    EXPECT_LE(nearest, 5.0);
  }
}

class CsvTracks : public ::testing::TestWithParam<std::pair<const char*, int>> {};

TEST_P(CsvTracks, LoadsWithCentrelineAndSides) {
  const std::string path = data_dir() + "/" + GetParam().first;
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "missing " << path;
  const Track t = load_track_csv(path);
  EXPECT_EQ(static_cast<int>(t.cones.size()), GetParam().second);
  EXPECT_EQ(t.kind, TrackKind::kFile);
  EXPECT_TRUE(t.closed);
  EXPECT_LE(max_step(t.centreline, true), 0.5 + 1e-9);
  EXPECT_GT(t.width, 2.5);
  EXPECT_LT(t.width, 6.0);
  for (std::size_t i = 0; i < t.cones.size(); ++i) EXPECT_EQ(t.cones[i].id, static_cast<int>(i));
  int blue = 0, blue_left = 0, yellow = 0, yellow_right = 0;
  for (const ConePlacement& c : t.cones) {
    const double d = (t.centreline[nearest_centre(t, c.position)] - c.position).norm();
    if (c.cone_class == ConeClass::kBlue) ++blue, blue_left += side_of(t, c.position) == 1;
    if (c.cone_class == ConeClass::kYellow) ++yellow, yellow_right += side_of(t, c.position) == -1;
    if (c.cone_class == ConeClass::kBlue || c.cone_class == ConeClass::kYellow) {
      // Real maps vary in width and spacing (the eufs big track widens to ~7.5 m in one
      // corner), so the derived centreline is off-centre there by up to ~2 m.
      EXPECT_LT(d, 0.5 * t.width + 2.0) << "cone " << c.id << " far from the derived centreline";
      EXPECT_GT(d, 0.5) << "cone " << c.id << " on the derived centreline";
    }
  }
  EXPECT_EQ(blue_left, blue);
  EXPECT_EQ(yellow_right, yellow);
  EXPECT_FALSE(polyline_self_intersects(t.centreline, true));
  // The car starts at the big orange cones when the map has them.
  for (const ConePlacement& c : t.cones) {
    if (c.cone_class == ConeClass::kLargeOrange) {
      EXPECT_LT((c.position - t.centreline[t.start_index]).norm(), 4.0);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(SharedData, CsvTracks,
                         ::testing::Values(std::make_pair("eufs_small_track.csv", 69),
                                           std::make_pair("eufs_big_track.csv", 187),
                                           std::make_pair("fsds_droneport.csv", 132)));

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = testing::scratch_file(name).string();
  std::ofstream(path) << text;
  return path;
}

std::string load_error(const std::string& path) {
  try {
    load_track_csv(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(CsvTracks, BadFilesNameFileLineAndProblem) {
  const std::string p1 = write_temp("conesight_bad_x.csv", "tag,x,y\nleft,1,2\nleft,abc,3\n");
  const std::string e1 = load_error(p1);
  EXPECT_NE(e1.find(p1 + ":3:"), std::string::npos) << e1;
  EXPECT_NE(e1.find("abc"), std::string::npos) << e1;
  const std::string p2 = write_temp("conesight_bad_tag.csv", "purple,1,2\n");
  const std::string e2 = load_error(p2);
  EXPECT_NE(e2.find(p2 + ":1:"), std::string::npos) << e2;
  EXPECT_NE(e2.find("unknown cone tag 'purple'"), std::string::npos) << e2;
  const std::string p3 = write_temp("conesight_bad_cols.csv", "tag,x,y\nleft,1,2\nright,4\n");
  const std::string e3 = load_error(p3);
  EXPECT_NE(e3.find(p3 + ":3:"), std::string::npos) << e3;
  EXPECT_NE(e3.find("3 columns"), std::string::npos) << e3;
  const std::string p4 = write_temp("conesight_few.csv", "left,0,0\nright,0,3\n");
  EXPECT_NE(load_error(p4).find("at least 3"), std::string::npos);
  EXPECT_NE(load_error("/nonexistent/track.csv").find("/nonexistent/track.csv"), std::string::npos);
  std::filesystem::remove(p1);
  std::filesystem::remove(p2);
  std::filesystem::remove(p3);
  std::filesystem::remove(p4);
}

TEST(CsvTracks, GenerateTrackReadsFileKind) {
  const std::string path = data_dir() + "/eufs_small_track.csv";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "missing " << path;
  TrackOptions o;
  o.kind = TrackKind::kFile;
  o.file = path;
  EXPECT_EQ(generate_track(o, 0).cones.size(), 69u);
}

}  // namespace
}  // namespace conesight::sim
