cmake_minimum_required(VERSION 3.21)
project(kdf_msgs C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/EngineState.msg"
  "msg/DrivetrainTorques.msg"
  "msg/ActuatorCommand.msg"
  "msg/ActuatorState.msg"
  "msg/OrderTrack.msg"
  "msg/RigMeasurement.msg"
  "msg/SampleBlock.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

# The PyPI ROS wheels were built in a manylinux container: their exported
# rosidl_generator_py targets name include directories under /opt/python/ that
# do not exist on the user's machine, and CMake's generate step fails on them.
# Point such targets at this interpreter's real include directories. Under a
# normal ROS install no target matches and this does nothing.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_kdf_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_kdf_target IN LISTS _kdf_imported)
  get_target_property(_kdf_includes ${_kdf_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_kdf_includes)
    set(_kdf_fixed "")
    set(_kdf_changed FALSE)
    foreach(_kdf_dir IN LISTS _kdf_includes)
      if(_kdf_dir MATCHES "^/opt/python/" AND NOT EXISTS "${_kdf_dir}")
        set(_kdf_changed TRUE)
        if(_kdf_dir MATCHES "numpy")
          list(APPEND _kdf_fixed ${Python3_NumPy_INCLUDE_DIRS})
        else()
          list(APPEND _kdf_fixed ${Python3_INCLUDE_DIRS})
        endif()
      else()
        list(APPEND _kdf_fixed "${_kdf_dir}")
      endif()
    endforeach()
    if(_kdf_changed)
      list(REMOVE_DUPLICATES _kdf_fixed)
      set_target_properties(${_kdf_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kdf_fixed}")
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
