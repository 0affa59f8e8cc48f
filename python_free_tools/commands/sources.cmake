# Subcommand sources: list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/<cmd>.cpp)
list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/train.cpp ${CMAKE_CURRENT_LIST_DIR}/train_flags.cpp ${CMAKE_CURRENT_LIST_DIR}/train_jobs.cpp)
list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/toy.cpp)
list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/predict.cpp)
list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/solve.cpp ${CMAKE_CURRENT_LIST_DIR}/sample_problems.cpp ${CMAKE_CURRENT_LIST_DIR}/rollout.cpp
  ${CMAKE_CURRENT_LIST_DIR}/datagen.cpp ${CMAKE_CURRENT_LIST_DIR}/eval.cpp ${CMAKE_CURRENT_LIST_DIR}/demo.cpp)
# bench-report and its library (report/: benchmark and eval JSON, tables, comparison).
list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/bench_report.cpp ${CMAKE_CURRENT_LIST_DIR}/../report/bench_json.cpp
  ${CMAKE_CURRENT_LIST_DIR}/../report/compare.cpp ${CMAKE_CURRENT_LIST_DIR}/../report/format.cpp
  ${CMAKE_CURRENT_LIST_DIR}/../report/report.cpp)
# paper-report (the paper-scale results page) and its part of report/.
list(APPEND MISO_TOOL_SOURCES ${CMAKE_CURRENT_LIST_DIR}/paper_report.cpp ${CMAKE_CURRENT_LIST_DIR}/../report/paper_scale.cpp)
