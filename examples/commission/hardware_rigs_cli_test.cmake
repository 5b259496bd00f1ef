# magctl-commission --rig dt2823:... and comedi:... on a machine without the board: the real
# paths are built in and refuse naming why (exit 1, a rig fault), a bad spelling exits 2.
file(MAKE_DIRECTORY ${WORK})
file(WRITE ${WORK}/spec.json "{\"references\": [{\"type\": \"sine\", \"amplitude_um\": 20, \"frequency_hz\": 50}]}\n")
function(expect rig status regex)
  execute_process(COMMAND ${COMMISSION} --rig ${rig} --spec ${WORK}/spec.json --out ${WORK}/out
                  RESULT_VARIABLE st OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT st EQUAL status OR NOT "${out}${err}" MATCHES "${regex}")
    message(FATAL_ERROR "--rig ${rig}: expected exit ${status} matching '${regex}', got ${st}:\n${out}${err}")
  endif()
  if("${out}${err}" MATCHES "not built into this program")
    message(FATAL_ERROR "--rig ${rig}: still refused as not built in:\n${out}${err}")
  endif()
endfunction()
expect(dt2823:0x240@4000 1 "--rig dt2823:0x240@4000: LinuxPortIo: ioperm\\(0x0240, 16\\) failed|no DT2823 detected|port I/O .* is not available")
expect(dt2823:0x1000000000 2 "port base 0x1000000000 does not fit 16 bits")
expect(dt2823:0x240@fast 2 "@fast: the rate must be a number")
expect(comedi:/dev/comedi-missing 1 "comedi_open\\(/dev/comedi-missing\\) failed|built without comedilib")
