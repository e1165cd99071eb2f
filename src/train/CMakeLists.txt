# Training of the networks. The loss and the trainer use libtorch (private); the public
# headers take plain options.
file(GLOB TRAIN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
conesight_add_component(train
  SOURCES ${TRAIN_SOURCES}
  DEPENDS conesight::detect conesight::keypoints conesight::io conesight::eval ${OpenCV_LIBS} yaml-cpp)
target_link_libraries(conesight_train PRIVATE ${TORCH_LIBRARIES})
target_include_directories(conesight_train SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_include_directories(conesight_train PRIVATE ${PROJECT_SOURCE_DIR}/src)
