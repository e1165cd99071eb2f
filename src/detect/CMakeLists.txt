# The detector. libtorch stays behind the few .cpp files that include yolo_net.h (network,
# model files, native backend, Darknet export); the public headers never see it.
file(GLOB DETECT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
conesight_add_component(detect
  SOURCES ${DETECT_SOURCES}
  DEPENDS conesight::core ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_link_libraries(conesight_detect PRIVATE ${TORCH_LIBRARIES})
target_include_directories(conesight_detect SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_include_directories(conesight_detect PRIVATE ${PROJECT_SOURCE_DIR}/src)
