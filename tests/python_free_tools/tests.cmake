# Tests of the `miso` tool, run as the built binary.
miso_add_test(cli_test ${CMAKE_CURRENT_LIST_DIR}/cli_test.cpp)
target_compile_definitions(cli_test PRIVATE MISO_BIN="$<TARGET_FILE:miso>" MISO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(cli_test miso)
# The report library behind `miso bench-report`, compiled into its test.
miso_add_test(bench_report_test ${CMAKE_CURRENT_LIST_DIR}/bench_report_test.cpp
  ${CMAKE_SOURCE_DIR}/python_free_tools/report/bench_json.cpp ${CMAKE_SOURCE_DIR}/python_free_tools/report/compare.cpp
  ${CMAKE_SOURCE_DIR}/python_free_tools/report/format.cpp ${CMAKE_SOURCE_DIR}/python_free_tools/report/report.cpp
  ${CMAKE_SOURCE_DIR}/python_free_tools/plot/svg.cpp)
target_include_directories(bench_report_test PRIVATE ${CMAKE_SOURCE_DIR}/python_free_tools)
miso_add_test(bench_report_cli_test ${CMAKE_CURRENT_LIST_DIR}/bench_report_cli_test.cpp)
target_compile_definitions(bench_report_cli_test PRIVATE MISO_BIN="$<TARGET_FILE:miso>")
add_dependencies(bench_report_cli_test miso)
# `miso train-jobs` and `train --time-limit-min`: interrupted and continued runs give the uninterrupted bytes.
miso_add_test(train_jobs_test ${CMAKE_CURRENT_LIST_DIR}/train_jobs_test.cpp)
target_compile_definitions(train_jobs_test PRIVATE MISO_BIN="$<TARGET_FILE:miso>")
add_dependencies(train_jobs_test miso)
# `miso paper-report` (report/paper_scale.*): its library compiled in, and the built binary for the command.
miso_add_test(paper_report_test ${CMAKE_CURRENT_LIST_DIR}/paper_report_test.cpp
  ${CMAKE_SOURCE_DIR}/python_free_tools/report/paper_scale.cpp ${CMAKE_SOURCE_DIR}/python_free_tools/report/bench_json.cpp
  ${CMAKE_SOURCE_DIR}/python_free_tools/report/format.cpp ${CMAKE_SOURCE_DIR}/python_free_tools/plot/svg.cpp)
target_include_directories(paper_report_test PRIVATE ${CMAKE_SOURCE_DIR}/python_free_tools)
target_compile_definitions(paper_report_test PRIVATE MISO_BIN="$<TARGET_FILE:miso>" MISO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(paper_report_test miso)
# `miso eval --episode-block`: blocks of episodes merge to the same report (the built binary).
miso_add_test(eval_episode_block_test ${CMAKE_CURRENT_LIST_DIR}/eval_episode_block_test.cpp)
target_compile_definitions(eval_episode_block_test PRIVATE MISO_BIN="$<TARGET_FILE:miso>")
add_dependencies(eval_episode_block_test miso)
# python_free_tools/paper_scale/run.sh across two "sessions" (CPU backend, small data): equals an uninterrupted run.
add_test(NAME paper_scale_pipeline COMMAND ${CMAKE_CURRENT_LIST_DIR}/paper_scale_pipeline_test.sh $<TARGET_FILE:miso> ${CMAKE_SOURCE_DIR})
set_tests_properties(paper_scale_pipeline PROPERTIES TIMEOUT 600)
# A program's own initializer through the tool (miso/initializer.hpp): listed by `eval --help`, run by
# `eval --methods` beside a built-in; an unknown method's error lists every registered initializer.
add_executable(miso_user_initializer_tool ${CMAKE_CURRENT_LIST_DIR}/user_initializer_tool.cpp)
target_link_libraries(miso_user_initializer_tool PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,miso_tool>")
set_target_properties(miso_user_initializer_tool PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME user_initializer_cli_help COMMAND miso_user_initializer_tool eval --help)
set_tests_properties(user_initializer_cli_help PROPERTIES PASS_REGULAR_EXPRESSION "user-zero-star: all-zero controls")
add_test(NAME user_initializer_cli_eval COMMAND miso_user_initializer_tool eval --task cartpole
         --methods warm-start,user-zero-star --mode multiple --K 2 --episodes 1 --steps 3)
set_tests_properties(user_initializer_cli_eval PROPERTIES PASS_REGULAR_EXPRESSION "user-zero-star +2 ")
add_test(NAME cli_unknown_method_lists_initializers COMMAND miso_user_initializer_tool eval --task cartpole
         --methods warm-start,no-such-method --K 2 --episodes 1 --steps 2)
set_tests_properties(cli_unknown_method_lists_initializers PROPERTIES
                     PASS_REGULAR_EXPRESSION "unknown method 'no-such-method' \\(registered initializers: warm-start, .*, oracle, user-zero-star\\)")
# --backend on every planning command: a bad value is named; cuda fails clearly where this build has no CUDA
# or the machine no GPU (on a GPU machine the same command runs and prints its result).
foreach(cmd "eval --task cartpole --episodes 1 --steps 2" "rollout --task cartpole --episodes 1 --steps 2"
            "datagen --task cartpole --episodes 1 --steps 2 --out backend_cli_test.safetensors" "demo --episodes 1 --out-dir backend_cli_demo"
            "predict --model ${CMAKE_SOURCE_DIR}/python_free_tools/models/cartpole/regression.safetensors --problems ${CMAKE_SOURCE_DIR}/tests/python_free_tools/data/cartpole_problems.json --out backend_cli_predicted.json"
            "solve --task cartpole --problems ${CMAKE_SOURCE_DIR}/tests/python_free_tools/data/cartpole_problems.json --out backend_cli_solved.json")
  string(REGEX MATCH "^[a-z]+" name "${cmd}")
  separate_arguments(args UNIX_COMMAND "${cmd}")
  add_test(NAME cli_backend_unknown_${name} COMMAND miso ${args} --backend gpu)
  set_tests_properties(cli_backend_unknown_${name} PROPERTIES PASS_REGULAR_EXPRESSION "unknown backend 'gpu' \\(expected cpu or cuda\\)")
  add_test(NAME cli_backend_cuda_${name} COMMAND miso ${args} --backend cuda)
  set_tests_properties(cli_backend_cuda_${name} PROPERTIES
                       PASS_REGULAR_EXPRESSION "this miso was built without CUDA|no CUDA device is visible to this process|wrote|mean cost|solved|pictures")
endforeach()
