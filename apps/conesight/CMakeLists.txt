file(GLOB APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT APP_SOURCES)
  return()
endif()
add_executable(conesight ${APP_SOURCES})
target_link_libraries(conesight PRIVATE conesight::core conesight::sim conesight::io conesight::eval conesight::detect conesight::keypoints
  conesight::train conesight::pipeline CLI11::CLI11 nlohmann_json::nlohmann_json conesight_warnings conesight_sanitizers ${CONESIGHT_MALLOC})
if(CONESIGHT_ENABLE_TESTS)
  add_test(NAME cli.help COMMAND conesight --help)
  add_test(NAME cli.version COMMAND conesight --version)
  set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "${PROJECT_VERSION}")

  # Smoke tests of the subcommands on a tiny recording (2 frames, ~5 s).
  set(smoke ${CMAKE_CURRENT_BINARY_DIR}/smoke)
  add_test(NAME cli.simulate.help COMMAND conesight simulate --help)
  set_tests_properties(cli.simulate.help PROPERTIES PASS_REGULAR_EXPRESSION "--track.*--seed")
  add_test(NAME cli.dataset.export.help COMMAND conesight dataset export --help)
  set_tests_properties(cli.dataset.export.help PROPERTIES PASS_REGULAR_EXPRESSION "--format")
  add_test(NAME cli.simulate.small COMMAND conesight simulate --track acceleration --seed 3
    --frames 2 --out ${smoke}/rec_a --force --preview ${smoke}/preview.png)
  add_test(NAME cli.simulate.same_seed COMMAND conesight simulate --track acceleration --seed 3
    --frames 2 --out ${smoke}/rec_b --force -q)
  set_tests_properties(cli.simulate.small cli.simulate.same_seed PROPERTIES
    FIXTURES_SETUP cli_recording RESOURCE_LOCK cli_smoke)
  # Same seed, same bytes.
  add_test(NAME cli.simulate.deterministic COMMAND diff -r ${smoke}/rec_a ${smoke}/rec_b)
  add_test(NAME cli.simulate.refuses_non_empty COMMAND conesight simulate --frames 1
    --out ${smoke}/rec_a)
  set_tests_properties(cli.simulate.refuses_non_empty PROPERTIES
    PASS_REGULAR_EXPRESSION "rec_a: output directory is not empty \\(use --force")
  add_test(NAME cli.simulate.unknown_track COMMAND conesight simulate --track nowhere
    --out ${smoke}/never)
  set_tests_properties(cli.simulate.unknown_track PROPERTIES
    PASS_REGULAR_EXPRESSION "^conesight: error: --track: unknown track 'nowhere'")
  add_test(NAME cli.simulate.start_speed_above_top COMMAND conesight simulate --speed 10
    --start-speed 12 --out ${smoke}/never)
  set_tests_properties(cli.simulate.start_speed_above_top PROPERTIES
    PASS_REGULAR_EXPRESSION "^conesight: error: --start-speed 12.* above the car's top speed of 10")
  add_test(NAME cli.dataset.yolo COMMAND conesight dataset export --recording ${smoke}/rec_a
    --format yolo --out ${smoke}/yolo --force)
  add_test(NAME cli.dataset.keypoints COMMAND conesight dataset export
    --recording ${smoke}/rec_a --format keypoints --out ${smoke}/keypoints --force)
  add_test(NAME cli.dataset.broken_recording COMMAND conesight dataset export
    --recording ${smoke} --format yolo --out ${smoke}/never)
  set_tests_properties(cli.dataset.broken_recording PROPERTIES
    PASS_REGULAR_EXPRESSION "recording.json: missing")
  # Traffic cones: a recording with them is detector data; its keypoints are refused.
  add_test(NAME cli.simulate.traffic_cones COMMAND conesight simulate --track skidpad --seed 3
    --frames 1 --no-depth --traffic-cone-probability 0.5 --out ${smoke}/rec_traffic --force -q)
  add_test(NAME cli.dataset.keypoints_refuses_traffic_cones COMMAND conesight dataset export
    --recording ${smoke}/rec_traffic --format keypoints --out ${smoke}/never)
  set_tests_properties(cli.dataset.keypoints_refuses_traffic_cones PROPERTIES
    DEPENDS cli.simulate.traffic_cones RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION
    "rec_traffic: simulated with --traffic-cone-probability 0.5: its traffic cones' keypoint")
  set_tests_properties(cli.simulate.traffic_cones PROPERTIES RESOURCE_LOCK cli_smoke)
  # Cones of other makers' shapes: detector data; keypoints and depth are refused.
  add_test(NAME cli.simulate.cone_variety COMMAND conesight simulate --track skidpad --seed 3
    --frames 1 --no-depth --cone-variety-probability 0.5 --out ${smoke}/rec_variety --force -q)
  add_test(NAME cli.dataset.keypoints_refuses_cone_variety COMMAND conesight dataset export
    --recording ${smoke}/rec_variety --format keypoints --out ${smoke}/never)
  set_tests_properties(cli.dataset.keypoints_refuses_cone_variety PROPERTIES
    DEPENDS cli.simulate.cone_variety RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION
    "rec_variety: simulated with --cone-variety-probability 0.5: its cones of other makers")
  add_test(NAME cli.eval.depth_refuses_cone_variety COMMAND conesight eval depth
    --recording ${smoke}/rec_variety --json ${smoke}/never.json)
  set_tests_properties(cli.eval.depth_refuses_cone_variety PROPERTIES
    DEPENDS cli.simulate.cone_variety RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION
    "rec_variety: simulated with --cone-variety-probability 0.5, whose cones are not the rules")
  set_tests_properties(cli.simulate.cone_variety PROPERTIES RESOURCE_LOCK cli_smoke)
  set_tests_properties(cli.simulate.deterministic cli.simulate.refuses_non_empty
    cli.dataset.yolo cli.dataset.keypoints cli.dataset.broken_recording PROPERTIES
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke)

  # Anchors and depth evaluation on the smoke recording's YOLO export and labels.
  add_test(NAME cli.anchors.yolo COMMAND conesight anchors --data ${smoke}/yolo -k 3)
  set_tests_properties(cli.anchors.yolo PROPERTIES DEPENDS cli.dataset.yolo
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "[0-9.]+,[0-9.]+,  [0-9.]+,[0-9.]+,  [0-9.]+,[0-9.]+")
  add_test(NAME cli.eval.depth COMMAND conesight eval depth --recording ${smoke}/rec_a
    --json ${smoke}/depth.json --plot ${smoke}/depth.png)
  set_tests_properties(cli.eval.depth PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "wrote .*depth.png")
  # No --keypoint-model: the default is found from the build directory, as `run` finds it.
  add_test(NAME cli.eval.depth.keypoints COMMAND conesight eval depth --recording ${smoke}/rec_a
    --source keypoints --json ${smoke}/depth_kp.json)
  set_tests_properties(cli.eval.depth.keypoints PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "mono: [1-9][0-9]* cones scored, 0 failed")
  # --config: the pipeline's options replace the defaults (no ground fit: no line about it), and
  # a bad value is refused naming the file and the key.
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/no_ground_fit.yaml "mono:\n  ground_fit: false\n")
  add_test(NAME cli.eval.depth.config COMMAND conesight eval depth --recording ${smoke}/rec_a
    --config ${CMAKE_CURRENT_BINARY_DIR}/no_ground_fit.yaml --json ${smoke}/depth_config.json)
  set_tests_properties(cli.eval.depth.config PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "wrote .*depth_config.json"
    FAIL_REGULAR_EXPRESSION "ground fit in")
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/bad_ground.yaml
    "mono:\n  ground:\n    tilt_rate_walk_deg_per_s_per_sqrt_s: -1\n")
  add_test(NAME cli.eval.depth.bad_config COMMAND conesight eval depth --recording
    ${smoke}/rec_a --config ${CMAKE_CURRENT_BINARY_DIR}/bad_ground.yaml --json ${smoke}/never.json)
  set_tests_properties(cli.eval.depth.bad_config PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION
    "bad_ground.yaml: 'mono.ground.tilt_rate_walk_deg_per_s_per_sqrt_s': must not be negative")
  add_test(NAME cli.eval.depth.unknown_source COMMAND conesight eval depth --recording
    ${smoke}/rec_a --source detector --json ${smoke}/never.json)
  set_tests_properties(cli.eval.depth.unknown_source PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "--source detector: unknown")

  # The detector commands on the smoke recording's YOLO export: a tiny network, one epoch.
  add_test(NAME cli.train.detector.help COMMAND conesight train detector --help)
  set_tests_properties(cli.train.detector.help PROPERTIES PASS_REGULAR_EXPRESSION "--resume")
  add_test(NAME cli.train.detector COMMAND conesight train detector --data ${smoke}/yolo
    --val ${smoke}/yolo --network tiny --epochs 1 --batch 1 --threads 1 --out ${smoke}/train
    --config ${PROJECT_SOURCE_DIR}/configs/train/detector.yaml)
  set_tests_properties(cli.train.detector PROPERTIES DEPENDS cli.dataset.yolo
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "validation mAP@0.5 [0-9.]+.*wrote .*model.pt")
  add_test(NAME cli.eval.detector COMMAND conesight eval detector --model ${smoke}/train/model.pt
    --data ${smoke}/yolo --min-height 4 --json ${smoke}/detector.json --plots ${smoke}/plots)
  set_tests_properties(cli.eval.detector PROPERTIES DEPENDS cli.train.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "mAP@0.5 [0-9.]+.*wrote .*iou_by_height.png")
  add_test(NAME cli.export.detector COMMAND conesight export detector
    --model ${smoke}/train/model.pt --out ${smoke}/darknet/tiny)
  set_tests_properties(cli.export.detector PROPERTIES DEPENDS cli.train.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "wrote .*tiny.cfg")
  add_test(NAME cli.eval.detector.darknet COMMAND conesight eval detector
    --model ${smoke}/darknet/tiny.cfg --data ${smoke}/yolo --json ${smoke}/detector_dnn.json)
  set_tests_properties(cli.eval.detector.darknet PROPERTIES DEPENDS cli.export.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "opencv-dnn backend")
  add_test(NAME cli.export.detector.onnx COMMAND conesight export detector
    --model ${smoke}/train/model.pt --out ${smoke}/onnx/tiny --format onnx)
  set_tests_properties(cli.export.detector.onnx PROPERTIES DEPENDS cli.train.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "wrote .*tiny.onnx")
  add_test(NAME cli.eval.detector.onnx COMMAND conesight eval detector
    --model ${smoke}/onnx/tiny.onnx --data ${smoke}/yolo --match-iou 0.3
    --json ${smoke}/detector_onnx.json)
  set_tests_properties(cli.eval.detector.onnx PROPERTIES DEPENDS cli.export.detector.onnx
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "opencv-dnn backend.*mAP@0.3 ")
  add_test(NAME cli.eval.detector.bad_model COMMAND conesight eval detector
    --model ${PROJECT_SOURCE_DIR}/README.md --data ${smoke}/yolo --json ${smoke}/never.json)
  set_tests_properties(cli.eval.detector.bad_model PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "README.md: unknown model type")
  add_test(NAME cli.eval.detector.bad_input_scale COMMAND conesight eval detector
    --model ${smoke}/train/model.pt --data ${smoke}/yolo --input-scale 1.78 0
    --json ${smoke}/never.json)
  set_tests_properties(cli.eval.detector.bad_input_scale PROPERTIES DEPENDS cli.train.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "--input-scale: scale_y must lie in \\(0, 8\\]")
  add_test(NAME cli.eval.detector.bad_box_fusion COMMAND conesight eval detector
    --model ${smoke}/train/model.pt --data ${smoke}/yolo --box-fusion 2
    --json ${smoke}/never.json)
  set_tests_properties(cli.eval.detector.bad_box_fusion PROPERTIES DEPENDS cli.train.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "box_fusion_iou: must be in 0..1")
  add_test(NAME cli.eval.detector.bad_near_pass COMMAND conesight eval detector
    --model ${smoke}/train/model.pt --data ${smoke}/yolo --near-pass 1.5
    --json ${smoke}/never.json)
  set_tests_properties(cli.eval.detector.bad_near_pass PROPERTIES DEPENDS cli.train.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "near_pass_scale: must be 0 \\(off\\) or in \\(0, 1\\)")
  add_test(NAME cli.eval.detector.bad_mask COMMAND conesight eval detector
    --model ${smoke}/train/model.pt --data ${smoke}/yolo --ignore-mask ${PROJECT_SOURCE_DIR}/README.md
    --json ${smoke}/never.json)
  set_tests_properties(cli.eval.detector.bad_mask PROPERTIES DEPENDS cli.train.detector
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "--ignore-mask: .*README.md: not an image")
  add_test(NAME cli.dataset.prepare.bad_stretch COMMAND conesight dataset prepare
    --data ${smoke}/yolo --out ${smoke}/never_prepared --scale 1 --stretch-x -1)
  set_tests_properties(cli.dataset.prepare.bad_stretch PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "stretch_x: must lie in \\(0, 8\\]")
  # The keypoint commands on the smoke recording's crops: one epoch, then its evaluation.
  add_test(NAME cli.train.keypoints.help COMMAND conesight train keypoints --help)
  set_tests_properties(cli.train.keypoints.help PROPERTIES PASS_REGULAR_EXPRESSION "--resume")
  add_test(NAME cli.train.keypoints COMMAND conesight train keypoints --data ${smoke}/keypoints
    --val ${smoke}/keypoints --epochs 1 --batch 2 --out ${smoke}/train_kp
    --config ${PROJECT_SOURCE_DIR}/configs/train/keypoints.yaml)
  set_tests_properties(cli.train.keypoints PROPERTIES DEPENDS cli.dataset.keypoints
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "validation error [0-9.]+.*wrote .*model.pt")
  add_test(NAME cli.eval.keypoints COMMAND conesight eval keypoints
    --model ${smoke}/train_kp/model.pt --data ${smoke}/keypoints --json ${smoke}/keypoints.json
    --plots ${smoke}/kp_plots)
  set_tests_properties(cli.eval.keypoints PROPERTIES DEPENDS cli.train.keypoints
    FIXTURES_REQUIRED cli_recording RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "constant baseline: mean error.*wrote .*samples.png")
  add_test(NAME cli.eval.keypoints.bad_model COMMAND conesight eval keypoints
    --model ${PROJECT_SOURCE_DIR}/README.md --data ${smoke}/keypoints --json ${smoke}/never.json)
  set_tests_properties(cli.eval.keypoints.bad_model PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "README.md: not a conesight keypoint model")
  add_test(NAME cli.eval.keypoints.bad_turn_step COMMAND conesight eval keypoints
    --model ${PROJECT_SOURCE_DIR}/README.md --data ${PROJECT_SOURCE_DIR} --json never.json
    --turn-step 3)
  set_tests_properties(cli.eval.keypoints.bad_turn_step PROPERTIES
    PASS_REGULAR_EXPRESSION "--turn-step: Value 3 not in range")
endif()

# The pipeline commands (issue 6): `run` on the smoke recording (stereo only when no keypoint
# model is shipped), its configuration, a bad configuration, `demo` on 3 frames, `bench`.
if(CONESIGHT_ENABLE_TESTS)
  add_test(NAME cli.run.print_config COMMAND conesight run --print-config)
  set_tests_properties(cli.run.print_config PROPERTIES PASS_REGULAR_EXPRESSION
    "max_restamp_ms: 15.*keypoint_model:")
  add_test(NAME cli.run.shipped_config COMMAND conesight run --print-config
    --config ${PROJECT_SOURCE_DIR}/configs/pipeline/default.yaml)
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/bad_pipeline.yaml "mono:\n  max_range_m: -3\n")
  add_test(NAME cli.run.bad_config COMMAND conesight run --print-config
    --config ${CMAKE_CURRENT_BINARY_DIR}/bad_pipeline.yaml)
  set_tests_properties(cli.run.bad_config PROPERTIES PASS_REGULAR_EXPRESSION
    "bad_pipeline.yaml: 'mono.max_range_m': must be positive")
  add_test(NAME cli.run.recording COMMAND conesight run --recording ${smoke}/rec_a
    --out ${smoke}/run --force --csv --annotate 1)
  set_tests_properties(cli.run.recording PROPERTIES FIXTURES_REQUIRED cli_recording
    RESOURCE_LOCK cli_smoke PASS_REGULAR_EXPRESSION "2 frames processed.*wrote .*summary.json")
  add_test(NAME cli.run.no_source COMMAND conesight run --out ${smoke}/never)
  set_tests_properties(cli.run.no_source PROPERTIES PASS_REGULAR_EXPRESSION
    "give exactly one source")
  add_test(NAME cli.demo.small COMMAND conesight demo --frames 3 --out ${smoke}/demo -q)
  set_tests_properties(cli.demo.small PROPERTIES RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "3 frames.*latency p50.*report.html")
  add_test(NAME cli.bench.small COMMAND conesight bench --cones 10 --candidates 2 --frames 1
    --repeat 1 --json ${smoke}/bench.json)
  set_tests_properties(cli.bench.small PROPERTIES RESOURCE_LOCK cli_smoke
    PASS_REGULAR_EXPRESSION "processing p50 .*wrote .*bench.json")
endif()
