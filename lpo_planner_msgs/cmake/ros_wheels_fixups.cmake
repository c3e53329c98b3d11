# Fix-ups for building this package against the ROS 2 Jazzy wheels from PyPI.
#
# Not used by CMakeLists.txt (which stays standard for a real ROS install): it is injected
# with -DCMAKE_PROJECT_INCLUDE=<this file>, by pyproject.toml (pip / scikit-build-core) or on
# the colcon command line (--cmake-args -DCMAKE_PROJECT_INCLUDE=...). CMake includes it at the
# end of the project() call, before any find_package().
#
# 1. The exported targets <pkg>::<pkg>__rosidl_generator_py of the message wheels name include
#    directories of the machine the wheels were built on (/opt/python/cp311-cp311/include/...),
#    which do not exist here; CMake refuses imported targets with non-existent include dirs at
#    generate time. Once the top-level CMakeLists.txt has run (cmake_language(DEFER), so after
#    every find_package()), drop those entries from every imported target.
# 2. Under scikit-build-core (SKBUILD defined) the interpreter's prefix (the virtual
#    environment, which is an ament prefix) is added to AMENT_PREFIX_PATH (for the ament index:
#    type supports) and CMAKE_PREFIX_PATH (for find_package), so a plain
#    `pip install --no-build-isolation ./lpo_planner_msgs` needs no environment variables.

if(CMAKE_VERSION VERSION_LESS 3.21)
  message(FATAL_ERROR "ros_wheels_fixups.cmake needs CMake >= 3.21 (cmake_language(DEFER)); "
                      "this is ${CMAKE_VERSION}")
endif()

if(SKBUILD)
  if(DEFINED Python_EXECUTABLE)
    set(_lpo_python "${Python_EXECUTABLE}")
  elseif(DEFINED Python3_EXECUTABLE)
    set(_lpo_python "${Python3_EXECUTABLE}")
  endif()
  if(DEFINED _lpo_python)
    execute_process(
      COMMAND "${_lpo_python}" -c "import sys; print(sys.prefix, end='')"
      OUTPUT_VARIABLE _lpo_prefix
      RESULT_VARIABLE _lpo_rc)
    if(_lpo_rc EQUAL 0 AND EXISTS "${_lpo_prefix}/share/ament_index")
      set(_lpo_ament "$ENV{AMENT_PREFIX_PATH}")
      string(REPLACE ":" ";" _lpo_ament_list "${_lpo_ament}")
      if(NOT _lpo_prefix IN_LIST _lpo_ament_list)
        if(_lpo_ament STREQUAL "")
          set(ENV{AMENT_PREFIX_PATH} "${_lpo_prefix}")
        else()
          set(ENV{AMENT_PREFIX_PATH} "${_lpo_prefix}:${_lpo_ament}")
        endif()
      endif()
      list(APPEND CMAKE_PREFIX_PATH "${_lpo_prefix}")
      message(STATUS "ros_wheels_fixups: ament prefix ${_lpo_prefix}")
    endif()
  endif()
endif()

function(_lpo_drop_missing_include_dirs directory)
  get_property(targets DIRECTORY "${directory}" PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs "${target}" INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(kept "")
    set(dropped "")
    foreach(dir IN LISTS dirs)
      # Keep generator expressions (evaluated later) and directories that exist.
      if(dir MATCHES "\\$<" OR EXISTS "${dir}")
        list(APPEND kept "${dir}")
      else()
        list(APPEND dropped "${dir}")
      endif()
    endforeach()
    if(dropped)
      set_property(TARGET "${target}" PROPERTY INTERFACE_INCLUDE_DIRECTORIES "${kept}")
      message(STATUS "ros_wheels_fixups: ${target}: dropped missing include dirs ${dropped}")
    endif()
  endforeach()
  get_property(subdirectories DIRECTORY "${directory}" PROPERTY SUBDIRECTORIES)
  foreach(subdirectory IN LISTS subdirectories)
    _lpo_drop_missing_include_dirs("${subdirectory}")
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}"
  CALL _lpo_drop_missing_include_dirs "${CMAKE_SOURCE_DIR}")
