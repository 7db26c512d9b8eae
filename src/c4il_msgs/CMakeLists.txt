cmake_minimum_required(VERSION 3.16)
project(c4il_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/StepResult.msg"
  "msg/Action.msg"
  "msg/StepResultBatch.msg"
  "msg/ActionBatch.msg"
  "msg/CorrespondenceReward.msg"
  "msg/CorrespondenceRewardBatch.msg"
  "msg/NodePair.msg"
  "msg/Correspondence.msg"
  "srv/Reset.srv"
  DEPENDENCIES std_msgs builtin_interfaces
)

# The ROS 2 wheels on PyPI export *__rosidl_generator_py targets whose include directories are
# those of the machine that built the wheels (/opt/python/...). Where such a directory does not
# exist here, replace it with this interpreter's Python and NumPy headers. In a normal ROS 2
# install every directory exists and nothing changes. It runs after rosidl_generate_interfaces,
# which finds further packages (service_msgs, ...) itself.
if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.21)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  get_directory_property(imported_targets IMPORTED_TARGETS)
  foreach(target IN LISTS imported_targets)
    if(NOT target MATCHES "__rosidl_generator_py$")
      continue()
    endif()
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(fixed "")
    set(changed FALSE)
    foreach(dir IN LISTS dirs)
      if(EXISTS "${dir}")
        list(APPEND fixed "${dir}")
      else()
        set(changed TRUE)
      endif()
    endforeach()
    if(changed)
      list(APPEND fixed ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
    endif()
  endforeach()
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
