# Cone keypoints (paper V-C): heatmap decoding, crop geometry and the keypoint network.
# libtorch stays behind keypoint_net.h (private); the public headers never see it.
file(GLOB KEYPOINTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
conesight_add_component(keypoints
  SOURCES ${KEYPOINTS_SOURCES}
  DEPENDS conesight::core ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_link_libraries(conesight_keypoints PRIVATE ${TORCH_LIBRARIES})
target_include_directories(conesight_keypoints SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_include_directories(conesight_keypoints PRIVATE ${PROJECT_SOURCE_DIR}/src)
