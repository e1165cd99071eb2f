file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_benchmark.cpp)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE conesight::core conesight::sim conesight::io conesight::mono conesight::stereo
    benchmark::benchmark conesight_warnings ${CONESIGHT_MALLOC})
endforeach()
# The detector benchmark runs libtorch directly (threads) and writes untrained models.
target_link_libraries(detector_benchmark PRIVATE conesight::detect conesight::train
  ${TORCH_LIBRARIES})
target_include_directories(detector_benchmark SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_compile_definitions(detector_benchmark PRIVATE
  CONESIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The sim-vs-real picture of docs/sim-rendering.md (not a benchmark; run by hand).
add_executable(sim_vs_real_picture ${CMAKE_CURRENT_SOURCE_DIR}/sim_vs_real_picture.cpp)
target_link_libraries(sim_vs_real_picture PRIVATE conesight::core conesight::sim
  conesight_warnings)

# The keypoint benchmark uses only the public keypoint API.
target_link_libraries(keypoint_benchmark PRIVATE conesight::keypoints)
target_compile_definitions(keypoint_benchmark PRIVATE CONESIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
