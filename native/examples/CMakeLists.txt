# Examples against small stand-ins for the SDK headers (stubs/): the SDKs are not installable
# here. With the real SDK, drop stubs/ from the include path and link its libraries instead
# (OpenHaptics: HD, HDU; CHAI3D: chai3d).
find_package(Threads REQUIRED)  # the stubs' scheduler / haptics thread
add_executable(xhap-example-openhaptics openhaptics_servo.c stubs/hd_stub.c)
target_include_directories(xhap-example-openhaptics PRIVATE stubs)
target_link_libraries(xhap-example-openhaptics PRIVATE xhap::xhap Threads::Threads)

include(CheckLanguage)
check_language(CXX)
if(CMAKE_CXX_COMPILER)
  enable_language(CXX)
  add_executable(xhap-example-chai3d chai3d_loop.cpp)
  set_target_properties(xhap-example-chai3d PROPERTIES CXX_STANDARD 11)
  target_include_directories(xhap-example-chai3d PRIVATE stubs)
  target_link_libraries(xhap-example-chai3d PRIVATE xhap::xhap Threads::Threads)
else()
  message(STATUS "no C++ compiler: the CHAI3D-style example is not built")
endif()
