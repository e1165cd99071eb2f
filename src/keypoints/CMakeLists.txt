# Cone keypoints (paper V-C): heatmap decoding and crop geometry; the network follows.
file(GLOB KEYPOINTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
conesight_add_component(keypoints
  SOURCES ${KEYPOINTS_SOURCES}
  DEPENDS conesight::core ${OpenCV_LIBS})
