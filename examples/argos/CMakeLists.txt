# The endocrine ARGoS example: one plugin library with the foot-bot controllers generated from
# the Chapter 4 and Chapter 5 models and the foraging loop functions.
#
#   endocrine compile models/ch4/sleep.endo --target c -o examples/argos/build/generated/sleep_arbitration.h
#   endocrine compile models/ch5/hibas.endo --target c -o examples/argos/build/generated/hibas.h
#   cmake -S examples/argos -B examples/argos/build -DCMAKE_BUILD_TYPE=Release
#   cmake --build examples/argos/build
#
# (run_replicates.sh does all of this.) With ARGoS installed under a prefix other than /usr or
# /usr/local, give CMAKE_PREFIX_PATH=<prefix>/share/argos3/cmake:<prefix>.
cmake_minimum_required(VERSION 3.10)
project(endocrine_argos CXX)

set(CMAKE_CXX_STANDARD 11)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(ARGoS REQUIRED)
include_directories(SYSTEM ${ARGOS_INCLUDE_DIRS})
link_directories(${ARGOS_LIBRARY_DIR})
link_libraries(${ARGOS_LDFLAGS})

# The headers written by `endocrine compile --target c` (not committed: they are generated).
set(ENDOCRINE_GENERATED_DIR "${CMAKE_CURRENT_BINARY_DIR}/generated" CACHE PATH
    "where endocrine compile --target c wrote sleep_arbitration.h and hibas.h")
if(NOT EXISTS "${ENDOCRINE_GENERATED_DIR}/sleep_arbitration.h")
  message(FATAL_ERROR "no ${ENDOCRINE_GENERATED_DIR}/sleep_arbitration.h: run\n"
    "  endocrine compile models/ch4/sleep.endo --target c -o ${ENDOCRINE_GENERATED_DIR}/sleep_arbitration.h\n"
    "first (run_replicates.sh does it)")
endif()

set(SOURCES endocrine_footbot.cpp endocrine_loop_functions.cpp sleep_controller.cpp)
if(EXISTS "${ENDOCRINE_GENERATED_DIR}/hibas.h" AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/hibas_controller.cpp")
  list(APPEND SOURCES hibas_controller.cpp)
  # the two-area arena of Chapter 5: the family `area` has 2 members
  set_source_files_properties(hibas_controller.cpp PROPERTIES COMPILE_DEFINITIONS HIBAS_AREA_SIZE=2)
endif()

add_library(endocrine_argos MODULE ${SOURCES})
target_include_directories(endocrine_argos PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${ENDOCRINE_GENERATED_DIR})
target_compile_options(endocrine_argos PRIVATE -Wall -Wextra)
target_link_libraries(endocrine_argos
  argos3core_simulator
  argos3plugin_simulator_entities
  argos3plugin_simulator_footbot
  argos3plugin_simulator_genericrobot)
