#pragma once
/// @file
/// Detector inputs (paper V-A): software binning of the full-resolution mono image and
/// cutting the rows above the horizon, with the coordinate maps between the detector's
/// image and the source image. Pixel centres are at integer coordinates and binning by b maps
/// u to (u + 0.5) / b - 0.5 (docs/conventions.md); box edges map by the same formula.

#include <opencv2/core.hpp>

#include "conesight/core/camera_model.h"
#include "conesight/core/geometry.h"
#include "conesight/core/labels.h"
#include "conesight/core/result.h"

namespace conesight::pipeline {

/// Averages factor x factor blocks (the image as a camera binned in software would give it,
/// CameraModel::binned). 8-bit grey or BGR. Rows and columns beyond whole blocks are dropped.
/// Fails for an empty image, another type, or factor < 1.
core::Result<cv::Mat> bin_image(const cv::Mat& image, int factor);

/// The highest image row (in the camera's pixels) at which a direction `margin_deg` above the
/// vehicle's horizontal plane appears, over the image width: rows above it can hold no cone on
/// flat ground while the camera is higher than the cone. Returns 0 when the horizon is above
/// the image and the height when it is below. `T_vehicle_camera`: the optical frame in the
/// vehicle frame.
double horizon_row(const core::CameraModel& camera, const core::Transform& T_vehicle_camera,
                   double margin_deg);

/// How a detector input was cut from a source image: first binned by `binning`, then rows from
/// `y0` (binned pixels) kept. Maps points and boxes both ways.
struct DetectorView {
  int binning = 1;  ///< factor from the source to the binned image
  int y0 = 0;       ///< first kept row of the binned image
  int width = 0;    ///< detector input width, px
  int height = 0;   ///< detector input height, px

  /// A detector-input pixel (or box edge) in source pixels.
  core::Vec2 to_source(const core::Vec2& p) const;
  /// A source pixel (or box edge) in detector-input pixels.
  core::Vec2 from_source(const core::Vec2& p) const;
  /// A detector-input box in source pixels (edges map like points).
  core::Box to_source(const core::Box& b) const;
  /// A source box in detector-input pixels.
  core::Box from_source(const core::Box& b) const;
  /// The camera of the detector input, given the source camera.
  core::CameraModel camera(const core::CameraModel& source) const;
};

/// Plans the view of a source image of `source_width` x `source_height`: bins by `binning`
/// and keeps rows from `first_row` (binned pixels, clamped to the image), with the kept height
/// rounded up to a multiple of `row_multiple` (so y0 moves up, never cutting a wanted row).
/// Precondition: binning >= 1, row_multiple >= 1.
DetectorView plan_view(int source_width, int source_height, int binning, double first_row,
                       int row_multiple);

/// Cuts the detector input from a source image as `view` says (binning, then rows). Fails
/// when the image does not have the size the view was planned for (source = width x binning).
core::Result<cv::Mat> make_detector_input(const cv::Mat& source, const DetectorView& view);

}  // namespace conesight::pipeline
