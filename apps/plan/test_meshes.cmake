# SPDX-License-Identifier: BSD-3-Clause
# Writes the meshes of cknn-plan's mesh-scene tests into DIR (cmake -DDIR=... -P): robot.obj, a
# unit cube centred on the origin; room.obj, a 10 x 10 floor (z from -0.5 to 0) with a 2 x 2 x 3
# pillar in its middle (x and y from 4 to 6); garbage.stl, a file no mesh reader accepts.
# Start 2,5,1 and goal 8,5,1 (identity rotation) are free; 5,5,1 is inside the pillar.

# Appends box LO..HI (three numbers each) to the OBJ text in variable OUT; BASE counts the
# vertices already in it and is advanced by 8.
function(append_box out base lo hi)
  set(text "${${out}}")
  foreach(corner RANGE 7)
    set(v "v")
    foreach(axis RANGE 2)
      math(EXPR bit "(${corner} >> ${axis}) & 1")
      if(bit)
        list(GET hi ${axis} c)
      else()
        list(GET lo ${axis} c)
      endif()
      string(APPEND v " ${c}")
    endforeach()
    string(APPEND text "${v}\n")
  endforeach()
  # Two triangles per face, corners numbered by bit 0 = x, 1 = y, 2 = z (OBJ counts from 1).
  foreach(face "0 2 6 4" "1 5 7 3" "0 4 5 1" "2 3 7 6" "0 1 3 2" "4 6 7 5")
    string(REPLACE " " ";" f "${face}")
    set(ids "")
    foreach(k ${f})
      math(EXPR id "${${base}} + ${k} + 1")
      list(APPEND ids ${id})
    endforeach()
    list(GET ids 0 a)
    list(GET ids 1 b)
    list(GET ids 2 c)
    list(GET ids 3 d)
    string(APPEND text "f ${a} ${b} ${c}\nf ${a} ${c} ${d}\n")
  endforeach()
  math(EXPR next "${${base}} + 8")
  set(${out} "${text}" PARENT_SCOPE)
  set(${base} ${next} PARENT_SCOPE)
endfunction()

file(MAKE_DIRECTORY "${DIR}")
set(robot "# cknn-plan test robot\n")
set(n 0)
append_box(robot n "-0.5;-0.5;-0.5" "0.5;0.5;0.5")
file(WRITE "${DIR}/robot.obj" "${robot}")

set(room "# cknn-plan test room\n")
set(n 0)
append_box(room n "0;0;-0.5" "10;10;0")
append_box(room n "4;4;0" "6;6;3")
file(WRITE "${DIR}/room.obj" "${room}")

file(WRITE "${DIR}/garbage.stl" "this is not a mesh\n")
