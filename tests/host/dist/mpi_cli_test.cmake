# dist_mpi_cli: the built `miso` under `mpirun -np 2` against one process without mpirun.
#   cmake -DMISO=<miso> -DMPIRUN="<mpirun;flags>" -DWORK=<dir> -P mpi_cli_test.cmake
# datagen (cart-pole box-DDP, reacher MPPI): the files are byte-identical and no shard is left;
# eval (one-off and sequential, 17 episodes over 2 ranks, the bundled Transformer among the methods):
# the JSON files are byte-identical;
# train: 2 ranks write one model; a rank that fails ends the run non-zero, naming the rank, and no
# final file is written.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

function(run_ok)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
endfunction()

function(same a b)
  execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${a} ${b} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${a} and ${b} differ")
  endif()
  message(STATUS "same bytes: ${a} ${b}")
endfunction()

set(NP2 ${MPIRUN} -np 2)

foreach(task cartpole reacher)
  set(args datagen --task ${task} --seed-range 10:15 --steps 4 --chunk 2)
  run_ok(${MISO} ${args} --out ${WORK}/${task}_1.safetensors)
  run_ok(${NP2} ${MISO} ${args} --out ${WORK}/${task}_2.safetensors)
  same(${WORK}/${task}_1.safetensors ${WORK}/${task}_2.safetensors)
  file(GLOB left ${WORK}/${task}_2.safetensors.*)
  if(left)
    message(FATAL_ERROR "shard files left behind: ${left}")
  endif()
endforeach()

foreach(setting one-off sequential)
  set(args eval --task cartpole --setting ${setting} --mode multiple --methods warm-start,warm-start-perturb,miso-wta-star,oracle
           --K 4 --episodes 17 --steps 5)
  run_ok(${MISO} ${args} --json ${WORK}/eval_${setting}_1.json)
  run_ok(${NP2} ${MISO} ${args} --json ${WORK}/eval_${setting}_2.json)
  same(${WORK}/eval_${setting}_1.json ${WORK}/eval_${setting}_2.json)
endforeach()

run_ok(${NP2} ${MISO} train --task cartpole --data ${WORK}/cartpole_2.safetensors --out ${WORK}/model.safetensors --K 2
       --layers 1 --width 16 --epochs 2 --batch 8 --quiet)
if(NOT EXISTS ${WORK}/model.safetensors)
  message(FATAL_ERROR "mpirun -np 2 miso train wrote no model")
endif()

# Rank 1's shard has a partial file without its sidecar: rank 1 refuses to resume, so the run fails.
set(bad ${WORK}/bad.safetensors)
file(WRITE ${bad}.rank1-of-2.partial "not a dataset")
execute_process(COMMAND ${NP2} ${MISO} datagen --task cartpole --seed-range 0:4 --steps 3 --out ${bad}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0 OR EXISTS ${bad})
  message(FATAL_ERROR "with a failing rank: exit ${rc}, or the final file was written\n${out}\n${err}")
endif()
string(FIND "${err}" "rank 1 of 2" at)
if(at EQUAL -1)
  message(FATAL_ERROR "the error does not name rank 1:\n${err}")
endif()
message(STATUS "failing rank reported: exit ${rc}")
