# libxhap: the receiver as a C library (docs/libxhap.md).
#
#   cmake -S native -B build && cmake --build build            # libxhap.so/.a, xhap-replay
#   cmake --install build --prefix /usr/local                   # + header, find_package, .pc
#
# The sources are the Python package's (src/xhap/realtime/native/): the same files the package
# compiles on first use, so the library and `xhap` agree bit for bit.
cmake_minimum_required(VERSION 3.16)
project(xhap VERSION 0.3.0 DESCRIPTION "haptic packet-loss restoration for 1 kHz loops"
        LANGUAGES C)

set(XHAP_ARCH "native" CACHE STRING
    "-march for the xhap kernel: native (tune for the build machine, AVX-512 where it has it; the \
Python package's choice), a baseline such as x86-64-v3 for a package run elsewhere, or empty")
option(XHAP_BUILD_EXAMPLES "build the OpenHaptics- and CHAI3D-style examples" ON)
option(XHAP_SANITIZE "build with AddressSanitizer and UBSan" OFF)

set(XHAP_SRC "${CMAKE_CURRENT_SOURCE_DIR}/../src/xhap/realtime/native" CACHE PATH
    "the C sources (the Python package's)")
if(NOT EXISTS "${XHAP_SRC}/include/xhap.h")
  message(FATAL_ERROR "libxhap sources not found in ${XHAP_SRC}")
endif()
include(GNUInstallDirs)

set(XHAP_SOURCES ${XHAP_SRC}/libxhap.c ${XHAP_SRC}/models.c ${XHAP_SRC}/bundle.c
    ${XHAP_SRC}/xhap_kernel.c)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)            # ISO C99
set(CMAKE_C_VISIBILITY_PRESET hidden)  # only the XHAP_API functions are exported
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # the kernel's flags are the native backend's (xhap.realtime.native.native_flags): the
  # reductions vectorise; the other files keep numpy's rounding order
  # A CPU without an extension the kernel was built for is refused at xhap_open (the kernel
  # lists them in xhapk_isa), never an illegal instruction in the servo thread.
  set(kernel_flags -O3 -fno-math-errno -fno-trapping-math -fno-signed-zeros -fassociative-math)
  include(CheckCCompilerFlag)
  if(XHAP_ARCH)
    check_c_compiler_flag(-march=${XHAP_ARCH} XHAP_HAS_MARCH)
    if(NOT XHAP_HAS_MARCH)
      message(FATAL_ERROR "the compiler refuses -march=${XHAP_ARCH} (set XHAP_ARCH)")
    endif()
    list(APPEND kernel_flags -march=${XHAP_ARCH})
    check_c_compiler_flag(-mprefer-vector-width=512 XHAP_HAS_VECTOR_WIDTH)
    if(XHAP_HAS_VECTOR_WIDTH)
      list(APPEND kernel_flags -mprefer-vector-width=512)
    endif()
  endif()
  set_source_files_properties(${XHAP_SRC}/xhap_kernel.c PROPERTIES COMPILE_OPTIONS
                              "${kernel_flags}")
  # clang contracts a*b+c into an FMA even in ISO C: the other files must round as numpy does
  set_source_files_properties(${XHAP_SRC}/libxhap.c ${XHAP_SRC}/models.c ${XHAP_SRC}/bundle.c
                              PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
  set(common_flags -Wall -Wextra)
  if(XHAP_SANITIZE)
    list(APPEND common_flags -fsanitize=address,undefined -fno-sanitize-recover=all
         -fno-omit-frame-pointer -g)
    add_link_options(-fsanitize=address,undefined)
  endif()
  add_compile_options(${common_flags})
endif()

find_library(XHAP_LIBM m)

add_library(xhap SHARED ${XHAP_SOURCES})
add_library(xhap_static STATIC ${XHAP_SOURCES})
foreach(t xhap xhap_static)
  target_include_directories(${t} PUBLIC $<BUILD_INTERFACE:${XHAP_SRC}/include>
                                         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_definitions(${t} PRIVATE _POSIX_C_SOURCE=200809L)
  if(XHAP_LIBM)
    target_link_libraries(${t} PUBLIC m)
  endif()
endforeach()
# 0.x: a minor release may change the ABI (xhap_info_t), so the soname carries the minor
set_target_properties(xhap PROPERTIES VERSION ${PROJECT_VERSION}
                      SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
                      PUBLIC_HEADER ${XHAP_SRC}/include/xhap.h)
set_target_properties(xhap_static PROPERTIES OUTPUT_NAME xhap POSITION_INDEPENDENT_CODE ON)
add_library(xhap::xhap ALIAS xhap)
add_library(xhap::xhap_static ALIAS xhap_static)

add_executable(xhap-replay ${XHAP_SRC}/replay.c ${XHAP_SRC}/tool_csv.c)
target_link_libraries(xhap-replay PRIVATE xhap_static)
# the UDP demo's operator loop in C
add_executable(xhap-operator ${XHAP_SRC}/operator.c ${XHAP_SRC}/tool_csv.c)
target_include_directories(xhap-operator PRIVATE ${XHAP_SRC})
target_link_libraries(xhap-operator PRIVATE xhap_static)
add_executable(xhap-fuzz ${XHAP_SRC}/fuzz_bundle.c)    # for the sanitizer build; not installed
target_include_directories(xhap-fuzz PRIVATE ${XHAP_SRC})
target_link_libraries(xhap-fuzz PRIVATE xhap_static)

if(XHAP_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# ---- install: library, header, find_package(xhap), pkg-config -----------------------------
install(TARGETS xhap xhap_static xhap-replay xhap-operator EXPORT xhapTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT xhapTargets NAMESPACE xhap:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/xhap)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/xhapConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/xhapConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/xhap)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/xhapConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/xhapConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/xhapConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/xhap)
# a relocatable .pc: its prefix is found from the file's own place (pkg-config's ${pcfiledir}),
# so `cmake --install build --prefix P` with any P gives the right flags
file(RELATIVE_PATH XHAP_PC_UP "${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig" "${CMAKE_INSTALL_PREFIX}")
string(REGEX REPLACE "/$" "" XHAP_PC_UP "${XHAP_PC_UP}")
foreach(d LIBDIR INCLUDEDIR)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_${d}}")
    set(XHAP_PC_${d} "${CMAKE_INSTALL_${d}}")
  else()
    set(XHAP_PC_${d} "\${prefix}/${CMAKE_INSTALL_${d}}")
  endif()
endforeach()
configure_file(xhap.pc.in ${CMAKE_CURRENT_BINARY_DIR}/xhap.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/xhap.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
