# Builds binaries/<platform>/<modelIdentifier>.<so|dylib|dll> of the FMU from the generic
# FMI layer (src/, include/) and one model folder (config.h, model.c).
#
#   cmake -S fmu -B build -DFMI_HEADERS_DIR=<folder with fmi2Functions.h>
#         -DFMU_BINARIES_DIR=<unzipped FMU>/binaries/<platform> [-DMODEL_BUILD_ID=<id>]
#         [-DMODEL=DroopMicrogrid|DroopMicrogridEMT] [-DSOLVER=solver|rosenbrock]
#         [-DMODEL_IDENTIFIER=<modelIdentifier>]
#   cmake --build build --config Release
#
# plant/build.py runs exactly this (CMake from PyPI, FMI headers from fmpy).
cmake_minimum_required(VERSION 3.16)
project(DroopMicrogrid LANGUAGES C)

set(MODEL DroopMicrogrid CACHE STRING "The model's source folder")
# src/<SOLVER>.c: "solver", explicit Dormand-Prince 5(4), or "rosenbrock", linearly
# implicit for stiff models (a model's config.h that needs it defines SOLVER_ROSENBROCK)
set(SOLVER solver CACHE STRING "The solver's source file in src/, without .c")
# the binary's name: the modelIdentifier of the model description (a generated
# microgrid other than the paper's has its own, DroopMicrogrid_<digest>)
set(MODEL_IDENTIFIER "${MODEL}" CACHE STRING "modelIdentifier, the binary's name")
set(FMI_HEADERS_DIR "" CACHE PATH "Folder holding the FMI 2.0 headers (fmi2Functions.h)")
set(FMU_BINARIES_DIR "${CMAKE_BINARY_DIR}/binaries" CACHE PATH "Where the binary goes")
set(MODEL_BUILD_ID "" CACHE STRING "Build identity stored in serialized FMU states")
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi2Functions.h")
  message(FATAL_ERROR "FMI_HEADERS_DIR must name a folder holding fmi2Functions.h")
endif()

add_library(${MODEL_IDENTIFIER} SHARED src/fmi2Functions.c src/ramps.c src/uptime.c
            src/${SOLVER}.c
            src/solver_common.c ${MODEL}/model.c)
# Only the FMI functions are exported: the sources themselves declare everything
# else hidden (include/internal.h), so a host's own build of the FMU's sources/
# hides them too; the preset here says the same for any file without it.
set_target_properties(${MODEL_IDENTIFIER} PROPERTIES
  PREFIX ""
  C_VISIBILITY_PRESET hidden
  C_STANDARD 99
  C_STANDARD_REQUIRED ON
  LIBRARY_OUTPUT_DIRECTORY "${FMU_BINARIES_DIR}"
  RUNTIME_OUTPUT_DIRECTORY "${FMU_BINARIES_DIR}")
foreach(config IN ITEMS DEBUG RELEASE RELWITHDEBINFO MINSIZEREL)
  set_target_properties(${MODEL_IDENTIFIER} PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY_${config} "${FMU_BINARIES_DIR}"
    RUNTIME_OUTPUT_DIRECTORY_${config} "${FMU_BINARIES_DIR}")
endforeach()
target_include_directories(${MODEL_IDENTIFIER} PRIVATE include ${MODEL} "${FMI_HEADERS_DIR}")
if(MODEL_BUILD_ID)
  target_compile_definitions(${MODEL_IDENTIFIER} PRIVATE "MODEL_BUILD_ID=\"${MODEL_BUILD_ID}\"")
endif()
if(MSVC)
  target_compile_options(${MODEL_IDENTIFIER} PRIVATE /W4 /WX)
else()
  target_compile_options(${MODEL_IDENTIFIER} PRIVATE -Wall -Wextra -Wpedantic -Werror)
endif()

# The binary must load into any host, not only one that already has libm loaded
# (Python does; a plain C importer does not): link libm explicitly, and refuse
# to link with any symbol left undefined.
if(UNIX AND NOT APPLE)
  target_link_libraries(${MODEL_IDENTIFIER} PRIVATE m)
  target_link_options(${MODEL_IDENTIFIER} PRIVATE "LINKER:--no-undefined")
endif()
