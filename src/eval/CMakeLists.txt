file(GLOB EVAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
conesight_add_component(eval
  SOURCES ${EVAL_SOURCES}
  DEPENDS conesight::core conesight::io conesight::mono conesight::stereo conesight::detect
    conesight::keypoints
    nlohmann_json::nlohmann_json ${OpenCV_LIBS})
