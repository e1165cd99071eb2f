# The perception pipeline (paper III, V-A, VI): frame sources, time treatment, binning and
# cropping, the mono and stereo pipelines in parallel, landmark merging and output. Plain C++
# and OpenCV: libtorch stays inside detect and keypoints.
# Video files and live cameras come through OpenCV's capture (videoio), needed only here.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio)
file(GLOB PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
conesight_add_component(pipeline
  SOURCES ${PIPELINE_SOURCES}
  DEPENDS conesight::core conesight::io conesight::sync conesight::mono conesight::stereo
    conesight::detect conesight::keypoints conesight::eval Threads::Threads
    nlohmann_json::nlohmann_json yaml-cpp ${OpenCV_LIBS})
if(TARGET conesight_pipeline)
  # Relative model paths that do not exist from the working directory are looked up here.
  target_compile_definitions(conesight_pipeline PRIVATE
    CONESIGHT_PROJECT_DIR="${PROJECT_SOURCE_DIR}")
endif()
