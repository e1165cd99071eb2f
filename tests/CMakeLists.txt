# One GoogleTest executable per component, from tests/<component>/*_test.cpp. Tests of the 3D
# components also link the simulator: it generates their data with exact ground truth.
set(TEST_EXTRA_mono conesight::sim)
set(TEST_EXTRA_stereo conesight::sim)
set(TEST_EXTRA_eval conesight::sim)
set(TEST_EXTRA_sync conesight::sim)
set(TEST_EXTRA_detect conesight::train)
set(TEST_EXTRA_train ${TORCH_LIBRARIES})
set(TEST_EXTRA_pipeline conesight::sim)
foreach(component core sim io sync mono stereo keypoints detect eval train pipeline)
  file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/*_test.cpp)
  if(TEST_SOURCES AND TARGET conesight_${component})
    conesight_add_test(${component}_tests SOURCES ${TEST_SOURCES}
      DEPENDS conesight::${component} ${TEST_EXTRA_${component}})
    # tests/support: helpers the tests share (scratch directories).
    target_include_directories(${component}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  endif()
endforeach()
# The training tests reach the loss and the network (libtorch) through the internal headers.
if(TARGET train_tests)
  target_include_directories(train_tests SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
  target_include_directories(train_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
endif()
# The sources stay as .clang-format lays them out (scripts/setup.sh installs clang-format; the
# check names each file that drifted).
find_program(CONESIGHT_CLANG_FORMAT clang-format)
if(CONESIGHT_CLANG_FORMAT)
  add_test(NAME format COMMAND ${PROJECT_SOURCE_DIR}/scripts/check_format.sh
    ${CONESIGHT_CLANG_FORMAT})
else()
  message(WARNING "clang-format not found: the layout test is left out (scripts/setup.sh)")
endif()
# Every public declaration in include/ carries a /// comment (docs/conventions.md, "Code"); the
# check names each one that lacks it. Debian's python3 (scripts/setup.sh) first; the script
# needs nothing but the standard library.
find_program(CONESIGHT_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(CONESIGHT_PYTHON3 python3)
if(CONESIGHT_PYTHON3)
  add_test(NAME doc_comments
    COMMAND ${CONESIGHT_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/check_doc_comments.py)
  # The check itself: on a header with seven undocumented declarations among documented, private
  # and inline-body ones it must name those seven and nothing else.
  add_test(NAME doc_comments.fixture
    COMMAND ${CONESIGHT_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/check_doc_comments.py
    ${CMAKE_CURRENT_SOURCE_DIR}/scripts/doc_comments_fixture.h)
  set_tests_properties(doc_comments.fixture PROPERTIES
    PASS_REGULAR_EXPRESSION "check_doc_comments: 7 public declarations without"
    FAIL_REGULAR_EXPRESSION
    "documented_by_trailing|documented_multi_line|documented_template|kDocumented|private_by_default_|hidden_field|struct Options")
else()
  message(WARNING "python3 not found: the doc-comment test is left out (scripts/setup.sh)")
endif()
