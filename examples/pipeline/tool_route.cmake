# CSV → magctl-identify --json → magctl-pipeline --model: the route a user takes with a real
# record. Arguments: IDENTIFY, PIPELINE, CSV, WORK.
file(MAKE_DIRECTORY ${WORK})
execute_process(COMMAND ${IDENTIFY} --data ${CSV} --model bj --nb 2 --nc 1 --nd 1 --nf 2 --nk 2 --fs 4000 --json
  OUTPUT_FILE ${WORK}/identified.json RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "magctl-identify failed (${rc}): ${err}")
endif()
execute_process(COMMAND ${PIPELINE} --model ${WORK}/identified.json
  OUTPUT_VARIABLE out RESULT_VARIABLE rc ERROR_VARIABLE err)
message("${out}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "magctl-pipeline --model failed (${rc}): ${err}")
endif()
if(NOT out MATCHES "minimal realisation: 3 states")
  message(FATAL_ERROR "the identified BJ(2,1,1,2,2) model was not realised with 3 states")
endif()
