cmake_minimum_required(VERSION 3.21)
project(af_hemo_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/HemodynamicState.msg"
  "msg/WaveformChunk.msg"
  "msg/BeatMetrics.msg"
  "msg/PatientEvent.msg"
  "msg/PatientInfo.msg"
  "srv/SetExercise.srv"
  "srv/SetHeartRate.srv"
  "srv/StartRecording.srv"
  DEPENDENCIES builtin_interfaces std_msgs
)

# PyPI-wheel ROS only: the wheels' exported *__rosidl_generator_py targets carry the include
# path of the machine that built them (/opt/python/...), which does not exist here. Point
# those targets at this interpreter's headers. On an apt install every path exists, so
# nothing is changed.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target ${_imported})
  if(_target MATCHES "__rosidl_generator_py$")
    get_target_property(_inc ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    foreach(_dir ${_inc})
      if(NOT EXISTS "${_dir}")
        set_property(TARGET ${_target} PROPERTY INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS}")
        break()
      endif()
    endforeach()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
