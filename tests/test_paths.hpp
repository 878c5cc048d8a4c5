// The paths a test needs: the source tree, the build tree and the dvs executable. They come
// from one small source that CMake writes into the build tree (tests/CMakeLists.txt), not from
// compile definitions: a definition holding a path differs from clone to clone, and a compiler
// cache (scripts/build.sh uses ccache) would then miss every test source instead of that one.
#pragma once

namespace dvs::test {
const char* sourceDirForTests();
const char* binaryDir();
const char* dvsExe();
}  // namespace dvs::test

#define DVS_SOURCE_DIR_FOR_TESTS ::dvs::test::sourceDirForTests()
#define DVS_BINARY_DIR ::dvs::test::binaryDir()
#define DVS_EXE ::dvs::test::dvsExe()
