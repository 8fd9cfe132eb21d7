# vbl info on a sequence with a gap: frames written by oiiotool (the peer tool), one line per
# frame, and the missing frame named.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
find_program(OIIOTOOL oiiotool REQUIRED)
foreach(f 0001 0002 0004)
  execute_process(COMMAND ${OIIOTOOL} --pattern constant:color=0.5,0.25,1 64x32 3 -d half
                          -o ${WORK}/probe.${f}.exr RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "oiiotool failed: ${rc}")
  endif()
endforeach()
execute_process(COMMAND ${VBL_BIN}/vbl info "${WORK}/probe.####.exr"
                OUTPUT_VARIABLE out RESULT_VARIABLE rc)
message("${out}")
if(NOT rc EQUAL 1)
  message(FATAL_ERROR "expected exit code 1 for a sequence with a gap, got ${rc}")
endif()
foreach(want "3 frames on disk" "     1  64 x 32 BGR half" "missing frames: 3")
  string(FIND "${out}" "${want}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "output lacks '${want}'")
  endif()
endforeach()
execute_process(COMMAND ${VBL_BIN}/vbl info "${WORK}/probe.%04d.exr" --frames 1-2
                OUTPUT_VARIABLE out RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "frames 1-2 are all there; exit code ${rc}\n${out}")
endif()
